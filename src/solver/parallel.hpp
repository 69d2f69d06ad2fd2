// Below this many items a loop runs on one thread: the fork/join of an OpenMP
// region (microseconds, far more when the cores are shared) would cost more than
// the work. Results do not depend on it (every reduction has a fixed order).
#pragma once
#include <algorithm>
#include <cstddef>
#include <cstdint>

namespace tangle {
inline constexpr std::size_t kMinParallel = 2048;
// The same for the loops over particles glued from pieces (the cross), whose step costs
// ~30 x a sphere's (a dozen piece pairs through the narrow phase, ~2.5 us per cross):
// from 128 of them the work of a loop (~300 us) dwarfs a fork/join (3-13 us measured).
// The demo's ~250 crosses were stepped on one thread below the sphere threshold.
inline constexpr std::size_t kMinParallelBodies = 128;

// The first of n items in thread t's share of nth contiguous shares of equal cost:
// prefix[i] is the cost of items [0, i) (prefix[0] = 0, prefix[n] the total). The share
// starts at the first item whose prefix reaches t / nth of the total, so shares cover
// the items in order, and each holds its ideal cost within one item's. Thread t's share
// is [cost_share_start(.., t, ..), cost_share_start(.., t + 1, ..)).
inline std::size_t cost_share_start(const std::uint64_t* prefix, std::size_t n, std::size_t t,
                                    std::size_t nth) {
  if (t == 0) return 0;
  if (t >= nth) return n;
  const std::uint64_t total = prefix[n];
  // floor(total t / nth) without overflow.
  const std::uint64_t target = total / nth * t + total % nth * t / nth;
  return static_cast<std::size_t>(std::lower_bound(prefix, prefix + n + 1, target) - prefix);
}
}

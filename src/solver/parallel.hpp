// Below this many items a loop runs on one thread: the fork/join of an OpenMP
// region (microseconds, far more when the cores are shared) would cost more than
// the work. Results do not depend on it (every reduction has a fixed order).
#pragma once
#include <cstddef>

namespace tangle {
inline constexpr std::size_t kMinParallel = 2048;
// The same for the loops over particles glued from pieces (the cross), whose step costs
// ~30 x a sphere's (a dozen piece pairs through the narrow phase, ~2.5 us per cross):
// from 128 of them the work of a loop (~300 us) dwarfs a fork/join (3-13 us measured).
// The demo's ~250 crosses were stepped on one thread below the sphere threshold.
inline constexpr std::size_t kMinParallelBodies = 128;
}

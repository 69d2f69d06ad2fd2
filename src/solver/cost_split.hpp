// System::cost_split, the force loops' split of their items over the threads by cost:
// included by the two translation units of the force loops (system.cpp, the generic
// groups; sphere_forces.cpp, the sphere rows).
#pragma once
#include <omp.h>

#include <cstdint>
#include <utility>

#include "solver/parallel.hpp"
#include "solver/system.hpp"

namespace tangle {

// This thread's range of n_items (inside the parallel region; every thread of the team
// calls it, once): the ranges split the items in order into equal shares of their cost,
// cost(i) for item i, by the items' cost at the last force evaluation. split_cost_ holds
// the prefix sums: each thread sums its static share of the items, then the shares'
// offsets are added. The split is kept for a few force evaluations (split_fresh_, decided
// by prepare_split before the region, which sizes the arrays), and reused only by a team
// of the size it was made for (with OMP_DYNAMIC a team can be smaller than the largest).
// Which thread computes an item changes no result.
template <class Cost>
std::pair<std::size_t, std::size_t> System::cost_split(std::size_t n_items, Cost&& cost) {
  const std::size_t n = n_items;
  const std::size_t nth = static_cast<std::size_t>(omp_get_num_threads());
  if (nth == 1) return {0, n};
  const std::size_t tid = static_cast<std::size_t>(omp_get_thread_num());
  std::size_t* starts = split_starts_.data();  // nth + 1
  // Every thread of the team decides alike.
  if (!split_fresh_ && split_threads_ == nth) return {starts[tid], starts[tid + 1]};
  std::uint64_t* prefix = split_cost_.data();  // n + 1, element 0 zero
  std::uint64_t* part = cost_part_.data();
  const std::size_t c0 = n * tid / nth, c1 = n * (tid + 1) / nth;
  std::uint64_t sum = 0;
  for (std::size_t i = c0; i < c1; ++i) {
    sum += cost(i);
    prefix[i + 1] = sum;
  }
  part[tid + 1] = sum;
#pragma omp barrier
  std::uint64_t offset = 0;
  for (std::size_t t = 0; t < tid; ++t) offset += part[t + 1];
  for (std::size_t i = c0; i < c1; ++i) prefix[i + 1] += offset;
#pragma omp barrier
  auto start = [&](std::size_t t) { return cost_share_start(prefix, n, t, nth); };  // parallel.hpp
  // (Each bound written by one thread; read again only in a later region.)
  if (tid == 0) {
    starts[0] = 0;
    split_threads_ = nth;
  }
  starts[tid + 1] = start(tid + 1);
  return {start(tid), starts[tid + 1]};
}

}  // namespace tangle

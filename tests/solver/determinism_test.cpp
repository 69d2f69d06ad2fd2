// Determinism is first-class (DESIGN.md decision 3): the same bits for 1 and 2
// threads, and for any storage order of the particles (what a re-sort by cell or a
// restart from a checkpoint changes).
#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numeric>
#include <random>

#include "solver/parallel.hpp"
#include "solver/scenes.hpp"
#include "support/state_by_id.hpp"

namespace tangle {
namespace {

using test::StateById;
using test::by_id;
using test::bit_differences;

// A packing of 5000 spheres falling from its lattice into contact (15 ms). With
// rolling friction the rows are the full layout; without it the lean one, whose force
// loop is a separate, vectorised path (solver/sphere_forces.cpp: lanes, rows
// partitioned by touching, padded incidence lists).
System falling_spheres(bool rolling) {
  System s;
  PackingSpec p;
  p.count = 5000;
  p.radius = 1e-3;
  p.aspect = 1.0;
  build_sphere_packing(s, p, false);
  if (rolling) {
    s.particle_particle.mu_r = 0.1;  // exercise the rolling terms too
    s.particle_wall.mu_r = 0.1;
  }
  s.prepare();
  for (int k = 0; k < 7000; ++k) s.step();  // contacts with history exist from here on
  return s;
}
const System& settling_start() {
  static System sys = falling_spheres(true);
  return sys;
}

// A copy whose storage is permuted at random, with the history carried by ids and the
// lists rebuilt: what a re-sort or a restart from a checkpoint does.
System shuffled_copy(const System& start, std::uint64_t seed) {
  System s = start;
  const std::vector<KeyedHistory> hist = s.history();
  std::vector<std::uint32_t> perm(s.store.size());
  std::iota(perm.begin(), perm.end(), 0u);
  std::mt19937_64 rng(seed);
  std::shuffle(perm.begin(), perm.end(), rng);
  s.store.permute(perm);
  s.contacts = ContactSet{};
  s.prepare(hist, /*forces_valid=*/true);
  return s;
}

StateById run_steps(System s, int threads, int steps) {
  const int saved = omp_get_max_threads();
  omp_set_num_threads(threads);
  for (int k = 0; k < steps; ++k) s.step();
  omp_set_num_threads(saved);
  return by_id(s);
}

TEST(Determinism, SameBitsForOneAndTwoThreads) {
  const System& start = settling_start();
  ASSERT_GT(start.diagnostics().contacts, 1000u) << "the packing should be in contact already";
  const StateById one = run_steps(start, 1, 2000);
  const StateById two = run_steps(start, 2, 2000);
  EXPECT_EQ(bit_differences(one, two), 0u);
  // And the run did move: the comparison is not between two frozen states.
  const StateById initial = by_id(start);
  EXPECT_GT(bit_differences(one, initial), start.store.size() / 2);
}

TEST(Determinism, SameBitsForAnyStorageOrder) {
  const System& start = settling_start();
  ASSERT_FALSE(start.history().empty());
  const System shuffled = shuffled_copy(start, 3);
  const StateById a = run_steps(start, 2, 500);
  const StateById b = run_steps(shuffled, 2, 500);
  EXPECT_EQ(bit_differences(a, b), 0u);
}

TEST(Determinism, LeanSpheresSameBitsForThreadsAndStorageOrder) {
  const System start = falling_spheres(false);
  ASSERT_TRUE(start.contacts.lean());
  ASSERT_GT(start.diagnostics().contacts, 1000u) << "the packing should be in contact already";
  const std::uint64_t rebuilds = start.rebuild_count;
  System one_sys = start;
  const int saved = omp_get_max_threads();
  omp_set_num_threads(1);
  for (int k = 0; k < 2000; ++k) one_sys.step();
  omp_set_num_threads(saved);
  // Contacts open and close and the lists are rebuilt while the packing settles: the
  // zero rows, the partition of the rows and the padding all take part.
  EXPECT_GT(one_sys.rebuild_count, rebuilds);
  const StateById one = by_id(one_sys);
  const StateById two = run_steps(start, 2, 2000);
  EXPECT_EQ(bit_differences(one, two), 0u);
  // Three threads: the pair loop's rows split by their cost (cost_split, in granules of
  // rows, made again every 16 steps and after each rebuild) with shares that do not divide.
  EXPECT_EQ(bit_differences(one, run_steps(start, 3, 2000)), 0u);
  EXPECT_GT(bit_differences(one, by_id(start)), start.store.size() / 2);
  EXPECT_EQ(bit_differences(run_steps(start, 2, 500), run_steps(shuffled_copy(start, 4), 1, 500)), 0u);
}

// 200 crosses (Table I) thrown at 0.3 m/s into each other in a 6 x 6 cm column: the
// narrow phase with its caches (separating axis, GJK simplex) and the merge.
const System& cross_start() {
  static System sys = [] {
    System s;
    use_paper_crosses(s);
    add_box_walls(s, 0.06, 0.06, 0.3);
    std::mt19937_64 rng(11);
    fill_lattice(s, 0, 200, Vec3::Zero(), Vec3(0.06, 0.06, 0.0), 0.0, 0.3, rng);
    s.prepare();
    for (int k = 0; k < 6000; ++k) s.step();
    return s;
  }();
  return sys;
}

TEST(Determinism, CrossesSameBitsForThreadsAndStorageOrder) {
  const System& start = cross_start();
  // Collisions are brief at these speeds: what matters is that every narrow-phase
  // level and the caches have been exercised before and during the comparison.
  ASSERT_GT(start.narrow_stats.gjk_warm, 1000u);
  ASSERT_GT(start.narrow_stats.sat_cached + start.narrow_stats.sat_full, 1000u);
  const StateById one = run_steps(start, 1, 1500);
  const StateById two = run_steps(start, 2, 1500);
  EXPECT_EQ(bit_differences(one, two), 0u);
  // Three threads: the force loop's split of the groups by their cost (System::group_split,
  // made again every 16 steps and after each rebuild) with shares that do not divide.
  EXPECT_EQ(bit_differences(one, run_steps(start, 3, 1500)), 0u);

  EXPECT_EQ(bit_differences(one, run_steps(shuffled_copy(start, 5), 1, 1500)), 0u);
  EXPECT_GT(bit_differences(one, by_id(start)), start.store.size() / 2);
}

TEST(Determinism, PointModelCrossesSameBitsForThreads) {
  // The paper's point contacts (ContactModel::Point): the same bits on 1 and 2 threads, and
  // another trajectory than the patch's from the same start (for the crosses that touch
  // face to face in these 500 steps: 37 of the 200).
  System start = cross_start();
  start.params.contact_model = ContactModel::Point;
  const StateById one = run_steps(start, 1, 500);
  EXPECT_EQ(bit_differences(one, run_steps(start, 2, 500)), 0u);
  EXPECT_GT(bit_differences(one, run_steps(cross_start(), 1, 500)), 20u);
}

TEST(Determinism, CoinsAndCrossesSameBitsForThreadsAndStorageOrder) {
  // The cylinders' flat contacts (contact_patch.hpp: cylinder_plane_patch, round_pair_patch):
  // four stacks of ten coins (Fig. 17's), tilted by up to 1e-3 rad and shaken at up to
  // 0.02 m/s, 50 um apart, falling onto the floor and onto each other, and 20 crosses dropped on top of
  // them: caps on the floor, on caps and on the crosses' arms. The same bits on 1, 2 and 3
  // threads and for another storage order.
  System s;
  use_paper_crosses(s);
  const double r = 0.5 * std::hypot(0.027, 0.002);
  s.types.push_back(make_composite_type("coin", {cylinder_piece(r, 0.0015, default_crust(0.003))}, 770.0));
  add_box_walls(s, 0.06, 0.06, 0.3);
  std::mt19937_64 rng(12);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int stack = 0; stack < 4; ++stack)
    for (int k = 0; k < 10; ++k) {
      const Vec3 at(0.015 + 0.03 * (stack % 2) + 1e-3 * u(rng), 0.015 + 0.03 * (stack / 2) + 1e-3 * u(rng),
                    0.00155 + 0.00305 * k);
      s.store.add(1, at, Quat(Eigen::AngleAxisd(1e-3 * u(rng), Vec3(u(rng), u(rng), 0.0).normalized())));
      s.store.v.back() = 0.02 * Vec3(u(rng), u(rng), u(rng));
    }
  fill_lattice(s, 0, 20, Vec3(0.0, 0.0, 0.05), Vec3(0.06, 0.06, 0.0), 0.0, 0.3, rng);
  s.prepare();
  for (int k = 0; k < 6000; ++k) s.step();
  ASSERT_GE(s.diagnostics().contacts, 15u);  // caps on caps (20 at this moment)
  ASSERT_GE(s.diagnostics().wall_contacts, 4u);
  const StateById one = run_steps(s, 1, 400);
  EXPECT_EQ(bit_differences(one, run_steps(s, 2, 400)), 0u);
  EXPECT_EQ(bit_differences(one, run_steps(s, 3, 400)), 0u);
  EXPECT_EQ(bit_differences(one, run_steps(shuffled_copy(s, 6), 1, 400)), 0u);
  EXPECT_GT(bit_differences(one, by_id(s)), s.store.size() / 2);
}

TEST(Determinism, CostSharesCoverTheItemsInOrderAndBalanceTheirCost) {
  // cost_share_start (solver/parallel.hpp), the force loop's split of the groups: for any
  // costs and thread count the shares are contiguous, in order, cover every item once, and
  // each holds its ideal share of the cost within the largest item's cost (plus one: the
  // shares' bounds are floors of the total's fractions).
  std::mt19937_64 rng(3);
  for (int trial = 0; trial < 200; ++trial) {
    const std::size_t n = trial % 7 == 0 ? trial % 3 : 1 + rng() % 500;
    const std::size_t nth = 1 + rng() % 17;
    std::vector<std::uint64_t> prefix(n + 1, 0);
    std::uint64_t largest = 0;
    for (std::size_t i = 0; i < n; ++i) {
      // Mostly cheap items with runs of dear ones (a pile's touching contacts).
      const std::uint64_t c = (i / 40) % 3 == 0 ? 2 + 40 * (rng() % 4) : 2 + rng() % 3;
      largest = std::max(largest, c);
      prefix[i + 1] = prefix[i] + c;
    }
    const double ideal = static_cast<double>(prefix[n]) / static_cast<double>(nth);
    std::size_t covered = 0;
    for (std::size_t t = 0; t < nth; ++t) {
      const std::size_t a = cost_share_start(prefix.data(), n, t, nth);
      const std::size_t b = cost_share_start(prefix.data(), n, t + 1, nth);
      ASSERT_EQ(a, covered) << "n " << n << " threads " << nth << " share " << t;
      ASSERT_LE(a, b);
      covered = b;
      const double share = static_cast<double>(prefix[b] - prefix[a]);
      EXPECT_LE(std::abs(share - ideal), static_cast<double>(largest + 1))
          << "n " << n << " threads " << nth << " share " << t;
    }
    EXPECT_EQ(covered, n);
  }
}

}  // namespace
}  // namespace tangle

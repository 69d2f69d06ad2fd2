// The linked-cell broad phase against all pairs (fast path vs brute force, in the
// manner of MESA-PD's LinkedCellsVsBruteForce): CellGrid::sort + find_pairs must
// give exactly the pair set of brute_force_pairs, once the sorted indices are mapped
// back through the permutation, on packings that stress it: varied radii, uniform
// and clustered, several margins, a jittered lattice (particles on cell faces), and
// a stray particle far away that forces the grid to coarsen.
#include "broadphase/cell_grid.hpp"

#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <random>
#include <vector>

#include "support/fp_exceptions.hpp"

namespace tangle {
namespace {

struct Packing {
  std::vector<Vec3> x;
  std::vector<double> r;
  double r_max = 0;
};

// Radii uniform in [r0 / 2, 3 r0 / 2] (a 3:1 polydispersity) [m].
double draw_radius(std::mt19937_64& rng, double r0) {
  return std::uniform_real_distribution<double>(0.5 * r0, 1.5 * r0)(rng);
}

// n particles uniform in a cube sized for a solid fraction of about `phi` (overlaps
// allowed: a broad phase does not care).
Packing uniform_packing(std::size_t n, double r0, double phi, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  Packing p;
  const double edge = std::cbrt(n * 4.18879 * r0 * r0 * r0 / phi);
  std::uniform_real_distribution<double> u(0.0, edge);
  for (std::size_t i = 0; i < n; ++i) {
    p.x.emplace_back(u(rng), u(rng), u(rng));
    p.r.push_back(draw_radius(rng, r0));
    p.r_max = std::max(p.r_max, p.r.back());
  }
  return p;
}

// n particles in a few Gaussian blobs of different widths: dense cores, empty space
// between them, so some cells hold dozens of particles and most hold none.
Packing clustered_packing(std::size_t n, double r0, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  Packing p;
  const Vec3 centres[] = {{0, 0, 0}, {40 * r0, 0, 0}, {0, 60 * r0, 10 * r0},
                          {25 * r0, 25 * r0, -30 * r0}, {-50 * r0, -20 * r0, 5 * r0}};
  const double sigmas[] = {4 * r0, 8 * r0, 2 * r0, 12 * r0, 6 * r0};
  std::uniform_int_distribution<int> pick(0, 4);
  std::normal_distribution<double> g(0.0, 1.0);
  for (std::size_t i = 0; i < n; ++i) {
    const int c = pick(rng);
    p.x.push_back(centres[c] + sigmas[c] * Vec3(g(rng), g(rng), g(rng)));
    p.r.push_back(draw_radius(rng, r0));
    p.r_max = std::max(p.r_max, p.r.back());
  }
  return p;
}

// A simple cubic lattice with spacing equal to the minimum cell edge, jittered by
// 1e-3 of it: rows of particles sit right on the cell faces.
Packing lattice_packing(int side, double r0, double margin, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  Packing p;
  const double a = 2.0 * r0 + margin;
  std::uniform_real_distribution<double> j(-1e-3 * a, 1e-3 * a);
  for (int k = 0; k < side; ++k)
    for (int jy = 0; jy < side; ++jy)
      for (int i = 0; i < side; ++i) {
        p.x.emplace_back(i * a + j(rng), jy * a + j(rng), k * a + j(rng));
        p.r.push_back(r0);
      }
  p.r_max = r0;
  return p;
}

// Checks perm, runs the grid on the permuted copy and returns its pairs in the
// original indexing, sorted; also checks each pair is (i < j) in sorted indexing and
// truly within the cut-off.
std::vector<IndexPair> grid_pairs(const Packing& p, double margin, CellGrid& grid,
                                  std::vector<std::uint32_t>& perm, double min_cell = -1.0) {
  const std::size_t n = p.x.size();
  if (min_cell < 0.0) min_cell = 2.0 * p.r_max + margin;  // as System::rebuild
  grid.sort(p.x, min_cell, perm);

  // A valid permutation: every old index exactly once.
  EXPECT_EQ(perm.size(), n);
  std::vector<char> seen(n, 0);
  for (std::uint32_t k : perm) {
    EXPECT_LT(k, n);
    if (k < n) {
      EXPECT_EQ(seen[k], 0) << "index " << k << " appears twice";
      seen[k] = 1;
    }
  }
  EXPECT_GE(grid.cell_size(), min_cell);

  std::vector<Vec3> xs(n);
  std::vector<double> rs(n);
  for (std::size_t k = 0; k < n; ++k) {
    xs[k] = p.x[perm[k]];
    rs[k] = p.r[perm[k]];
  }
  std::vector<IndexPair> sorted_pairs;
  grid.find_pairs(xs, rs, margin, sorted_pairs);
  std::vector<IndexPair> out;
  out.reserve(sorted_pairs.size());
  for (const auto& [i, j] : sorted_pairs) {
    EXPECT_LT(i, j);
    const double cut = rs[i] + rs[j] + margin;
    EXPECT_LT((xs[i] - xs[j]).squaredNorm(), cut * cut * (1.0 + 1e-12));
    out.emplace_back(std::min(perm[i], perm[j]), std::max(perm[i], perm[j]));
  }
  std::sort(out.begin(), out.end());
  return out;
}

std::vector<IndexPair> reference_pairs(const Packing& p, double margin) {
  std::vector<IndexPair> ref;
  brute_force_pairs(p.x, p.r, margin, ref);
  std::sort(ref.begin(), ref.end());
  return ref;
}

// Exact equality of the sets (no tolerance: the same strict inequality on the same
// doubles; random positions sit nowhere near a rounding tie), and no duplicates.
void expect_same_pairs(const std::vector<IndexPair>& got, const std::vector<IndexPair>& ref) {
  EXPECT_TRUE(std::adjacent_find(got.begin(), got.end()) == got.end()) << "duplicate pairs";
  ASSERT_EQ(got.size(), ref.size());
  std::vector<IndexPair> missing, extra;
  std::set_difference(ref.begin(), ref.end(), got.begin(), got.end(), std::back_inserter(missing));
  std::set_difference(got.begin(), got.end(), ref.begin(), ref.end(), std::back_inserter(extra));
  EXPECT_TRUE(missing.empty()) << missing.size() << " pairs missing, first (" << missing[0].first
                               << ", " << missing[0].second << ")";
  EXPECT_TRUE(extra.empty()) << extra.size() << " extra pairs";
}

constexpr double kR0 = 1e-3;

TEST(CellGrid, UniformPackingsMatchBruteForce) {
  for (std::size_t n : {2000u, 5000u}) {
    for (double phi : {0.05, 0.3}) {
      const Packing p = uniform_packing(n, kR0, phi, 11 + n);
      for (double margin : {0.0, 0.1 * kR0, 0.5 * kR0, 2.0 * kR0}) {
        CellGrid grid;
        std::vector<std::uint32_t> perm;
        const auto got = grid_pairs(p, margin, grid, perm);
        const auto ref = reference_pairs(p, margin);
        EXPECT_GT(ref.size(), 0u);
        SCOPED_TRACE(testing::Message() << "n " << n << " phi " << phi << " margin " << margin);
        expect_same_pairs(got, ref);
      }
    }
  }
}

TEST(CellGrid, ClusteredPackingsMatchBruteForce) {
  for (std::uint64_t seed : {1u, 2u}) {
    const Packing p = clustered_packing(4000, kR0, seed);
    for (double margin : {0.0, 0.2 * kR0, 1.0 * kR0}) {
      CellGrid grid;
      std::vector<std::uint32_t> perm;
      const auto got = grid_pairs(p, margin, grid, perm);
      SCOPED_TRACE(testing::Message() << "seed " << seed << " margin " << margin);
      expect_same_pairs(got, reference_pairs(p, margin));
    }
  }
}

// A cell edge larger than the minimum (the caller may ask for a coarser grid) must
// change nothing.
TEST(CellGrid, CoarserCellsMatchBruteForce) {
  const Packing p = uniform_packing(3000, kR0, 0.2, 5);
  const double margin = 0.3 * kR0;
  const auto ref = reference_pairs(p, margin);
  for (double factor : {1.0, 1.7, 4.0}) {
    CellGrid grid;
    std::vector<std::uint32_t> perm;
    SCOPED_TRACE(testing::Message() << "cell factor " << factor);
    expect_same_pairs(grid_pairs(p, margin, grid, perm, factor * (2.0 * p.r_max + margin)), ref);
  }
}

TEST(CellGrid, JitteredLatticeOnCellFacesMatchesBruteForce) {
  const double margin = 0.1 * kR0;
  const Packing p = lattice_packing(15, kR0, margin, 3);  // 3375 particles
  CellGrid grid;
  std::vector<std::uint32_t> perm;
  const auto got = grid_pairs(p, margin, grid, perm);
  const auto ref = reference_pairs(p, margin);
  // The spacing equals the cut-off, so the jitter puts about half of the 9450
  // lattice bonds inside it (4693 here): a non-trivial set.
  EXPECT_GT(ref.size(), 3u * 14u * 15u * 15u / 4u);
  expect_same_pairs(got, ref);
}

// The permutation is stable within a cell and groups the particles by cell: sorting
// an already sorted copy again gives the identity.
TEST(CellGrid, SortIsIdempotent) {
  const Packing p = uniform_packing(2000, kR0, 0.2, 9);
  CellGrid grid;
  std::vector<std::uint32_t> perm;
  grid.sort(p.x, 2.0 * p.r_max, perm);
  std::vector<Vec3> xs(p.x.size());
  for (std::size_t k = 0; k < xs.size(); ++k) xs[k] = p.x[perm[k]];
  std::vector<std::uint32_t> perm2;
  grid.sort(xs, 2.0 * p.r_max, perm2);
  for (std::size_t k = 0; k < perm2.size(); ++k) ASSERT_EQ(perm2[k], k);
}

// A stray particle a kilometre away (along one axis, then along the diagonal, which
// would ask for ~1e18 cells at the nominal edge) must not blow up the grid: the cell
// count stays within the documented cap of about 2 N + 64, and the pairs stay exact.
TEST(CellGrid, FarStrayParticleDoesNotExplodeTheCellCount) {
  for (const Vec3& far : {Vec3(1e3, 0, 0), Vec3(1e3, 1e3, 1e3), Vec3(-1e3, 5e2, -2e2)}) {
    Packing p = uniform_packing(2000, kR0, 0.2, 21);
    p.x.push_back(far);
    p.r.push_back(kR0);
    const double margin = 0.2 * kR0;
    CellGrid grid;
    std::vector<std::uint32_t> perm;
    const auto got = grid_pairs(p, margin, grid, perm);
    const std::size_t n = p.x.size();
    SCOPED_TRACE(testing::Message() << "stray at " << far.transpose());
    EXPECT_LE(grid.cell_count(), 2 * n + 64);
    EXPECT_EQ(grid.cell_count(),
              static_cast<std::size_t>(grid.nx()) * grid.ny() * grid.nz());
    expect_same_pairs(got, reference_pairs(p, margin));
  }
}

// The pair list is the same, in the same order, for 1 and 2 threads (per-thread
// buffers concatenated in thread order over contiguous blocks of cells).
// The packing sorted by the grid's cells (what System does before find_pairs).
struct Sorted {
  std::vector<Vec3> x;
  std::vector<double> r;
};
Sorted sort_into(CellGrid& grid, const Packing& p, double margin) {
  std::vector<std::uint32_t> perm;
  grid.sort(p.x, 2.0 * p.r_max + margin, perm);
  Sorted s{std::vector<Vec3>(p.x.size()), std::vector<double>(p.x.size())};
  for (std::size_t k = 0; k < s.x.size(); ++k) {
    s.x[k] = p.x[perm[k]];
    s.r[k] = p.r[perm[k]];
  }
  return s;
}

TEST(CellGrid, SamePairListForOneAndTwoThreads) {
  const Packing p = clustered_packing(5000, kR0, 4);
  const double margin = 0.2 * kR0;
  const int saved = omp_get_max_threads();
  std::vector<std::vector<IndexPair>> lists;
  for (int threads : {1, 2}) {
    omp_set_num_threads(threads);
    CellGrid grid;
    const Sorted s = sort_into(grid, p, margin);
    lists.emplace_back();
    grid.find_pairs(s.x, s.r, margin, lists.back());
  }
  omp_set_num_threads(saved);
  EXPECT_GT(lists[0].size(), 0u);
  EXPECT_TRUE(lists[0] == lists[1]);
}

// The list streamed by blocks of cells (find_pairs_in, as System::rebuild hands the
// candidates of non-lean rows to ContactSet) is find_pairs' list, in its order.
TEST(CellGrid, BlocksOfCellsConcatenateToTheList) {
  const Packing p = clustered_packing(5000, kR0, 4);
  const double margin = 0.2 * kR0;
  CellGrid grid;
  const Sorted sorted = sort_into(grid, p, margin);
  const std::vector<Vec3>& xs = sorted.x;
  const std::vector<double>& rs = sorted.r;
  std::vector<IndexPair> whole, streamed, block;
  grid.find_pairs(xs, rs, margin, whole);
  for (std::size_t c = 0; c < grid.cell_count(); c += 37) {
    grid.find_pairs_in(xs, rs, margin, c, c + 37, block);
    streamed.insert(streamed.end(), block.begin(), block.end());
  }
  EXPECT_GT(whole.size(), 0u);
  EXPECT_TRUE(whole == streamed);
}

// Degenerate inputs: no particle, one particle, all particles at the same point.
TEST(CellGrid, DegenerateInputs) {
  CellGrid grid;
  std::vector<std::uint32_t> perm;
  std::vector<IndexPair> pairs;
  std::vector<Vec3> none;
  std::vector<double> rnone;
  grid.sort(none, 1e-3, perm);
  EXPECT_TRUE(perm.empty());
  grid.find_pairs(none, rnone, 0.0, pairs);
  EXPECT_TRUE(pairs.empty());

  std::vector<Vec3> one{Vec3(1, 2, 3)};
  std::vector<double> rone{1e-3};
  grid.sort(one, 2e-3, perm);
  ASSERT_EQ(perm.size(), 1u);
  EXPECT_EQ(perm[0], 0u);
  grid.find_pairs(one, rone, 0.0, pairs);
  EXPECT_TRUE(pairs.empty());

  std::vector<Vec3> same(50, Vec3(0.5, 0.5, 0.5));
  std::vector<double> rsame(50, 1e-3);
  grid.sort(same, 2e-3, perm);
  grid.find_pairs(same, rsame, 0.0, pairs);
  EXPECT_EQ(pairs.size(), 50u * 49u / 2u);
}

}  // namespace
}  // namespace tangle

#include "broadphase/cell_grid.hpp"

#include <omp.h>

#include "solver/parallel.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace tangle {

void CellGrid::sort(std::span<const Vec3> x, double min_cell, std::vector<std::uint32_t>& perm) {
  const std::size_t n = x.size();
  Vec3 lo = Vec3::Constant(std::numeric_limits<double>::infinity());
  Vec3 hi = -lo;
  for (std::size_t i = 0; i < n; ++i) {
    lo = lo.cwiseMin(x[i]);
    hi = hi.cwiseMax(x[i]);
  }
  if (n == 0) lo = hi = Vec3::Zero();
  const Vec3 span = (hi - lo).cwiseMax(Vec3::Constant(min_cell));
  cell_ = min_cell;
  const double max_cells = 2.0 * static_cast<double>(n) + 64.0;
  for (;;) {
    double total = 1.0;
    for (int d = 0; d < 3; ++d) total *= std::floor(span[d] / cell_) + 1.0;
    if (total <= max_cells) break;
    cell_ *= 1.25;
  }
  for (int d = 0; d < 3; ++d) n_[d] = static_cast<int>(std::floor(span[d] / cell_)) + 1;
  origin_ = lo;
  const std::size_t cells = static_cast<std::size_t>(n_[0]) * n_[1] * n_[2];

  cell_of_.resize(n);
  const double inv = 1.0 / cell_;
#pragma omp parallel for schedule(static) if (n >= kMinParallel)
  for (std::size_t i = 0; i < n; ++i) {
    int c[3];
    for (int d = 0; d < 3; ++d)
      c[d] = std::clamp(static_cast<int>((x[i][d] - origin_[d]) * inv), 0, n_[d] - 1);
    cell_of_[i] = static_cast<std::uint32_t>((static_cast<std::size_t>(c[2]) * n_[1] + c[1]) *
                                                 n_[0] + c[0]);
  }
  // Counting sort, stable: particles keep their relative order inside a cell.
  cell_start_.assign(cells + 1, 0);
  for (std::size_t i = 0; i < n; ++i) ++cell_start_[cell_of_[i] + 1];
  for (std::size_t c = 0; c < cells; ++c) cell_start_[c + 1] += cell_start_[c];
  perm.resize(n);
  std::vector<std::uint32_t> cursor(cell_start_.begin(), cell_start_.end() - 1);
  for (std::size_t i = 0; i < n; ++i) perm[cursor[cell_of_[i]]++] = static_cast<std::uint32_t>(i);
}

namespace {
// Half shell: the 13 neighbour cells lexicographically after the own cell.
constexpr int kShell[13][3] = {{1, 0, 0},  {-1, 1, 0}, {0, 1, 0},  {1, 1, 0},  {-1, -1, 1},
                               {0, -1, 1}, {1, -1, 1}, {-1, 0, 1}, {0, 0, 1},  {1, 0, 1},
                               {-1, 1, 1}, {0, 1, 1},  {1, 1, 1}};
}  // namespace

void CellGrid::cell_pairs(long c, std::span<const Vec3> x, std::span<const double> r, double margin,
                          std::vector<IndexPair>& buf) const {
  const int nx = n_[0], ny = n_[1], nz = n_[2];
  const int cx = static_cast<int>(c % nx);
  const int cy = static_cast<int>((c / nx) % ny);
  const int cz = static_cast<int>(c / (static_cast<long>(nx) * ny));
  const std::uint32_t b0 = cell_start_[c], b1 = cell_start_[c + 1];
  for (std::uint32_t i = b0; i < b1; ++i) {
    const Vec3 xi = x[i];
    const double ri = r[i] + margin;
    for (std::uint32_t j = i + 1; j < b1; ++j) {
      const double cut = ri + r[j];
      if ((xi - x[j]).squaredNorm() < cut * cut) buf.emplace_back(i, j);
    }
    for (const auto& o : kShell) {
      const int ox = cx + o[0], oy = cy + o[1], oz = cz + o[2];
      if (ox < 0 || oy < 0 || oz < 0 || ox >= nx || oy >= ny || oz >= nz) continue;
      const long oc = (static_cast<long>(oz) * ny + oy) * nx + ox;
      for (std::uint32_t j = cell_start_[oc]; j < cell_start_[oc + 1]; ++j) {
        const double cut = ri + r[j];
        if ((xi - x[j]).squaredNorm() < cut * cut) buf.emplace_back(std::min(i, j), std::max(i, j));
      }
    }
  }
}

void CellGrid::find_pairs(std::span<const Vec3> x, std::span<const double> r, double margin,
                          std::vector<IndexPair>& out) {
  const int nthreads = omp_get_max_threads();
  if (static_cast<int>(thread_pairs_.size()) < nthreads) thread_pairs_.resize(nthreads);
  const long cells = static_cast<long>(cell_count());
  int used_threads = 1;
  out.clear();
#pragma omp parallel if (x.size() >= kMinParallel)
  {
    const int tid = omp_get_thread_num();
#pragma omp single
    used_threads = omp_get_num_threads();
    // Thread 0's block comes first in the list: it writes there directly, so only the
    // other threads' pairs pass through a buffer (one copy of the list, not two).
    std::vector<IndexPair>& buf = tid == 0 ? out : thread_pairs_[tid];
    buf.clear();
#pragma omp for schedule(static)
    for (long c = 0; c < cells; ++c) cell_pairs(c, x, r, margin, buf);
  }
  std::size_t total = out.size();
  for (int t = 1; t < used_threads; ++t) total += thread_pairs_[t].size();
  out.reserve(total);
  for (int t = 1; t < used_threads; ++t) out.insert(out.end(), thread_pairs_[t].begin(), thread_pairs_[t].end());
}

void CellGrid::find_pairs_in(std::span<const Vec3> x, std::span<const double> r, double margin,
                             std::size_t c0, std::size_t c1, std::vector<IndexPair>& out) const {
  out.clear();
  c1 = std::min(c1, cell_count());
  for (std::size_t c = c0; c < c1; ++c) cell_pairs(static_cast<long>(c), x, r, margin, out);
}

void brute_force_pairs(std::span<const Vec3> x, std::span<const double> r, double margin,
                       std::vector<IndexPair>& out) {
  out.clear();
  const std::uint32_t n = static_cast<std::uint32_t>(x.size());
  for (std::uint32_t i = 0; i < n; ++i)
    for (std::uint32_t j = i + 1; j < n; ++j) {
      const double cut = r[i] + margin + r[j];
      if ((x[i] - x[j]).squaredNorm() < cut * cut) out.emplace_back(i, j);
    }
}

}  // namespace tangle

// Linked-cell broad phase: a counting sort of the particles by cell, then the
// candidate pairs of the half-shell neighbourhood (own cell + 13 forward cells),
// so every pair is examined once.
//
// The grid is rebuilt from the particles' bounding box at every neighbour-list
// rebuild. The counting sort gives a permutation that the caller applies to the
// particle store (cell order = memory order, for locality); after that, the
// particles of cell c are the storage range [cell_start[c], cell_start[c+1]).
#pragma once
#include <cstdint>
#include <span>
#include <utility>
#include <vector>

#include "kernels/vec.hpp"

namespace tangle {

using IndexPair = std::pair<std::uint32_t, std::uint32_t>;

class CellGrid {
 public:
  // Computes the grid for cell edge >= min_cell and the stable permutation that
  // sorts the particles by cell: perm[k] is the old index of the particle that goes
  // to position k. Caps the number of cells at about 2 N + 64 so a stray particle
  // far away cannot blow the memory up (the cells grow instead).
  void sort(std::span<const Vec3> x, double min_cell, std::vector<std::uint32_t>& perm);

  // After the store has been permuted with sort()'s perm: all pairs (i < j) of
  // particles whose centres are closer than r[i] + r[j] + margin. Each thread
  // fills its own buffer over a contiguous block of cells (thread 0 fills `out`
  // itself); the buffers are appended in thread order, so the list is the same for
  // any thread count.
  void find_pairs(std::span<const Vec3> x, std::span<const double> r, double margin,
                  std::vector<IndexPair>& out);

  // The pairs of find_pairs found from the particles of cells [c0, c1), in its order: the
  // whole list is the concatenation over consecutive ranges (a caller that streams the
  // candidates holds one block of cells at a time). Serial; replaces out's contents.
  void find_pairs_in(std::span<const Vec3> x, std::span<const double> r, double margin,
                     std::size_t c0, std::size_t c1, std::vector<IndexPair>& out) const;

  int nx() const { return n_[0]; }
  int ny() const { return n_[1]; }
  int nz() const { return n_[2]; }
  double cell_size() const { return cell_; }
  std::size_t cell_count() const { return cell_start_.empty() ? 0 : cell_start_.size() - 1; }

 private:
  // Appends the pairs of cell c (its particles against the rest of the cell and the
  // half shell).
  void cell_pairs(long c, std::span<const Vec3> x, std::span<const double> r, double margin,
                  std::vector<IndexPair>& buf) const;
  Vec3 origin_ = Vec3::Zero();
  double cell_ = 1.0;
  int n_[3] = {1, 1, 1};
  std::vector<std::uint32_t> cell_of_;     // per particle, before the permutation
  std::vector<std::uint32_t> cell_start_;  // size cells + 1
  std::vector<std::vector<IndexPair>> thread_pairs_;  // threads 1.. (capacity kept)
};

// Reference for tests: all pairs (i < j) closer than r[i] + r[j] + margin, O(N^2).
void brute_force_pairs(std::span<const Vec3> x, std::span<const double> r, double margin,
                       std::vector<IndexPair>& out);

}  // namespace tangle

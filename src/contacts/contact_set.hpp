// The contacts of one neighbour-list period: particle piece pairs and
// particle-wall piece pairs that may touch before the next rebuild, each with its
// persistent history (DESIGN.md decision 9), the per-contact force outputs of
// this step, and the transposed list that gathers them per particle in a fixed
// order (decision 10).
//
// Layout, measured against the alternatives of decision 9: the history lives in a
// flat array aligned with the pair list, so a step reads it with no look-up at
// all; a hash look-up is needed only at a rebuild, to carry the history of the
// contacts that persist into the new list. The carry is a per-particle flat map
// (CSR rows by the lower id, scanned linearly: rows hold a handful of contacts).
#pragma once
#include <atomic>
#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <span>
#include <vector>

#include "broadphase/cell_grid.hpp"
#include "kernels/contact_law.hpp"
#include "model/particle_store.hpp"
#include "model/particle_type.hpp"
#include "model/wall.hpp"

namespace tangle {

// A candidate contact between piece pa of particle a and piece pb of particle b
// (storage indices). Always oriented so that id[a] < id[b], which makes every
// per-pair quantity independent of the storage order.
struct PairContact {
  std::uint32_t a, b;
  std::uint16_t pa, pb;
};
static_assert(sizeof(PairContact) == 12);

struct WallContact {
  std::uint32_t i;
  std::uint16_t piece, wall;
};
static_assert(sizeof(WallContact) == 8);

// History of a piece pair without rolling friction (the piece layout of the pair rows,
// e.g. crosses): ContactHistory with the patch's twisting spring as a scalar. A patch
// stores its twist spring along its normal (m_k = m_spring n) and reads it back at its
// next step as m_k . n_prev, n_prev being that same n: whether a row's contacts are
// patches is fixed by its pieces' kinds (two boxes, or a box and a wall), so the step
// before a read was a patch step of that row (or the contact is new, m_k zero). The
// scalar kept is m_k . n_prev, formed where m_k was (the same operations, so the same
// bits as the Vec3): 64 B, not 80.
struct PieceHistory {
  Vec3 delta_t = Vec3::Zero();  // as ContactHistory::delta_t
  Vec3 n_prev = Vec3::Zero();   // as ContactHistory::n_prev
  double twist = 0.0;           // m_k . n_prev: the patch's twisting spring [N m]
  double rho2 = 0.0;            // as ContactHistory::rho2
};
static_assert(sizeof(PieceHistory) == 64, "PieceHistory: two Vec3 and two doubles");

// History of one contact stored with its stable key, for the carry across a rebuild
// and for checkpoints. For a wall contact, id_b is the wall index and kWallFlag is set
// in pb.
struct KeyedHistory {
  std::uint32_t id_a, id_b;
  std::uint16_t pa, pb;
  ContactHistory h;
  // Cached narrow-phase data: last step's GJK simplex. Carried even for a pair not in
  // contact, because a warm and a cold GJK agree only to round-off: dropping the
  // cache at a rebuild would make the bits depend on when the lists were rebuilt.
  std::uint32_t simplex = 0;
  bool active = true;  // touching: h is meaningful
  // The twisting spring as the next step reads it, m_k . n_prev (PieceHistory::twist).
  // A row of the piece layout exports it here and m_k = twist n_prev (that product
  // dotted with n_prev is the twist to round-off only). NaN: not given, m_k . n_prev.
  double twist = std::numeric_limits<double>::quiet_NaN();
  double twist_value() const { return std::isnan(twist) ? h.m_k.dot(h.n_prev) : twist; }
};

// The carry of a pair row of the piece layout: 72 B where a KeyedHistory takes 104.
struct PieceCarry {
  std::uint32_t id_a, id_b;
  std::uint8_t pa, pb;  // pieces (at most System::kMaxPieces = 8)
  std::uint8_t active;  // touching: h is meaningful
  std::uint8_t pad = 0;
  std::uint32_t simplex;
  PieceHistory h;
};
static_assert(sizeof(PieceCarry) == 80);

// The carry of a touching sphere pair in the lean layout (pieces 0, no simplex, no
// rolling slot): 56 B where a KeyedHistory takes 104.
struct SphereCarry {
  std::uint32_t id_a, id_b;
  TangentialHistory h;
};
static_assert(sizeof(SphereCarry) == 56);

// Per-contact output of a step, kept for the gather, the diagnostics and the analysis.
struct ContactOutput {
  Vec3 f;        // force on a (on the particle, for a wall contact) [N]
  Vec3 ta;       // torque on a about its centre of mass [N m]
  Vec3 tb;       // torque on b
};

// An allocator whose value-less construct leaves the element default-initialised
// (for Eigen's vectors: not written): resize() then only reserves address space, and
// a page becomes resident when a row is first written to it.
template <class T>
struct DefaultInitAllocator : std::allocator<T> {
  template <class U>
  struct rebind {
    using other = DefaultInitAllocator<U>;
  };
  DefaultInitAllocator() = default;
  template <class U>
  DefaultInitAllocator(const DefaultInitAllocator<U>&) noexcept {}
  template <class U>
  void construct(U* p) noexcept {
    ::new (static_cast<void*>(p)) U;
  }
  template <class U, class... Args>
  void construct(U* p, Args&&... args) {
    std::allocator_traits<std::allocator<T>>::construct(*this, p, std::forward<Args>(args)...);
  }
};

// Candidate particle pairs handed over block by block: fills `block` with the next
// ones (in the order of one whole list) and returns false when none are left.
using CandidateSource = std::function<bool(std::vector<IndexPair>& block)>;

// Output of a lean sphere pair row (no rolling friction): the contact point is
// -s n from each sphere's centre, s = r - delta/2, so the torque on either sphere is
// -s (n x f) (n x f is the same for both: n and f both flip). The row keeps n x f and
// delta/2 and the gather forms s from the sphere's own radius: 56 B, not 72.
struct SphereOutput {
  Vec3 f;             // force on a [N]
  Vec3 nxf;           // n x f [N]
  double half_delta;  // delta_n / 2 [m]
};
static_assert(sizeof(SphereOutput) == 56);

// How the pair rows hold their history and outputs (chosen at each rebuild).
enum class RowLayout : std::uint8_t {
  Full,   // pair_hist (ContactHistory): rolling friction on (its spring is m_k)
  Lean,   // sphere_hist and sphere_out: every particle a sphere, no rolling friction
  Piece,  // piece_hist (PieceHistory): any other system without rolling friction
};

class ContactSet {
 public:
  std::vector<PairContact> pairs;
  // Pair rows in one of three layouts (RowLayout, chosen at the rebuild). Full:
  // pair_hist. Piece: piece_hist. Both have pair_out through pair_slot. Lean, for
  // systems of spheres without rolling friction: sphere_hist (no rolling slot, 48 B)
  // and sphere_out (56 B). The arrays of the other layouts are empty.
  std::vector<ContactHistory> pair_hist;
  std::vector<PieceHistory> piece_hist;
  std::vector<std::uint8_t> pair_active;  // touching at the last force evaluation
  // The outputs of the touching rows of the full and piece layouts: row k's is
  // pair_out[pair_slot[k]]; pair_slot[k] is kZeroSlot, a row of zeros, exactly when
  // !pair_active[k]. The force loop hands out the slots of a step from the front
  // (next_output_slot: ~43 %
  // of a cross's rows touch), so the pages past them are never written and never
  // resident: pair_out is sized for every row plus a block per thread, as address
  // space (DefaultInitAllocator).
  std::vector<ContactOutput, DefaultInitAllocator<ContactOutput>> pair_out;
  std::vector<std::uint32_t> pair_slot;
  std::vector<TangentialHistory> sphere_hist;
  std::vector<SphereOutput> sphere_out;  // one more than pairs: a zero row at the end,
                                         // read by the branch-free gather for rows not touching
  // The piece pairs of one particle pair are contiguous: group g is
  // [group_start[g], group_start[g+1]). Duplicate contacts are merged within a group.
  std::vector<std::uint32_t> group_start;
  // Narrow-phase caches of the full and piece layouts (empty in the lean one).
  std::vector<std::int8_t> pair_axis;     // cached separating axis of a box pair, -1: none
  std::vector<std::uint32_t> pair_simplex;  // cached GJK simplex (narrow_phase.hpp), 0: none

  std::vector<WallContact> walls;          // grouped by particle, CSR by wall_start
  std::vector<std::uint32_t> wall_start;   // size N + 1
  std::vector<ContactHistory> wall_hist;
  std::vector<std::uint8_t> wall_active;
  std::vector<ContactOutput> wall_out;

  // Transposed pair list: for particle i, inc[inc_start[i] .. inc_start[i+1]) are
  // 2 * pair + side (side 0: i is a), sorted by (partner id, own piece, partner piece).
  // The lean layout pads each list to a multiple of kIncidenceBlock with 2 * pairs.size(),
  // the code of sphere_out's zero row.
  static constexpr std::uint32_t kIncidenceBlock = 4;
  // The lean rows come in blocks of this many, touching rows first (build_rows).
  static constexpr std::size_t kTouchBlock = 1024;
  std::vector<std::uint32_t> inc_start;
  std::vector<std::uint32_t> inc;

  // What a rebuild carries over, keyed by ids (each vector sized exactly: at 10^6
  // particles it is ~100-400 MB). keyed: wall contacts, the full layout's pair rows and
  // a checkpoint's records; spheres: the lean layout's touching pairs; pieces: the
  // piece layout's pair rows that touch or hold a simplex.
  struct Carry {
    std::vector<KeyedHistory> keyed;
    std::vector<SphereCarry> spheres;
    std::vector<PieceCarry> pieces;
    void clear() {
      std::vector<KeyedHistory>().swap(keyed);
      std::vector<SphereCarry>().swap(spheres);
      std::vector<PieceCarry>().swap(pieces);
    }
  };

  // Snapshot of every touching contact and every cached simplex, keyed by ids (call
  // before the store is re-sorted). Pair contacts first, then wall contacts.
  void collect_history(const ParticleStore& s, std::vector<KeyedHistory>& out) const;

  // The snapshot a rebuild carries over (call before the store is re-sorted).
  void collect_carry(const ParticleStore& s, Carry& out) const;
  // Frees the outputs and the transposed list (the next rebuild and force evaluation
  // rewrite them; the lean layout's wall outputs are kept): call before collect_carry,
  // so that the carry is not allocated while they are alive (~550 B per cross, ~225 B
  // per sphere).
  void release_outputs();
  // Frees the rows of the full and piece layouts (every array but the lean layout's,
  // whose capacity the next rebuild reuses): once collect_carry has taken what they
  // hold, the next rebuild's arrays need not be allocated while they are alive.
  void release_rows();

  // Builds the lists for the current (already re-sorted) store from the candidate
  // particle pairs, and restores the history of contacts found in `carry` (released
  // once read). layout: RowLayout::Lean needs every particle a single sphere and no
  // rolling friction; Piece needs no rolling friction.
  void rebuild(const ParticleStore& s, std::span<const ParticleType> types,
               std::span<const Wall> wall_list, std::span<const IndexPair> candidates,
               double skin, Carry& carry, RowLayout layout);
  // The same, freeing the list once the rows are made from it (the lean layout: before
  // the rows' history and outputs are allocated; 8 B per candidate).
  void rebuild(const ParticleStore& s, std::span<const ParticleType> types,
               std::span<const Wall> wall_list, std::vector<IndexPair>&& candidates,
               double skin, Carry& carry, RowLayout layout);
  // The same from candidates handed over block by block (the full and piece layouts:
  // a list of every candidate is never held; 30 per cross, 240 B).
  void rebuild(const ParticleStore& s, std::span<const ParticleType> types,
               std::span<const Wall> wall_list, const CandidateSource& candidates,
               double skin, Carry& carry, RowLayout layout);

  RowLayout layout() const { return layout_; }
  bool lean() const { return layout_ == RowLayout::Lean; }
  // Row k in any layout: the force on a, the normal of the last evaluation, and the
  // history as the full layout holds it (m_k zero in the lean one, twist n_prev in the
  // piece one).
  Vec3 pair_force(std::size_t k) const { return lean() ? sphere_out[k].f : pair_out[pair_slot[k]].f; }
  Vec3 pair_normal(std::size_t k) const {
    switch (layout_) {
      case RowLayout::Lean: return sphere_hist[k].n_prev;
      case RowLayout::Piece: return piece_hist[k].n_prev;
      default: return pair_hist[k].n_prev;
    }
  }
  ContactHistory pair_history(std::size_t k) const {
    switch (layout_) {
      case RowLayout::Lean:
        return ContactHistory{sphere_hist[k].delta_t, sphere_hist[k].n_prev, Vec3::Zero()};
      case RowLayout::Piece:
        return ContactHistory{piece_hist[k].delta_t, piece_hist[k].n_prev,
                              piece_hist[k].twist * piece_hist[k].n_prev, piece_hist[k].rho2};
      default: return pair_hist[k];
    }
  }

  std::size_t active_pair_count() const;
  std::size_t active_wall_count() const;

  // The force and torque on particle (storage index) i from its touching pair contacts
  // of the full and piece layouts (ContactOutput f, ta, tb), added to f and t in the
  // transposed list's fixed order; and from its touching wall contacts. The gather of
  // every force loop (decision 10: the same bits for any thread count).
  void add_pair_outputs(std::size_t i, Vec3& f, Vec3& t) const {
    for (std::uint32_t r = inc_start[i]; r < inc_start[i + 1]; ++r) {
      const std::uint32_t code = inc[r];
      // Without a branch on touching (a coin toss per row, mispredicted half the time):
      // a row not touching reads the zero row, and adding +0 leaves every sum as it
      // is (a sum that starts at +0 never becomes -0), so the same bits.
      const ContactOutput& o = pair_out[pair_slot[code >> 1]];
      if (code & 1u) {
        f -= o.f;
        t += o.tb;
      } else {
        f += o.f;
        t += o.ta;
      }
    }
  }
  void add_wall_outputs(std::size_t i, Vec3& f, Vec3& t) const {
    for (std::uint32_t r = wall_start[i]; r < wall_start[i + 1]; ++r) {
      if (!wall_active[r]) continue;
      f += wall_out[r].f;
      t += wall_out[r].ta;
    }
  }

  // Output slots of the full and piece layouts, handed out by the force loop: each
  // thread takes kSlotBlock at a time from a shared cursor, so a step writes the first
  // (touching rows + kSlotBlock x threads) rows of pair_out. The slots' order depends
  // on the threads' timing; what is in them, and the gather's order, do not.
  static constexpr std::uint32_t kSlotBlock = 256;
  static constexpr std::uint32_t kZeroSlot = 0;  // pair_slot of a row not touching
  // Before a step's force loop on `threads` threads: the cursor back to the first slot
  // after the zero row, pair_out sized for the worst case (the full layout's sphere
  // loop, slot k + 1 for row k, fits).
  void reset_output_slots(int threads);
  // A slot from the thread's block [next, end), a new block when it is used up.
  std::uint32_t next_output_slot(std::uint32_t& next, std::uint32_t& end) {
    if (next == end) {
      next = slot_cursor_.v.fetch_add(kSlotBlock, std::memory_order_relaxed);
      end = next + kSlotBlock;
    }
    return next++;
  }

  static constexpr std::uint16_t kWallFlag = 0x8000;

 private:
  void build_rows(const ParticleStore& s, std::span<const ParticleType> types,
                  std::span<const Wall> wall_list, std::span<const IndexPair> candidates,
                  const CandidateSource* source, double skin, Carry& carry, RowLayout layout,
                  std::vector<IndexPair>* owned = nullptr);
  RowLayout layout_ = RowLayout::Full;
  // The slot cursor: a step's scratch, not state (a copy starts from 0).
  struct SlotCursor {
    alignas(64) std::atomic<std::uint32_t> v{0};  // a cache line of its own
    char pad[60];
    SlotCursor() = default;
    SlotCursor(const SlotCursor&) {}
    SlotCursor& operator=(const SlotCursor&) { return *this; }
  };
  SlotCursor slot_cursor_;
  std::vector<std::uint32_t> carry_start_;
  std::vector<std::uint32_t> carry_index_;
};

}  // namespace tangle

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
#include <cstdint>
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
};

// The carry of a touching sphere pair in the lean layout (pieces 0, no simplex, no
// rolling slot): 56 B where a KeyedHistory takes 96.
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

class ContactSet {
 public:
  std::vector<PairContact> pairs;
  // Pair rows in one of two layouts (lean(), chosen at the rebuild). Full: pair_hist
  // and pair_out. Lean, for systems of spheres without rolling friction: sphere_hist
  // (no rolling slot, 48 B) and sphere_out (56 B), and pair_hist, pair_out are empty.
  // The crosses' path always has the full layout (its twist spring is in m_k).
  std::vector<ContactHistory> pair_hist;
  std::vector<std::uint8_t> pair_active;  // touching at the last force evaluation
  std::vector<ContactOutput> pair_out;
  std::vector<TangentialHistory> sphere_hist;
  std::vector<SphereOutput> sphere_out;  // one more than pairs: a zero row at the end,
                                         // read by the branch-free gather for rows not touching
  // The piece pairs of one particle pair are contiguous: group g is
  // [group_start[g], group_start[g+1]). Duplicate contacts are merged within a group.
  std::vector<std::uint32_t> group_start;
  // Narrow-phase caches of the full layout (empty in the lean one).
  std::vector<std::int8_t> pair_axis;     // cached separating axis of a box pair, -1: none
  std::vector<std::uint32_t> pair_simplex;  // cached GJK simplex (narrow_phase.hpp), 0: none

  std::vector<WallContact> walls;          // grouped by particle, CSR by wall_start
  std::vector<std::uint32_t> wall_start;   // size N + 1
  std::vector<ContactHistory> wall_hist;
  std::vector<std::uint8_t> wall_active;
  std::vector<ContactOutput> wall_out;

  // Transposed pair list: for particle i, inc[inc_start[i] .. inc_start[i+1]) are
  // 2 * pair + side (side 0: i is a), sorted by (partner id, own piece, partner piece).
  std::vector<std::uint32_t> inc_start;
  std::vector<std::uint32_t> inc;

  // Snapshot of every touching contact and every cached simplex, keyed by ids (call
  // before the store is re-sorted). Pair contacts first, then wall contacts.
  void collect_history(const ParticleStore& s, std::vector<KeyedHistory>& out) const;

  // The snapshot a rebuild carries over, each vector sized exactly (one allocation,
  // not a doubling series: at 10^6 spheres the carry is ~100-200 MB). The full layout:
  // collect_history's records in `out`. The lean one: the touching pairs as SphereCarry
  // in `sphere_out`, the wall contacts in `out`.
  void collect_carry(const ParticleStore& s, std::vector<KeyedHistory>& out,
                     std::vector<SphereCarry>& sphere_out) const;

  // Builds the lists for the current (already re-sorted) store from the candidate
  // particle pairs, and restores the history of contacts found in `carry` and
  // `sphere_carry`. lean: the lean layout of the pair rows (every particle a single
  // sphere, no rolling friction).
  void rebuild(const ParticleStore& s, std::span<const ParticleType> types,
               std::span<const Wall> wall_list, std::span<const IndexPair> candidates,
               double skin, std::span<const KeyedHistory> carry, bool lean,
               std::span<const SphereCarry> sphere_carry = {});

  bool lean() const { return lean_; }
  // Row k in either layout: the force on a, the normal of the last evaluation, and
  // the history as the full layout holds it (m_k zero in the lean one).
  Vec3 pair_force(std::size_t k) const { return lean_ ? sphere_out[k].f : pair_out[k].f; }
  Vec3 pair_normal(std::size_t k) const {
    return lean_ ? sphere_hist[k].n_prev : pair_hist[k].n_prev;
  }
  ContactHistory pair_history(std::size_t k) const {
    if (!lean_) return pair_hist[k];
    return ContactHistory{sphere_hist[k].delta_t, sphere_hist[k].n_prev, Vec3::Zero()};
  }

  std::size_t active_pair_count() const;
  std::size_t active_wall_count() const;

  // The force and torque on particle (storage index) i from its touching pair contacts
  // of the full layout (ContactOutput f, ta, tb), added to f and t in the transposed
  // list's fixed order; and from its touching wall contacts. The gather of every force
  // loop (decision 10: the same bits for any thread count).
  void add_pair_outputs(std::size_t i, Vec3& f, Vec3& t) const {
    for (std::uint32_t r = inc_start[i]; r < inc_start[i + 1]; ++r) {
      const std::uint32_t code = inc[r];
      if (!pair_active[code >> 1]) continue;
      const ContactOutput& o = pair_out[code >> 1];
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

  static constexpr std::uint16_t kWallFlag = 0x8000;

 private:
  bool lean_ = false;
  std::vector<std::uint32_t> carry_start_;
  std::vector<std::uint32_t> carry_index_;
};

}  // namespace tangle

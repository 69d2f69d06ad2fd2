#include "solver/contact_network.hpp"

#include <algorithm>

#include "contacts/narrow_phase.hpp"

namespace tangle {

namespace {

// The merge of duplicate contacts (System::generic_contacts) may hand slot k the
// geometry of a later slot of the same group: among the candidates that touch, the
// one whose normal is the law's normal (n_prev) is the contact that was applied.
template <class Candidates>
const CrustContact* pick(const CrustContact& own, const Vec3& n_used, Candidates&& others) {
  constexpr double kSame = 1.0 - 1e-12;
  if (own.status == ContactStatus::Contact && own.normal.dot(n_used) >= kSame) return &own;
  const CrustContact* best = own.status == ContactStatus::Contact ? &own : nullptr;
  double best_dot = best ? own.normal.dot(n_used) : -2.0;
  others([&](const CrustContact& c) {
    if (c.status != ContactStatus::Contact) return;
    const double d = c.normal.dot(n_used);
    if (d > best_dot) best_dot = d, best = &c;
  });
  return best;
}

void finish(ContactRecord& r, const Vec3& f) {
  r.force = f;
  r.fn = f.dot(r.normal);
  r.ft = f - r.fn * r.normal;
}

}  // namespace

std::vector<ContactRecord> contact_network(const System& sys) {
  const ContactSet& cs = sys.contacts;
  const ParticleStore& s = sys.store;
  std::vector<ContactRecord> out;
  out.reserve(cs.active_pair_count() + cs.active_wall_count());
  NarrowStats st;  // discarded
  const bool patch = sys.params.contact_model == ContactModel::Patch;  // as the run's step

  auto pose_of = [&](std::uint32_t i, std::uint16_t piece) {
    const Piece& p = sys.types[s.type[i]].pieces[piece];
    return piece_pose(s.x[i], s.q[i].toRotationMatrix(), p);
  };

  // Particle pairs, group by group (the piece pairs of one particle pair).
  const std::size_t ng = cs.group_start.empty() ? 0 : cs.group_start.size() - 1;
  std::vector<CrustContact> cc;
  for (std::size_t g = 0; g < ng; ++g) {
    const std::uint32_t k0 = cs.group_start[g], k1 = cs.group_start[g + 1];
    bool any = false;
    for (std::uint32_t k = k0; k < k1; ++k) any = any || cs.pair_active[k];
    if (!any) continue;
    const std::uint32_t a = cs.pairs[k0].a, b = cs.pairs[k0].b;
    const ParticleType& ta = sys.types[s.type[a]];
    const ParticleType& tb = sys.types[s.type[b]];
    cc.assign(k1 - k0, CrustContact{});
    for (std::uint32_t k = k0; k < k1; ++k) {
      const PairContact& pc = cs.pairs[k];
      std::int8_t axis = k < cs.pair_axis.size() ? cs.pair_axis[k] : std::int8_t{-1};
      std::uint32_t simplex = k < cs.pair_simplex.size() ? cs.pair_simplex[k] : 0u;
      cc[k - k0] = piece_contact(ta.pieces[pc.pa], pose_of(a, pc.pa), tb.pieces[pc.pb],
                                 pose_of(b, pc.pb), axis, simplex, st, patch);
    }
    for (std::uint32_t k = k0; k < k1; ++k) {
      if (!cs.pair_active[k]) continue;
      const PairContact& pc = cs.pairs[k];
      const Vec3 n_used = cs.pair_normal(k);
      const CrustContact* c = pick(cc[k - k0], n_used, [&](auto&& visit) {
        for (std::uint32_t k2 = k + 1; k2 < k1; ++k2)
          if (cs.pairs[k2].pa == pc.pa || cs.pairs[k2].pb == pc.pb) visit(cc[k2 - k0]);
      });
      CrustContact cold;
      if (!c) {
        // Touching at the step, not on the recomputation: round-off of a grazing
        // contact. A cold query, and at worst a zero overlap.
        std::int8_t axis = -1;
        std::uint32_t simplex = 0;
        cold = piece_contact(ta.pieces[pc.pa], pose_of(a, pc.pa), tb.pieces[pc.pb], pose_of(b, pc.pb),
                             axis, simplex, st, patch);
        if (cold.status != ContactStatus::Contact) {
          cold.delta = 0.0;
          cold.point = 0.5 * (pose_of(a, pc.pa).position + pose_of(b, pc.pb).position);
        }
        c = &cold;
      }
      ContactRecord r;
      r.id_a = s.id[a];
      r.id_b = s.id[b];
      r.wall = -1;
      r.piece_a = pc.pa;
      r.piece_b = pc.pb;
      r.point = c->point;
      r.normal = n_used;
      r.overlap = c->delta;
      finish(r, cs.pair_force(k));
      out.push_back(r);
    }
  }

  // Wall contacts, particle by particle.
  const std::size_t n = s.size();
  std::vector<CrustContact> wc;
  for (std::size_t i = 0; i < n && i + 1 < cs.wall_start.size(); ++i) {
    const std::uint32_t k0 = cs.wall_start[i], k1 = cs.wall_start[i + 1];
    bool any = false;
    for (std::uint32_t k = k0; k < k1; ++k) any = any || cs.wall_active[k];
    if (!any) continue;
    const ParticleType& t = sys.types[s.type[i]];
    wc.assign(k1 - k0, CrustContact{});
    for (std::uint32_t k = k0; k < k1; ++k) {
      const WallContact& w = cs.walls[k];
      const Wall& wall = sys.walls[w.wall];
      if (!wall.active) continue;
      const ConvexPiece plate = make_box(Vec3(0.0, wall.half_u, wall.half_v), 0.0);
      const Pose plate_pose{wall.point, (Mat3() << wall.normal, wall.u, wall.v).finished()};
      wc[k - k0] = wall_contact(t.pieces[w.piece], pose_of(static_cast<std::uint32_t>(i), w.piece),
                                wall, plate, plate_pose, st, patch);
    }
    for (std::uint32_t k = k0; k < k1; ++k) {
      if (!cs.wall_active[k]) continue;
      const WallContact& w = cs.walls[k];
      const Vec3 n_used = cs.wall_hist[k].n_prev;
      const CrustContact* c = pick(wc[k - k0], n_used, [&](auto&& visit) {
        for (std::uint32_t k2 = k + 1; k2 < k1; ++k2)
          if (cs.walls[k2].wall == w.wall) visit(wc[k2 - k0]);
      });
      CrustContact none;
      if (!c) {
        none.point = pose_of(static_cast<std::uint32_t>(i), w.piece).position;
        c = &none;
      }
      ContactRecord r;
      r.id_a = s.id[i];
      r.id_b = w.wall;
      r.wall = static_cast<std::int32_t>(w.wall);
      r.piece_a = w.piece;
      r.piece_b = 0;
      r.point = c->point;
      r.normal = n_used;
      r.overlap = c->delta;
      finish(r, cs.wall_out[k].f);
      out.push_back(r);
    }
  }
  return out;
}

std::vector<std::uint32_t> contacts_per_particle(const System& sys) {
  const ContactSet& cs = sys.contacts;
  const ParticleStore& s = sys.store;
  std::uint32_t max_id = 0;
  for (std::uint32_t id : s.id) max_id = std::max(max_id, id);
  std::vector<std::uint32_t> count(s.size() == 0 ? 0 : static_cast<std::size_t>(max_id) + 1, 0);
  for (std::size_t k = 0; k < cs.pairs.size() && k < cs.pair_active.size(); ++k) {
    if (!cs.pair_active[k]) continue;
    ++count[s.id[cs.pairs[k].a]];
    ++count[s.id[cs.pairs[k].b]];
  }
  for (std::size_t k = 0; k < cs.walls.size() && k < cs.wall_active.size(); ++k)
    if (cs.wall_active[k]) ++count[s.id[cs.walls[k].i]];
  return count;
}

}  // namespace tangle

#include "contacts/contact_set.hpp"

#include "kernels/box_sat.hpp"

#include <algorithm>
#include <optional>

#include "solver/parallel.hpp"

namespace tangle {

void ContactSet::collect_history(const ParticleStore& s, std::vector<KeyedHistory>& out) const {
  out.clear();
  const bool cached = pair_simplex.size() == pairs.size();
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    const std::uint32_t simplex = cached ? pair_simplex[k] : 0u;
    if (!pair_active[k] && simplex == 0) continue;
    const PairContact& p = pairs[k];
    out.push_back({s.id[p.a], s.id[p.b], p.pa, p.pb,
                   pair_active[k] ? pair_history(k) : ContactHistory{}, simplex, pair_active[k] != 0});
  }
  for (std::size_t k = 0; k < walls.size(); ++k) {
    if (!wall_active[k]) continue;
    const WallContact& c = walls[k];
    out.push_back({s.id[c.i], c.wall, c.piece, kWallFlag, wall_hist[k], 0u, true});
  }
}

void ContactSet::collect_carry(const ParticleStore& s, std::vector<KeyedHistory>& out,
                               std::vector<SphereCarry>& sphere_out) const {
  const std::size_t np = pairs.size(), nw = walls.size();
  if (!lean_) {
    const bool cached = pair_simplex.size() == np;
    std::size_t count = 0;
#pragma omp parallel for schedule(static) reduction(+ : count) if (np >= kMinParallel)
    for (std::size_t k = 0; k < np; ++k) count += pair_active[k] || (cached && pair_simplex[k] != 0);
    for (std::size_t k = 0; k < nw; ++k) count += wall_active[k] != 0;
    sphere_out.clear();
    out.clear();
    out.reserve(count);
    collect_history(s, out);
    return;
  }
  // The touching pairs in row order, in parallel: a count per block of rows, the
  // blocks' offsets, then each block writes its own (the same records in the same
  // order for any thread count).
  constexpr std::size_t kBlock = 4096;
  const std::size_t nb = (np + kBlock - 1) / kBlock;
  std::vector<std::size_t> offset(nb + 1, 0);
#pragma omp parallel for schedule(static) if (np >= kMinParallel)
  for (std::size_t b = 0; b < nb; ++b) {
    std::size_t c = 0;
    for (std::size_t k = b * kBlock; k < std::min(np, (b + 1) * kBlock); ++k) c += pair_active[k] != 0;
    offset[b + 1] = c;
  }
  for (std::size_t b = 0; b < nb; ++b) offset[b + 1] += offset[b];
  std::vector<SphereCarry>().swap(sphere_out);
  sphere_out.resize(offset[nb]);
#pragma omp parallel for schedule(static) if (np >= kMinParallel)
  for (std::size_t b = 0; b < nb; ++b) {
    std::size_t j = offset[b];
    for (std::size_t k = b * kBlock; k < std::min(np, (b + 1) * kBlock); ++k) {
      if (!pair_active[k]) continue;
      const PairContact& p = pairs[k];
      sphere_out[j++] = {s.id[p.a], s.id[p.b], sphere_hist[k]};
    }
  }
  std::size_t count_w = 0;
  for (std::size_t k = 0; k < nw; ++k) count_w += wall_active[k] != 0;
  out.clear();
  out.reserve(count_w);
  for (std::size_t k = 0; k < nw; ++k) {
    if (!wall_active[k]) continue;
    const WallContact& c = walls[k];
    out.push_back({s.id[c.i], c.wall, c.piece, kWallFlag, wall_hist[k], 0u, true});
  }
}

void ContactSet::rebuild(const ParticleStore& s, std::span<const ParticleType> types,
                         std::span<const Wall> wall_list, std::span<const IndexPair> candidates,
                         double skin, std::span<const KeyedHistory> carry, bool lean,
                         std::span<const SphereCarry> sphere_carry) {
  const std::size_t n = s.size();

  // Carry rows by id_a (a counting sort), for the look-ups below. The index holds
  // k for carry[k] and nk + j for sphere_carry[j].
  std::uint32_t max_id = 0;
  for (std::size_t k = 0; k < n; ++k) max_id = std::max(max_id, s.id[k]);
  const std::uint32_t nk = static_cast<std::uint32_t>(carry.size());
  const std::uint32_t nc = nk + static_cast<std::uint32_t>(sphere_carry.size());
  auto carry_id_a = [&](std::uint32_t k) { return k < nk ? carry[k].id_a : sphere_carry[k - nk].id_a; };
  carry_start_.assign(static_cast<std::size_t>(max_id) + 2, 0);
  for (std::uint32_t k = 0; k < nc; ++k)
    if (carry_id_a(k) <= max_id) ++carry_start_[carry_id_a(k) + 1];
  for (std::size_t k = 0; k + 1 < carry_start_.size(); ++k) carry_start_[k + 1] += carry_start_[k];
  carry_index_.resize(nc);
  {
    std::vector<std::uint32_t> cursor(carry_start_.begin(), carry_start_.end() - 1);
    for (std::uint32_t k = 0; k < nc; ++k)
      if (carry_id_a(k) <= max_id) carry_index_[cursor[carry_id_a(k)]++] = k;
  }
  // The carried record of a contact: its history (full or tangential), simplex and
  // whether it touched.
  struct Found {
    const ContactHistory* h = nullptr;
    const TangentialHistory* th = nullptr;
    std::uint32_t simplex = 0;
    bool active = false;
  };
  auto find_carry = [&](std::uint32_t ia, std::uint32_t ib, std::uint16_t pa,
                        std::uint16_t pb) -> std::optional<Found> {
    if (ia > max_id) return std::nullopt;
    for (std::uint32_t r = carry_start_[ia]; r < carry_start_[ia + 1]; ++r) {
      const std::uint32_t k = carry_index_[r];
      if (k < nk) {
        const KeyedHistory& c = carry[k];
        if (c.id_b == ib && c.pa == pa && c.pb == pb) return Found{&c.h, nullptr, c.simplex, c.active};
      } else {
        const SphereCarry& c = sphere_carry[k - nk];
        if (c.id_b == ib && pa == 0 && pb == 0) return Found{nullptr, &c.h, 0u, true};
      }
    }
    return std::nullopt;
  };

  // Piece pairs of every candidate particle pair, oriented by id. Spheres: one row and
  // one group per candidate, so both are sized exactly instead of grown by doubling.
  if (lean) {
    if (pairs.capacity() < candidates.size()) std::vector<PairContact>().swap(pairs);
    if (group_start.capacity() < candidates.size() + 1) std::vector<std::uint32_t>().swap(group_start);
    pairs.reserve(candidates.size());
    group_start.reserve(candidates.size() + 1);
  }
  pairs.clear();
  group_start.clear();
  if (lean) {
    // One sphere pair per candidate: a parallel map (every particle has one piece, so
    // there is no piece-level cull).
    const std::size_t nc = candidates.size();
    pairs.resize(nc);
    group_start.resize(nc + 1);
#pragma omp parallel for schedule(static) if (nc >= kMinParallel)
    for (std::size_t k = 0; k < nc; ++k) {
      std::uint32_t a = candidates[k].first, b = candidates[k].second;
      if (s.id[a] > s.id[b]) std::swap(a, b);
      pairs[k] = {a, b, 0, 0};
      group_start[k] = static_cast<std::uint32_t>(k);
    }
    group_start[nc] = static_cast<std::uint32_t>(nc);
  }
  for (const IndexPair& cp : (lean ? std::span<const IndexPair>{} : candidates)) {
    std::uint32_t a = cp.first, b = cp.second;
    if (s.id[a] > s.id[b]) std::swap(a, b);
    const ParticleType& ta = types[s.type[a]];
    const ParticleType& tb = types[s.type[b]];
    group_start.push_back(static_cast<std::uint32_t>(pairs.size()));
    for (std::uint16_t pa = 0; pa < ta.pieces.size(); ++pa)
      for (std::uint16_t pb = 0; pb < tb.pieces.size(); ++pb) {
        // Piece-level cull: pieces farther apart than their reach plus the skin
        // cannot touch before the next rebuild (the skin bounds the motion of every
        // point of either particle, rotation included).
        if (ta.pieces.size() > 1 || tb.pieces.size() > 1) {
          const Piece& qa = ta.pieces[pa];
          const Piece& qb = tb.pieces[pb];
          const Vec3 ca = s.x[a] + s.q[a] * qa.position;
          const Vec3 cb = s.x[b] + s.q[b] * qb.position;
          const double reach = qa.radius + qb.radius + skin;
          if ((ca - cb).squaredNorm() >= reach * reach) continue;
          // Two boxes: their sharp boxes separated by more than the skin cannot touch
          // before the next rebuild (an arm's bounding sphere is mostly empty space).
          if (qa.kind == PieceKind::Box && qb.kind == PieceKind::Box) {
            const Mat3 ra = s.q[a].toRotationMatrix(), rb = s.q[b].toRotationMatrix();
            const Pose xa{ca, ra * qa.rotation}, xb{cb, rb * qb.rotation};
            if (box_sat(qa.half_extents, xa, qb.half_extents, xb, skin).separated) continue;
          }
        }
        pairs.push_back({a, b, pa, pb});
      }
    if (group_start.back() == pairs.size()) group_start.pop_back();
  }
  if (!lean) group_start.push_back(static_cast<std::uint32_t>(pairs.size()));
  lean_ = lean;
  if (lean) {
    // Spheres have no separating axis or simplex to cache (5 B per row).
    std::vector<std::int8_t>().swap(pair_axis);
    std::vector<std::uint32_t>().swap(pair_simplex);
    std::vector<ContactHistory>().swap(pair_hist);
    std::vector<ContactOutput>().swap(pair_out);
    sphere_hist.assign(pairs.size(), TangentialHistory{});
    // Sized exactly, freed before it grows (resize would double the capacity and copy).
    if (sphere_out.capacity() < pairs.size() + 1) std::vector<SphereOutput>().swap(sphere_out);
    sphere_out.reserve(pairs.size() + 1);
    sphere_out.resize(pairs.size() + 1);
    sphere_out.back() = SphereOutput{Vec3::Zero(), Vec3::Zero(), 0.0};
  } else {
    pair_axis.assign(pairs.size(), -1);
    pair_simplex.assign(pairs.size(), 0u);
    std::vector<TangentialHistory>().swap(sphere_hist);
    std::vector<SphereOutput>().swap(sphere_out);
    pair_hist.assign(pairs.size(), ContactHistory{});
    pair_out.resize(pairs.size());
  }
  pair_active.assign(pairs.size(), 0);
  // The look-ups only read the carry: a parallel loop, each row written by one thread.
  const std::size_t np = pairs.size();
#pragma omp parallel for schedule(static) if (np >= kMinParallel)
  for (std::size_t k = 0; k < np; ++k) {
    const PairContact& p = pairs[k];
    if (const std::optional<Found> c = find_carry(s.id[p.a], s.id[p.b], p.pa, p.pb)) {
      if (!lean) pair_simplex[k] = c->simplex;
      if (c->active) {
        // The lean layout has no rolling slot: it is chosen only without rolling
        // friction, where m_k stays zero (and a lean record only carries into it).
        if (lean)
          sphere_hist[k] = c->th ? *c->th : TangentialHistory{c->h->delta_t, c->h->n_prev};
        else
          pair_hist[k] = c->th ? ContactHistory{c->th->delta_t, c->th->n_prev, Vec3::Zero()} : *c->h;
        pair_active[k] = 1;
      }
    }
  }

  // Wall candidates: every piece within its bounding reach of an active wall.
  walls.clear();
  wall_start.assign(n + 1, 0);
  for (std::uint32_t i = 0; i < n; ++i) {
    const ParticleType& t = types[s.type[i]];
    for (std::uint16_t w = 0; w < wall_list.size(); ++w) {
      if (!wall_list[w].active) continue;
      const WallProximity pr = wall_proximity(wall_list[w], s.x[i]);
      if (pr.distance >= t.bounding_radius + skin) continue;
      for (std::uint16_t p = 0; p < t.pieces.size(); ++p) {
        if (t.pieces.size() > 1) {
          const Vec3 c = s.x[i] + s.q[i] * t.pieces[p].position;
          if (wall_proximity(wall_list[w], c).distance >= t.pieces[p].radius + skin) continue;
        }
        walls.push_back({i, p, w});
      }
    }
    wall_start[i + 1] = static_cast<std::uint32_t>(walls.size());
  }
  wall_hist.assign(walls.size(), ContactHistory{});
  wall_active.assign(walls.size(), 0);
  wall_out.resize(walls.size());
  for (std::size_t k = 0; k < walls.size(); ++k) {
    const WallContact& c = walls[k];
    if (const std::optional<Found> h = find_carry(s.id[c.i], c.wall, c.piece, kWallFlag);
        h && h->h) {
      wall_hist[k] = *h->h;
      wall_active[k] = 1;
    }
  }

  // Transposed list, rows sorted by stable keys so that a particle's forces are
  // summed in an order that depends on ids only.
  inc_start.assign(n + 1, 0);
  for (const PairContact& p : pairs) {
    ++inc_start[p.a + 1];
    ++inc_start[p.b + 1];
  }
  for (std::size_t i = 0; i < n; ++i) inc_start[i + 1] += inc_start[i];
  inc.resize(2 * pairs.size());
  {
    std::vector<std::uint32_t> cursor(inc_start.begin(), inc_start.end() - 1);
    for (std::uint32_t k = 0; k < pairs.size(); ++k) {
      inc[cursor[pairs[k].a]++] = 2 * k;
      inc[cursor[pairs[k].b]++] = 2 * k + 1;
    }
  }
  auto key = [&](std::uint32_t code) {
    const PairContact& p = pairs[code >> 1];
    const bool side_b = code & 1u;
    const std::uint64_t partner = side_b ? s.id[p.a] : s.id[p.b];
    const std::uint64_t own_piece = side_b ? p.pb : p.pa;
    const std::uint64_t other_piece = side_b ? p.pa : p.pb;
    return (partner << 32) | (own_piece << 16) | other_piece;
  };
#pragma omp parallel for schedule(dynamic, 256) if (n >= kMinParallel)
  for (std::size_t i = 0; i < n; ++i)
    std::sort(inc.begin() + inc_start[i], inc.begin() + inc_start[i + 1],
              [&](std::uint32_t x, std::uint32_t y) { return key(x) < key(y); });
  // The carry's index is needed only here (4 B per id and per carried contact).
  std::vector<std::uint32_t>().swap(carry_start_);
  std::vector<std::uint32_t>().swap(carry_index_);
}

std::size_t ContactSet::active_pair_count() const {
  std::size_t c = 0;
  for (std::uint8_t a : pair_active) c += a;
  return c;
}

std::size_t ContactSet::active_wall_count() const {
  std::size_t c = 0;
  for (std::uint8_t a : wall_active) c += a;
  return c;
}

}  // namespace tangle

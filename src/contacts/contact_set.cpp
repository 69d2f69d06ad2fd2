#include "contacts/contact_set.hpp"

#include "kernels/box_sat.hpp"

#include <omp.h>
#if defined(__GLIBC__)
#include <malloc.h>
#endif

#include <algorithm>
#include <optional>

#include "solver/parallel.hpp"

namespace tangle {

void ContactSet::collect_history(const ParticleStore& s, std::vector<KeyedHistory>& out) const {
  out.clear();
  const bool cached = pair_simplex.size() == pairs.size();
  const bool piece = layout_ == RowLayout::Piece;
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    const std::uint32_t simplex = cached ? pair_simplex[k] : 0u;
    if (!pair_active[k] && simplex == 0) continue;
    const PairContact& p = pairs[k];
    out.push_back({s.id[p.a], s.id[p.b], p.pa, p.pb,
                   pair_active[k] ? pair_history(k) : ContactHistory{}, simplex, pair_active[k] != 0});
    if (piece) out.back().twist = pair_active[k] ? piece_hist[k].twist : 0.0;
  }
  for (std::size_t k = 0; k < walls.size(); ++k) {
    if (!wall_active[k]) continue;
    const WallContact& c = walls[k];
    out.push_back({s.id[c.i], c.wall, c.piece, kWallFlag, wall_hist[k], 0u, true});
  }
}

namespace {
// The records of rows [0, np) that keep(k) selects, in row order, made by make(k):
// in parallel, a count per block of rows, the blocks' offsets, then each block writes
// its own (the same records in the same order for any thread count), sized exactly.
template <class T, class Keep, class Make>
void gather_rows(std::size_t np, std::vector<T>& out, Keep&& keep, Make&& make) {
  constexpr std::size_t kBlock = 4096;
  const std::size_t nb = (np + kBlock - 1) / kBlock;
  std::vector<std::size_t> offset(nb + 1, 0);
#pragma omp parallel for schedule(static) if (np >= kMinParallel)
  for (std::size_t b = 0; b < nb; ++b) {
    std::size_t c = 0;
    for (std::size_t k = b * kBlock; k < std::min(np, (b + 1) * kBlock); ++k) c += keep(k) ? 1 : 0;
    offset[b + 1] = c;
  }
  for (std::size_t b = 0; b < nb; ++b) offset[b + 1] += offset[b];
  std::vector<T>().swap(out);
  out.resize(offset[nb]);
#pragma omp parallel for schedule(static) if (np >= kMinParallel)
  for (std::size_t b = 0; b < nb; ++b) {
    std::size_t j = offset[b];
    for (std::size_t k = b * kBlock; k < std::min(np, (b + 1) * kBlock); ++k)
      if (keep(k)) out[j++] = make(k);
  }
}
}  // namespace

void ContactSet::collect_carry(const ParticleStore& s, Carry& out) const {
  const std::size_t np = pairs.size(), nw = walls.size();
  out.clear();
  if (layout_ == RowLayout::Full) {
    const bool cached = pair_simplex.size() == np;
    std::size_t count = 0;
#pragma omp parallel for schedule(static) reduction(+ : count) if (np >= kMinParallel)
    for (std::size_t k = 0; k < np; ++k) count += pair_active[k] || (cached && pair_simplex[k] != 0);
    for (std::size_t k = 0; k < nw; ++k) count += wall_active[k] != 0;
    out.keyed.reserve(count);
    collect_history(s, out.keyed);
    return;
  }
  if (layout_ == RowLayout::Lean) {
    gather_rows(np, out.spheres, [&](std::size_t k) { return pair_active[k] != 0; },
                [&](std::size_t k) {
                  const PairContact& p = pairs[k];
                  return SphereCarry{s.id[p.a], s.id[p.b], sphere_hist[k]};
                });
  } else {
    // Every row that touches or holds a simplex (the one narrow-phase cache that is
    // carried, see KeyedHistory::simplex).
    const bool cached = pair_simplex.size() == np;
    gather_rows(np, out.pieces,
                [&](std::size_t k) { return pair_active[k] || (cached && pair_simplex[k] != 0); },
                [&](std::size_t k) {
                  const PairContact& p = pairs[k];
                  PieceCarry c{s.id[p.a], s.id[p.b], static_cast<std::uint8_t>(p.pa),
                               static_cast<std::uint8_t>(p.pb), pair_active[k], 0,
                               cached ? pair_simplex[k] : 0u, PieceHistory{}};
                  if (pair_active[k]) c.h = piece_hist[k];
                  return c;
                });
  }
  std::size_t count_w = 0;
  for (std::size_t k = 0; k < nw; ++k) count_w += wall_active[k] != 0;
  out.keyed.reserve(count_w);
  for (std::size_t k = 0; k < nw; ++k) {
    if (!wall_active[k]) continue;
    const WallContact& c = walls[k];
    out.keyed.push_back({s.id[c.i], c.wall, c.piece, kWallFlag, wall_hist[k], 0u, true});
  }
}

namespace {
template <class V>
void release(V& v) {
  V().swap(v);
}
}  // namespace

void ContactSet::release_outputs() {
  release(inc);
  if (layout_ == RowLayout::Lean) {
    release(sphere_out);
    return;
  }
  release(pair_out);
  release(pair_slot);
  release(wall_out);
}

void ContactSet::release_rows() {
  if (layout_ == RowLayout::Lean) return;
  release(pairs);
  release(pair_hist);
  release(piece_hist);
  release(pair_active);
  release(pair_out);
  release(pair_slot);
  release(group_start);
  release(pair_axis);
  release(pair_simplex);
  release(walls);
  release(wall_hist);
  release(wall_active);
  release(wall_out);
}

void ContactSet::reset_output_slots(int threads) {
  slot_cursor_.v.store(kZeroSlot + 1, std::memory_order_relaxed);
  const std::size_t need = pairs.size() + 1 + static_cast<std::size_t>(kSlotBlock) * std::max(threads, 1);
  if (pair_out.size() < need) {
    // Freed first: growing in place would copy (and so write) every row.
    decltype(pair_out)().swap(pair_out);
    pair_out.resize(need);
  }
  pair_out[kZeroSlot] = ContactOutput{Vec3::Zero(), Vec3::Zero(), Vec3::Zero()};
}

void ContactSet::rebuild(const ParticleStore& s, std::span<const ParticleType> types,
                         std::span<const Wall> wall_list, std::span<const IndexPair> candidates,
                         double skin, Carry& carry, RowLayout layout) {
  build_rows(s, types, wall_list, candidates, nullptr, skin, carry, layout);
}

void ContactSet::rebuild(const ParticleStore& s, std::span<const ParticleType> types,
                         std::span<const Wall> wall_list, std::vector<IndexPair>&& candidates,
                         double skin, Carry& carry, RowLayout layout) {
  build_rows(s, types, wall_list, candidates, nullptr, skin, carry, layout, &candidates);
}

void ContactSet::rebuild(const ParticleStore& s, std::span<const ParticleType> types,
                         std::span<const Wall> wall_list, const CandidateSource& candidates,
                         double skin, Carry& carry, RowLayout layout) {
  if (layout == RowLayout::Lean) {
    // The lean rows are a parallel map of one whole list.
    std::vector<IndexPair> all, block;
    while (candidates(block)) all.insert(all.end(), block.begin(), block.end());
    build_rows(s, types, wall_list, all, nullptr, skin, carry, layout);
    return;
  }
  build_rows(s, types, wall_list, {}, &candidates, skin, carry, layout);
}

void ContactSet::build_rows(const ParticleStore& s, std::span<const ParticleType> types,
                            std::span<const Wall> wall_list, std::span<const IndexPair> candidates,
                            const CandidateSource* source, double skin, Carry& carry,
                            RowLayout layout, std::vector<IndexPair>* owned) {
  const std::size_t n = s.size();
  const bool lean = layout == RowLayout::Lean;

  // Carry rows by id_a (a counting sort), for the look-ups below. The index holds
  // k for keyed[k], nk + j for spheres[j] and nk + ns + j for pieces[j].
  std::uint32_t max_id = 0;
  for (std::size_t k = 0; k < n; ++k) max_id = std::max(max_id, s.id[k]);
  const std::span<const KeyedHistory> keyed = carry.keyed;
  const std::span<const SphereCarry> spheres = carry.spheres;
  const std::span<const PieceCarry> pieces = carry.pieces;
  const std::uint32_t nk = static_cast<std::uint32_t>(keyed.size());
  const std::uint32_t nks = nk + static_cast<std::uint32_t>(spheres.size());
  const std::uint32_t nc = nks + static_cast<std::uint32_t>(pieces.size());
  auto carry_id_a = [&](std::uint32_t k) {
    return k < nk ? keyed[k].id_a : k < nks ? spheres[k - nk].id_a : pieces[k - nks].id_a;
  };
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
  // The carried record of a contact, by its index as above (~0u: none).
  auto find_carry = [&](std::uint32_t ia, std::uint32_t ib, std::uint16_t pa,
                        std::uint16_t pb) -> std::uint32_t {
    if (ia > max_id) return ~0u;
    for (std::uint32_t r = carry_start_[ia]; r < carry_start_[ia + 1]; ++r) {
      const std::uint32_t k = carry_index_[r];
      if (k < nk) {
        const KeyedHistory& c = keyed[k];
        if (c.id_b == ib && c.pa == pa && c.pb == pb) return k;
      } else if (k < nks) {
        if (spheres[k - nk].id_b == ib && pa == 0 && pb == 0) return k;
      } else {
        const PieceCarry& c = pieces[k - nks];
        if (c.id_b == ib && c.pa == pa && c.pb == pb) return k;
      }
    }
    return ~0u;
  };

  // Piece pairs of every candidate particle pair, oriented by id. Spheres: one row and
  // one group per candidate, so both are sized exactly instead of grown by doubling (with
  // rolling friction too: the full layout of single-piece particles, given the whole list).
  bool single_pieces = true;
  for (const ParticleType& t : types) single_pieces = single_pieces && t.pieces.size() == 1;
  const bool one_row_each = lean || (single_pieces && !source);
  if (one_row_each) {
    if (pairs.capacity() < candidates.size()) std::vector<PairContact>().swap(pairs);
    if (group_start.capacity() < candidates.size() + 1) std::vector<std::uint32_t>().swap(group_start);
    pairs.reserve(candidates.size());
    group_start.reserve(candidates.size() + 1);
  }
  pairs.clear();
  group_start.clear();
  if (one_row_each) {
    // One sphere pair per candidate: a parallel map (every particle has one piece, so
    // there is no piece-level cull).
    const std::size_t ncand = candidates.size();
    pairs.resize(ncand);
    group_start.resize(ncand + 1);
#pragma omp parallel for schedule(static) if (ncand >= kMinParallel)
    for (std::size_t k = 0; k < ncand; ++k) {
      std::uint32_t a = candidates[k].first, b = candidates[k].second;
      if (s.id[a] > s.id[b]) std::swap(a, b);
      pairs[k] = {a, b, 0, 0};
      group_start[k] = static_cast<std::uint32_t>(k);
    }
    group_start[ncand] = static_cast<std::uint32_t>(ncand);
    // Within each block of kTouchBlock rows, the pairs that touch now come first (a
    // stable partition): until the next rebuild the force loop's branch on touching
    // then changes about twice per block, so it is predicted, and the rows that do
    // not touch (~40 % in a settled packing) cost only their distance test. Blocks
    // keep the rows' order by cell (locality) and every thread's share of the
    // touching rows even. The order of rows changes no result: each row's law sees
    // its own inputs only, and the gather sums in id order (inc below).
    const std::size_t nblocks = (ncand + kTouchBlock - 1) / kTouchBlock;
#pragma omp parallel for schedule(static) if (ncand >= kMinParallel)
    for (std::size_t blk = 0; blk < nblocks; ++blk) {
      const auto first = pairs.begin() + static_cast<std::ptrdiff_t>(blk * kTouchBlock);
      const auto last = pairs.begin() + static_cast<std::ptrdiff_t>(std::min(ncand, (blk + 1) * kTouchBlock));
      std::stable_partition(first, last, [&](const PairContact& p) {
        const double rsum = types[s.type[p.a]].bounding_radius + types[s.type[p.b]].bounding_radius;
        return (s.x[p.a] - s.x[p.b]).squaredNorm() < rsum * rsum;
      });
    }
  }
  if (owned) {
    std::vector<IndexPair>().swap(*owned);
    candidates = {};
  }
  // The rows of one candidate appended to (rows, groups): its piece pairs that pass the
  // cull, as one group (none if every piece pair is culled). Reads only. Not inlined:
  // inlined into both loops below, a rebuild of 3000 falling crosses took 30 % longer.
  auto add_candidate = [&](const IndexPair& cp, std::vector<PairContact>& rows,
                           std::vector<std::uint32_t>& groups) __attribute__((noinline)) {
    std::uint32_t a = cp.first, b = cp.second;
    if (s.id[a] > s.id[b]) std::swap(a, b);
    const ParticleType& ta = types[s.type[a]];
    const ParticleType& tb = types[s.type[b]];
    groups.push_back(static_cast<std::uint32_t>(rows.size()));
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
        rows.push_back({a, b, pa, pb});
      }
    if (groups.back() == rows.size()) groups.pop_back();
  };
  // A block of candidates: with several threads each culls a contiguous share into its
  // own rows, appended in share order, so the rows are those of the serial loop for any
  // thread count (the cull, two boxes' separating-axis test per piece pair, was the
  // serial bulk of a cross rebuild: 15 % of a step of 3000 falling crosses in perf).
  std::vector<std::vector<PairContact>> local_rows;
  std::vector<std::vector<std::uint32_t>> local_groups;
  auto add_block = [&](std::span<const IndexPair> block) {
    // (A small block alone: a parallel region costs a few microseconds.)
    const int nt = block.size() >= 1024 ? omp_get_max_threads() : 1;
    if (nt == 1) {
      for (const IndexPair& cp : block) add_candidate(cp, pairs, group_start);
      return;
    }
    local_rows.resize(static_cast<std::size_t>(nt));
    local_groups.resize(static_cast<std::size_t>(nt));
#pragma omp parallel num_threads(nt)
    {
      const std::size_t t = static_cast<std::size_t>(omp_get_thread_num());
      const std::size_t nth = static_cast<std::size_t>(omp_get_num_threads());
      std::vector<PairContact>& rows = local_rows[t];
      std::vector<std::uint32_t>& groups = local_groups[t];
      rows.clear();
      groups.clear();
      const std::size_t lo = block.size() * t / nth, hi = block.size() * (t + 1) / nth;
      for (std::size_t c = lo; c < hi; ++c) add_candidate(block[c], rows, groups);
    }
    for (std::size_t t = 0; t < local_rows.size(); ++t) {
      const std::uint32_t base = static_cast<std::uint32_t>(pairs.size());
      for (const std::uint32_t g : local_groups[t]) group_start.push_back(base + g);
      pairs.insert(pairs.end(), local_rows[t].begin(), local_rows[t].end());
      local_rows[t].clear();
      local_groups[t].clear();
    }
  };
  if (!one_row_each) {
    if (source) {
      std::vector<IndexPair> block;
      while ((*source)(block)) add_block(block);
    } else {
      add_block(candidates);
    }
    decltype(local_rows)().swap(local_rows);
    decltype(local_groups)().swap(local_groups);
    group_start.push_back(static_cast<std::uint32_t>(pairs.size()));
    // Grown by doubling: the unused tail was never written (not resident), but it is
    // address space a later rebuild would keep; give it back.
    pairs.shrink_to_fit();
    group_start.shrink_to_fit();
  }
  layout_ = layout;
  const std::size_t np = pairs.size();
  if (lean) {
    // Spheres have no separating axis or simplex to cache (5 B per row).
    std::vector<std::int8_t>().swap(pair_axis);
    std::vector<std::uint32_t>().swap(pair_simplex);
    std::vector<ContactHistory>().swap(pair_hist);
    std::vector<PieceHistory>().swap(piece_hist);
    decltype(pair_out)().swap(pair_out);
    std::vector<std::uint32_t>().swap(pair_slot);
    sphere_hist.assign(np, TangentialHistory{});
    // Sized exactly, freed before it grows (resize would double the capacity and copy).
    if (sphere_out.capacity() < np + 1) std::vector<SphereOutput>().swap(sphere_out);
    sphere_out.reserve(np + 1);
    sphere_out.resize(np + 1);
    // Every row zero, the extra one at np included: the lean gather reads a row whether
    // it touches or not, and the force loop zeroes a row again when its contact ends.
#pragma omp parallel for schedule(static) if (np >= kMinParallel)
    for (std::size_t k = 0; k <= np; ++k) sphere_out[k] = SphereOutput{Vec3::Zero(), Vec3::Zero(), 0.0};
  } else {
    pair_axis.assign(np, -1);
    pair_simplex.assign(np, 0u);
    std::vector<TangentialHistory>().swap(sphere_hist);
    std::vector<SphereOutput>().swap(sphere_out);
    if (layout == RowLayout::Full) {
      std::vector<PieceHistory>().swap(piece_hist);
      pair_hist.assign(np, ContactHistory{});
    } else {
      std::vector<ContactHistory>().swap(pair_hist);
      piece_hist.assign(np, PieceHistory{});
    }
  }
  pair_active.assign(np, 0);
  // The look-ups only read the carry: a parallel loop, each row written by one thread.
#pragma omp parallel for schedule(static) if (np >= kMinParallel)
  for (std::size_t k = 0; k < np; ++k) {
    const PairContact& p = pairs[k];
    const std::uint32_t c = find_carry(s.id[p.a], s.id[p.b], p.pa, p.pb);
    if (c == ~0u) continue;
    // The history in this layout from the record's (a layout changes only at a
    // prepare(); the lean layout has no rolling slot: it is chosen only without rolling
    // friction, where m_k stays zero).
    if (c < nk) {
      const KeyedHistory& r = keyed[c];
      if (!lean) pair_simplex[k] = r.simplex;
      if (!r.active) continue;
      if (layout == RowLayout::Lean) sphere_hist[k] = TangentialHistory{r.h.delta_t, r.h.n_prev};
      else if (layout == RowLayout::Piece) piece_hist[k] = PieceHistory{r.h.delta_t, r.h.n_prev, r.twist_value(), r.h.rho2};
      else pair_hist[k] = r.h;
    } else if (c < nks) {
      const TangentialHistory& h = spheres[c - nk].h;
      if (layout == RowLayout::Lean) sphere_hist[k] = h;
      else if (layout == RowLayout::Piece) piece_hist[k] = PieceHistory{h.delta_t, h.n_prev, Vec3::Zero().dot(h.n_prev)};
      else pair_hist[k] = ContactHistory{h.delta_t, h.n_prev, Vec3::Zero()};
    } else {
      const PieceCarry& r = pieces[c - nks];
      if (!lean) pair_simplex[k] = r.simplex;
      if (!r.active) continue;
      if (layout == RowLayout::Lean) sphere_hist[k] = TangentialHistory{r.h.delta_t, r.h.n_prev};
      else if (layout == RowLayout::Piece) piece_hist[k] = r.h;
      else pair_hist[k] = ContactHistory{r.h.delta_t, r.h.n_prev, r.h.twist * r.h.n_prev, r.h.rho2};
    }
    pair_active[k] = 1;
  }

  // Wall candidates: every piece within its bounding reach of an active wall. Each thread
  // takes a contiguous share of the particles into its own list, and the lists are copied
  // into place in share order: the rows of the serial loop for any thread count (serial,
  // this loop was 7 % of a sphere rebuild on one thread, perf).
  walls.clear();
  wall_start.assign(n + 1, 0);
  {
    const int nt = n >= kMinParallel ? omp_get_max_threads() : 1;
    std::vector<std::vector<WallContact>> local(static_cast<std::size_t>(nt));
#pragma omp parallel num_threads(nt)
    {
      const std::size_t t = static_cast<std::size_t>(omp_get_thread_num());
      const std::size_t nth = static_cast<std::size_t>(omp_get_num_threads());
      const std::size_t i0 = n * t / nth, i1 = n * (t + 1) / nth;
      std::vector<WallContact>& mine = local[t];
      for (std::size_t ii = i0; ii < i1; ++ii) {
        const std::uint32_t i = static_cast<std::uint32_t>(ii);
        const std::size_t before = mine.size();
        const ParticleType& t_i = types[s.type[i]];
        for (std::uint16_t w = 0; w < wall_list.size(); ++w) {
          if (!wall_list[w].active) continue;
          const WallProximity pr = wall_proximity(wall_list[w], s.x[i]);
          if (pr.distance >= t_i.bounding_radius + skin) continue;
          for (std::uint16_t p = 0; p < t_i.pieces.size(); ++p) {
            if (t_i.pieces.size() > 1) {
              const Vec3 c = s.x[i] + s.q[i] * t_i.pieces[p].position;
              if (wall_proximity(wall_list[w], c).distance >= t_i.pieces[p].radius + skin) continue;
            }
            mine.push_back({i, p, w});
          }
        }
        wall_start[i + 1] = static_cast<std::uint32_t>(mine.size() - before);  // a count, summed below
      }
#pragma omp barrier
#pragma omp single
      {
        for (std::size_t i = 0; i < n; ++i) wall_start[i + 1] += wall_start[i];
        walls.resize(wall_start[n]);
      }
      std::copy(mine.begin(), mine.end(), walls.begin() + wall_start[i0]);
    }
  }
  if (!lean) walls.shrink_to_fit();
  wall_hist.assign(walls.size(), ContactHistory{});
  wall_active.assign(walls.size(), 0);
#pragma omp parallel for schedule(static) if (walls.size() >= kMinParallel)
  for (std::size_t k = 0; k < walls.size(); ++k) {
    const WallContact& c = walls[k];
    const std::uint32_t h = find_carry(s.id[c.i], c.wall, c.piece, kWallFlag);
    if (h < nk) {
      wall_hist[k] = keyed[h].h;
      wall_active[k] = 1;
    }
  }
  // The carry and its index are needed only here (at 10^6 crosses ~450 MB): gone
  // before the transposed list is allocated.
  carry.clear();
  std::vector<std::uint32_t>().swap(carry_start_);
  std::vector<std::uint32_t>().swap(carry_index_);
#if defined(__GLIBC__)
  // The rebuild has freed arrays of every size; those below glibc's mmap threshold
  // (32 MB: a Vec3 per particle at 10^6, the carry's index) were on the heap, whose
  // free chunks stay resident until trimmed (measured at 10^6 crosses: ~85 B per cross
  // that the outputs and poses allocated next would have come on top of).
  malloc_trim(0);
#endif
  wall_out.resize(walls.size());

  // Transposed list, rows sorted by stable keys so that a particle's forces are
  // summed in an order that depends on ids only.
  // The lean layout pads each particle's list to a multiple of kIncidenceBlock with the
  // zero row's code 2 np (side a), so that its gather runs whole blocks: the loop's
  // trip count then takes one of a few values instead of ~8 (a particle has 0 to ~12
  // incidences), and its exit is mispredicted less often.
  const std::uint32_t block = lean ? kIncidenceBlock : 1;
  inc_start.assign(n + 1, 0);
  for (const PairContact& p : pairs) {
    ++inc_start[p.a + 1];
    ++inc_start[p.b + 1];
  }
  for (std::size_t i = 0; i < n; ++i)
    inc_start[i + 1] = inc_start[i] + (inc_start[i + 1] + block - 1) / block * block;
  inc.resize(inc_start[n]);
  std::vector<std::uint32_t> cursor(inc_start.begin(), inc_start.end() - 1);
  for (std::uint32_t k = 0; k < pairs.size(); ++k) {
    inc[cursor[pairs[k].a]++] = 2 * k;
    inc[cursor[pairs[k].b]++] = 2 * k + 1;
  }
  if (lean)
    for (std::size_t i = 0; i < n; ++i)
      std::fill(inc.begin() + cursor[i], inc.begin() + inc_start[i + 1],
                static_cast<std::uint32_t>(2 * pairs.size()));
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
    std::sort(inc.begin() + inc_start[i], inc.begin() + cursor[i],
              [&](std::uint32_t x, std::uint32_t y) { return key(x) < key(y); });

  if (!lean) {
    // Output slots, after the carry is gone: the touching rows' first, zero until the
    // next force evaluation (which hands them out again), and room for its blocks.
    pair_slot.assign(np, kZeroSlot);
    decltype(pair_out)().swap(pair_out);
    reset_output_slots(omp_get_max_threads());
    std::uint32_t next = kZeroSlot + 1;
    for (std::size_t k = 0; k < np; ++k)
      if (pair_active[k]) {
        pair_slot[k] = next;
        pair_out[next++] = ContactOutput{Vec3::Zero(), Vec3::Zero(), Vec3::Zero()};
      }
  }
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

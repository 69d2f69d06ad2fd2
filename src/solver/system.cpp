#include "solver/system.hpp"

#include <fmt/format.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <new>
#include <numbers>
#include <stdexcept>

#include "contacts/narrow_phase.hpp"
#include "kernels/lanes8.hpp"
#include "kernels/rigid_body.hpp"
#include "solver/cost_split.hpp"
#include "solver/parallel.hpp"

namespace tangle {

namespace {
// Fixed block size of every reduction: partial sums per block, then a serial sum
// over blocks, so diagnostics have the same bits for any thread count.
constexpr std::size_t kReduceBlock = 2048;

// An upper bound on the rotation angle between two unit quaternions, without acos:
// the chord c = |a -+ b| (the sign that makes it shortest) is 2 sin(angle / 4), and
// asin(x) <= x + x^3 / 3 for x <= 1/2, so angle <= 2 c + c^3 / 6 up to c = 1
// (3.5 % above the true angle at the most, at c = 1; never below it).
double quat_angle_bound(const Quat& a, const Quat& b) {
  const double s = a.dot(b) >= 0.0 ? 1.0 : -1.0;
  const double c2 = (a.coeffs() - s * b.coeffs()).squaredNorm();
  if (c2 >= 1.0) return std::numbers::pi;
  const double c = std::sqrt(c2);
  return 2.0 * c + c * c2 / 6.0;
}
}  // namespace

double System::min_contact_time(std::string* which) const {
  double best = std::numeric_limits<double>::infinity();
  const std::size_t nt = types.size();
  for (std::size_t a = 0; a < nt; ++a) {
    for (std::size_t b = a; b < nt; ++b) {
      const double ma = types[a].mass, mb = types[b].mass;
      const double m = ma * mb / (ma + mb);
      const ContactCoeffs& c = pp_coeffs_[a * nt + b];
      const double tc = contact_time(c.kn, particle_particle.en, m);
      if (tc < best) {
        best = tc;
        if (which)
          *which = fmt::format("particle-particle ('{}', '{}')", types[a].name, types[b].name);
      }
    }
    for (std::size_t w = 0; w < walls.size(); ++w) {
      const ContactCoeffs& c = pw_coeffs_[a * walls.size() + w];
      const double tc = contact_time(c.kn, particle_wall.en, types[a].mass);
      if (tc < best) {
        best = tc;
        if (which)
          *which = fmt::format("particle-wall ('{}', wall '{}')", types[a].name, walls[w].name);
      }
    }
  }
  return best;
}

void System::resolve_coefficients() {
  const std::size_t nt = types.size(), nw = walls.size();
  pp_coeffs_.assign(nt * nt, {});
  pp_reff_.assign(nt * nt, 0.0);
  pw_coeffs_.assign(nt * nw, {});
  rolling_ = false;
  for (std::size_t a = 0; a < nt; ++a) {
    for (std::size_t b = 0; b < nt; ++b) {
      const double ma = types[a].mass, mb = types[b].mass;
      const double m = ma * mb / (ma + mb);
      // Rolling friction only between spheres (DESIGN.md decision 5).
      const bool spheres = types[a].single_sphere && types[b].single_sphere;
      const double ra = types[a].pieces[0].radius, rb = types[b].pieces[0].radius;
      const double rij = spheres ? ra * rb / (ra + rb) : 0.0;
      MaterialSpec spec = particle_particle;
      if (!spheres) spec.mu_r = 0.0;
      pp_coeffs_[a * nt + b] = resolve_material(spec, m, 2.0 * rij);
      pp_reff_[a * nt + b] = rij;
      rolling_ = rolling_ || spec.mu_r > 0.0;
    }
    for (std::size_t w = 0; w < nw; ++w) {
      MaterialSpec spec = particle_wall;
      if (!types[a].single_sphere) spec.mu_r = 0.0;
      if (!walls[w].frictional) {
        spec.mu = 0.0;
        spec.mu_r = 0.0;
      }
      pw_coeffs_[a * nw + w] = resolve_material(spec, types[a].mass, types[a].pieces[0].radius);
      rolling_ = rolling_ || spec.mu_r > 0.0;
    }
  }
}

void System::prepare(std::span<const KeyedHistory> carry, bool forces_valid) {
  if (types.empty()) throw SetupError("no particle types defined");
  for (const ParticleType& t : types)
    if (t.mass <= 0.0 || t.pieces.empty())
      throw SetupError(fmt::format("particle type '{}' has no mass or no pieces", t.name));
  for (const ParticleType& t : types)
    if (t.pieces.size() > kMaxPieces)
      throw SetupError(fmt::format("particle type '{}' has {} pieces; at most {} are supported",
                                   t.name, t.pieces.size(), kMaxPieces));
  plates_.clear();
  for (const Wall& w : walls) {
    // The gate as GJK sees it: a box core of zero thickness and no crust.
    plates_.push_back(make_box(Vec3(0.0, w.half_u, w.half_v), 0.0));
  }
  if (!(params.dt > 0.0)) throw SetupError(fmt::format("dt = {} s must be positive", params.dt));
  auto check_material = [](const MaterialSpec& m, const char* which) {
    const bool ok = m.from_procedure ? (m.delta_max > 0.0 && m.v_max > 0.0 && m.en > 0.0)
                                     : (m.kn > 0.0 && m.en > 0.0);
    if (!ok)
      throw SetupError(fmt::format("{} material has no stiffness: give kn > 0 (or delta_max, "
                                   "v_max > 0) and en > 0", which));
  };
  check_material(particle_particle, "particle-particle");
  if (!walls.empty()) check_material(particle_wall, "particle-wall");
  resolve_coefficients();

  std::string which;
  const double tc = min_contact_time(&which);
  if (params.dt > tc / 10.0 && !params.allow_large_dt)
    throw SetupError(fmt::format(
        "dt = {:.4g} s exceeds T_c/10 = {:.4g} s of the {} contact (T_c = {:.4g} s, eq. 12); "
        "lower dt (T_c/20 = {:.4g} s is the recommended value) or set allow_large_dt = true",
        params.dt, tc / 10.0, which, tc, tc / 20.0));

  max_bounding_ = 0.0;
  double min_bounding = std::numeric_limits<double>::infinity();
  for (const ParticleType& t : types) {
    max_bounding_ = std::max(max_bounding_, t.bounding_radius);
    min_bounding = std::min(min_bounding, t.bounding_radius);
  }
  skin_ = params.skin > 0.0 ? params.skin : 0.2 * min_bounding;

  if (carry.empty()) {
    contacts.release_outputs();
    contacts.collect_carry(store, carry_);
  } else {
    carry_.clear();
    carry_.keyed.assign(carry.begin(), carry.end());
  }
  contacts.release_rows();
  rebuild();
  if (!forces_valid) compute_forces();
}

void System::rebuild() {
  const double cell = 2.0 * max_bounding_ + skin_;
  grid_.sort(store.x, cell, perm_);
  store.permute(perm_);
  const std::size_t n = store.size();
  radius_.resize(n);
#pragma omp parallel for schedule(static) if (n >= kMinParallel)
  for (std::size_t i = 0; i < n; ++i) {
    radius_[i] = types[store.type[i]].bounding_radius;
    store.x_ref[i] = store.x[i];
    store.q_ref[i] = store.q[i];
  }
  piece_offset_.resize(n + 1);
  piece_offset_[0] = 0;
  for (std::size_t i = 0; i < n; ++i)
    piece_offset_[i + 1] = piece_offset_[i] + static_cast<std::uint32_t>(types[store.type[i]].pieces.size());
  // The poses are rewritten by every force evaluation: not alive while the lists and
  // the carry are (96 B per piece).
  std::vector<Pose>().swap(piece_pose_);
  // contacts.rebuild releases the carried history once read: ~120-450 B per particle
  // that would otherwise stay resident between rebuilds (collect_carry sizes it again).
  const RowLayout layout = row_layout();
  // Spheres (with or without rolling friction): the whole candidate list, found by the
  // threads (~7 pairs, 56 B per sphere). Streamed block by block, each block's search ran on
  // one thread: a rebuild of 20000 landing spheres with rolling friction took 383 ns per
  // sphere on 1 thread and 395 on 2 (bench/RESULTS.md, session 15).
  if (layout == RowLayout::Lean || spheres_only()) {
    grid_.find_pairs(store.x, radius_, skin_, candidates_);
    contacts.rebuild(store, types, walls, std::move(candidates_), skin_, carry_, layout);
  } else {
    // The candidates block of cells by block of cells, in the order of find_pairs'
    // list: 30 per cross, a list of 240 B per cross never held.
    std::vector<IndexPair>().swap(candidates_);
    constexpr std::size_t kCellBlock = 4096;
    std::size_t next_cell = 0;
    const CandidateSource source = [&](std::vector<IndexPair>& block) {
      if (next_cell >= grid_.cell_count()) return false;
      grid_.find_pairs_in(store.x, radius_, skin_, next_cell, next_cell + kCellBlock, block);
      next_cell += kCellBlock;
      return true;
    };
    contacts.rebuild(store, types, walls, source, skin_, carry_, layout);
  }
  carry_.clear();
  piece_pose_.resize(piece_offset_[n]);
  wall_disp_ = 0.0;
  ++rebuild_count;
}

void System::step() {
  const double dt = params.dt;
  const std::size_t n = store.size();
  // max_d2: the largest squared displacement of the particles without a rotation arm
  // (spheres), so one square root per step, not one per particle (sqrt is monotonic and
  // correctly rounded: sqrt of the max is the max of the sqrts).
  double max_disp = 0.0, max_d2 = 0.0;
  double t0 = omp_get_wtime();
  if (spheres_only()) {
    max_d2 = sphere_kick_drift();  // the same loop for spheres, inlined (sphere_forces.cpp)
  } else {
    // Eight bodies at a time where all eight are anisotropic (crosses: the rotor is a
    // latency-bound chain of five sub-rotations, ~120 ns per body alone): the
    // translation element-wise on the stored triplets, the rotor on components
    // (anisotropic_kick_drift, kernels/rigid_body.hpp), the same formulas as the scalar
    // path, which takes the tail, mixed blocks and any block whose rotor leaves the
    // series: the same bits wherever a thread split puts the block boundaries.
    const std::uint16_t* type = store.type.data();
    double* xs = store.x.data()->data();
    double* vs = store.v.data()->data();
    double* ws = store.w.data()->data();
    const double* fs = store.f.data()->data();
    const double* ts = store.t.data()->data();
    double* qs = store.q.data()->coeffs().data();
    auto displacement = [&](std::size_t i, double& disp, double& d2) {
      const ParticleType& t = types[type[i]];
      const Vec3 dx = store.x[i] - store.x_ref[i];
      if (t.rotation_arm > 0.0)
        disp = std::max(disp, dx.norm() + t.rotation_arm * quat_angle_bound(store.q[i], store.q_ref[i]));
      else
        d2 = std::max(d2, dx.squaredNorm());
    };
    const std::size_t nb = n / 8;
#pragma omp parallel reduction(max : max_disp, max_d2) if (n >= kMinParallelBodies)
    {
      auto scalar = [&](std::size_t i) {
        const ParticleType& t = types[type[i]];
        kick_drift(store.x[i], store.v[i], store.f[i], 1.0 / t.mass, dt);
        rotate_kick_drift(store.q[i], store.w[i], store.t[i], t.inertia, dt, t.isotropic);
      };
#pragma omp for schedule(static) nowait
      for (std::size_t b = 0; b < nb; ++b) {
        const std::size_t i0 = 8 * b, o = 24 * b;
        bool anisotropic = true;
        for (int p = 0; p < 8; ++p) anisotropic = anisotropic && !types[type[i0 + p]].isotropic;
        if (!anisotropic) {
          for (int p = 0; p < 8; ++p) {
            scalar(i0 + p);
            displacement(i0 + p, max_disp, max_d2);
          }
          continue;
        }
        alignas(64) double cv[8], in[3][8], hi[3][8];
        for (int p = 0; p < 8; ++p) {
          const ParticleType& t = types[type[i0 + p]];
          cv[p] = 0.5 * dt * (1.0 / t.mass);  // kick_drift's coefficient, the same bits
          for (int k = 0; k < 3; ++k) {
            in[k][p] = t.inertia[k];
            hi[k][p] = (0.5 * dt) / t.inertia[k];
          }
        }
        V8 c0, c1, c2;
        spread3(load8(cv), c0, c1, c2);
        const V8 v0 = load8(vs + o) + c0 * load8(fs + o);
        const V8 v1 = load8(vs + o + 8) + c1 * load8(fs + o + 8);
        const V8 v2 = load8(vs + o + 16) + c2 * load8(fs + o + 16);
        store8(vs + o, v0); store8(vs + o + 8, v1); store8(vs + o + 16, v2);
        store8(xs + o, load8(xs + o) + dt * v0);
        store8(xs + o + 8, load8(xs + o + 8) + dt * v1);
        store8(xs + o + 16, load8(xs + o + 16) + dt * v2);
        double* qb = qs + 32 * b;
        V8 q4[4] = {load8(qb), load8(qb + 8), load8(qb + 16), load8(qb + 24)};
        V8 q[4], w[3], t[3];
        split4(q4, q[0], q[1], q[2], q[3]);
        split3(load8(ws + o), load8(ws + o + 8), load8(ws + o + 16), w[0], w[1], w[2]);
        split3(load8(ts + o), load8(ts + o + 8), load8(ts + o + 16), t[0], t[1], t[2]);
        const V8 inv[3] = {load8(in[0]), load8(in[1]), load8(in[2])};
        const V8 hiv[3] = {load8(hi[0]), load8(hi[1]), load8(hi[2])};
        V8 worst = {};  // the largest squared half angle of the sub-rotations, per lane
        anisotropic_kick_drift(q, w, t, inv, hiv, dt, [&](const V8& h, V8& c, V8& s) {
          const V8 h2 = h * h;
          worst = h2 > worst ? h2 : worst;
          cos_sin_series(h, h2, c, s);
        });
        bool series = true;
        for (int p = 0; p < 8; ++p) series = series && worst[p] < 1e-6;
        if (series) {
          join4(q[0], q[1], q[2], q[3], q4);
          for (int k = 0; k < 4; ++k) store8(qb + 8 * k, q4[k]);
          V8 a, bb, c;
          join3(w[0], w[1], w[2], a, bb, c);
          store8(ws + o, a); store8(ws + o + 8, bb); store8(ws + o + 16, c);
        } else {  // a fast spinner in the block: each rotor by the scalar path
          for (int p = 0; p < 8; ++p) {
            const ParticleType& tp = types[type[i0 + p]];
            rotate_kick_drift(store.q[i0 + p], store.w[i0 + p], store.t[i0 + p], tp.inertia, dt, false);
          }
        }
        for (int p = 0; p < 8; ++p) displacement(i0 + p, max_disp, max_d2);
      }
#pragma omp for schedule(static)
      for (std::size_t i = 8 * nb; i < n; ++i) {
        scalar(i);
        displacement(i, max_disp, max_d2);
      }
    }
  }
  max_disp = std::max(max_disp, std::sqrt(max_d2));
  for (Wall& w : walls) {
    if (!w.active) continue;
    const double s = w.velocity.norm() * dt;
    if (s > 0.0) {
      w.point += w.velocity * dt;
      wall_disp_ += s;
    }
  }
  time += dt;
  ++step_count;
  double t1 = omp_get_wtime();
  stage_times.integrate += t1 - t0;
  // Pairs stay valid while 2 max_disp <= skin; walls while max_disp + wall_disp <= skin.
  if (max_disp > 0.5 * skin_ || wall_disp_ > 0.5 * skin_) {
    contacts.release_outputs();
    contacts.collect_carry(store, carry_);
    contacts.release_rows();
    rebuild();
    t0 = omp_get_wtime();
    stage_times.rebuild += t0 - t1;
    t1 = t0;
  }
  // The second half kick is done by the gather, particle by particle, as soon as its
  // force is summed: one pass over the store less (the same operations on the same
  // values as a loop of its own, so the same bits).
  forces(true);
  stage_times.forces += omp_get_wtime() - t1;
}

RowLayout System::row_layout() const {
  if (rolling_) return RowLayout::Full;
  return spheres_only() ? RowLayout::Lean : RowLayout::Piece;
}

bool System::spheres_only() const {
  bool spheres = true;
  for (const ParticleType& t : types) spheres = spheres && t.single_sphere;
  return spheres;
}

void System::compute_forces() { forces(false); }

void System::forces(bool kick) {
  // One dispatch per step into a loop specialised for the model variant (STYLE.md).
  const bool spheres = spheres_only();
  if (contacts.layout() != row_layout())
    throw std::logic_error("System: contact rows out of date (call prepare() after changing "
                           "types or materials)");
  if (!contacts.lean()) contacts.reset_output_slots(omp_get_max_threads());
  const int variant = (params.memory ? 2 : 0) + (rolling_ ? 1 : 0);
  if (spheres) {
    switch (variant) {
      case 0: sphere_forces<false, false>(kick); break;
      case 1: sphere_forces<false, true>(kick); break;
      case 2: sphere_forces<true, false>(kick); break;
      default: sphere_forces<true, true>(kick); break;
    }
    return;
  }
  switch (variant) {
    case 0: compute_forces_impl<false, false>(kick); break;
    case 1: compute_forces_impl<false, true>(kick); break;
    case 2: compute_forces_impl<true, false>(kick); break;
    default: compute_forces_impl<true, true>(kick); break;
  }
}

template <bool Memory, bool Rolling>
void System::compute_forces_impl(bool kick) {
  const std::size_t n = store.size();
  const double dt = params.dt;
  const std::uint16_t* type = store.type.data();
  ContactSet& cs = contacts;

  NarrowStats stats_total;
  prepare_split(cs.group_start.empty() ? 0 : cs.group_start.size() - 1);  // group_split's
#pragma omp parallel if (n >= kMinParallelBodies)
  {
    NarrowStats st;
    generic_contacts<Memory, Rolling>(st);

    // Deterministic accumulation: each particle gathers its contacts in id order.
#pragma omp for schedule(static)
    for (std::size_t i = 0; i < n; ++i) {
      Vec3 fsum = Vec3::Zero(), tsum = Vec3::Zero();
      cs.add_pair_outputs(i, fsum, tsum);
      cs.add_wall_outputs(i, fsum, tsum);
      const ParticleType& t = types[type[i]];
      store.f[i] = fsum + t.mass * params.gravity;
      store.t[i] = tsum;
      if (kick) {
        tangle::kick(store.v[i], store.f[i], 1.0 / t.mass, dt);
        rotate_kick(store.q[i], store.w[i], store.t[i], t.inertia, dt, t.isotropic);
      }
    }
#pragma omp critical(tangle_narrow_stats)
    stats_total += st;
  }
  narrow_stats += stats_total;
}

// Before the force loop's region: whether its split is made anew (after a rebuild, a change
// of thread count, or kSplitSteps evaluations), with its arrays sized for n_items (not in
// the region).
void System::prepare_split(std::size_t n_items) {
  constexpr std::uint64_t kSplitSteps = 16;
  const std::size_t max_threads = static_cast<std::size_t>(omp_get_max_threads());
  split_fresh_ = split_rebuild_ != rebuild_count || split_starts_.size() != max_threads + 1 ||
                 split_cost_.size() != n_items + 1 || step_count - split_step_ >= kSplitSteps;
  if (split_fresh_) {
    split_cost_.resize(n_items + 1);
    split_cost_[0] = 0;
    cost_part_.assign(max_threads + 1, 0);
    split_starts_.resize(max_threads + 1);
    split_rebuild_ = rebuild_count;
    split_step_ = step_count;
  }
}

// This thread's range of the force loop's groups: a group costs kGroupCost + kRowCost per
// row + kTouchCost per row that touched at the last force evaluation (pair_active).
std::pair<std::size_t, std::size_t> System::group_split() {
  constexpr std::uint64_t kGroupCost = 2, kRowCost = 1, kTouchCost = 40;
  const ContactSet& cs = contacts;
  const std::size_t ng = cs.group_start.empty() ? 0 : cs.group_start.size() - 1;
  return cost_split(ng, [&](std::size_t g) {
    const std::uint32_t k0 = cs.group_start[g], k1 = cs.group_start[g + 1];
    std::uint64_t touching = 0;
    for (std::uint32_t k = k0; k < k1; ++k) touching += cs.pair_active[k];
    return kGroupCost + kRowCost * (k1 - k0) + kTouchCost * touching;
  });
}

// Contacts of particles glued from pieces: per particle pair (group), every piece
// pair through the narrow-phase hierarchy, then the merge of duplicates, then the law.
// Runs inside the parallel region of compute_forces_impl.
template <bool Memory, bool Rolling>
void System::generic_contacts(NarrowStats& st) {
  const double dt = params.dt;
  const std::size_t nt = types.size(), nw = walls.size();
  const Vec3* x = store.x.data();
  const Vec3* v = store.v.data();
  const Vec3* w = store.w.data();
  const std::uint16_t* type = store.type.data();
  ContactSet& cs = contacts;
  const bool patch = params.contact_model == ContactModel::Patch;

  // Two contacts of one particle pair are one physical contact when one body's side
  // is the same piece, the normals agree and both contact points lie in the region
  // the other body's two pieces share (the 2 x 2 x 3 mm centre of a cross): that
  // neighbour must not be pushed twice. A yes/no merge flips as a patch's centre
  // crosses the region's edge, and so doubles or halves the force on a resting body
  // (measured: stacks of crosses kept rocking at 1e-4 m/s). So the decision is a
  // weight phi in [0, 1], continuous in the poses: a smoothstep of how deep both
  // points lie in the shared region (1 inside, 0 one crust outside) times a smoothstep
  // of the normals' agreement (1 within 0.01 rad, 0 beyond 0.02 rad); each contact's
  // force and torques are divided by its number of copies 1 + sum of phi over its
  // duplicates. Two contacts wholly in the shared region are then one contact
  // carried half by each.
  constexpr double kMergeCos = 0.99995;      // cos(0.01 rad)
  constexpr double kMergeCosZero = 0.99980;  // cos(0.02 rad)
  auto shared_weight = [&](std::uint32_t body, const ParticleType& t, std::uint16_t p1,
                           std::uint16_t p2, const Vec3& c1, const Vec3& c2) {
    const Mat3 rt = store.q[body].toRotationMatrix().transpose();
    const Vec3 l1 = rt * (c1 - x[body]), l2 = rt * (c2 - x[body]);
    const Piece &q1 = t.pieces[p1], &q2 = t.pieces[p2];
    const double tol = std::max(q1.shape.crust, q2.shape.crust);
    const double depth = std::min(std::min(piece_inside_depth(q1, l1, tol), piece_inside_depth(q2, l1, tol)),
                                  std::min(piece_inside_depth(q1, l2, tol), piece_inside_depth(q2, l2, tol)));
    return smoothstep01(1.0 + depth / tol);
  };

  // Against a wall a polytope piece touches with a whole feature (a face resting on
  // the floor): the contacts are one only if both touching features lie in the
  // shared region, not merely their centroids (two arms flat on the floor are two
  // contacts, whose centroids both happen to be the centre of the cross).
  auto wall_feature_shared = [&](std::uint32_t i, const ParticleType& t, const Mat3& r,
                                 std::uint16_t p1, std::uint16_t p2, const CrustContact& c1,
                                 const CrustContact& c2) {
    const Mat3 rt = r.transpose();
    const double tol = std::max(t.pieces[p1].shape.crust, t.pieces[p2].shape.crust);
    bool all = true;
    auto check = [&](const Vec3& y) {
      const Vec3 l = rt * (y - x[i]);
      all = all && piece_contains(t.pieces[p1], l, tol) && piece_contains(t.pieces[p2], l, tol);
    };
    for (std::uint16_t p : {p1, p2}) {
      const Piece& pc = t.pieces[p];
      const CrustContact& c = p == p1 ? c1 : c2;
      if (!for_each_deepest_vertex(pc, piece_pose(x[i], r, pc), c.normal, check)) check(c.point);
    }
    return all;
  };

  // One bed per plane, and no contact on a buried edge. The flat contacts of one
  // particle pair whose faces lie in one plane of each particle (Piece::face_plane: the
  // cross's broad faces, over both arms) share one Winkler bed: stiffness per area k_n
  // over the union's overlap area (a split face's strips, FaceSplit, and the band's
  // piece's face each counted once), each contact carrying int p+ over its own overlap
  // / that area. The bed's energy (k_n / 2A) int p+^2 dA is then one function of the
  // poses wherever a face lies on the plane. And a contact whose feature on its
  // incident body lies within another piece of that body (the first arm's long edge
  // under the second arm's face, across the centre square) is not a feature of the
  // particle's surface: its point and line parts go, by a smoothstep of how deep the
  // point lies in the other piece (1 inside, 0 one crust outside); its bed part stays
  // (a face's overlap is real wherever it is measured from). Measured before, each
  // contact a bed of its own piece's face: a 1.6 x 1.6 mm face pressed onto a cross felt
  // k_n delta on an arm and up to 1.98 k_n delta straddling the centre square's edge
  // (Cross.FaceSlidingOverTheSeamFeelsOneBed), a force field with no potential; a box's
  // edge tilted 0.03 rad crossing that edge, 1.97 k_n delta (Cross.TiltedEdgeCrossing-
  // TheSeamFeelsOneContact).
  // How far inside piece p the body-frame point l lies: 1 inside, 0 one crust outside.
  auto inside = [](const Piece& p, const Vec3& l) {
    const double tol = p.shape.crust;
    return smoothstep01(1.0 + piece_inside_depth(p, l, tol) / tol);
  };
  // How deep the contact point of row pc (contact c) lies within another piece of its
  // incident body.
  auto buried_in_other_piece = [&](const CrustContact& c, const PairContact& pc,
                                   const ParticleType& ta, const ParticleType& tb) {
    const std::uint32_t body = c.ref_b ? pc.a : pc.b;
    const ParticleType& t = c.ref_b ? ta : tb;
    const std::uint16_t own = c.ref_b ? pc.pa : pc.pb;
    const Vec3 l = store.q[body].conjugate() * (c.point - x[body]);
    double beta = 0.0;
    for (std::size_t j = 0; j < t.pieces.size(); ++j)
      if (j != own) beta = std::max(beta, inside(t.pieces[j], l));
    return beta;
  };
  // A touching row of a plane's bed of overlap `area` (the union's), mean p+^2 `pp` (the
  // union's: its rows' bed_ipp over area) and bed weight wd, its non-bed parts kept by
  // `keep` (1 - how buried its point is).
  auto share_plane_bed = [](CrustContact& c, double area, double pp, double wd, double keep) {
    if (!(c.bed_area > 0.0)) {
      // No patch: a point contact of the faces' features (an edge beside the other
      // face's edge). Where the plane's bed holds (wd) it is the bed's edge, which
      // carries nothing there; and nothing at all on a buried feature.
      c.delta *= keep * (1.0 - wd);
      c.blend_torque *= keep * (1.0 - wd);
      c.blend_force *= keep * (1.0 - wd);
      c.w_bed = wd;
    } else {
      const double bed = c.bed_part();
      c.delta = c.w_bed * c.bed_ip / area + keep * (c.delta - bed);
      // The bed's tangential force: the union's area and mean (contact_patch.hpp,
      // ref_edges_add).
      c.edge_k2 = 0.5 / area;
      c.edge_k0 = pp * c.edge_k2;
      c.blend_force *= keep;
      c.blend_torque *= keep;  // the line's and the point's part (the bed's gradient: as kept)
      const double fa = c.bed_area / area;
      const PatchMoments& bm = c.bed_moments;
      const PatchMoments& t = c.moments;  // the bed's part bm plus the weights' t - bm
      c.moments = PatchMoments{fa * bm.xx + keep * (t.xx - bm.xx), fa * bm.xy + keep * (t.xy - bm.xy),
                               fa * bm.xz + keep * (t.xz - bm.xz), fa * bm.yy + keep * (t.yy - bm.yy),
                               fa * bm.yz + keep * (t.yz - bm.yz), fa * bm.zz + keep * (t.zz - bm.zz)};
    }
    if (!(c.delta > 0.0)) c.status = ContactStatus::Separated;
  };

  // The overlap area of the faces in planes (plane_a, plane_b) of the rows of group
  // k0 .. k0 + nk that hold no bed of their own: those that do not touch, and those that
  // touch with an empty patch (box_faces_overlap_area; a row whose pieces' bounding
  // spheres are apart has none). Measured before, when a touching row with an empty patch
  // counted no area (seed 1 of CrossSettling/PouredColumn with session 19's yield, from
  // 5.09 s): two crosses face on face, one bed over three arm pairs, the fourth touching
  // at a corner 1.5 nm deep with its faces' overlap 5.3e-6 m^2 outside the bed; as that
  // row yielded to the next (one_bed_per_plane's `covered`) and was left out, and came
  // back, the bed's area changed by 26 % and its force by 20 %; around a loop of 0.1 nm
  // of sink and 1e-8 rad of tilt the pair's forces did net work 1.6 % of their gross
  // work, and the pile vibrated at 1e-7 m/s mean for ever.
  // guess_a, guess_b: the faces to try first (a touching row's: the planes' faces of the
  // other pieces of a cross have the same index).
  // edge_n0, edge_m0: their reference edges' int n ds on A and its moment about `about`
  // (box_faces_overlap_area), added to.
  auto idle_overlap = [&](const CrustContact* cc, std::uint32_t k0, std::uint32_t nk,
                          const ParticleType& ta, const ParticleType& tb, int plane_a,
                          int plane_b, int guess_a, int guess_b, Vec3& edge_n0, Vec3& edge_m0,
                          const Vec3& about) {
    double area = 0.0;
    for (std::uint32_t j = 0; j < nk; ++j) {
      if (cc[j].status == ContactStatus::Contact && cc[j].bed_area > 0.0) continue;
      const PairContact& pc = cs.pairs[k0 + j];
      const Piece& pa = ta.pieces[pc.pa];
      const Piece& pb = tb.pieces[pc.pb];
      if (pa.kind != PieceKind::Box || pb.kind != PieceKind::Box) continue;
      int fa = pa.face_plane[guess_a] == plane_a ? guess_a : -1;
      int fb = pb.face_plane[guess_b] == plane_b ? guess_b : -1;
      for (int f = 0; f < 6 && fa < 0; ++f)
        if (pa.face_plane[f] == plane_a) fa = f;
      for (int f = 0; f < 6 && fb < 0; ++f)
        if (pb.face_plane[f] == plane_b) fb = f;
      if (fa < 0 || fb < 0) continue;
      // Sharp boxes apart on a face axis in their planes (the cached separating axis,
      // box_sat.hpp's numbering) keep their cores two crusts apart along it: their faces
      // cannot overlap seen along the normal (the faces within 2e-3 rad of each other
      // where a bed holds, so the projection moves them by less than 1e-6 m).
      const int ax = cs.pair_axis[k0 + j];
      if ((ax >= 0 && ax < 3 && ax != fa >> 1) || (ax >= 3 && ax < 6 && ax - 3 != fb >> 1)) continue;
      const Pose& xa = piece_pose_[piece_offset_[pc.a] + pc.pa];
      const Pose& xb = piece_pose_[piece_offset_[pc.b] + pc.pb];
      if ((xa.position - xb.position).squaredNorm() >= (pa.radius + pb.radius) * (pa.radius + pb.radius))
        continue;
      area += box_faces_overlap_area(pa.shape.core_half_extents, xa,
                                     pa.has_face_split ? pa.face_split.data() : nullptr, fa,
                                     pb.shape.core_half_extents, xb,
                                     pb.has_face_split ? pb.face_split.data() : nullptr, fb,
                                     &edge_n0, &edge_m0, about);
    }
    return area;
  };

  auto one_bed_per_plane = [&](CrustContact* cc, std::uint32_t k0, std::uint32_t k1,
                               const ParticleType& ta, const ParticleType& tb, double* held) {
    const std::uint32_t nk = k1 - k0;
    int plane_a[kMaxPieces * kMaxPieces], plane_b[kMaxPieces * kMaxPieces];
    bool done[kMaxPieces * kMaxPieces];
    for (std::uint32_t i = 0; i < nk; ++i) {
      const CrustContact& c = cc[i];
      done[i] = c.status != ContactStatus::Contact || c.face_a < 0;
      if (done[i]) continue;
      const PairContact& pc = cs.pairs[k0 + i];
      plane_a[i] = ta.pieces[pc.pa].face_plane[c.face_a];
      plane_b[i] = tb.pieces[pc.pb].face_plane[c.face_b];
    }
    const std::uint32_t a = cs.pairs[k0].a, b = cs.pairs[k0].b;
    // (Each row's burial once: `covered` asks it of every covering candidate.)
    double burial[kMaxPieces * kMaxPieces];
    for (std::uint32_t i = 0; i < nk; ++i) burial[i] = -1.0;
    auto buried = [&](std::uint32_t i) {
      if (burial[i] < 0.0) burial[i] = buried_in_other_piece(cc[i], cs.pairs[k0 + i], ta, tb);
      return burial[i];
    };
    // A row whose point lies over the band of its reference face that another piece of the
    // reference body covers (FaceSplit: the cross's centre square), or over its own face
    // inside that other piece, is a point contact there that the covering piece's row
    // carries already, as a bed, a line or a point of its patch. Its point rule's part of
    // the overlap (delta - patch_part: all of it for an empty patch) yields to that row by
    // a smoothstep of how deep its point lies in the covering piece (1 inside, 0 one
    // crust outside) times min(1, the covering row's overlap / its own; that row's non-bed
    // part as kept where its feature is buried, so that no row yields to a buried edge):
    // all of it where the covering row holds the same feature as deep, nothing where no
    // such row is in contact (an edge at the rim of the face, measured in seed 12:
    // yielding there made a bang-bang force and a pile rocking at 1e-4 m/s). Its bed and
    // line bed (patch_part: the patch's overlap off the band) stay. The merge below leaves
    // it out by the part yielded. Measured before:
    // - (seed 2 of CrossSettling/PouredColumn under an earlier narrow-phase rounding) an
    //   arm's edge lying across another cross's centre square at 0.05 rad felt the line
    //   bed of the covering arm's row and this row's GJK point on top, the merge sharing
    //   them by where their points lay (0.5 mm apart, one in the square and one not); that
    //   pair's contacts did +4.8e-13 J of work per 0.05 s and the pile crept at 9e-8 m/s;
    // - (session 18, seed 21, from 5.14 s) only rows with an empty patch yielded: an arm
    //   tilted 0.11 rad under another cross, its edge on the seam of that cross's centre
    //   square, had a patch (faces' overlap 7.3e-8 m^2, bed weight 0, p+ reaching past the
    //   band) whenever its overlap passed 6.1 nm and none below; each time the yield
    //   switched off and on, its force jumped by k_n 4.4 nm, that row did +4.2e-11 J of net
    //   work per 0.02 s and the pile vibrated at about 40 kHz, 1e-6 m/s mean, for ever (now
    //   at rest from there, 1.1e-12 m/s mean; Cross.EdgeOnTheSeamKeepsItsYieldAsItsPatch-
    //   Appears);
    // - (session 19) with a row's line bed yielding too (seed 44): an arm's long edge lying
    //   level across another cross's centre, its point in the centre square, lost its line
    //   over the second arm; that row's forces did net work of 73 % of their gross and the
    //   pile vibrated at 3e-5 m/s;
    // - without the covering row's burial in the weight, a box's edge tilted 0.03 rad over
    //   the centre square's edge yielded to the first arm's buried edge and felt 0.03 k_n
    //   delta (Cross.TiltedEdgeCrossingTheSeamFeelsOneContact).
    auto covered = [&](std::uint32_t i) {
      const CrustContact& c = cc[i];
      const PairContact& pc = cs.pairs[k0 + i];
      const bool ref_a = c.ref_b == 0;
      const std::uint32_t body = ref_a ? a : b;
      const ParticleType& t = ref_a ? ta : tb;
      const std::uint16_t own = ref_a ? pc.pa : pc.pb, inc = ref_a ? pc.pb : pc.pa;
      const Vec3 l = store.q[body].conjugate() * (c.point - x[body]);
      double w = 0.0;
      for (std::uint32_t j = 0; j < nk; ++j) {
        const CrustContact& cj = cc[j];
        const PairContact& pj = cs.pairs[k0 + j];
        const std::uint16_t cover = ref_a ? pj.pa : pj.pb, inc_j = ref_a ? pj.pb : pj.pa;
        if (j == i || inc_j != inc || cover == own || cj.status != ContactStatus::Contact ||
            !(cj.bed_area > 0.0))
          continue;
        // The covering row's overlap as it carries it: its non-bed part goes where its own
        // feature is buried (share_plane_bed).
        const double kept = cj.bed_part() + (1.0 - buried(j)) * (cj.delta - cj.bed_part());
        w = std::max(w, inside(t.pieces[cover], l) * std::min(1.0, kept / c.delta));
      }
      return w;
    };
    for (std::uint32_t i = 0; i < nk; ++i) {
      CrustContact& c = cc[i];
      if (done[i] || !(c.w_bed < 1.0)) continue;
      const double w = covered(i);
      if (!(w > 0.0)) continue;
      held[i] = 1.0 - w;
      if (c.bed_area > 0.0) {
        // (held: the part of the whole overlap kept, for the merge below; a patch may
        // touch with no overlap at all, a line bed out of reach.)
        const double before = c.delta;
        c.delta = c.patch_part + held[i] * (c.delta - c.patch_part);
        held[i] = before > 0.0 ? c.delta / before : 0.0;
      } else {
        c.delta *= held[i];
        c.blend_torque *= held[i];
        c.blend_force *= held[i];
      }
      if (!(c.delta > 0.0)) {
        c.status = ContactStatus::Separated;
        done[i] = true;
      }
    }
    for (std::uint32_t i = 0; i < nk; ++i) {
      if (done[i]) continue;
      std::uint32_t members[kMaxPieces * kMaxPieces];
      // (members: the touching rows of plane pair (plane_a[i], plane_b[i]).)
      std::uint32_t m = 0;
      for (std::uint32_t j = i; j < nk; ++j)
        if (!done[j] && plane_a[j] == plane_a[i] && plane_b[j] == plane_b[i]) {
          members[m++] = j;
          done[j] = true;
        }
      double area = 0.0, wd = 0.0, ipp = 0.0;
      std::uint32_t first_bed = nk;  // the first row with a bed: it carries the idle rows' edges
      for (std::uint32_t r = 0; r < m; ++r) {
        const CrustContact& cr = cc[members[r]];
        area += cr.bed_area;
        ipp += cr.bed_ipp;
        if (cr.bed_area > 0.0) {
          wd = std::max(wd, cr.w_bed);
          if (first_bed == nk) first_bed = members[r];
        }
      }
      // The bed is the faces' whole overlap: the piece pairs of this plane pair that do not
      // touch count their overlap too (box_faces_overlap_area), so that the bed's area does
      // not jump as one of them comes into contact. Measured before (seed 12 of the
      // 30-cross column with the line beds' moments): a cross lying face down on another,
      // two of their four arm pairs touching and a third opening and closing, the union's
      // area jumping by 62 % each time; the pair's contacts did +1.1e-8 J per 0.05 s and
      // the column chattered at 8e-5 m/s for as long as it was run.
      // Their edges count in the bed's tangential force as the area's derivative (the
      // -<p+^2> term: they bound no p+), carried by the first row with a bed.
      double idle = 0.0;
      if (wd > 0.0) {
        CrustContact& cf = cc[first_bed];
        Vec3 n0 = cf.edge(CrustContact::kEdgeN0), m0 = cf.edge(CrustContact::kEdgeM0);
        idle = idle_overlap(cc, k0, nk, ta, tb, plane_a[i], plane_b[i], cc[i].face_a, cc[i].face_b,
                            n0, m0, cf.point);
        cf.set_edge(CrustContact::kEdgeN0, n0);
        cf.set_edge(CrustContact::kEdgeM0, m0);
      }
      if (m < 2 && !(idle > 0.0)) continue;
      area += idle;
      for (std::uint32_t r = 0; r < m; ++r)
        share_plane_bed(cc[members[r]], area, ipp / area, wd, 1.0 - buried(members[r]));
    }
  };

  // Per-group scratch without the cost of value-initialising kMaxPieces^2 contacts
  // (4 KB) for every particle pair of every step: slots are constructed as they are filled.
  union Slot {
    CrustContact c;
    Slot() {}
  };

  // Rolling friction keeps the full rows (ContactHistory, its spring in m_k); without
  // it a pair row holds a PieceHistory, the twist spring as a scalar (its definition).
  auto apply = [&](auto& h, std::uint8_t& active, ContactOutput& out, const CrustContact& c,
                   const ContactCoeffs& coef, double r_eff, std::uint32_t a, const Vec3& vb,
                   const Vec3& wb, const Vec3& xb, bool wall, double share) {
    using History = std::decay_t<decltype(h)>;
    constexpr bool kScalarTwist = std::is_same_v<History, PieceHistory>;
    const Vec3 la = c.point - x[a], lb = c.point - xb;
    const Vec3 v_rel = (v[a] + w[a].cross(la)) - (vb + wb.cross(lb));
    if (!active) {
      if constexpr (kScalarTwist)
        h = PieceHistory{Vec3::Zero(), c.normal, Vec3::Zero().dot(c.normal)};
      else
        h = ContactHistory{Vec3::Zero(), c.normal, Vec3::Zero()};
      active = 1;
    }
    const Vec3 w_rel = w[a] - wb;
    // The twisting spring of a patch lives in m_k (rolling friction is off for every
    // pair that has a patch), m_spring n, read as m_k . n_prev: read it before the law
    // rotates or clears it. A PieceHistory holds that product already.
    double twist_prev;
    if constexpr (kScalarTwist) {
      twist_prev = h.twist;
    } else {
      const Vec3 m_k = h.m_k, n_prev = h.n_prev;
      twist_prev = m_k.dot(n_prev);
    }
    // Patch torques (contact_patch.hpp): the normal dashpots and the tangential
    // springs and dashpots spread evenly over the overlap polygon, about C, with T its
    // area second moment. Rocking: the normal dashpots give -eta_n S w_rel, S =
    // [n]x T [n]x^T (measured: without it a bar rocked on the floor for ever).
    // Twisting about n (measured: without it a lone cross on the floor kept spinning
    // at 1.5e-3 rad/s): in the law (PatchTwist, kernels/contact_law.hpp). A point
    // contact has T = 0: the paper's law alone.
    PatchTwist tw;
    Vec3 f_blend = Vec3::Zero();
    if (c.patch) {
      tw.rho2 = c.moments.trace();
      tw.wn = w_rel.dot(c.normal);
      tw.spring = twist_prev;
      tw.rho2_prev = h.rho2;
    }
    const ContactForceOut fo = contact_force<Memory, Rolling>(
        coef, c.normal, c.delta, v_rel, w_rel, r_eff, dt, h, c.patch ? &tw : nullptr);
    Vec3 torque = fo.torque;
    if (c.patch) {
      const Vec3& n = c.normal;
      const Mat3 tm = c.moments.matrix();
      torque -= coef.eta_n * n.cross(tm * w_rel.cross(n));
      if constexpr (Memory) {
        if constexpr (kScalarTwist) {
          // What the next step reads: m_k . n_prev with n_prev = n (the law set it).
          const Vec3 m_k = tw.spring * n;
          const Vec3 n_next = h.n_prev;
          h.twist = m_k.dot(n_next);
        } else {
          h.m_k = tw.spring * n;
        }
      }
      torque += tw.torque * n;
      h.rho2 = tw.rho2 > 0.0 ? tw.rho2 : 0.0;
      // The patch's blend of bed, line bed and point rule: the torque of its weights'
      // gradients (contact_patch.hpp, apply_patch), on the incident core (the particle of
      // a wall contact; A where the reference face is B's), its opposite on the other.
      if (c.w_bed < 1.0) {
        torque += (c.ref_b ? coef.kn : -coef.kn) * c.blend_torque;
        f_blend = coef.kn * c.blend_force;
      }
      // The bed's tangential elastic force on A and its moment (contact_patch.hpp,
      // ref_edges_add), its opposite on B at the same points.
      if (c.edge_k2 > 0.0) {
        f_blend += coef.kn * c.edge_force();
        torque += coef.kn * c.edge_torque();
      }
    }
    // A duplicate's share (merge weights above): the history evolves unscaled, the
    // outputs carry the share.
    const Vec3 f = share * (fo.force + f_blend);
    torque *= share;
    out.f = f;
    out.ta = la.cross(f) + torque;
    out.tb = wall ? Vec3::Zero() : Vec3(-(lb.cross(f)) - torque);
  };

  // World poses of every piece, once per step (a pair loop would redo each a dozen times),
  // into the array rebuild() sized: this runs on every thread, and a resize here was a
  // data race (measured: 2 of 10 builds of a 10^6-cross packing came out different).
  const std::size_t n_all = store.size();
#pragma omp for schedule(static)
  for (std::size_t i = 0; i < n_all; ++i) {
    const ParticleType& t = types[type[i]];
    const Mat3 r = store.q[i].toRotationMatrix();
    for (std::size_t p = 0; p < t.pieces.size(); ++p)
      piece_pose_[piece_offset_[i] + p] = piece_pose(x[i], r, t.pieces[p]);
  }
  const Pose* poses = piece_pose_.data();
  // This thread's block of output slots (ContactSet::next_output_slot).
  std::uint32_t slot_next = 0, slot_end = 0;
  auto* hist = [&] {
    if constexpr (Rolling) return cs.pair_hist.data();
    else return cs.piece_hist.data();
  }();

  // Each thread takes one contiguous range of groups, so it writes one contiguous range
  // of rows (flags, slots, history); the gather below reads the same ranges. With
  // schedule(dynamic, 64) the threads' chunks interleaved and shared cache lines at every
  // chunk boundary (measured, dense 10^4 crosses: 2 threads 1668-1688 -> 1359-1384 ns per
  // particle-step, 1 thread 2727-2736 -> 2539-2545 ns). The ranges hold equal shares of
  // the groups' cost, not of their count (group_split: a touching row costs the face
  // test, the patch and the law, ~40 times a row culled by its bounding spheres or its
  // cached axis). Measured, 2 threads: building BM_CrossStep's 3000-cross pour, this loop
  // took 45.1 and 28.5 s on the two threads with equal counts, 41.1 and 37.8 s with equal
  // costs; BM_CrossStep/3000/2 861 -> 800 ns per particle-step (minima of 12). Which
  // thread computes a group changes no result.
  const auto [g_begin, g_end] = group_split();
  for (std::size_t g = g_begin; g < g_end; ++g) {
    const std::uint32_t k0 = cs.group_start[g], k1 = cs.group_start[g + 1];
    const std::uint32_t a = cs.pairs[k0].a, b = cs.pairs[k0].b;
    const ParticleType& ta = types[type[a]];
    const ParticleType& tb = types[type[b]];
    Slot slots[kMaxPieces * kMaxPieces];
    CrustContact* cc = &slots[0].c;
    static_assert(sizeof(Slot) == sizeof(CrustContact));
    for (std::uint32_t k = k0; k < k1; ++k) {
      const PairContact& pc = cs.pairs[k];
      const Piece& pa = ta.pieces[pc.pa];
      const Piece& pb = tb.pieces[pc.pb];
      new (&cc[k - k0]) CrustContact(piece_contact(pa, poses[piece_offset_[a] + pc.pa], pb,
                                                   poses[piece_offset_[b] + pc.pb],
                                                   cs.pair_axis[k], cs.pair_simplex[k], st, patch));
    }
    // Most particle pairs of a packing touch with one piece pair or none: the bed of a
    // plane and the merge below act between two contacts, so they are skipped for fewer
    // (the same bits: with one contact they change nothing).
    std::uint32_t touching = 0;
    for (std::uint32_t k = k0; k < k1; ++k) touching += cc[k - k0].status == ContactStatus::Contact;
    const std::size_t ci = static_cast<std::size_t>(type[a]) * nt + type[b];
    // The law on row k with its share of a merged contact (1 / its copies).
    auto emit = [&](std::uint32_t k, double share) {
      const CrustContact& c = cc[k - k0];
      if (c.status != ContactStatus::Contact) {
        cs.pair_active[k] = 0;
        cs.pair_slot[k] = ContactSet::kZeroSlot;
        return;
      }
      const std::uint32_t slot = cs.next_output_slot(slot_next, slot_end);
      cs.pair_slot[k] = slot;
      apply(hist[k], cs.pair_active[k], cs.pair_out[slot], c, pp_coeffs_[ci], pp_reff_[ci], a,
            v[b], w[b], x[b], false, share);
    };
    if (touching < 2) {
      // One touching row with a bed: its plane's bed still counts the overlap of the pair's
      // rows that do not touch (one_bed_per_plane; nothing to merge).
      if (touching == 1 && k1 - k0 >= 2)
        for (std::uint32_t k = k0; k < k1; ++k) {
          CrustContact& c = cc[k - k0];
          if (c.status != ContactStatus::Contact) continue;
          if (c.face_a >= 0 && c.bed_area > 0.0 && c.w_bed > 0.0) {
            const PairContact& pc = cs.pairs[k];
            Vec3 n0 = c.edge(CrustContact::kEdgeN0), m0 = c.edge(CrustContact::kEdgeM0);
            const double idle =
                idle_overlap(cc, k0, k1 - k0, ta, tb, ta.pieces[pc.pa].face_plane[c.face_a],
                             tb.pieces[pc.pb].face_plane[c.face_b], c.face_a, c.face_b, n0, m0,
                             c.point);
            if (idle > 0.0) {
              c.set_edge(CrustContact::kEdgeN0, n0);
              c.set_edge(CrustContact::kEdgeM0, m0);
              const double area = c.bed_area + idle;
              share_plane_bed(c, area, c.bed_ipp / area, c.w_bed,
                              1.0 - buried_in_other_piece(c, pc, ta, tb));
            }
          }
          break;
        }
      for (std::uint32_t k = k0; k < k1; ++k) emit(k, 1.0);
      continue;
    }
    double copies[kMaxPieces * kMaxPieces], held[kMaxPieces * kMaxPieces],
        point_part[kMaxPieces * kMaxPieces];
    for (std::uint32_t k = k0; k < k1; ++k) {
      const CrustContact& c = cc[k - k0];
      copies[k - k0] = held[k - k0] = 1.0;
      point_part[k - k0] = c.delta > 0.0 ? std::clamp((c.delta - c.patch_part) / c.delta, 0.0, 1.0) : 0.0;
    }
    one_bed_per_plane(cc, k0, k1, ta, tb, held);
    for (std::uint32_t k2 = k0 + 1; k2 < k1; ++k2) {
      const CrustContact& c2 = cc[k2 - k0];
      if (c2.status != ContactStatus::Contact) continue;
      for (std::uint32_t k = k0; k < k2; ++k) {
        const CrustContact& c1 = cc[k - k0];
        if (c1.status != ContactStatus::Contact) continue;
        const double cosn = c1.normal.dot(c2.normal);
        if (!(cosn > kMergeCosZero)) continue;
        // A flat contact's bed already leaves out the band its piece shares with the
        // other piece (FaceSplit, contact_patch.hpp): no duplicate to share with there.
        // Sharing a bed by a weight of where its point lies made the forces
        // non-conservative (measured: two crosses leaning face to face crept for ever
        // at 1e-5 m/s in a poured column). (Tested first: the shared region's depth
        // costs four point-in-piece tests.) The same holds for a line bed (its edge
        // clipped to the same strips): only the rows' point rules' parts of their overlaps
        // (delta - patch_part) are shared. Measured before, when line beds were shared
        // as points (bed weight 0): an arm's long edge lying level across another cross's
        // centre (seed 44 of the poured column under session 19's first yield) felt a
        // force field whose work around a loop of 10 nm of sink and 1e-5 rad of tilt was
        // 14 % of its gross work, and that cross rocked on the edge at 3e-5 m/s for ever.
        const double shared_part = point_part[k - k0] * point_part[k2 - k0];
        if (!(shared_part > 0.0)) continue;
        const PairContact &p1 = cs.pairs[k], &p2 = cs.pairs[k2];
        double phi = 0.0;
        if (p1.pa == p2.pa) phi = shared_weight(b, tb, p1.pb, p2.pb, c1.point, c2.point);
        if (p1.pb == p2.pb) phi = std::max(phi, shared_weight(a, ta, p1.pa, p2.pa, c1.point, c2.point));
        phi *= smoothstep01((cosn - kMergeCosZero) / (kMergeCos - kMergeCosZero));
        phi *= shared_part * held[k - k0] * held[k2 - k0];
        copies[k - k0] += phi;
        copies[k2 - k0] += phi;
      }
    }
    for (std::uint32_t k = k0; k < k1; ++k) emit(k, 1.0 / copies[k - k0]);
  }

  const std::size_t n = store.size();
#pragma omp for schedule(dynamic, 32)
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint32_t k0 = cs.wall_start[i], k1 = cs.wall_start[i + 1];
    if (k0 == k1) continue;
    const ParticleType& t = types[type[i]];
    const Mat3 r = store.q[i].toRotationMatrix();
    Slot slots[kMaxPieces * 8];
    CrustContact* cc = &slots[0].c;
    const std::uint32_t kmax = std::min<std::uint32_t>(k1, k0 + kMaxPieces * 8);
    for (std::uint32_t k = k0; k < kmax; ++k) {
      const WallContact& wc = cs.walls[k];
      const Wall& wall = walls[wc.wall];
      if (!wall.active) {
        new (&cc[k - k0]) CrustContact();
        continue;
      }
      const Piece& p = t.pieces[wc.piece];
      const Pose plate{wall.point, (Mat3() << wall.normal, wall.u, wall.v).finished()};
      new (&cc[k - k0])
          CrustContact(wall_contact(p, poses[piece_offset_[i] + wc.piece], wall, plates_[wc.wall], plate, st, patch));
    }
    for (std::uint32_t k2 = k0 + 1; k2 < kmax; ++k2) {
      CrustContact& c2 = cc[k2 - k0];
      if (c2.status != ContactStatus::Contact) continue;
      for (std::uint32_t k = k0; k < k2; ++k) {
        CrustContact& c1 = cc[k - k0];
        if (c1.status != ContactStatus::Contact || cs.walls[k].wall != cs.walls[k2].wall ||
            c1.normal.dot(c2.normal) < kMergeCos || (c1.w_bed == 1.0 && c2.w_bed == 1.0) ||
            !wall_feature_shared(i, t, r, cs.walls[k].piece, cs.walls[k2].piece, c1, c2))
          continue;
        if (cs.wall_active[k2] && !cs.wall_active[k]) std::swap(c1, c2), std::swap(cs.wall_active[k], cs.wall_active[k2]), std::swap(cs.wall_hist[k], cs.wall_hist[k2]);
        c2.status = ContactStatus::Separated;
        break;
      }
    }
    for (std::uint32_t k = k0; k < kmax; ++k) {
      const WallContact& wc = cs.walls[k];
      ContactOutput& out = cs.wall_out[k];
      const CrustContact& c = cc[k - k0];
      if (c.status != ContactStatus::Contact) {
        cs.wall_active[k] = 0;
        continue;
      }
      const double r_eff = t.pieces[wc.piece].radius;
      apply(cs.wall_hist[k], cs.wall_active[k], out, c,
            pw_coeffs_[static_cast<std::size_t>(type[i]) * nw + wc.wall], r_eff, i,
            walls[wc.wall].velocity, Vec3::Zero(), c.point, true, 1.0);
    }
  }
}

Diagnostics System::diagnostics() const {
  Diagnostics d;
  const std::size_t n = store.size();
  if (n == 0) return d;
  const std::size_t nb = (n + kReduceBlock - 1) / kReduceBlock;
  struct Partial {
    double speed = 0, omega = 0, ket = 0, ker = 0, maxv = 0, mass = 0;
    Vec3 mx = Vec3::Zero();
  };
  std::vector<Partial> part(nb);
#pragma omp parallel for schedule(static) if (n >= kMinParallel)
  for (std::size_t b = 0; b < nb; ++b) {
    Partial p;
    const std::size_t e = std::min(n, (b + 1) * kReduceBlock);
    for (std::size_t i = b * kReduceBlock; i < e; ++i) {
      const ParticleType& t = types[store.type[i]];
      const double s = store.v[i].norm();
      p.speed += s;
      p.maxv = std::max(p.maxv, s);
      p.omega += store.w[i].norm();
      p.ket += 0.5 * t.mass * s * s;
      const Vec3 wb = store.q[i].conjugate() * store.w[i];
      p.ker += 0.5 * wb.dot(t.inertia.cwiseProduct(wb));
      p.mass += t.mass;
      p.mx += t.mass * store.x[i];
    }
    part[b] = p;
  }
  Partial tot;
  for (const Partial& p : part) {
    tot.speed += p.speed;
    tot.omega += p.omega;
    tot.ket += p.ket;
    tot.ker += p.ker;
    tot.maxv = std::max(tot.maxv, p.maxv);
    tot.mass += p.mass;
    tot.mx += p.mx;
  }
  d.mean_speed = tot.speed / static_cast<double>(n);
  d.mean_omega = tot.omega / static_cast<double>(n);
  d.max_speed = tot.maxv;
  d.ke_trans = tot.ket;
  d.ke_rot = tot.ker;
  d.com = tot.mx / tot.mass;
  d.contacts = contacts.active_pair_count();
  d.wall_contacts = contacts.active_wall_count();
  return d;
}

std::vector<KeyedHistory> System::history() const {
  std::vector<KeyedHistory> out;
  contacts.collect_history(store, out);
  return out;
}

}  // namespace tangle

// Contact forces of a system whose particles are all single spheres (issue 2's dense
// packings): the pair loop, the wall loop and the deterministic gather, with the
// step's second half kick folded into the gather.
//
// A translation unit of its own: inside system.cpp, with the generic narrow phase,
// GCC's inline-growth limits were reached and the law, rotate_between and Eigen's
// 3-vector helpers were called out of line (measured: 182 -> 164 ns per
// particle-step just from raising the limits). Here the loop is small enough to be
// inlined whole.
//
// Rows come in two layouts (contact_set.hpp): without rolling friction the lean one
// (TangentialHistory, SphereOutput: 104 B per row, not 144), with it the full one.
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <type_traits>

#include "kernels/contact_law.hpp"
#include "kernels/rigid_body.hpp"
#include "solver/parallel.hpp"
#include "solver/system.hpp"

namespace tangle {

template <bool Memory, bool Rolling>
void System::sphere_forces(bool kick) {
  const double dt = params.dt;
  const std::size_t nt = types.size(), nw = walls.size();
  const std::size_t np = contacts.pairs.size(), nwc = contacts.walls.size();
  const std::size_t n = store.size();
  const Vec3* x = store.x.data();
  const Vec3* v = store.v.data();
  const Vec3* w = store.w.data();
  const std::uint16_t* type = store.type.data();
  // Every particle is one sphere at its centre of mass: its radius is the bounding
  // radius cached at the rebuild.
  const double* rad = radius_.data();
  const PairContact* pairs = contacts.pairs.data();
  std::uint8_t* active = contacts.pair_active.data();
  const ContactCoeffs* pp = pp_coeffs_.data();
  const double* pp_reff = pp_reff_.data();
  ContactSet& cs = contacts;
  const KickCoeffs* kc = kick_coeffs();
  const SphereOutput* sout = cs.sphere_out.data();
  const std::uint32_t none = static_cast<std::uint32_t>(np);  // the lean layout's zero row
  // Rolling friction needs the full rows (m_k, and a torque that is not -s n x f).
  using History = std::conditional_t<Rolling, ContactHistory, TangentialHistory>;
  History* hist;
  if constexpr (Rolling)
    hist = cs.pair_hist.data();
  else
    hist = cs.sphere_hist.data();

#pragma omp parallel if (n >= kMinParallel)
  {
#pragma omp for schedule(static) nowait
    for (std::size_t k = 0; k < np; ++k) {
      const PairContact& pc = pairs[k];
      const std::uint32_t a = pc.a, b = pc.b;
      const double ra = rad[a], rb = rad[b];
      const Vec3 d = x[a] - x[b];
      const double rsum = ra + rb;
      const double dist2 = d.squaredNorm();
      if (dist2 >= rsum * rsum || dist2 == 0.0) {
        active[k] = 0;
        continue;
      }
      const double dist = std::sqrt(dist2);
      const Vec3 nrm = d / dist;
      const double delta = rsum - dist;
      // Contact point: midpoint of the surface points ca - ra n and cb + rb n, so the
      // lever arms are -sa n and sb n (the sphere centres are the centres of mass).
      const double half_delta = 0.5 * delta;
      const double sa = ra - half_delta, sb = rb - half_delta;
      const Vec3 v_rel = (v[a] - v[b]) - (sa * w[a] + sb * w[b]).cross(nrm);
      const Vec3 w_rel = w[a] - w[b];
      History& h = hist[k];
      if (!active[k]) {
        h = History{};
        h.n_prev = nrm;
        active[k] = 1;
      }
      const std::size_t ci = static_cast<std::size_t>(type[a]) * nt + type[b];
      const ContactForceOut fo =
          contact_force<Memory, Rolling>(pp[ci], nrm, delta, v_rel, w_rel, pp_reff[ci], dt, h);
      const Vec3 nxf = nrm.cross(fo.force);
      if constexpr (Rolling) {
        ContactOutput& out = cs.pair_out[k];
        out.f = fo.force;
        out.ta = fo.torque - sa * nxf;
        out.tb = -sb * nxf - fo.torque;
      } else {
        SphereOutput& out = cs.sphere_out[k];
        out.f = fo.force;
        out.nxf = nxf;
        out.half_delta = half_delta;
      }
    }

#pragma omp for schedule(static)
    for (std::size_t k = 0; k < nwc; ++k) {
      const WallContact& wc = cs.walls[k];
      const Wall& wall = walls[wc.wall];
      const std::uint32_t i = wc.i;
      const double r = rad[i];
      const Vec3 c = x[i];
      ContactOutput& out = cs.wall_out[k];
      WallProximity pr{Vec3::UnitZ(), r};
      if (wall.active) pr = wall_proximity(wall, c);
      const double delta = r - pr.distance;
      if (!wall.active || delta <= 0.0) {
        cs.wall_active[k] = 0;
        continue;
      }
      const Vec3 nrm = pr.normal;
      const Vec3 pt = c - (r - 0.5 * delta) * nrm;
      const Vec3 li = pt - x[i];
      const Vec3 v_rel = v[i] + w[i].cross(li) - wall.velocity;
      ContactHistory& h = cs.wall_hist[k];
      if (!cs.wall_active[k]) {
        h = ContactHistory{Vec3::Zero(), nrm, Vec3::Zero()};
        cs.wall_active[k] = 1;
      }
      const ContactForceOut fo = contact_force<Memory, Rolling>(
          pw_coeffs_[static_cast<std::size_t>(type[i]) * nw + wc.wall], nrm, delta, v_rel, w[i],
          r, dt, h);
      out.f = fo.force;
      out.ta = li.cross(fo.force) + fo.torque;
    }

    // Deterministic accumulation: each particle gathers its contacts in id order.
#pragma omp for schedule(static)
    for (std::size_t i = 0; i < n; ++i) {
      Vec3 fsum = Vec3::Zero(), tsum = Vec3::Zero();
      const double ri = rad[i];
      // Only touching contacts have an output this step.
      for (std::uint32_t r = cs.inc_start[i]; r < cs.inc_start[i + 1]; ++r) {
        const std::uint32_t code = cs.inc[r];
        const std::uint32_t k = code >> 1;
        if constexpr (Rolling) {
          if (!active[k]) continue;
          const ContactOutput& o = cs.pair_out[k];
          if (code & 1u) {
            fsum -= o.f;
            tsum += o.tb;
          } else {
            fsum += o.f;
            tsum += o.ta;
          }
        } else {
          // Without a branch: touching or not, and side a or b, are both close to a
          // coin toss per incidence (42 % of the rows do not touch), and mispredicted
          // branches cost more than the arithmetic. A row not touching reads the zero
          // row at np (adding zeros leaves the sums' bits as they are); side b adds
          // (-1) f, which is exactly fsum - f. The torque -s (n x f) with
          // s = r - delta/2 is written (delta/2 - r) (n x f): the same bits.
          const std::uint32_t touching = 0u - static_cast<std::uint32_t>(active[k] != 0);
          const SphereOutput& o = sout[(k & touching) | (none & ~touching)];
          const double side = 1.0 - 2.0 * static_cast<double>(code & 1u);
          fsum += side * o.f;
          tsum += (o.half_delta - ri) * o.nxf;
        }
      }
      for (std::uint32_t r = cs.wall_start[i]; r < cs.wall_start[i + 1]; ++r) {
        if (!cs.wall_active[r]) continue;
        fsum += cs.wall_out[r].f;
        tsum += cs.wall_out[r].ta;
      }
      const KickCoeffs& c = kc[type[i]];
      const Vec3 f = fsum + c.weight;
      store.f[i] = f;
      store.t[i] = tsum;
      if (kick) {
        tangle::kick(store.v[i], f, c.inv_m, dt);
        // rotate_kick of an isotropic body, written out so that it is inlined.
        if (c.isotropic)
          store.w[i] += c.kick_w * tsum;
        else
          rotate_kick(store.q[i], store.w[i], tsum, types[type[i]].inertia, dt, false);
      }
    }
  }
}

double System::sphere_kick_drift() {
  const double dt = params.dt;
  const std::size_t n = store.size();
  const KickCoeffs* kc = kick_coeffs();
  double max_d2 = 0.0;
#pragma omp parallel for schedule(static) reduction(max : max_d2) if (n >= kMinParallel)
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint16_t ty = store.type[i];
    kick_drift(store.x[i], store.v[i], store.f[i], kc[ty].inv_m, dt);
    if (kc[ty].isotropic)
      rotate_kick_drift_isotropic(store.q[i], store.w[i], store.t[i], kc[ty].kick_w, dt);
    else
      rotate_kick_drift(store.q[i], store.w[i], store.t[i], types[ty].inertia, dt, false);
    max_d2 = std::max(max_d2, (store.x[i] - store.x_ref[i]).squaredNorm());
  }
  return max_d2;
}

// The kick coefficients per type: 1 / m and 0.5 dt / I, the values the kernels would
// compute per body (the same bits), once per step instead of two divisions per body.
const System::KickCoeffs* System::kick_coeffs() {
  kick_.resize(types.size());
  for (std::size_t k = 0; k < types.size(); ++k) {
    const ParticleType& t = types[k];
    kick_[k] = KickCoeffs{1.0 / t.mass, 0.5 * params.dt / t.inertia[0], t.mass * params.gravity,
                          t.isotropic};
  }
  return kick_.data();
}

template void System::sphere_forces<false, false>(bool);
template void System::sphere_forces<false, true>(bool);
template void System::sphere_forces<true, false>(bool);
template void System::sphere_forces<true, true>(bool);

}  // namespace tangle

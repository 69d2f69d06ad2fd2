// Linear spring-dashpot contact law with tangential memory, Section II B of the
// paper, eq. (5)-(8), and the rolling-friction torque of Appendix A, eq. (A1)-(A5).
//
// Frames and signs: everything is in the world frame. The unit normal n points
// from body b to body a; v_rel and w_rel are the velocity and angular velocity of
// a relative to b at the contact point. The returned force and rolling torque act
// on a; b receives their opposites. Reads the previous step's history, writes this
// step's (in place). No allocation, no branches on anything but the physics.
#pragma once
#include <cmath>

#include "kernels/vec.hpp"

namespace tangle {

// Coefficients of one contact, resolved for the pair's reduced mass m_ij.
struct ContactCoeffs {
  double kn = 0;      // [N/m]
  double eta_n = 0;   // [N s/m]
  double kt = 0;      // [N/m]
  double eta_t = 0;   // [N s/m]
  double mu = 0;      // Coulomb coefficient mu_c
  double kr = 0;      // rolling stiffness [N m / rad]
  double eta_r = 0;   // rolling damping [N m s / rad]
  double mu_r = 0;    // rolling friction coefficient; the saturation is mu_r R_ij |F_n| (A5)
};

// What a contact remembers from one step to the next. A contact that is new
// this step starts from zero displacement and n_prev = n.
struct ContactHistory {
  Vec3 delta_t = Vec3::Zero();  // cumulative tangential displacement [m], eq. (8)
  Vec3 n_prev = Vec3::Zero();   // last step's normal, to build q_rot
  Vec3 m_k = Vec3::Zero();      // spring part of the rolling torque [N m], eq. (A2)
  double rho2 = 0.0;            // a patch's second moment at the last step [m^2] (PatchTwist)
};
static_assert(sizeof(ContactHistory) == 80, "ContactHistory: three Vec3 and a double");

// The history of a contact without rolling friction (sphere pairs of a system with
// mu_r = 0, ContactSet's lean rows): ContactHistory without the rolling slot m_k.
struct TangentialHistory {
  Vec3 delta_t = Vec3::Zero();  // as ContactHistory::delta_t
  Vec3 n_prev = Vec3::Zero();   // as ContactHistory::n_prev
};
static_assert(sizeof(TangentialHistory) == 48, "TangentialHistory: two Vec3, no padding");

struct ContactForceOut {
  Vec3 force;   // on a [N]
  Vec3 torque;  // rolling torque on a [N m] (zero without rolling)
  double fn;    // normal force magnitude [N]
};

// Rotates v by the rotation that takes the unit vector from onto the unit vector to:
// the q_rot v q_rot^-1 of eq. (8) and (A2). Rodrigues' formula with
// (1 - cos) / sin^2 = 1 / (1 + cos), which stays exact for the tiny rotations of
// one time step (no division by a vanishing sine).
inline Vec3 rotate_between(const Vec3& from, const Vec3& to, const Vec3& v) {
  const Vec3 k = from.cross(to);
  const double c = from.dot(to);
  if (c <= -1.0 + 1e-12) return -v;  // normal flipped: not reachable in one step of a real contact
  return c * v + k.cross(v) + k * (k.dot(v) / (1.0 + c));
}

// The friction of a contact patch (contact_patch.hpp): the tangential force and the
// twisting torque about n of a face pressed on a face.
//  - Twist: the tangential springs and dashpots spread over the patch give a spring
//    -k_t rho^2 (twist angle), incremental with memory, and a dashpot -eta_t rho^2 w_n,
//    rho^2 = tr T the patch's second moment about its point.
//  - One Coulomb bound for both, |f_t|^2 + (M / rho)^2 <= (mu F_n)^2 (the elliptic
//    approximation of a sliding patch's limit surface, Howe and Cutkosky 1996): the
//    trial pair (f_t, M / rho) is scaled onto it. A patch's point is the centroid of the
//    penetration, which for a face resting on a face (overlap ~3e-9 m) crosses the
//    whole face as the face tilts by 1e-7 rad; with two separate bounds a spinning bar's
//    slip at that point, w x r, drew the full mu F_n in a direction that flips as the
//    point crosses the centre, a rocking torque with an infinite gain: measured, a bar
//    set spinning flat on the floor at 100 rad/s hopped at once (normal force between
//    0.2 and 2.7 m g) and stopped in 0.1245 s instead of the twisting law's 0.1289 s.
//    Under one bound a pure spin takes the whole bound as torque, a pure slide as force,
//    and the force of a spinning patch grows from zero with |r| / rho.
//  - Saturated, the twisting spring keeps the capped torque alone (Cundall and Strack's
//    rule), not eq. (8)'s analogue, the capped torque minus this step's dashpot: rho^2
//    changes with the patch from step to step, so that memory came back next step as
//    eta_t (rho^2 - rho'^2) w_n, which for a spinning bar exceeded the cap with the
//    spin's sign. Measured: a bar spinning at 190 rad/s, sliding and hopping on the floor
//    spun up to 245 rad/s and gained half its energy in 0.3 s
//    (tests/contacts/patch_friction_test.cpp). The tangential spring keeps eq. (8)'s
//    displacement for the scaled force, -(f_t + eta_t v_t) / k_t.
//  - A patch that shrinks takes its springs' torque with it: last step's spring torque is
//    scaled by rho^2 / rho'^2 when rho^2 < rho'^2 (the springs that left the patch carried
//    their share), and kept when the patch grows (the new springs join unstretched). Kept
//    as it was, a torque M held by a shrinking patch stores M^2 / (2 k_t rho^2), more
//    energy than the twist put in: a rocking patch whose rho^2 swings at every rock
//    (the patch's point crosses the face, above) pumped that into the pile. Measured: a
//    30-cross poured column (seed 8 of tests/contacts/cross_settling_test.cpp) crept at
//    1e-8 to 7e-8 m/s for ever with the torque kept; with the scaling it rests at 0.46 s
//    and stays at 6e-13 m/s. Under this rule the spring's energy M^2 / (2 k_t rho^2)
//    never grows when rho^2 changes: it shrinks by rho^2 / rho'^2 with the patch, and
//    falls when the patch grows.
struct PatchTwist {
  double rho2 = 0;    // tr T [m^2]
  double wn = 0;      // spin of a relative to b about n [rad/s]
  double spring = 0;  // in: last step's spring torque about n; out: this step's [N m]
  double rho2_prev = 0;  // in: last step's rho2 (0: not known, no scaling)
  double torque = 0;  // out: the twisting torque on a about n [N m]
};

// Scales the trial pair (ft, m / rho) onto |f_t|^2 + (M / rho)^2 <= f_max^2; ft2 is
// |ft|^2, rho2 >= 0 (rho2 = 0: no twist, the plain Coulomb cap on ft). Returns whether
// it was past the bound.
inline bool patch_bound(Vec3& ft, double ft2, double& m, double rho2, double f_max) {
  const double s2 = ft2 + (rho2 > 0.0 ? m * m / rho2 : 0.0);
  if (!(s2 > f_max * f_max)) return false;
  const double scale = f_max / std::sqrt(s2);
  ft *= scale;
  m *= scale;
  return true;
}

// One evaluation of the law. delta_n > 0 is the overlap [m], r_eff the reduced radius
// R_ij used by the rolling saturation (A5), dt the time step. History is
// ContactHistory, or TangentialHistory when Rolling is off (it has no m_k).
template <bool Memory, bool Rolling, class History = ContactHistory>
inline ContactForceOut contact_force(const ContactCoeffs& c, const Vec3& n, double delta_n,
                                     const Vec3& v_rel, const Vec3& w_rel, double r_eff,
                                     double dt, History& h, PatchTwist* twist = nullptr) {
  ContactForceOut out;
  // Eq. (5): overlap rate is minus the approach velocity along n.
  const double vn = v_rel.dot(n);
  const double fn = std::max(c.kn * delta_n - c.eta_n * vn, 0.0);
  out.fn = fn;
  const Vec3 vt = v_rel - vn * n;
  const double f_max = c.mu * fn;

  if constexpr (Memory) {
    // Eq. (8), first line: carry delta_t into the new tangent plane, then integrate v_t.
    Vec3 d = rotate_between(h.n_prev, n, h.delta_t);
    d -= d.dot(n) * n;  // strip the round-off normal component the rotation leaves
    d += vt * dt;
    Vec3 ft = -c.kt * d - c.eta_t * vt;  // eq. (6) before saturation
    const double ft2 = ft.squaredNorm();
    if (twist) {
      const double rho2 = twist->rho2 > 0.0 ? twist->rho2 : 0.0;  // NaN or negative: no twist
      double m_prev = twist->spring;
      if (rho2 < twist->rho2_prev) m_prev *= rho2 / twist->rho2_prev;
      double m_spring = m_prev - c.kt * rho2 * twist->wn * dt;
      double m_tw = m_spring - c.eta_t * rho2 * twist->wn;
      if (patch_bound(ft, ft2, m_tw, rho2, f_max)) {
        d = (-ft - c.eta_t * vt) / c.kt;
        m_spring = m_tw;
      }
      twist->spring = m_spring;
      twist->torque = m_tw;
    } else if (ft2 > f_max * f_max) {
      // Eq. (6)-(7): saturate along u_t,cumul; eq. (8), second line: the displacement
      // that reproduces this force, so the force stays continuous when it desaturates.
      const Vec3 u = ft / std::sqrt(ft2);
      ft = f_max * u;
      d = (-f_max * u - c.eta_t * vt) / c.kt;
    }
    h.delta_t = d;
    out.force = fn * n + ft;
  } else {
    // Model without history: viscous tangential force, Coulomb-capped.
    Vec3 ft = -c.eta_t * vt;
    const double ft2 = ft.squaredNorm();
    if (twist) {
      const double rho2 = twist->rho2 > 0.0 ? twist->rho2 : 0.0;  // NaN or negative: no twist
      double m_tw = -c.eta_t * rho2 * twist->wn;
      patch_bound(ft, ft2, m_tw, rho2, f_max);
      twist->spring = 0.0;
      twist->torque = m_tw;
    } else if (ft2 > f_max * f_max) {
      ft *= f_max / std::sqrt(ft2);
    }
    out.force = fn * n + ft;
  }

  if constexpr (Rolling) {
    const double m_max = c.mu_r * r_eff * fn;  // (A5)
    if constexpr (Memory) {
      // Eq. (A1)-(A4): incremental spring torque, saturated on its spring part only.
      Vec3 mk = rotate_between(h.n_prev, n, h.m_k) - c.kr * (w_rel * dt);
      const double mk2 = mk.squaredNorm();
      Vec3 md = Vec3::Zero();
      if (mk2 > m_max * m_max) {
        mk *= m_max / std::sqrt(mk2);  // (A2) second line, along u_r,cumul of (A4)
      } else {
        md = -c.eta_r * w_rel;  // (A3): damping only while the spring is unsaturated
      }
      h.m_k = mk;
      out.torque = mk + md;
    } else {
      // Without history the torque is the viscous part alone, capped at M_max.
      Vec3 md = -c.eta_r * w_rel;
      const double md2 = md.squaredNorm();
      if (md2 > m_max * m_max) md *= m_max / std::sqrt(md2);
      out.torque = md;
    }
  } else {
    out.torque = Vec3::Zero();
  }
  h.n_prev = n;
  return out;
}

}  // namespace tangle

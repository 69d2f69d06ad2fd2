// Unit checks of the contact law kernel, eq. (5)-(8) and (A1)-(A5): each branch
// of the law on hand-built contact states, with the expected value worked out in
// the comment. Frames as in the header: n from b to a, v_rel = velocity of a
// relative to b, the returned force acts on a.
#include "kernels/contact_law.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "support/fp_exceptions.hpp"

namespace tangle {
namespace {

// Coefficients of the order of a 1.5 mm glass bead (m ~ 3.5e-5 kg): k_n ~ 1e5 N/m,
// damping a few percent of critical. Only the ratios matter for these checks.
ContactCoeffs coeffs() {
  ContactCoeffs c;
  c.kn = 1.0e5;
  c.eta_n = 0.05;
  c.kt = 3.0e4;
  c.eta_t = 0.02;
  c.mu = 0.5;
  c.kr = 2.0e-3;
  c.eta_r = 1.0e-8;
  c.mu_r = 0.1;
  return c;
}

const Vec3 kN = Vec3::UnitZ();
constexpr double kDt = 1e-6;

ContactHistory fresh(const Vec3& n) { return ContactHistory{Vec3::Zero(), n, Vec3::Zero()}; }

// Eq. (5): F_n = max(k_n delta_n + eta_n d(delta_n)/dt, 0). A fast separation
// (v_rel along +n, d(delta_n)/dt = -v_n) makes the dashpot term win: the force is
// zero, never attractive, and so is the friction it bounds. Exact: max(., 0).
TEST(ContactLaw, NormalForceClippedOnFastSeparation) {
  const ContactCoeffs c = coeffs();
  const double delta = 1e-7;  // k_n delta = 0.01 N
  const double vn = 1.0;      // eta_n vn = 0.05 N > 0.01 N
  const Vec3 v_rel(0.3, -0.2, vn);
  ContactHistory h = fresh(kN);
  h.delta_t = Vec3(1e-6, 0, 0);  // a spring left from the approach
  const ContactForceOut o =
      contact_force<true, true>(c, kN, delta, v_rel, Vec3(1, 2, 3), 1e-3, kDt, h);
  EXPECT_EQ(o.fn, 0.0);
  EXPECT_EQ(o.force, Vec3::Zero());
  EXPECT_EQ(o.torque, Vec3::Zero());
  // Slower separation: the force is k_n delta - eta_n vn > 0, along +n.
  ContactHistory h2 = fresh(kN);
  const ContactForceOut o2 =
      contact_force<true, false>(c, kN, delta, Vec3(0, 0, 0.1), Vec3::Zero(), 0, kDt, h2);
  EXPECT_DOUBLE_EQ(o2.fn, c.kn * delta - c.eta_n * 0.1);
  EXPECT_DOUBLE_EQ(o2.force.z(), o2.fn);
  // Approach (vn < 0) adds the dashpot.
  ContactHistory h3 = fresh(kN);
  const ContactForceOut o3 =
      contact_force<true, false>(c, kN, delta, Vec3(0, 0, -0.1), Vec3::Zero(), 0, kDt, h3);
  EXPECT_DOUBLE_EQ(o3.fn, c.kn * delta + c.eta_n * 0.1);
}

// Static contact (v_t = 0) with a stored displacement: eq. (6) is the pure spring
// -k_t delta_t, and the history is carried unchanged (same tangent plane).
// Tolerance: exact up to one rounding (the plane projection of a vector already in
// the plane subtracts an exact zero).
TEST(ContactLaw, StaticSpringWithMemory) {
  const ContactCoeffs c = coeffs();
  const double delta = 1e-6;  // F_n = 0.1 N, mu F_n = 0.05 N
  ContactHistory h = fresh(kN);
  h.delta_t = Vec3(4e-7, -3e-7, 0);  // |k_t delta_t| = 0.015 N < 0.05 N
  const Vec3 d0 = h.delta_t;
  const ContactForceOut o =
      contact_force<true, false>(c, kN, delta, Vec3::Zero(), Vec3::Zero(), 0, kDt, h);
  EXPECT_DOUBLE_EQ(o.fn, c.kn * delta);
  EXPECT_DOUBLE_EQ(o.force.x(), -c.kt * d0.x());
  EXPECT_DOUBLE_EQ(o.force.y(), -c.kt * d0.y());
  EXPECT_DOUBLE_EQ(o.force.z(), c.kn * delta);
  EXPECT_EQ(h.delta_t, d0);

  // Sticking under a constant slip speed: after k steps delta_t = k v_t dt and
  // F_t = -k_t k v_t dt - eta_t v_t (unsaturated). Tolerance 1e-12 relative: k
  // additions of equal terms.
  ContactHistory g = fresh(kN);
  const Vec3 vt(1e-3, 2e-3, 0);
  ContactForceOut og{};
  const int k = 100;
  for (int s = 0; s < k; ++s)
    og = contact_force<true, false>(c, kN, delta, vt, Vec3::Zero(), 0, kDt, g);
  const Vec3 expect = -c.kt * (k * kDt) * vt - c.eta_t * vt;
  EXPECT_LT((og.force.head<2>() - expect.head<2>()).norm(), 1e-12 * expect.norm());
  EXPECT_LT((g.delta_t - k * kDt * vt).norm(), 1e-12 * (k * kDt * vt).norm());
}

// Saturation: |-k_t delta_t - eta_t v_t| > mu F_n gives |F_t| = mu F_n along the
// trial direction (eq. 6-7), and the stored delta_t is eq. (8) second line, the
// displacement that reproduces the saturated force: -k_t delta_t - eta_t v_t = F_t.
// Tolerance 1e-14 relative: a normalisation and a product.
TEST(ContactLaw, SaturationIsExactlyMuFn) {
  const ContactCoeffs c = coeffs();
  const double delta = 1e-6;
  const double f_max = c.mu * c.kn * delta;
  ContactHistory h = fresh(kN);
  h.delta_t = Vec3(1e-5, 5e-6, 0);  // |k_t delta_t| = 0.34 N >> 0.05 N
  const Vec3 vt(0.01, -0.02, 0);
  const Vec3 trial = -c.kt * (h.delta_t + vt * kDt) - c.eta_t * vt;
  const ContactForceOut o =
      contact_force<true, false>(c, kN, delta, vt, Vec3::Zero(), 0, kDt, h);
  const Vec3 ft(o.force.x(), o.force.y(), 0);
  EXPECT_NEAR(ft.norm(), f_max, 1e-14 * f_max);
  EXPECT_NEAR(o.force.z(), c.kn * delta, 1e-14 * c.kn * delta);
  EXPECT_LT((ft.normalized() - trial.normalized()).norm(), 1e-14);
  const Vec3 reproduced = -c.kt * h.delta_t - c.eta_t * vt;
  EXPECT_LT((reproduced - ft).norm(), 1e-14 * f_max);
  EXPECT_NEAR(h.delta_t.z(), 0.0, 1e-20);
}

// Continuity through desaturation (the reason for eq. 8, second line): slide at
// +v until saturated, then reverse. Without damping the force must then move by
// exactly k_t |v| dt per step, from -mu F_n towards +mu F_n, with no jump; a law
// that kept integrating delta_t while saturated would stay stuck at -mu F_n for
// many steps, one that reset delta_t would jump by mu F_n. Tolerance on each
// step's change: k_t |v| dt (1 + 1e-9), the 1e-9 covering rounding.
TEST(ContactLaw, ContinuousThroughDesaturation) {
  ContactCoeffs c = coeffs();
  c.eta_t = 0.0;
  const double delta = 1e-6;
  const double f_max = c.mu * c.kn * delta;        // 0.05 N
  const double v = 0.1;                             // k_t v dt = 3e-3 N per step
  const double step_change = c.kt * v * kDt;
  ContactHistory h = fresh(kN);
  double fx = 0.0;
  for (int s = 0; s < 100; ++s) {  // 100 steps: far past saturation (17 steps)
    fx = contact_force<true, false>(c, kN, delta, Vec3(v, 0, 0), Vec3::Zero(), 0, kDt, h)
             .force.x();
  }
  EXPECT_NEAR(fx, -f_max, 1e-14 * f_max);
  int steps_to_opposite = 0;
  for (int s = 0; s < 100; ++s) {
    const double f_new =
        contact_force<true, false>(c, kN, delta, Vec3(-v, 0, 0), Vec3::Zero(), 0, kDt, h)
            .force.x();
    EXPECT_LE(std::abs(f_new - fx), step_change * (1.0 + 1e-9)) << "reversal step " << s;
    if (f_new < f_max * (1.0 - 1e-12)) {
      // Unsaturated on the way back: moves by exactly k_t v dt.
      EXPECT_NEAR(f_new - fx, step_change, 1e-9 * step_change) << "reversal step " << s;
      ++steps_to_opposite;
    }
    fx = f_new;
  }
  EXPECT_NEAR(fx, f_max, 1e-14 * f_max);
  // 2 mu F_n / (k_t v dt) = 33.3 steps to cross from -mu F_n to +mu F_n.
  EXPECT_EQ(steps_to_opposite, 33);

  // With damping the reversal also flips eta_t v_t, and the jump is bounded by
  // k_t |v| dt + eta_t |Delta v_t| (the spring part stays continuous).
  c.eta_t = 0.05;  // eta_t |Delta v| = 0.01 N
  ContactHistory g = fresh(kN);
  Vec3 f_old = Vec3::Zero();
  for (int s = 0; s < 100; ++s)
    f_old = contact_force<true, false>(c, kN, delta, Vec3(v, 0, 0), Vec3::Zero(), 0, kDt, g).force;
  const Vec3 f_rev =
      contact_force<true, false>(c, kN, delta, Vec3(-v, 0, 0), Vec3::Zero(), 0, kDt, g).force;
  const double bound = c.kt * v * kDt + c.eta_t * 2.0 * v;
  EXPECT_LE((f_rev - f_old).norm(), bound * (1.0 + 1e-9));
  EXPECT_NEAR((f_rev - f_old).norm(), bound, 1e-9 * bound);
}

// Eq. (8), q_rot: the stored displacement is carried into the new tangent plane by
// the rotation taking the old normal onto the new one. Its length is kept and it
// ends orthogonal to the new normal; for a rotation about an axis in the old plane
// the image is known in closed form. Tolerance 1e-14 relative: Rodrigues' formula
// on unit vectors.
TEST(ContactLaw, HistoryRotatedIntoNewTangentPlane) {
  const ContactCoeffs c = coeffs();
  const double delta = 1e-6;
  for (double angle : {1e-9, 1e-4, 0.01, 0.3, 1.2}) {
    // Old normal z, new normal turned by `angle` about y: x -> (cos, 0, -sin).
    const Vec3 n_new(std::sin(angle), 0.0, std::cos(angle));
    ContactHistory h = fresh(kN);
    const double d0 = 2e-7;
    h.delta_t = Vec3(d0, 0, 0);
    const ContactForceOut o =
        contact_force<true, false>(c, n_new, delta, Vec3::Zero(), Vec3::Zero(), 0, kDt, h);
    EXPECT_NEAR(h.delta_t.norm(), d0, 1e-14 * d0) << "angle " << angle;
    EXPECT_NEAR(h.delta_t.dot(n_new), 0.0, 1e-14 * d0) << "angle " << angle;
    const Vec3 expect = d0 * Vec3(std::cos(angle), 0.0, -std::sin(angle));
    EXPECT_LT((h.delta_t - expect).norm(), 1e-14 * d0) << "angle " << angle;
    EXPECT_EQ(h.n_prev, n_new);
    // The force is the rotated spring plus the normal force.
    const Vec3 f_expect = c.kn * delta * n_new - c.kt * h.delta_t;
    EXPECT_LT((o.force - f_expect).norm(), 1e-14 * f_expect.norm()) << "angle " << angle;
  }
  // Generic: a displacement with components along and across the rotation axis,
  // and a general new normal. The component along the axis k = n_old x n_new is
  // unchanged by the rotation.
  const Vec3 n_old = Vec3(0.3, -0.5, 0.8).normalized();
  const Vec3 n_new = Vec3(0.35, -0.45, 0.82).normalized();
  Vec3 d = Vec3(1.0, 2.0, -0.4);
  d = 3e-7 * (d - d.dot(n_old) * n_old).normalized();
  ContactHistory h{d, n_old, Vec3::Zero()};
  contact_force<true, false>(c, n_new, delta, Vec3::Zero(), Vec3::Zero(), 0, kDt, h);
  EXPECT_NEAR(h.delta_t.norm(), d.norm(), 1e-14 * d.norm());
  EXPECT_NEAR(h.delta_t.dot(n_new), 0.0, 1e-14 * d.norm());
  const Vec3 axis = n_old.cross(n_new).normalized();
  EXPECT_NEAR(h.delta_t.dot(axis), d.dot(axis), 1e-14 * d.norm());
  // rotate_between maps from onto to and preserves lengths.
  EXPECT_LT((rotate_between(n_old, n_new, n_old) - n_new).norm(), 1e-15);
  const Vec3 any(0.7, -1.1, 0.2);
  EXPECT_NEAR(rotate_between(n_old, n_new, any).norm(), any.norm(), 1e-15 * any.norm());
}

// Memory = false: no spring term at all. A stored displacement is ignored and a
// static contact carries no tangential force; a sliding one carries -eta_t v_t,
// Coulomb-capped. Exact up to one rounding.
TEST(ContactLaw, NoMemoryHasNoSpring) {
  const ContactCoeffs c = coeffs();
  const double delta = 1e-6;
  ContactHistory h = fresh(kN);
  h.delta_t = Vec3(1e-6, 0, 0);  // would be 0.03 N with memory
  ContactForceOut o =
      contact_force<false, false>(c, kN, delta, Vec3::Zero(), Vec3::Zero(), 0, kDt, h);
  EXPECT_EQ(o.force.x(), 0.0);
  EXPECT_EQ(o.force.y(), 0.0);
  EXPECT_DOUBLE_EQ(o.force.z(), c.kn * delta);

  const Vec3 vt(0.2, -0.1, 0);  // eta_t |v_t| = 4.5e-3 N < mu F_n = 0.05 N
  o = contact_force<false, false>(c, kN, delta, vt, Vec3::Zero(), 0, kDt, h);
  EXPECT_DOUBLE_EQ(o.force.x(), -c.eta_t * vt.x());
  EXPECT_DOUBLE_EQ(o.force.y(), -c.eta_t * vt.y());
  // Repeating the same sliding step gives the same force: nothing accumulates.
  const ContactForceOut o2 = contact_force<false, false>(c, kN, delta, vt, Vec3::Zero(), 0, kDt, h);
  EXPECT_EQ(o2.force, o.force);

  const Vec3 fast(10.0, 0, 0);  // eta_t v = 0.2 N > 0.05 N: capped
  o = contact_force<false, false>(c, kN, delta, fast, Vec3::Zero(), 0, kDt, h);
  EXPECT_NEAR(o.force.x(), -c.mu * c.kn * delta, 1e-15);
}

// A contact patch (PatchTwist): the tangential force and the twisting torque under one
// bound, |f_t|^2 + (M / rho)^2 <= (mu F_n)^2. A pure spin takes the whole bound as a
// torque -mu F_n rho sign(w_n) and no force; saturated, the twisting spring keeps the
// capped torque and the tangential spring eq. (8)'s displacement for the scaled force,
// -(f_t + eta_t v_t) / k_t. Exact to round-off.
TEST(ContactLaw, PatchSpinAndSlideShareOneCoulombBound) {
  const ContactCoeffs c = coeffs();
  const double delta = 1e-6, rho2 = 4e-6;  // rho = 2 mm
  const double fmax = c.mu * c.kn * delta;
  const double m_cap = fmax * std::sqrt(rho2);
  // Pure spin at 50 rad/s: the dashpot, eta_t rho^2 w_n = 4e-6 N m, is below the bound
  // mu F_n rho = 1e-4 N m; 1000 steps of the spring, k_t rho^2 w_n dt each, pass it.
  ContactHistory h = fresh(kN);
  PatchTwist tw;
  tw.rho2 = rho2;
  tw.wn = 50.0;
  ContactForceOut o{};
  for (int s = 0; s < 1000; ++s) {
    o = contact_force<true, false>(c, kN, delta, Vec3::Zero(), Vec3(0, 0, tw.wn), 0, kDt, h, &tw);
  }
  EXPECT_NEAR(tw.torque, -m_cap, 1e-12 * m_cap);
  EXPECT_EQ(tw.spring, tw.torque);
  EXPECT_LT(o.force.head<2>().norm(), 1e-15);
  // Unsaturated, from a fresh spring.
  PatchTwist t2;
  t2.rho2 = rho2;
  t2.wn = 0.1;
  ContactHistory h2 = fresh(kN);
  contact_force<true, false>(c, kN, delta, Vec3::Zero(), Vec3(0, 0, 0.1), 0, kDt, h2, &t2);
  EXPECT_DOUBLE_EQ(t2.spring, -c.kt * rho2 * 0.1 * kDt);
  EXPECT_DOUBLE_EQ(t2.torque, t2.spring - c.eta_t * rho2 * 0.1);
  // Slide and spin at once, past the bound (trial 0.07 N and 8.6e-5 N m): on the bound,
  // along the trial (f*, M* / rho).
  PatchTwist t3;
  t3.rho2 = rho2;
  t3.wn = 20.0;
  t3.spring = 0.9 * m_cap;
  ContactHistory h3 = fresh(kN);
  h3.delta_t = Vec3(-0.9 * fmax / c.kt, 0, 0);
  const Vec3 vt(-0.5, 0.0, 0);
  const Vec3 f_trial = -c.kt * (h3.delta_t + vt * kDt) - c.eta_t * vt;
  const double m_trial = t3.spring - c.kt * rho2 * t3.wn * kDt - c.eta_t * rho2 * t3.wn;
  const ContactForceOut o3 =
      contact_force<true, false>(c, kN, delta, vt, Vec3(0, 0, t3.wn), 0, kDt, h3, &t3);
  const Vec3 ft = o3.force - o3.fn * kN;
  EXPECT_NEAR(ft.squaredNorm() + t3.torque * t3.torque / rho2, fmax * fmax, 1e-12 * fmax * fmax);
  const double scale = fmax / std::sqrt(f_trial.squaredNorm() + m_trial * m_trial / rho2);
  EXPECT_NEAR(ft.x(), scale * f_trial.x(), 1e-12 * fmax);
  EXPECT_NEAR(t3.torque, scale * m_trial, 1e-12 * m_cap);
  EXPECT_EQ(t3.spring, t3.torque);
  EXPECT_NEAR((h3.delta_t - (-ft - c.eta_t * vt) / c.kt).norm(), 0.0, 1e-12 * fmax / c.kt);
}

// (A2)-(A5): under a constant relative spin the spring torque grows by -k_r w dt per
// step, with the damping -eta_r w added while unsaturated; once |M_k| reaches M_max
// = mu_r R_ij F_n it stays there, along -w, with no damping (A3). Tolerance 1e-14
// relative on the saturated value, 1e-12 on the accumulated spring.
// A patch's twisting spring does no net work on the bodies over a cycle in which the
// patch shrinks and grows back: twist by theta on the large patch (rho^2 = R), shrink to
// r, twist back by theta, grow back. A spring that kept its torque through the shrink
// returned 1/2 k_t (R - r) theta^2 more than it took (the pump of the rocking pile, see
// PatchTwist); scaled with the patch it returns 1/2 k_t r theta^2 of the
// 1/2 k_t R theta^2 it took and keeps no torque at the end. The spring's work on a,
// sum of M w_n dt, is exact to the O(1/n) of n steps a phase; tolerance 2 % of the
// cycle's terms. Unsaturated throughout (M stays below half of mu F_n rho).
TEST(ContactLaw, PatchTwistGainsNoEnergyWhenThePatchShrinks) {
  const ContactCoeffs c = coeffs();
  const double delta = 1e-5, big = 4e-6, small = 1e-6;
  const double theta = 1e-4;
  const int n = 200;
  const double wn = theta / (n * kDt);
  ContactHistory h = fresh(kN);
  PatchTwist tw;
  double work = 0.0, rho2_prev = 0.0;
  auto phase = [&](double rho2, double w, int steps) {
    for (int s = 0; s < steps; ++s) {
      tw.rho2 = rho2;
      tw.rho2_prev = rho2_prev;
      tw.wn = w;
      contact_force<true, false>(c, kN, delta, Vec3::Zero(), Vec3(0, 0, w), 0, kDt, h, &tw);
      work += tw.spring * w * kDt;
      rho2_prev = rho2;
      EXPECT_LT(std::abs(tw.torque), 0.5 * c.mu * c.kn * delta * std::sqrt(rho2));
    }
  };
  phase(big, wn, n);
  const double m_twisted = tw.spring;
  EXPECT_NEAR(m_twisted, -c.kt * big * theta, 1e-9 * c.kt * big * theta);
  phase(small, 0.0, 1);  // the shrink: the springs that left take 3/4 of the torque
  EXPECT_NEAR(tw.spring, m_twisted * small / big, 1e-12 * std::abs(m_twisted));
  phase(small, -wn, n);
  phase(big, 0.0, 1);  // the growth: new springs unstretched, the torque kept
  const double in = 0.5 * c.kt * big * theta * theta, out = 0.5 * c.kt * small * theta * theta;
  EXPECT_NEAR(work, out - in, 0.02 * in);
  EXPECT_LT(work, 0.0);
  EXPECT_LT(std::abs(tw.spring), 1e-9 * std::abs(m_twisted));
}

TEST(ContactLaw, RollingTorqueSaturatesAtMuRRFn) {
  const ContactCoeffs c = coeffs();
  const double delta = 1e-6, r_eff = 1.5e-3;
  const double fn = c.kn * delta;
  const double m_max = c.mu_r * r_eff * fn;  // 1.5e-5 N m
  const Vec3 w(0.0, 2.0, 0.0);               // rolling about y: k_r w dt = 4e-9 N m per step
  ContactHistory h = fresh(kN);
  ContactForceOut o{};
  o = contact_force<true, true>(c, kN, delta, Vec3::Zero(), w, r_eff, kDt, h);
  EXPECT_LT((o.torque - (-c.kr * kDt * w - c.eta_r * w)).norm(), 1e-12 * o.torque.norm());
  for (int s = 1; s < 10; ++s)
    o = contact_force<true, true>(c, kN, delta, Vec3::Zero(), w, r_eff, kDt, h);
  EXPECT_LT((h.m_k - (-c.kr * 10 * kDt * w)).norm(), 1e-12 * h.m_k.norm());
  // 1.5e-5 / 4e-9 = 3750 steps to saturate; run 5000.
  for (int s = 10; s < 5000; ++s)
    o = contact_force<true, true>(c, kN, delta, Vec3::Zero(), w, r_eff, kDt, h);
  EXPECT_NEAR(o.torque.norm(), m_max, 1e-14 * m_max);
  EXPECT_LT((o.torque.normalized() + w.normalized()).norm(), 1e-14);
  EXPECT_NEAR(h.m_k.norm(), m_max, 1e-14 * m_max);
  // Without memory: the viscous torque alone, capped at the same M_max.
  ContactHistory g = fresh(kN);
  const Vec3 w_fast(0.0, 1e4, 0.0);  // eta_r w = 1e-4 > M_max
  o = contact_force<false, true>(c, kN, delta, Vec3::Zero(), w_fast, r_eff, kDt, g);
  EXPECT_NEAR(o.torque.norm(), m_max, 1e-14 * m_max);
  o = contact_force<false, true>(c, kN, delta, Vec3::Zero(), w, r_eff, kDt, g);
  EXPECT_LT((o.torque + c.eta_r * w).norm(), 1e-15 * c.eta_r * w.norm());
  // Rolling off: no torque whatever the spin.
  o = contact_force<true, false>(c, kN, delta, Vec3::Zero(), w_fast, r_eff, kDt, g);
  EXPECT_EQ(o.torque, Vec3::Zero());
}

}  // namespace
}  // namespace tangle

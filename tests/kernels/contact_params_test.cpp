// Contact-parameter procedure of Section II C 2 (eq. 11-19) and Appendix A 2
// (eq. A6-A9): analytic identities between the formulas, their elastic limit, and
// the numbers of Table II of the paper.
#include "kernels/contact_params.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>

#include "support/fp_exceptions.hpp"

namespace tangle {
namespace {

constexpr double kPi = std::numbers::pi;

// Mass of a solid sphere [kg].
double sphere_mass(double radius, double rho) {
  return rho * 4.0 / 3.0 * kPi * radius * radius * radius;
}

double rel_err(double a, double b) { return std::abs(a - b) / std::abs(b); }

struct Case {
  double m_eff, e_n, delta_max, v_max;
};

// A spread over six decades of mass and the whole (0, 1] range of e_n, e_n = 1 included.
const Case kCases[] = {
    {5.2e-6, 0.45, 5e-6, 2.62},  {5.2e-6, 0.05, 1e-5, 1.0},   {1.3e-3, 0.5, 1e-5, 1.0},
    {1.3e-3, 0.85, 2e-4, 3.0},   {7.7e-2, 0.99, 5e-5, 2.4},   {7.7e-2, 0.999999, 5e-5, 2.4},
    {2.0e-7, 1.0, 1e-6, 0.3},    {2.0e-7, 0.2, 1e-6, 0.3},
};

// Eq. (16) is eq. (13) solved for k_n, so the round trip must give delta_max back.
// Tolerance 1e-12 relative: a few dozen flops of double rounding (~1e-16 each) with
// no cancellation; atan and sin are well conditioned here.
TEST(ContactParams, Eq16InvertedByEq13) {
  for (const Case& c : kCases) {
    const double kn = kn_from_max_overlap(c.m_eff, c.e_n, c.delta_max, c.v_max);
    ASSERT_TRUE(std::isfinite(kn) && kn > 0.0) << "e_n = " << c.e_n;
    const double d = max_overlap(kn, c.e_n, c.m_eff, c.v_max);
    EXPECT_LT(rel_err(d, c.delta_max), 1e-12) << "e_n = " << c.e_n << " m = " << c.m_eff;
  }
}

// Eq. (13) scales linearly with the impact speed (the oscillator is linear): the
// overlap at v_max / 2 is delta_max / 2. Tolerance as above.
TEST(ContactParams, MaxOverlapLinearInSpeed) {
  for (const Case& c : kCases) {
    const double kn = kn_from_max_overlap(c.m_eff, c.e_n, c.delta_max, c.v_max);
    EXPECT_LT(rel_err(max_overlap(kn, c.e_n, c.m_eff, 0.5 * c.v_max), 0.5 * c.delta_max), 1e-12);
  }
}

// Eq. (12) is the half period pi / omega of the damped oscillator, with omega from
// eq. (14) and gamma_n = eta_n / (2 m) from eq. (17); eq. (11) must then give e_n
// back. Tolerance 1e-12 relative (rounding only, omega^2 = omega_0^2 - gamma^2 loses
// at most a factor 1 / (1 - ln(e)^2 / (pi^2 + ln(e)^2)) < 2 for e_n >= 0.05).
TEST(ContactParams, Eq12AgreesWithEq11) {
  for (const Case& c : kCases) {
    const double kn = kn_from_max_overlap(c.m_eff, c.e_n, c.delta_max, c.v_max);
    const double tc = contact_time(kn, c.e_n, c.m_eff);
    const double eta_n = eta_n_from_restitution(kn, c.e_n, c.m_eff);
    const double gamma = eta_n / (2.0 * c.m_eff);
    const double omega0_sq = kn / c.m_eff;
    const double omega = std::sqrt(omega0_sq - gamma * gamma);  // eq. (14)
    EXPECT_LT(rel_err(tc, kPi / omega), 1e-12) << "e_n = " << c.e_n;
    const double e_eq11 = std::exp(-gamma * kPi / omega);
    EXPECT_LT(rel_err(e_eq11, c.e_n), 1e-12) << "e_n = " << c.e_n;
    // Eq. (15): zeta = omega / gamma = -pi / ln(e_n) (skip e_n = 1, where gamma = 0).
    if (c.e_n < 1.0) {
      EXPECT_LT(rel_err(omega / gamma, -kPi / std::log(c.e_n)), 1e-12);
    }
  }
}

// The elastic limit e_n = 1: no damping, the undamped oscillator's closed forms
// T_c = pi sqrt(m / k_n), delta_max = v sqrt(m / k_n), and every quantity finite.
// Tolerance 1e-14: these are two or three roundings each.
TEST(ContactParams, ElasticLimitIsFinite) {
  const double m = 1.3e-3, d = 1e-5, v = 1.0;
  const double kn = kn_from_max_overlap(m, 1.0, d, v);
  EXPECT_LT(rel_err(kn, m * v * v / (d * d)), 1e-14);
  EXPECT_EQ(eta_n_from_restitution(kn, 1.0, m), 0.0);
  EXPECT_LT(rel_err(contact_time(kn, 1.0, m), kPi * std::sqrt(m / kn)), 1e-14);
  EXPECT_LT(rel_err(max_overlap(kn, 1.0, m, v), d), 1e-14);

  double kt = -1.0, eta_t = -1.0;
  tangential_from_restitution(kn, 1.0, 1.0, m, 3.5, kt, eta_t);
  EXPECT_LT(rel_err(kt, kn / 3.5), 1e-14);
  EXPECT_EQ(eta_t, 0.0);
  // e_n = 1 with a dissipative tangential direction: eq. (19) is 0/0 as written, the
  // folded form -2 m omega_0 ln(e_t) / (factor pi) is finite.
  tangential_from_restitution(kn, 1.0, 0.5, m, 3.5, kt, eta_t);
  EXPECT_TRUE(std::isfinite(kt) && std::isfinite(eta_t));
  EXPECT_LT(rel_err(eta_t, -2.0 * m * std::sqrt(kn / m) * std::log(0.5) / (3.5 * kPi)), 1e-14);

  ContactParamInputs in;
  in.m_eff = m;
  in.e_n = 1.0;
  in.e_t = 1.0;
  in.delta_max = d;
  in.v_max = v;
  in.mu_r = 0.1;
  in.radius = 1e-3;
  const ContactParams p = contact_params_from_procedure(in);
  for (double x : {p.kn, p.eta_n, p.gamma_n, p.kt, p.eta_t, p.gamma_t, p.kr, p.eta_r, p.Tc, p.dt})
    EXPECT_TRUE(std::isfinite(x));
  EXPECT_EQ(p.eta_n, 0.0);
  EXPECT_EQ(p.eta_r, 0.0);
}

// The elastic limit is continuous: e_n = 1 - 1e-9 gives the e_n = 1 values to
// O(ln e_n) = 1e-9 (the shape factor of eq. (16) deviates from 1 linearly in 1/zeta).
// Tolerance 1e-7 relative, 100x the expected deviation.
TEST(ContactParams, ElasticLimitIsContinuous) {
  const double m = 1.3e-3, d = 1e-5, v = 1.0, e = 1.0 - 1e-9;
  const double kn1 = kn_from_max_overlap(m, 1.0, d, v), kn = kn_from_max_overlap(m, e, d, v);
  EXPECT_LT(rel_err(kn, kn1), 1e-7);
  EXPECT_LT(rel_err(contact_time(kn, e, m), contact_time(kn1, 1.0, m)), 1e-7);
  EXPECT_LT(rel_err(max_overlap(kn, e, m, v), max_overlap(kn1, 1.0, m, v)), 1e-7);
  EXPECT_LT(eta_n_from_restitution(kn, e, m), 1e-7 * std::sqrt(kn * m));
}

// Eq. (18)-(19) as printed: k_t and eta_t from k_n, eta_n and the ratio of the
// logarithms (the kernel folds eq. (17) in; both forms must agree where both exist).
// For solid spheres 1 + m_ij (R_i^2/I_i + R_j^2/I_j) = 7/2 for a pair of equal
// spheres (m_ij = m/2, R^2/I = 5/(2m) each) and for a sphere on a wall (m_ij = m).
// Tolerance 1e-12 relative: rounding only.
TEST(ContactParams, TangentialEq18Eq19) {
  const double r = 1e-3, m = sphere_mass(r, 2500.0), inertia = 0.4 * m * r * r;
  const double factor_pair = 1.0 + 0.5 * m * (2.0 * r * r / inertia);
  const double factor_wall = 1.0 + m * (r * r / inertia);
  EXPECT_NEAR(factor_pair, 3.5, 1e-14);
  EXPECT_NEAR(factor_wall, 3.5, 1e-14);

  const double e_n = 0.45, e_t = 0.3;
  const double kn = 7.3e5;
  const double m_eff = 0.5 * m;
  const double eta_n = eta_n_from_restitution(kn, e_n, m_eff);
  double kt = 0, eta_t = 0;
  tangential_from_restitution(kn, e_n, e_t, m_eff, 3.5, kt, eta_t);
  const double ln_n = std::log(e_n), ln_t = std::log(e_t);
  EXPECT_LT(rel_err(kt, kn / 3.5 * (kPi * kPi + ln_t * ln_t) / (kPi * kPi + ln_n * ln_n)), 1e-12);
  EXPECT_LT(rel_err(eta_t, eta_n / 3.5 * ln_t / ln_n), 1e-12);
  // e_t = e_n gives back the normal coefficients divided by the factor.
  tangential_from_restitution(kn, e_n, e_n, m_eff, 3.5, kt, eta_t);
  EXPECT_LT(rel_err(kt, kn / 3.5), 1e-12);
  EXPECT_LT(rel_err(eta_t, eta_n / 3.5), 1e-12);
}

// Table II of the paper (Appendix B 2, hopper discharge): glass beads, rho = 2500
// kg/m^3, R = 1 mm, e_n = 0.45, e_t = 0.3, delta_max = 0.005 R at the speed of a
// 35 cm drop, for a pair of equal spheres (m_ij = m / 2). The table prints k_n ~
// 7.34e5 N/m, k_t ~ 2.26e5 N/m, gamma_t ~ 4.0e4 1/s (gamma_t = eta_t / (2 m_ij)).
// Tolerance 1 % relative: the table rounds to 3 (k) and 2 (gamma_t) significant
// digits; gamma_t computes to 3.97e4, 0.6 % below the printed 4.0e4.
TEST(ContactParams, TableTwoOfThePaper) {
  const double r = 1e-3, rho = 2500.0;
  const double m = sphere_mass(r, rho);
  ContactParamInputs in;
  in.m_eff = 0.5 * m;
  in.e_n = 0.45;
  in.e_t = 0.3;
  in.delta_max = 0.005 * r;
  in.v_max = std::sqrt(2.0 * 9.81 * 0.35);
  in.tangential_factor = 3.5;
  const ContactParams p = contact_params_from_procedure(in);
  EXPECT_NEAR(p.kn, 7.34e5, 0.01 * 7.34e5);
  EXPECT_NEAR(p.kt, 2.26e5, 0.01 * 2.26e5);
  EXPECT_NEAR(p.gamma_t, 4.0e4, 0.01 * 4.0e4);
  // The table's time step 5e-7 s is T_c / 17 (T_c = 8.65e-6 s): a little above the
  // recommended T_c / 20, well below the T_c / 10 the engine accepts.
  EXPECT_GT(5.0e-7, p.dt);
  EXPECT_LT(5.0e-7, p.Tc / 10.0);
  EXPECT_LT(rel_err(p.dt, p.Tc / 20.0), 1e-15);
  EXPECT_LT(rel_err(p.gamma_n, p.eta_n / (2.0 * in.m_eff)), 1e-15);
  EXPECT_LT(rel_err(p.gamma_t, p.eta_t / (2.0 * in.m_eff)), 1e-15);
}

// Appendix A 2: Jiang's torque (A6) with the shape parameter delta_r = 6 mu_r (A8)
// gives (A9): k_r = (delta_r R)^2 k_n / 12 = 3 k_n mu_r^2 R^2, likewise eta_r; and
// the saturation (A7) (1/6) delta_r R |F_n| equals (A5) mu_r R |F_n|.
// Tolerance 1e-14 relative: rounding only.
TEST(ContactParams, RollingA6ToA9) {
  const double kn = 7.34e5, eta_n = 0.21, r = 1e-3;
  for (double mu_r : {0.01, 0.1, 0.45}) {
    const double delta_r = 6.0 * mu_r;  // (A8)
    const double kr_a6 = (delta_r * r) * (delta_r * r) * kn / 12.0;
    const double eta_r_a6 = (delta_r * r) * (delta_r * r) * eta_n / 12.0;
    EXPECT_LT(rel_err(rolling_stiffness(kn, mu_r, r), kr_a6), 1e-14);
    EXPECT_LT(rel_err(rolling_damping(eta_n, mu_r, r), eta_r_a6), 1e-14);
    EXPECT_LT(rel_err(rolling_stiffness(kn, mu_r, r), 3.0 * kn * mu_r * mu_r * r * r), 1e-14);
    const double fn = 0.37;
    EXPECT_LT(rel_err(delta_r * r * fn / 6.0, mu_r * r * fn), 1e-14);
  }
  // Through the whole procedure: rolling terms follow k_n and eta_n by (A9), and
  // mu_r = 0 switches them off.
  ContactParamInputs in;
  in.m_eff = 5.2e-6;
  in.e_n = 0.45;
  in.e_t = 0.3;
  in.delta_max = 5e-6;
  in.v_max = 2.62;
  in.mu_r = 0.45;
  in.radius = r;
  ContactParams p = contact_params_from_procedure(in);
  EXPECT_LT(rel_err(p.kr, 3.0 * p.kn * 0.45 * 0.45 * r * r), 1e-14);
  EXPECT_LT(rel_err(p.eta_r, 3.0 * p.eta_n * 0.45 * 0.45 * r * r), 1e-14);
  in.mu_r = 0.0;
  p = contact_params_from_procedure(in);
  EXPECT_EQ(p.kr, 0.0);
  EXPECT_EQ(p.eta_r, 0.0);
}

// Independent oracle for the clipped law: RK4 on m delta'' = -max(k_n delta + eta_n
// delta', 0) from delta = 0, delta' = v, until the overlap closes; after the force has
// vanished the speed is constant, so delta' at the crossing is the exit speed.
// 2e5 steps per contact: RK4's error, even across the kink of the force's slope at
// t*, stays below 1e-10 (checked by halving the step).
double rk4_clipped_restitution(double kn, double eta_n, double m) {
  const double tc = kPi / std::sqrt(kn / m);
  const double h = tc / 2e5;
  double d = 0.0, dd = 1.0;
  auto acc = [&](double x, double xd) { return -std::max(kn * x + eta_n * xd, 0.0) / m; };
  for (int s = 0; s < 2000000; ++s) {
    const double k1x = dd, k1v = acc(d, dd);
    const double k2x = dd + 0.5 * h * k1v, k2v = acc(d + 0.5 * h * k1x, dd + 0.5 * h * k1v);
    const double k3x = dd + 0.5 * h * k2v, k3v = acc(d + 0.5 * h * k2x, dd + 0.5 * h * k2v);
    const double k4x = dd + h * k3v, k4v = acc(d + h * k3x, dd + h * k3v);
    d += h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
    dd += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
    if (d < 0.0) return -dd;
  }
  return -1.0;
}

// The clipped restitution of eq. (5) (Schwager & Poeschel): above e_n, by 10 % at
// e_n = 0.5 and 0.5 % at e_n = 0.85, against the RK4 oracle (tolerance 1e-8); and
// the damping that restores e_n exactly (tolerance 1e-12 on the closed form, 1e-8 on
// the oracle), which is stronger than eq. (17)'s (it must take back the extra speed).
TEST(ContactParams, ClippedRestitutionAndExactDamping) {
  const double m = 1.77e-5;
  for (double e_n : {0.3, 0.5, 0.85, 0.99}) {
    const double kn = kn_from_max_overlap(m, e_n, 1e-5, 1.0);
    const double eta17 = eta_n_from_restitution(kn, e_n, m);
    const double e_clip = clipped_restitution(kn, eta17, m);
    EXPECT_NEAR(e_clip, rk4_clipped_restitution(kn, eta17, m), 1e-8) << "e_n " << e_n;
    EXPECT_GT(e_clip, e_n);
    if (e_n == 0.5) {
      EXPECT_NEAR(e_clip / e_n - 1.0, 0.1006, 5e-4);
    }
    if (e_n == 0.85) {
      EXPECT_NEAR(e_clip / e_n - 1.0, 0.0054, 5e-4);
    }
    const double eta_x = eta_n_exact_restitution(kn, e_n, m);
    EXPECT_GT(eta_x, eta17);
    EXPECT_NEAR(clipped_restitution(kn, eta_x, m), e_n, 1e-12) << "e_n " << e_n;
    EXPECT_NEAR(rk4_clipped_restitution(kn, eta_x, m), e_n, 1e-8) << "e_n " << e_n;
  }
  EXPECT_EQ(clipped_restitution(1e5, 0.0, 1e-5), 1.0);
  EXPECT_EQ(eta_n_exact_restitution(1e5, 1.0, 1e-5), 0.0);
}

}  // namespace
}  // namespace tangle

// Contact-parameter procedure of Section II C 2 (eq. 11-19) and the rolling
// relations of Appendix A 2 (eq. A9). Pure functions of scalars, SI units.
//
//   m_eff      reduced mass m_ij = m_i m_j / (m_i + m_j) [kg]; a wall contact has m_ij = m_i
//   e_n, e_t   normal and tangential restitution coefficients, in (0, 1]
//   delta_max  target maximum overlap at the impact speed v_max [m], [m/s]
//   k_n, eta_n normal stiffness [N/m] and damping [N s/m]; gamma_n = eta_n / (2 m_ij) [1/s]
//   k_t, eta_t tangential stiffness and damping; gamma_t = eta_t / (2 m_ij)
//   k_r, eta_r rolling stiffness [N m/rad] and damping [N m s/rad]
#pragma once
#include <cmath>
#include <numbers>

namespace tangle {

struct ContactParamInputs {
  double m_eff = 0.0;
  double e_n = 0.0;
  double e_t = 0.0;
  double delta_max = 0.0;
  double v_max = 0.0;
  // 1 + m_ij (R_i^2 / I_i + R_j^2 / I_j) of eq. (18)-(19). For solid spheres,
  // sphere-sphere or sphere-wall, it is 1 + 5/2 = 3.5 whatever the radii.
  double tangential_factor = 3.5;
  double mu_r = 0.0;    // rolling friction coefficient; 0 = no rolling terms
  double radius = 0.0;  // R of eq. (A9) [m]
};

struct ContactParams {
  double kn = 0, eta_n = 0, gamma_n = 0;
  double kt = 0, eta_t = 0, gamma_t = 0;
  double kr = 0, eta_r = 0;
  double Tc = 0;  // contact time, eq. (12) [s]
  double dt = 0;  // recommended time step T_c / 20 (Kruggel-Emden) [s]
};

// ln(e) with e = 1 giving exactly 0 (the elastic limit of every formula below).
inline double log_restitution(double e) { return e >= 1.0 ? 0.0 : std::log(e); }

// Eq. (17): eta_n = -2 m_ij omega_0 ln(e_n) / sqrt(pi^2 + ln(e_n)^2), omega_0^2 = k_n / m_ij.
inline double eta_n_from_restitution(double kn, double e_n, double m_eff) {
  const double le = log_restitution(e_n);
  const double pi = std::numbers::pi;
  return -2.0 * m_eff * std::sqrt(kn / m_eff) * le / std::sqrt(pi * pi + le * le);
}

// Eq. (12): T_c = sqrt(m_ij (pi^2 + ln(e_n)^2) / k_n).
inline double contact_time(double kn, double e_n, double m_eff) {
  const double le = log_restitution(e_n);
  const double pi = std::numbers::pi;
  return std::sqrt(m_eff * (pi * pi + le * le) / kn);
}

// Eq. (13)-(15): maximum overlap of a gravity-less head-on impact at speed v.
inline double max_overlap(double kn, double e_n, double m_eff, double v) {
  const double eta = eta_n_from_restitution(kn, e_n, m_eff);
  const double gamma = eta / (2.0 * m_eff);
  const double omega = std::sqrt(kn / m_eff - gamma * gamma);
  // T_max = atan(zeta) / omega with zeta = omega / gamma; gamma = 0 gives T_max = pi / (2 omega).
  const double t_max = gamma > 0.0 ? std::atan(omega / gamma) / omega
                                   : 0.5 * std::numbers::pi / omega;
  return v / omega * std::exp(-gamma * t_max) * std::sin(omega * t_max);
}

// Eq. (16): k_n giving the overlap delta_max at the impact speed v_max.
inline double kn_from_max_overlap(double m_eff, double e_n, double delta_max, double v_max) {
  const double le = log_restitution(e_n);
  double shape = 1.0;  // e^{-atan(zeta)/zeta} sin(atan(zeta)) (1 + 1/zeta^2)^(1/2) -> 1 as e_n -> 1
  double inv_zeta2 = 0.0;
  if (le < 0.0) {
    const double zeta = -std::numbers::pi / le;  // eq. (15)
    const double a = std::atan(zeta);
    shape = std::exp(-a / zeta) * std::sin(a);
    inv_zeta2 = 1.0 / (zeta * zeta);
  }
  const double r = v_max / delta_max * shape;
  return m_eff * (1.0 + inv_zeta2) * r * r;
}

// Eq. (18)-(19) with eq. (17) folded in so that e_n = 1 needs no 0/0:
// eta_n ln(e_t)/ln(e_n) = -2 m_ij omega_0 ln(e_t) / sqrt(pi^2 + ln(e_n)^2).
inline void tangential_from_restitution(double kn, double e_n, double e_t, double m_eff,
                                        double factor, double& kt_out, double& eta_t_out) {
  const double ln_n = log_restitution(e_n);
  const double ln_t = log_restitution(e_t);
  const double pi2 = std::numbers::pi * std::numbers::pi;
  kt_out = kn / factor * (pi2 + ln_t * ln_t) / (pi2 + ln_n * ln_n);
  eta_t_out = -2.0 * m_eff * std::sqrt(kn / m_eff) * ln_t / std::sqrt(pi2 + ln_n * ln_n) / factor;
}

// Eq. (A9): k_r = 3 k_n mu_r^2 R^2, eta_r = 3 eta_n mu_r^2 R^2.
inline double rolling_stiffness(double kn, double mu_r, double radius) {
  return 3.0 * kn * mu_r * mu_r * radius * radius;
}
inline double rolling_damping(double eta_n, double mu_r, double radius) {
  return 3.0 * eta_n * mu_r * mu_r * radius * radius;
}

// Restitution actually produced by eq. (5), whose max(., 0) ends the contact when the
// force vanishes, before the overlap does (Schwager & Poeschel 2007). With
// x = gamma_n / omega: the force k_n delta + eta_n d(delta)/dt vanishes at
// omega t* = pi - atan(2 x / (1 - x^2)), and the spheres leave with
// e = exp(-x omega t*) (cos(omega t*) - x sin(omega t*)) (in magnitude). Eq. (11) is
// the unclipped exp(-x pi); the clipped value is higher: by 0.5 % at e_n = 0.85,
// by 10 % at e_n = 0.5.
inline double clipped_restitution(double kn, double eta_n, double m_eff) {
  const double gamma = eta_n / (2.0 * m_eff);
  const double omega0_2 = kn / m_eff;
  if (gamma * gamma >= 0.5 * omega0_2) return 0.0;  // strongly overdamped: no clean rebound formula
  const double omega = std::sqrt(omega0_2 - gamma * gamma);
  const double x = gamma / omega;
  const double phase = std::numbers::pi - std::atan2(2.0 * x, 1.0 - x * x);
  return std::exp(-x * phase) * -(std::cos(phase) - x * std::sin(phase));
}

// The eta_n for which eq. (5) with its clipping gives exactly the restitution e_n
// (bisection on the monotone clipped_restitution; a relative precision of 1e-14).
inline double eta_n_exact_restitution(double kn, double e_n, double m_eff) {
  if (e_n >= 1.0) return 0.0;
  double lo = 0.0, hi = eta_n_from_restitution(kn, e_n, m_eff);
  while (clipped_restitution(kn, hi, m_eff) > e_n) hi *= 2.0;
  for (int it = 0; it < 200 && hi - lo > 1e-14 * hi; ++it) {
    const double mid = 0.5 * (lo + hi);
    (clipped_restitution(kn, mid, m_eff) > e_n ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

// Steps 2-4 of Section II C 2, then (A9) and the time step T_c / 20.
inline ContactParams contact_params_from_procedure(const ContactParamInputs& in) {
  ContactParams p;
  p.kn = kn_from_max_overlap(in.m_eff, in.e_n, in.delta_max, in.v_max);
  p.Tc = contact_time(p.kn, in.e_n, in.m_eff);
  p.eta_n = eta_n_from_restitution(p.kn, in.e_n, in.m_eff);
  p.gamma_n = p.eta_n / (2.0 * in.m_eff);
  tangential_from_restitution(p.kn, in.e_n, in.e_t, in.m_eff, in.tangential_factor, p.kt,
                              p.eta_t);
  p.gamma_t = p.eta_t / (2.0 * in.m_eff);
  if (in.mu_r > 0.0) {
    p.kr = rolling_stiffness(p.kn, in.mu_r, in.radius);
    p.eta_r = rolling_damping(p.eta_n, in.mu_r, in.radius);
  }
  p.dt = p.Tc / 20.0;
  return p;
}

}  // namespace tangle

// Materials are pairs (DESIGN.md decision 6): one specification for
// particle-particle contacts and one for particle-wall contacts. A specification
// gives either the coefficients directly (Table I: k_n, e_n, k_t, gamma_t, mu) or
// the physical inputs of the procedure of Section II C 2 (e_n, e_t, delta_max,
// v_max, mu). Either way it is resolved per pair of particle types, because the
// damping coefficients depend on the reduced mass m_ij.
#pragma once
#include "kernels/contact_law.hpp"
#include "kernels/contact_params.hpp"

namespace tangle {

struct MaterialSpec {
  bool from_procedure = false;
  double en = 1.0;        // normal restitution
  double mu = 0.0;        // Coulomb coefficient
  double mu_r = 0.0;      // rolling friction coefficient (spheres); 0 = off
  // false: eta_n from eq. (17), as in the paper; the clipping of eq. (5) then makes the
  // actual restitution higher than e_n (0.5 % at e_n = 0.85, 10 % at 0.5).
  // true: eta_n chosen so that the clipped law restitutes exactly e_n.
  bool exact_restitution = false;
  // Direct coefficients.
  double kn = 0.0;        // [N/m]
  double kt = 0.0;        // [N/m]
  double gamma_t = 0.0;   // eta_t / (2 m_ij) [1/s]
  double kr = -1.0;       // [N m/rad]; < 0: eq. (A9) from k_n
  double eta_r = -1.0;    // [N m s/rad]; < 0: eq. (A9) from eta_n
  // Procedure inputs.
  double et = 1.0;
  double delta_max = 0.0;  // [m]
  double v_max = 0.0;      // [m/s]
};

// Coefficients of a contact between bodies of reduced mass m_eff. rolling_radius is
// the R of eq. (A9): the sphere radius for identical spheres and for a wall contact,
// 2 R_ij in general (the same thing for identical spheres).
inline ContactCoeffs resolve_material(const MaterialSpec& s, double m_eff, double rolling_radius) {
  ContactCoeffs c;
  c.mu = s.mu;
  c.mu_r = s.mu_r;
  if (s.from_procedure) {
    ContactParamInputs in;
    in.m_eff = m_eff;
    in.e_n = s.en;
    in.e_t = s.et;
    in.delta_max = s.delta_max;
    in.v_max = s.v_max;
    in.mu_r = s.mu_r;
    in.radius = rolling_radius;
    const ContactParams p = contact_params_from_procedure(in);
    c.kn = p.kn;
    c.eta_n = p.eta_n;
    c.kt = p.kt;
    c.eta_t = p.eta_t;
  } else {
    c.kn = s.kn;
    c.eta_n = eta_n_from_restitution(s.kn, s.en, m_eff);
    c.kt = s.kt;
    c.eta_t = 2.0 * m_eff * s.gamma_t;
  }
  if (s.exact_restitution) c.eta_n = eta_n_exact_restitution(c.kn, s.en, m_eff);
  if (s.mu_r > 0.0) {
    c.kr = s.kr >= 0.0 ? s.kr : rolling_stiffness(c.kn, s.mu_r, rolling_radius);
    c.eta_r = s.eta_r >= 0.0 ? s.eta_r : rolling_damping(c.eta_n, s.mu_r, rolling_radius);
  }
  return c;
}

}  // namespace tangle

// Mechanical energy of a system's bodies, for the energy-conservation tests: kinetic
// (translation and rotation about the principal axes) and gravitational [J]. The contacts'
// elastic energy is left out (a test adds it where it can compute it).
#pragma once
#include <algorithm>
#include <functional>

#include "solver/scenes.hpp"
#include "solver/system.hpp"

namespace tangle::test {

// Table I's stiffness without damping (e_n 0.999999) or friction: the energy tests' material.
inline MaterialSpec elastic_frictionless() {
  MaterialSpec m = table1_material(0.0);
  m.en = 0.999999;
  m.kt = 0.0;
  m.gamma_t = 0.0;
  return m;
}

inline double body_energy(const System& s) {
  double e = 0.0;
  for (std::size_t i = 0; i < s.store.size(); ++i) {
    const ParticleType& t = s.types[s.store.type[i]];
    const Vec3 wb = s.store.q[i].conjugate() * s.store.w[i];
    e += 0.5 * t.mass * s.store.v[i].squaredNorm() + 0.5 * wb.dot(t.inertia.cwiseProduct(wb)) -
         t.mass * s.params.gravity.dot(s.store.x[i]);
  }
  return e;
}

// Steps sys to t_end; the largest rise of body_energy + extra (e.g. a contact's elastic
// energy) over its starting value [J].
inline double max_energy_rise(System& sys, double t_end,
                              const std::function<double()>& extra = [] { return 0.0; }) {
  const double e0 = body_energy(sys) + extra();
  double worst = 0.0;
  while (sys.time < t_end) {
    sys.step();
    worst = std::max(worst, body_energy(sys) + extra() - e0);
  }
  return worst;
}

}  // namespace tangle::test

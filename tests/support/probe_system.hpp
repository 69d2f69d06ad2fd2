// Two bodies without gravity, for the contact tests: `base` (type 0) at the origin, flat,
// and `probe` (type 1) at `at`, turned by `q`; Table I's materials, prepared (one force
// evaluation done: the time step plays no part).
#pragma once
#include "solver/scenes.hpp"

namespace tangle::test {

inline System probe_system(const ParticleType& base, const ParticleType& probe, const Vec3& at,
                           const Quat& q, ContactModel model = ContactModel::Patch) {
  System sys;
  sys.types = {base, probe};
  sys.particle_particle = table1_material(0.46);
  sys.particle_wall = table1_material(0.62);
  sys.params.dt = 2.5e-6;
  sys.params.gravity = Vec3::Zero();
  sys.params.allow_large_dt = true;
  sys.params.contact_model = model;
  sys.store.add(0, Vec3::Zero(), Quat::Identity());
  sys.store.add(1, at, q);
  sys.prepare();
  return sys;
}

}  // namespace tangle::test

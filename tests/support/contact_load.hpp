// The elastic load of one contact (kernels/gjk.hpp, CrustContact) as the force loop applies
// it (system.cpp, apply), per unit k_n, and the bed's energy's gradient by central
// differences: for the tests that check the patch's forces derive from its energy.
#pragma once
#include <algorithm>
#include <cmath>
#include <cstdio>

#include "contacts/narrow_phase.hpp"

namespace tangle::test {

// The elastic load on A of contact c, per unit k_n: the force delta n plus the blend's
// force and the bed's tangential force, at the point, and the torque about x_a with A's
// couple of the blend (its torque acts on the incident core) and the bed's.
inline void elastic_load_on_a(const CrustContact& c, const Vec3& x_a, Vec3& f, Vec3& t) {
  f = c.delta * c.normal + c.blend_force + c.edge_force();
  t = (c.point - x_a).cross(f) + (c.ref_b ? 1.0 : -1.0) * c.blend_torque + c.edge_torque();
}

// A contact's bed energy per unit k_n, w_bed (1 / 2A) int p+^2 dA (where the bed takes all,
// the contact's whole elastic energy).
inline double bed_energy(const CrustContact& c) { return c.bed_ipp * c.edge_k2; }

// Minus the gradient of energy(x) about x0 by central differences, in the three
// translations (step ht) into gf and the three rotations about A's centre (hr) into gt.
template <class Energy>
void energy_gradient(Energy energy, const Pose& x0, Vec3& gf, Vec3& gt, double ht = 1e-8,
                     double hr = 1e-6) {
  for (int d = 0; d < 3; ++d) {
    Pose xp = x0, xm = x0;
    xp.position[d] += ht;
    xm.position[d] -= ht;
    gf[d] = -(energy(xp) - energy(xm)) / (2.0 * ht);
    const Mat3 rp = Eigen::AngleAxisd(hr, Vec3::Unit(d)).toRotationMatrix();
    xp = Pose{x0.position, rp * x0.rotation};
    xm = Pose{x0.position, rp.transpose() * x0.rotation};
    gt[d] = -(energy(xp) - energy(xm)) / (2.0 * hr);
  }
}

// The load on A of contact_at(x0) and minus the gradient of bed_energy(contact_at(x)) about
// x0 (energy_gradient).
struct LoadAndGradient {
  Vec3 f, t, gf, gt;
};
template <class ContactAt>
LoadAndGradient load_and_bed_gradient(ContactAt contact_at, const Pose& x0) {
  LoadAndGradient r;
  elastic_load_on_a(contact_at(x0), x0.position, r.f, r.t);
  energy_gradient([&](const Pose& x) { return bed_energy(contact_at(x)); }, x0, r.gf, r.gt);
  return r;
}

}  // namespace tangle::test

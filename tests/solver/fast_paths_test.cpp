// The integrators' and the sphere loop's fast paths against the general ones, bit for bit.
//
// The first half step of a spheres-only system (System::sphere_kick_drift, eight
// spheres at a time) against the scalar kernels of kernels/rigid_body.hpp, bit for bit:
// blocks of eight, a tail of fewer, two types, and fast spinners whose rotor leaves the
// series for the trigonometric branch (one inside a block, one in the tail). Bits, not
// a tolerance: the thread split moves the block boundaries, so determinism across
// thread counts rests on both paths giving the same bits.
#include <gtest/gtest.h>

#include <cstring>
#include <random>

#include "kernels/rigid_body.hpp"
#include "solver/scenes.hpp"
#include "solver/system.hpp"
#include "support/state_by_id.hpp"
#include "support/fp_exceptions.hpp"

namespace tangle {
namespace {

bool same_bits(const double* a, const double* b, std::size_t n) {
  return std::memcmp(a, b, n * sizeof(double)) == 0;
}

// Both material pairs from the procedure of Section II C 2 (the values do not matter
// here, only that the set-up accepts the time step).
void procedure_materials(System& sys) {
  for (MaterialSpec* m : {&sys.particle_particle, &sys.particle_wall}) {
    m->from_procedure = true;
    m->en = 0.5;
    m->et = 0.5;
    m->mu = 0.5;
    m->delta_max = 1e-5;
    m->v_max = 1.0;
  }
}

TEST(SphereKickDrift, EightWideMatchesScalarKernelsBitForBit) {
  System sys;
  sys.params.dt = 1e-6;
  procedure_materials(sys);
  sys.types.push_back(make_sphere_type("small", 1e-3, 2500.0));
  sys.types.push_back(make_sphere_type("large", 1.6e-3, 1200.0));
  std::mt19937_64 rng(12);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const std::size_t n = 8 * 5 + 5;  // five blocks and a tail of five
  // A loose cluster: some pairs touch, so forces and torques are not just the weight.
  for (std::size_t i = 0; i < n; ++i) {
    const Vec3 x(4e-3 * u(rng), 4e-3 * u(rng), 4e-3 * u(rng));
    sys.store.add(static_cast<std::uint16_t>(i % 3 == 0), x,
                  Quat(u(rng), u(rng), u(rng), u(rng)).normalized());
    sys.store.v.back() = Vec3(u(rng), u(rng), u(rng));
    sys.store.w.back() = 300.0 * Vec3(u(rng), u(rng), u(rng));
  }
  // |omega| dt / 2 > 1e-3: the trigonometric branch.
  sys.store.w[13] = Vec3(1500.0, -1200.0, 600.0);
  sys.store.w[43] = Vec3(-900.0, 1400.0, 1100.0);
  sys.prepare();
  double tsum = 0.0;
  for (const Vec3& t : sys.store.t) tsum += t.norm();
  ASSERT_GT(tsum, 0.0) << "no contact torque: the test would not exercise the omega kick";

  // Expected: the scalar kernels on the state before the step.
  ParticleStore ref = sys.store;
  const double dt = sys.params.dt;
  for (std::size_t i = 0; i < n; ++i) {
    const ParticleType& t = sys.types[ref.type[i]];
    kick_drift(ref.x[i], ref.v[i], ref.f[i], 1.0 / t.mass, dt);
    rotate_kick_drift_isotropic(ref.q[i], ref.w[i], ref.t[i], 0.5 * dt / t.inertia[0], dt);
  }
  sys.step();
  // The step's gather then adds the second half kick with the new forces: x and q it
  // leaves, v and w get the same kick here.
  for (std::size_t i = 0; i < n; ++i) {
    const ParticleType& t = sys.types[ref.type[i]];
    kick(ref.v[i], sys.store.f[i], 1.0 / t.mass, dt);
    ref.w[i] += (0.5 * dt / t.inertia[0]) * sys.store.t[i];
  }
  EXPECT_TRUE(same_bits(sys.store.x.data()->data(), ref.x.data()->data(), 3 * n));
  EXPECT_TRUE(same_bits(sys.store.q.data()->coeffs().data(), ref.q.data()->coeffs().data(), 4 * n));
  EXPECT_TRUE(same_bits(sys.store.v.data()->data(), ref.v.data()->data(), 3 * n));
  EXPECT_TRUE(same_bits(sys.store.w.data()->data(), ref.w.data()->data(), 3 * n));
  for (std::size_t i = 0; i < n; ++i) {
    EXPECT_NEAR(sys.store.q[i].norm(), 1.0, 1e-15) << "body " << i;
    EXPECT_TRUE(sys.store.x[i] == ref.x[i]) << "body " << i;
    EXPECT_TRUE(sys.store.q[i].coeffs() == ref.q[i].coeffs()) << "body " << i;
  }
}

// The same for the anisotropic first half step (System::step on bodies glued from
// pieces, eight at a time, kernels/rigid_body.hpp's anisotropic_kick_drift): crosses in
// blocks of eight, a tail, a block mixed with an isotropic body (a sphere) and fast
// spinners whose sub-rotations leave the series (one in a block, one in the tail).
TEST(CrossKickDrift, EightWideMatchesScalarKernelsBitForBit) {
  System sys;
  sys.params.dt = 2.5e-6;
  procedure_materials(sys);
  sys.types.push_back(make_cross_type("cross", 0.027, 0.002, 0.003, 770.0));
  sys.types.push_back(make_sphere_type("bead", 2e-3, 2500.0));
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const std::size_t n = 8 * 6 + 3;
  for (std::size_t i = 0; i < n; ++i) {
    // Far apart (no contacts): forces are the weight; the torques are set below.
    const Vec3 x(0.05 * static_cast<double>(i % 7), 0.05 * static_cast<double>(i / 7), 0.0);
    sys.store.add(i == 20 ? 1 : 0, x, Quat(u(rng), u(rng), u(rng), u(rng)).normalized());
    sys.store.v.back() = Vec3(u(rng), u(rng), u(rng));
    sys.store.w.back() = 200.0 * Vec3(u(rng), u(rng), u(rng));
  }
  // Sub-rotation half angles of ~0.1 rad (|omega| dt / 4 for the X and Y ones): far
  // beyond the series (below 1e-3 rad its result has the trigonometric bits anyway).
  sys.store.w[11] = Vec3(9e4, -7e4, 8e4);
  sys.store.w[49] = Vec3(-8e4, 9e4, 7e4);
  sys.prepare();
  for (std::size_t i = 0; i < n; ++i) sys.store.t[i] = 1e-6 * Vec3(u(rng), u(rng), u(rng));
  ParticleStore ref = sys.store;
  const double dt = sys.params.dt;
  for (std::size_t i = 0; i < n; ++i) {
    const ParticleType& t = sys.types[ref.type[i]];
    kick_drift(ref.x[i], ref.v[i], ref.f[i], 1.0 / t.mass, dt);
    rotate_kick_drift(ref.q[i], ref.w[i], ref.t[i], t.inertia, dt, t.isotropic);
  }
  sys.step();
  // x and q are final after the first half step (the gather kicks v and w only).
  EXPECT_TRUE(same_bits(sys.store.x.data()->data(), ref.x.data()->data(), 3 * n));
  EXPECT_TRUE(same_bits(sys.store.q.data()->coeffs().data(), ref.q.data()->coeffs().data(), 4 * n));
  for (std::size_t i = 0; i < n; ++i) {
    EXPECT_TRUE(sys.store.q[i].coeffs() == ref.q[i].coeffs()) << "body " << i;
    EXPECT_NEAR(sys.store.q[i].norm(), 1.0, 1e-15) << "body " << i;
  }
  // omega after the first half: redo the step's second kick on the reference.
  for (std::size_t i = 0; i < n; ++i) {
    const ParticleType& t = sys.types[ref.type[i]];
    rotate_kick(ref.q[i], ref.w[i], sys.store.t[i], t.inertia, dt, t.isotropic);
  }
  EXPECT_TRUE(same_bits(sys.store.w.data()->data(), ref.w.data()->data(), 3 * n));
}

// The drift is the exact rotation by |omega| dt about omega: the series and the
// trigonometric branch against the closed form, on both sides of the switch.
TEST(SphereKickDrift, IsotropicDriftIsTheExactRotation) {
  for (const double wdt : {1e-5, 1.9e-3, 2.1e-3, 0.3}) {
    const Vec3 axis = Vec3(0.3, -0.5, 0.8).normalized();
    const double dt = 1e-6;
    const Vec3 omega = axis * (wdt / dt);
    const Quat q0 = Quat(0.2, 0.4, -0.1, 0.9).normalized();
    Quat q = q0;
    rotate_drift_isotropic(q, omega, dt);
    const Quat expect = Quat(Eigen::AngleAxisd(wdt, axis)) * q0;
    EXPECT_LT((q.coeffs() - expect.coeffs()).norm(), 4e-16) << "omega dt = " << wdt;
  }
}

// One particle type: the pair loop writes the radius and the coefficients into its
// lanes once, not per row (sphere_forces.cpp). The same packing with every third sphere
// given a second type identical to the first takes the per-row loads: the same bits.
TEST(SphereForces, OneTypeFastPathMatchesPerRowCoefficients) {
  System one;
  PackingSpec p;
  p.count = 400;
  build_sphere_packing(one, p, false);
  one.prepare();
  for (int k = 0; k < 8000; ++k) one.step();  // into contact, with history
  ASSERT_EQ(one.types.size(), 1u);
  System two = one;
  two.types.push_back(two.types[0]);
  two.types[1].name = "twin";
  for (std::size_t i = 0; i < two.store.size(); ++i)
    if (two.store.id[i] % 3 == 0) two.store.type[i] = 1;
  const std::vector<KeyedHistory> hist = two.history();
  two.contacts = ContactSet{};
  two.prepare(hist, /*forces_valid=*/true);
  std::size_t touching = 0;
  for (std::uint8_t a : one.contacts.pair_active) touching += a != 0;
  ASSERT_GT(touching, 200u) << "too few contacts to fill the lanes";
  for (int k = 0; k < 500; ++k) {
    one.step();
    two.step();
  }
  EXPECT_EQ(test::bit_differences(test::by_id(one), test::by_id(two)), 0u);
}

}  // namespace
}  // namespace tangle

// Binary impacts through the whole step (broad phase, contact set, law, Verlet
// integrator) against the closed forms of the linear spring-dashpot, eq. (11)-(16),
// with no gravity. Parameters from the procedure of Section II C 2: R = 1.5 mm glass
// beads (rho = 2500), delta_max = 1e-5 m at v_max = the impact speed 1 m/s.
//
// One subtlety the closed forms of the paper leave out: eq. (11)-(12) describe the
// free damped oscillator, but eq. (5) clips the force at zero. The dashpot term makes
// the oscillator's force vanish at t* < T_c, where d(delta)/dt < 0; after t* the
// clipped law applies no force (the free oscillator would pull the bodies back), so
// the bodies leave faster than e_n v and earlier than T_c. With zeta = omega/gamma:
//   tan(omega t*) = -2 gamma omega / (omega^2 - gamma^2)   (k_n delta + eta_n delta' = 0)
//   e_eff = -delta'(t*) / v,  t_end = t* + delta(t*) / |delta'(t*)|.
// For e_n = 0.5: e_eff = 0.5503 (+10 %), t_end = 0.9957 T_c; for e_n = 0.85: e_eff =
// 0.8546 (+0.54 %), t_end = 0.99994 T_c. The restitution is therefore checked against
// e_eff, the exact value for the law as specified (eq. 5 with its max), and the
// deviation from e_n is printed; the maximum overlap (reached before t*) is exactly
// eq. (13).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>

#include <omp.h>

#include "kernels/contact_params.hpp"
#include "solver/system.hpp"
#include "support/fp_exceptions.hpp"

namespace tangle {
namespace {

// One thread: a two-body system has nothing to share out, and under `ctest -j`
// each OpenMP barrier of a step can wait for a descheduled worker (measured:
// 0.2 s on one thread, 167 s on two on a loaded 2-core machine).
const int kOneThread = (omp_set_num_threads(1), 1);

constexpr double kPi = std::numbers::pi;
constexpr double kR = 1.5e-3;
constexpr double kRho = 2500.0;
constexpr double kDeltaMax = 1e-5;
constexpr double kV = 1.0;

double sphere_mass() { return kRho * 4.0 / 3.0 * kPi * kR * kR * kR; }

// Exact response of the clipped linear spring-dashpot (see the file comment) to a
// unit-speed impact: restitution and duration in units of eq. (12)'s T_c.
struct ClippedImpact {
  double restitution;
  double duration_over_tc;
};
ClippedImpact clipped_impact(double e_n) {
  if (e_n >= 1.0) return {1.0, 1.0};
  const double omega = 1.0, gamma = -std::log(e_n) / kPi;  // gamma / omega = 1 / zeta
  const double ts = (kPi - std::atan2(2.0 * gamma * omega, omega * omega - gamma * gamma)) / omega;
  const double d = std::exp(-gamma * ts) * std::sin(omega * ts) / omega;
  const double dd =
      std::exp(-gamma * ts) * (std::cos(omega * ts) - gamma / omega * std::sin(omega * ts));
  return {-dd, (ts + d / -dd) / (kPi / omega)};
}

MaterialSpec procedure_material(double e_n, double e_t, double mu) {
  MaterialSpec s;
  s.from_procedure = true;
  s.en = e_n;
  s.et = e_t;
  s.mu = mu;
  s.delta_max = kDeltaMax;
  s.v_max = kV;
  return s;
}

struct ImpactResult {
  double restitution = 0;  // separation / approach speed
  double duration = 0;     // steps with the contact active x dt [s]
  double max_overlap = 0;  // [m]
  double tc = 0;           // eq. (12) [s]
  double delta13 = 0;      // eq. (13) [m]
  double dt = 0;
};

// Two equal spheres approaching head-on at relative speed kV, m_ij = m / 2.
ImpactResult sphere_sphere(double e_n, double e_t, int steps_per_tc) {
  const double m_eff = 0.5 * sphere_mass();
  const double kn = kn_from_max_overlap(m_eff, e_n, kDeltaMax, kV);
  ImpactResult r;
  r.tc = contact_time(kn, e_n, m_eff);
  r.delta13 = max_overlap(kn, e_n, m_eff, kV);
  r.dt = r.tc / steps_per_tc;

  System sys;
  sys.params.dt = r.dt;
  sys.params.gravity = Vec3::Zero();
  sys.params.memory = true;
  sys.types.push_back(make_sphere_type("bead", kR, kRho));
  sys.particle_particle = procedure_material(e_n, e_t, 0.5);
  sys.particle_wall = sys.particle_particle;
  // Start 0.2 T_c before contact, off the step grid by an irrational fraction.
  const double gap = 0.5 * kV * r.tc * (0.2 + 0.3183 / steps_per_tc);
  sys.store.add(0, Vec3(-kR - gap, 0, 0), Quat::Identity());
  sys.store.add(0, Vec3(kR + gap, 0, 0), Quat::Identity());
  sys.store.v[0] = Vec3(0.5 * kV, 0, 0);
  sys.store.v[1] = Vec3(-0.5 * kV, 0, 0);
  sys.prepare();

  int active_steps = 0;
  const int total = static_cast<int>(1.6 * steps_per_tc);
  for (int s = 0; s < total; ++s) {
    sys.step();
    const std::uint32_t a = sys.store.index_of_id[0], b = sys.store.index_of_id[1];
    const double overlap = 2.0 * kR - (sys.store.x[b] - sys.store.x[a]).norm();
    r.max_overlap = std::max(r.max_overlap, overlap);
    if (sys.diagnostics().contacts > 0) ++active_steps;
  }
  EXPECT_EQ(sys.diagnostics().contacts, 0u) << "still in contact at the end of the run";
  const std::uint32_t a = sys.store.index_of_id[0], b = sys.store.index_of_id[1];
  r.restitution = (sys.store.v[b] - sys.store.v[a]).x() / kV;
  r.duration = active_steps * r.dt;
  return r;
}

// A sphere falling onto a plane at kV, m_ij = m.
ImpactResult sphere_wall(double e_n, double e_t, int steps_per_tc) {
  const double m_eff = sphere_mass();
  const double kn = kn_from_max_overlap(m_eff, e_n, kDeltaMax, kV);
  ImpactResult r;
  r.tc = contact_time(kn, e_n, m_eff);
  r.delta13 = max_overlap(kn, e_n, m_eff, kV);
  r.dt = r.tc / steps_per_tc;

  System sys;
  sys.params.dt = r.dt;
  sys.params.gravity = Vec3::Zero();
  sys.params.memory = true;
  sys.types.push_back(make_sphere_type("bead", kR, kRho));
  sys.particle_wall = procedure_material(e_n, e_t, 0.5);
  sys.particle_particle = sys.particle_wall;
  Wall floor;
  floor.name = "floor";
  floor.kind = WallKind::Plane;
  floor.point = Vec3::Zero();
  floor.normal = Vec3::UnitZ();
  sys.walls.push_back(floor);
  const double gap = kV * r.tc * (0.2 + 0.3183 / steps_per_tc);
  sys.store.add(0, Vec3(0, 0, kR + gap), Quat::Identity());
  sys.store.v[0] = Vec3(0, 0, -kV);
  sys.prepare();

  int active_steps = 0;
  const int total = static_cast<int>(1.6 * steps_per_tc);
  for (int s = 0; s < total; ++s) {
    sys.step();
    r.max_overlap = std::max(r.max_overlap, kR - sys.store.x[0].z());
    if (sys.diagnostics().wall_contacts > 0) ++active_steps;
  }
  EXPECT_EQ(sys.diagnostics().wall_contacts, 0u) << "still in contact at the end of the run";
  r.restitution = sys.store.v[0].z() / kV;
  r.duration = active_steps * r.dt;
  return r;
}

void report(const char* what, double e_n, int n, const ImpactResult& r) {
  const ClippedImpact ref = clipped_impact(e_n);
  std::printf(
      "[%s e_n=%.2f dt=Tc/%d] e=%.6f (e_eff %.6f: %+.3f%%, e_n: %+.3f%%)  T=%.4g s (eq.12 "
      "%+.3f%%, clipped %+.3f%%)  delta=%.5g m (eq.13 %+.3f%%)\n",
      what, e_n, n, r.restitution, ref.restitution, 100 * (r.restitution / ref.restitution - 1),
      100 * (r.restitution / e_n - 1), r.duration, 100 * (r.duration / r.tc - 1),
      100 * (r.duration / (ref.duration_over_tc * r.tc) - 1), r.max_overlap,
      100 * (r.max_overlap / r.delta13 - 1));
}

// Tolerances (from the brief of this test):
//   restitution: 0.5 % of the exact value of the clipped law (e_eff above);
//   duration: 2 % of T_c around the clipped law's exact duration, and around eq.
//     (12) from T_c / 100 (the count of active steps is quantised by dt; the
//     clipped contact is 0.43 % shorter than eq. (12) for e_n = 0.5);
//   maximum overlap: 2 % of eq. (13) (sampling the peak at dt loses (pi dt/T_c)^2/8).
void check(const ImpactResult& r, double e_n) {
  const ClippedImpact ref = clipped_impact(e_n);
  EXPECT_NEAR(r.restitution, ref.restitution, 0.005 * ref.restitution);
  EXPECT_NEAR(r.duration, ref.duration_over_tc * r.tc, 0.02 * r.tc);
  // Against eq. (12) itself only from T_c / 100: at T_c / 50 one step is 2 % of T_c,
  // the whole tolerance, and the count (49 or 50 steps for a clipped contact of
  // 49.78 steps at e_n = 0.5) lands on the boundary.
  if (r.tc / r.dt > 99.0) {
    EXPECT_NEAR(r.duration, r.tc, 0.02 * r.tc);
  }
  EXPECT_NEAR(r.max_overlap, r.delta13, 0.02 * r.delta13);
  // Eq. (16) was solved for delta_max = 1e-5 m at this speed.
  EXPECT_NEAR(r.delta13, kDeltaMax, 1e-12 * kDeltaMax);
}

class Impact : public ::testing::TestWithParam<std::tuple<double, int>> {};

TEST_P(Impact, SphereSphereHeadOn) {
  const auto [e_n, n] = GetParam();
  const ImpactResult r = sphere_sphere(e_n, 0.5, n);
  report("sphere-sphere", e_n, n, r);
  check(r, e_n);
}

TEST_P(Impact, SphereWallHeadOn) {
  const auto [e_n, n] = GetParam();
  const ImpactResult r = sphere_wall(e_n, 0.5, n);
  report("sphere-wall", e_n, n, r);
  check(r, e_n);
}

INSTANTIATE_TEST_SUITE_P(ClosedForms, Impact,
                         ::testing::Combine(::testing::Values(0.5, 0.85),
                                            ::testing::Values(50, 100, 1000)));

// An elastic (e_n = e_t = 1: no dashpots) oblique impact of a spinning sphere on a
// frictional plane (mu = 0.5): the only non-conservative element left is Coulomb
// sliding, which dissipates, so the kinetic energy (translation + rotation) may
// never exceed its initial value, neither at the end nor at any step of the run.
// Returns the largest relative gain over the run; *final_gain is the one at the end.
double grazing_energy_gain(int steps_per_tc, const Vec3& v0, const Vec3& w0, double phase,
                           double* final_gain) {
  const double m = sphere_mass();
  const double kn = kn_from_max_overlap(m, 1.0, kDeltaMax, kV);
  const double tc = contact_time(kn, 1.0, m);
  System sys;
  sys.params.dt = tc / steps_per_tc;
  sys.params.gravity = Vec3::Zero();
  sys.params.memory = true;
  sys.types.push_back(make_sphere_type("bead", kR, kRho));
  sys.particle_wall = procedure_material(1.0, 1.0, 0.5);
  sys.particle_particle = sys.particle_wall;
  Wall floor;
  floor.name = "floor";
  sys.walls.push_back(floor);
  const double gap = -v0.z() * tc * (0.2 + phase / steps_per_tc);
  sys.store.add(0, Vec3(0, 0, kR + gap), Quat::Identity());
  sys.store.v[0] = v0;
  sys.store.w[0] = w0;
  sys.prepare();
  const Diagnostics d0 = sys.diagnostics();
  const double e0 = d0.ke_trans + d0.ke_rot;
  double e_max = e0;
  bool touched = false;
  const int total = static_cast<int>(1.6 * steps_per_tc);
  for (int s = 0; s < total; ++s) {
    sys.step();
    const Diagnostics d = sys.diagnostics();
    e_max = std::max(e_max, d.ke_trans + d.ke_rot);
    touched = touched || d.wall_contacts > 0;
  }
  EXPECT_TRUE(touched);
  EXPECT_EQ(sys.diagnostics().wall_contacts, 0u) << "still in contact at the end of the run";
  const Diagnostics d1 = sys.diagnostics();
  *final_gain = (d1.ke_trans + d1.ke_rot) / e0 - 1.0;
  return e_max / e0 - 1.0;
}

// Incidence 18 degrees below the plane at 0.95 m/s, spins from 20 % against rolling
// to pure sliding (slip = 1: no spin about the in-plane axes), plus a twist, each
// with four phases of the contact start on the step grid.
//
// Tolerance 1e-9 relative, at dt = T_c / 3000. The bound is on the physics, not on
// Verlet: velocity Verlet does not conserve energy exactly across the switch-on and
// switch-off of a spring, and its error depends on where the contact starts between
// two steps. Measured over 16 phases (largest relative gain): T_c/50 2.1e-6, T_c/100
// 2.7e-7, T_c/400 5.8e-9 .. 4.4e-8, T_c/1000 7.4e-9, T_c/2000 and finer none; the
// gain falls off as dt^2 or faster, so it is integration error, not a law that
// creates energy (one that did would not converge away).
TEST(GrazingImpact, ElasticNeverGainsEnergy) {
  const Vec3 v0(0.9, 0.2, -0.3);
  const Vec3 rolling(-v0.y() / kR, v0.x() / kR, 0.0);  // w x (-R z) = -v_t
  for (double slip : {-0.2, 0.05, 0.2, 1.0}) {
    const Vec3 w0 = (1.0 - slip) * rolling + Vec3(0, 0, 300.0);
    for (double phase : {0.0, 0.25, 0.5, 0.75}) {
      double final_gain = 0;
      const double max_gain = grazing_energy_gain(3000, v0, w0, phase, &final_gain);
      EXPECT_LE(max_gain, 1e-9) << "slip " << slip << " phase " << phase;
      EXPECT_LE(final_gain, 1e-9) << "slip " << slip << " phase " << phase;
    }
  }
}

}  // namespace
}  // namespace tangle

// Binary impacts through the whole step (broad phase, contact set, law, Verlet
// integrator) against the closed forms of the linear spring-dashpot, eq. (11)-(16),
// with no gravity. Parameters from the procedure of Section II C 2: R = 1.5 mm glass
// beads (rho = 2500), delta_max = 1e-5 m at v_max = the impact speed 1 m/s.
//
// One subtlety the closed forms of the paper leave out: eq. (11)-(12) describe the
// free damped oscillator, but eq. (5) clips the force at zero. The dashpot term makes
// the oscillator's force vanish at t* < T_c, where d(delta)/dt < 0; after t* the
// clipped law applies no force (the free oscillator would pull the bodies back), so
// the bodies leave faster than e_n v and earlier than T_c. With x = gamma / omega:
//   omega t* = pi - atan2(2 x, 1 - x^2)   (k_n delta + eta_n delta' = 0)
//   e_eff = -delta'(t*) / v,  t_end = t* + delta(t*) / |delta'(t*)|.
// With eta_n from eq. (17): e_eff = 0.5503 (+10 %) and t_end = 0.9957 T_c for e_n =
// 0.5; e_eff = 0.8546 (+0.54 %) and t_end = 0.99994 T_c for e_n = 0.85. So the runs
// are made twice: with the paper's damping (MaterialSpec::exact_restitution = false),
// checked against e_eff, the exact value for the law as specified; and with the
// damping that makes the clipped law restitute e_n (exact_restitution = true),
// checked against e_n itself. Every reference below is computed from the
// coefficients the engine resolved (resolve_material), by the closed forms of this
// file, independently of the kernel's clipped_restitution.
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

MaterialSpec procedure_material(double e_n, double e_t, double mu, bool exact = false) {
  MaterialSpec s;
  s.from_procedure = true;
  s.en = e_n;
  s.et = e_t;
  s.mu = mu;
  s.delta_max = kDeltaMax;
  s.v_max = kV;
  s.exact_restitution = exact;
  return s;
}

// Closed forms of the clipped linear spring-dashpot (file comment) for the resolved
// k_n, eta_n and reduced mass, at impact speed kV.
struct Reference {
  double restitution;  // e_eff, exit / approach speed
  double duration;     // t_end: the overlap closes [s]
  double tc;           // pi / omega, eq. (12) for these coefficients [s]
  double max_overlap;  // eq. (13) with T_max of eq. (15) [m]
};
Reference clipped_reference(const ContactCoeffs& c, double m_eff) {
  const double gamma = c.eta_n / (2.0 * m_eff);
  const double omega = std::sqrt(c.kn / m_eff - gamma * gamma);
  const double x = gamma / omega;
  Reference r;
  r.tc = kPi / omega;
  const double t_max = (x > 0.0 ? std::atan(1.0 / x) : 0.5 * kPi) / omega;
  r.max_overlap = kV / omega * std::exp(-gamma * t_max) * std::sin(omega * t_max);
  if (x == 0.0) {
    r.restitution = 1.0;
    r.duration = r.tc;
    return r;
  }
  const double ts = (kPi - std::atan2(2.0 * x, 1.0 - x * x)) / omega;
  const double d = kV / omega * std::exp(-gamma * ts) * std::sin(omega * ts);
  const double dd = kV * std::exp(-gamma * ts) * (std::cos(omega * ts) - x * std::sin(omega * ts));
  r.restitution = -dd / kV;
  r.duration = ts + d / -dd;
  return r;
}

struct ImpactResult {
  double restitution = 0;  // separation / approach speed
  double duration = 0;     // steps with the contact active x dt [s]
  double max_overlap = 0;  // [m]
  double dt = 0;
  Reference ref{};
};

struct ImpactCase {
  double e_n;
  int steps_per_tc;  // dt = T_c / steps_per_tc, T_c of eq. (12)
  bool exact;        // MaterialSpec::exact_restitution
};

// Two equal spheres approaching head-on at relative speed kV (m_ij = m / 2), or one
// sphere falling onto a plane at kV (m_ij = m).
ImpactResult head_on(const ImpactCase& ic, bool wall) {
  const double m_eff = wall ? sphere_mass() : 0.5 * sphere_mass();
  const MaterialSpec spec = procedure_material(ic.e_n, 0.5, 0.5, ic.exact);
  ImpactResult r;
  r.ref = clipped_reference(resolve_material(spec, m_eff, kR), m_eff);
  const double kn = kn_from_max_overlap(m_eff, ic.e_n, kDeltaMax, kV);
  const double tc12 = contact_time(kn, ic.e_n, m_eff);
  r.dt = tc12 / ic.steps_per_tc;

  System sys;
  sys.params.dt = r.dt;
  sys.params.gravity = Vec3::Zero();
  sys.params.memory = true;
  sys.types.push_back(make_sphere_type("bead", kR, kRho));
  sys.particle_particle = spec;
  sys.particle_wall = spec;
  // Start 0.2 T_c before contact, off the step grid by a fraction 0.3183 of a step.
  const double gap = kV * tc12 * (0.2 + 0.3183 / ic.steps_per_tc);
  if (wall) {
    Wall floor;
    floor.name = "floor";
    floor.kind = WallKind::Plane;
    floor.point = Vec3::Zero();
    floor.normal = Vec3::UnitZ();
    sys.walls.push_back(floor);
    sys.store.add(0, Vec3(0, 0, kR + gap), Quat::Identity());
    sys.store.v[0] = Vec3(0, 0, -kV);
  } else {
    sys.store.add(0, Vec3(-kR - 0.5 * gap, 0, 0), Quat::Identity());
    sys.store.add(0, Vec3(kR + 0.5 * gap, 0, 0), Quat::Identity());
    sys.store.v[0] = Vec3(0.5 * kV, 0, 0);
    sys.store.v[1] = Vec3(-0.5 * kV, 0, 0);
  }
  sys.prepare();

  // Separation speed along the normal, and the overlap, by stable id.
  auto separation = [&] {
    if (wall) return sys.store.v[0].z();
    const std::uint32_t a = sys.store.index_of_id[0], b = sys.store.index_of_id[1];
    return (sys.store.v[b] - sys.store.v[a]).x();
  };
  auto overlap = [&] {
    if (wall) return kR - sys.store.x[0].z();
    const std::uint32_t a = sys.store.index_of_id[0], b = sys.store.index_of_id[1];
    return 2.0 * kR - (sys.store.x[b] - sys.store.x[a]).norm();
  };
  auto touching = [&] {
    const Diagnostics d = sys.diagnostics();
    return (wall ? d.wall_contacts : d.contacts) > 0;
  };
  int active_steps = 0;
  const int total = static_cast<int>(1.6 * ic.steps_per_tc);
  for (int s = 0; s < total; ++s) {
    sys.step();
    r.max_overlap = std::max(r.max_overlap, overlap());
    if (touching()) ++active_steps;
  }
  EXPECT_FALSE(touching()) << "still in contact at the end of the run";
  r.restitution = separation() / kV;
  r.duration = active_steps * r.dt;
  return r;
}

// Tolerances (from the brief of this test):
//   restitution: 0.5 % of e_eff (paper damping) or of e_n (exact damping);
//   duration: 2 % of T_c around the clipped law's t_end, and around pi / omega
//     (eq. 12) from T_c / 100 on: the count of active steps is quantised by dt, and
//     at T_c / 50 one step is the whole 2 % (the clipped contact lasts 49.78 steps
//     at e_n = 0.5, the count gives 49 or 50, on the boundary of eq. (12)'s band);
//   maximum overlap: 2 % of eq. (13) (sampling the peak at dt loses (pi dt/T_c)^2/8).
void check(const ImpactCase& ic, const ImpactResult& r) {
  const double e_ref = ic.exact ? ic.e_n : r.ref.restitution;
  if (ic.exact) {
    EXPECT_NEAR(r.ref.restitution, ic.e_n, 1e-10) << "the exact damping misses e_n";
  } else {
    // Eq. (16) was solved for delta_max = 1e-5 m at this speed.
    EXPECT_NEAR(r.ref.max_overlap, kDeltaMax, 1e-12 * kDeltaMax);
  }
  EXPECT_NEAR(r.restitution, e_ref, 0.005 * e_ref);
  EXPECT_NEAR(r.duration, r.ref.duration, 0.02 * r.ref.tc);
  if (ic.steps_per_tc >= 100) {
    EXPECT_NEAR(r.duration, r.ref.tc, 0.02 * r.ref.tc);
  }
  EXPECT_NEAR(r.max_overlap, r.ref.max_overlap, 0.02 * r.ref.max_overlap);
  std::printf(
      "[%s e_n=%.2f dt=Tc/%d] e=%.6f (vs %s %+.3f%%, vs e_n %+.3f%%)  T=%.4g s (vs t_end "
      "%+.3f%%, vs pi/omega %+.3f%%)  delta=%.5g m (vs eq.13 %+.3f%%)\n",
      ic.exact ? "exact-damping" : "eq17-damping", ic.e_n, ic.steps_per_tc, r.restitution,
      ic.exact ? "e_n" : "e_eff", 100 * (r.restitution / e_ref - 1),
      100 * (r.restitution / ic.e_n - 1), r.duration, 100 * (r.duration / r.ref.duration - 1),
      100 * (r.duration / r.ref.tc - 1), r.max_overlap,
      100 * (r.max_overlap / r.ref.max_overlap - 1));
}

class Impact : public ::testing::TestWithParam<std::tuple<double, int, bool>> {
 protected:
  ImpactCase impact_case() const {
    const auto [e_n, n, exact] = GetParam();
    return {e_n, n, exact};
  }
};

TEST_P(Impact, SphereSphereHeadOn) {
  const ImpactCase ic = impact_case();
  std::printf("sphere-sphere ");
  check(ic, head_on(ic, false));
}

TEST_P(Impact, SphereWallHeadOn) {
  const ImpactCase ic = impact_case();
  std::printf("sphere-wall ");
  check(ic, head_on(ic, true));
}

INSTANTIATE_TEST_SUITE_P(ClosedForms, Impact,
                         ::testing::Combine(::testing::Values(0.5, 0.85),
                                            ::testing::Values(50, 100, 1000),
                                            ::testing::Bool()));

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

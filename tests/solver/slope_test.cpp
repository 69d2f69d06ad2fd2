// A sphere at rest on a slope below its friction angle: the static state that the
// memory terms of eq. (8) and (A2) exist to produce (Appendix B 1, Fig. 22).
//
// Set-up. The slope is the plane z = 0 with gravity tilted by theta, tan(theta) =
// 0.2 (11.3 degrees). A single sphere would roll down any slope, so it is held by
// rolling friction as well as sliding friction: at rest the contact must carry the
// tangential force m g sin(theta) (needs mu >= tan(theta)) and, since that force has
// the lever arm R about the centre, a rolling torque m g sin(theta) R <= mu_r R F_n
// (needs mu_r >= tan(theta)). Here mu = mu_r = 0.5, so both hold with a margin that
// also covers the overshoot of the first settling oscillation (2 x 0.2 < 0.5).
//
// With memory, the tangential spring k_t delta_t and the rolling spring M_k balance
// gravity exactly and the sphere stops dead. Without memory (Memory = false) the
// contact has only its dashpots -eta_t v_t and -eta_r w: a resting sphere feels no
// tangential force at all, so it must move for the dashpots to hold it, and it
// creeps down at the speed where the viscous forces balance gravity.
//
// Parameters for a short run: a 1 cm glass bead (rho = 2500), particle-wall contact
// from the procedure with e_n = e_t = 0.5 and delta_max = 1 % R at 1 m/s, giving
// T_c = 0.43 ms and dt = T_c / 20 = 22 us. The settling oscillations (tangential and
// rolling springs) decay at a rate of order gamma_n = 1.6e3 1/s; 0.1 s of settling
// is some 160 decay times. The measurement then runs 1 s, about 46 000 steps, per
// variant (0.6 s each on one core). Measured: with memory 3e-22 m, without 2.9e-3 m.
#include <gtest/gtest.h>
#include <omp.h>

#include <cmath>
#include <cstdio>

#include "kernels/contact_params.hpp"
#include "solver/system.hpp"
#include "support/fp_exceptions.hpp"

namespace tangle {
namespace {

// One thread: a one-body system has nothing to share out, and under `ctest -j`
// each OpenMP barrier of a step can wait for a descheduled worker.
const int kOneThread = (omp_set_num_threads(1), 1);

constexpr double kR = 1e-2;
constexpr double kRho = 2500.0;
constexpr double kG = 9.81;
constexpr double kTanTheta = 0.2;

struct SlopeResult {
  double displacement = 0;      // |x(t0 + 1 s) - x(t0)| [m]
  double max_displacement = 0;  // max over the second of |x - x(t0)| [m]
  double speed = 0;             // |v| at the end [m/s]
};

SlopeResult run_slope(bool memory) {
  System sys;
  sys.types.push_back(make_sphere_type("bead", kR, kRho));
  const double m = sys.types[0].mass;
  MaterialSpec s;
  s.from_procedure = true;
  s.en = 0.5;
  s.et = 0.5;
  s.mu = 0.5;
  s.mu_r = 0.5;
  s.delta_max = 0.01 * kR;
  s.v_max = 1.0;
  sys.particle_wall = s;
  sys.particle_particle = s;
  const double kn = kn_from_max_overlap(m, s.en, s.delta_max, s.v_max);
  const double dt = contact_time(kn, s.en, m) / 20.0;
  sys.params.dt = dt;
  const double theta = std::atan(kTanTheta);
  sys.params.gravity = kG * Vec3(std::sin(theta), 0.0, -std::cos(theta));
  sys.params.memory = memory;
  Wall slope;
  slope.name = "slope";
  sys.walls.push_back(slope);
  sys.store.add(0, Vec3(0, 0, kR - m * kG * std::cos(theta) / kn), Quat::Identity());
  sys.prepare();

  const int settle = static_cast<int>(0.1 / dt), measure = static_cast<int>(1.0 / dt);
  for (int k = 0; k < settle; ++k) sys.step();
  const Vec3 x0 = sys.store.x[0];
  SlopeResult r;
  for (int k = 0; k < measure; ++k) {
    sys.step();
    r.max_displacement = std::max(r.max_displacement, (sys.store.x[0] - x0).norm());
  }
  r.displacement = (sys.store.x[0] - x0).norm();
  r.speed = sys.store.v[0].norm();
  EXPECT_EQ(sys.diagnostics().wall_contacts, 1u) << "the sphere left the slope";
  return r;
}

// Tolerance 1e-9 m over 1 s (from the brief), 1e-7 R: a static state in the sense of
// Appendix B 1, residual velocity near round-off.
TEST(Slope, WithMemoryTheSphereStaysPut) {
  const SlopeResult r = run_slope(true);
  std::printf("[slope, memory] displacement over 1 s %.3e m (max %.3e m), final speed %.3e m/s\n",
              r.displacement, r.max_displacement, r.speed);
  EXPECT_LT(r.displacement, 1e-9);
  EXPECT_LT(r.max_displacement, 1e-9);
  EXPECT_LT(r.speed, 1e-9);
}

// Without memory it creeps: more than 1e-6 m over the same second (from the brief);
// the viscous balance predicts millimetres per second, so the bound is loose on
// purpose. The creep is downhill (+x).
TEST(Slope, WithoutMemoryTheSphereCreeps) {
  const SlopeResult r = run_slope(false);
  std::printf("[slope, no memory] displacement over 1 s %.3e m, final speed %.3e m/s\n",
              r.displacement, r.speed);
  EXPECT_GT(r.displacement, 1e-6);
}

}  // namespace
}  // namespace tangle

// A sphere launched sliding on a floor: the textbook slide-to-roll transition, and
// the deceleration of a rolling sphere by the rolling-friction torque (A1)-(A5).
//
// Closed forms for a solid sphere (I = 2/5 m R^2) thrown at v0 without spin on a
// plane with Coulomb coefficient mu: while it slides, the friction mu m g slows the
// centre (dv/dt = -mu g) and spins it up (R dw/dt = 5/2 mu g), so the slip v - R w
// falls at 7/2 mu g and vanishes at t_s = 2 v0 / (7 mu g), after which the sphere
// rolls at 5/7 v0 for ever (no rolling friction). With a rolling torque mu_r R F_n
// opposing the spin, a rolling sphere decelerates at 5/7 mu_r g and stops.
//
// Set-up: R = 5 mm glass bead (rho = 2500, m = 1.31 g), particle-wall contact from
// the procedure with e_n = e_t = 0.5 and delta_max = 1 % R at 1 m/s, which gives
// T_c = 0.22 ms, dt = T_c / 20 (the recommended step), and a static overlap
// m g / k_n = 0.09 % of delta_max.
#include <gtest/gtest.h>
#include <omp.h>

#include <cmath>
#include <cstdio>
#include <numbers>

#include "kernels/contact_params.hpp"
#include "solver/system.hpp"
#include "support/fp_exceptions.hpp"

namespace tangle {
namespace {

// One thread: a one-body system has nothing to share out, and under `ctest -j`
// each OpenMP barrier of a step can wait for a descheduled worker.
const int kOneThread = (omp_set_num_threads(1), 1);

constexpr double kR = 5e-3;
constexpr double kRho = 2500.0;
constexpr double kG = 9.81;

struct Bead {
  System sys;
  double dt = 0;
};

// A sphere resting on the plane z = 0, settled for `settle` seconds with the given
// friction coefficients.
void make_bead(Bead& b, double mu, double mu_r, double settle) {
  System& sys = b.sys;
  sys.types.push_back(make_sphere_type("bead", kR, kRho));
  const double m = sys.types[0].mass;
  MaterialSpec s;
  s.from_procedure = true;
  s.en = 0.5;
  s.et = 0.5;
  s.mu = mu;
  s.mu_r = mu_r;
  s.delta_max = 0.01 * kR;
  s.v_max = 1.0;
  sys.particle_wall = s;
  sys.particle_particle = s;
  const double kn = kn_from_max_overlap(m, s.en, s.delta_max, s.v_max);
  b.dt = contact_time(kn, s.en, m) / 20.0;
  sys.params.dt = b.dt;
  sys.params.gravity = Vec3(0, 0, -kG);
  sys.params.memory = true;
  Wall floor;
  floor.name = "floor";
  sys.walls.push_back(floor);
  sys.store.add(0, Vec3(0, 0, kR - m * kG / kn), Quat::Identity());  // static overlap
  sys.prepare();
  const int n = static_cast<int>(settle / b.dt);
  for (int k = 0; k < n; ++k) sys.step();
}

// Slip speed of the contact point, v + w x (-R z), along x.
double slip(const System& sys) {
  const Vec3 v = sys.store.v[0], w = sys.store.w[0];
  return (v + w.cross(Vec3(0, 0, -kR))).x();
}

// Tolerances:
//   final speed: 1 % of 5/7 v0 (from the brief). The tangential spring makes the
//     end of the slide a damped stick oscillation (period ~T_c) that has died out
//     long before t = 2.5 t_s.
//   sliding time: 3 %. Measured as the first time the slip falls below 1 % of v0,
//     i.e. 0.99 t_s in the rigid model; the transition is smeared over a few T_c
//     (0.2 % of t_s) by the spring, and the sliding deceleration includes the
//     dashpot's share of F_n (zero at rest).
TEST(Rolling, SlidingSphereReachesFiveSeventhsRolling) {
  Bead b;
  make_bead(b, 0.3, 0.0, 0.02);
  System& sys = b.sys;
  const double mu = 0.3, v0 = 1.0;
  const double t_s = 2.0 * v0 / (7.0 * mu * kG);  // 0.0971 s
  sys.store.v[0] = Vec3(v0, 0, 0);
  sys.store.w[0] = Vec3::Zero();
  const double t0 = sys.time;
  double t_roll = -1.0;
  const int n = static_cast<int>(2.5 * t_s / b.dt);
  for (int k = 0; k < n; ++k) {
    sys.step();
    if (t_roll < 0.0 && std::abs(slip(sys)) <= 0.01 * v0) t_roll = sys.time - t0;
  }
  ASSERT_GT(t_roll, 0.0) << "the sphere never stopped sliding";
  const double v_end = sys.store.v[0].x();
  const double rw_end = kR * sys.store.w[0].y();
  std::printf("[rolling] v_end / v0 = %.6f (5/7 = %.6f, %+.3f%%), R w / v = %.6f, "
              "t_slide = %.5f s (0.99 t_s = %.5f s, %+.2f%%)\n",
              v_end / v0, 5.0 / 7.0, 100 * (v_end / (5.0 / 7.0 * v0) - 1), rw_end / v_end,
              t_roll, 0.99 * t_s, 100 * (t_roll / (0.99 * t_s) - 1));
  EXPECT_NEAR(v_end, 5.0 / 7.0 * v0, 0.01 * 5.0 / 7.0 * v0);
  EXPECT_NEAR(rw_end, v_end, 0.01 * v_end) << "not rolling without slip";
  EXPECT_NEAR(t_roll, 0.99 * t_s, 0.03 * t_s);
  // It rolls in a straight line and stays on the floor.
  EXPECT_LT(std::abs(sys.store.v[0].y()), 1e-9);
  EXPECT_LT(std::abs(sys.store.v[0].z()), 1e-6);
  EXPECT_EQ(sys.diagnostics().wall_contacts, 1u);
}

// Rolling friction mu_r = 0.1: a sphere rolling at 0.2 m/s decelerates at
// 5/7 mu_r g = 0.70 m/s^2 and stops after 0.29 s. Tolerances: deceleration 5 %
// (measured over the middle of the run, where the rolling spring is saturated and
// the law is exactly mu_r R F_n; F_n carries the normal dashpot's small share);
// stopped: speed below 1e-4 of the initial one at 1.5 x the stopping time, and
// still there 0.1 s later (the rolling spring holds it, it does not roll back).
TEST(Rolling, RollingFrictionStopsTheSphere) {
  const double mu_r = 0.1, v0 = 0.2;
  Bead b;
  make_bead(b, 0.3, mu_r, 0.02);
  System& sys = b.sys;
  sys.store.v[0] = Vec3(v0, 0, 0);
  sys.store.w[0] = Vec3(0, v0 / kR, 0);
  const double a = 5.0 / 7.0 * mu_r * kG;
  const double t_stop = v0 / a;
  const double t0 = sys.time;
  double v_quarter = -1, v_half = -1;
  const int n = static_cast<int>(1.5 * t_stop / b.dt);
  for (int k = 0; k < n; ++k) {
    sys.step();
    const double t = sys.time - t0;
    if (v_quarter < 0 && t >= 0.25 * t_stop) v_quarter = sys.store.v[0].x();
    if (v_half < 0 && t >= 0.5 * t_stop) v_half = sys.store.v[0].x();
  }
  const double a_measured = (v_quarter - v_half) / (0.25 * t_stop);
  const double v_end = sys.store.v[0].norm();
  const double x_end = sys.store.x[0].x();
  for (int k = 0; k < static_cast<int>(0.1 / b.dt); ++k) sys.step();
  const double x_later = sys.store.x[0].x();
  std::printf("[rolling friction] deceleration %.4f m/s^2 (5/7 mu_r g = %.4f, %+.2f%%), "
              "speed at 1.5 t_stop %.3e m/s, drift over 0.1 s %.3e m\n",
              a_measured, a, 100 * (a_measured / a - 1), v_end, x_later - x_end);
  EXPECT_NEAR(a_measured, a, 0.05 * a);
  EXPECT_LT(v_end, 1e-4 * v0);
  EXPECT_LT(sys.store.v[0].norm(), 1e-4 * v0);
  EXPECT_LT(std::abs(x_later - x_end), 1e-6);
  // Distance rolled v0^2 / (2 a) = 2.9 cm, within 5 %.
  EXPECT_NEAR(x_end, v0 * v0 / (2 * a), 0.05 * v0 * v0 / (2 * a));
}

}  // namespace
}  // namespace tangle

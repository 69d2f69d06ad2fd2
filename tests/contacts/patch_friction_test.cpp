// Friction of a flat contact (a contact patch, contact_patch.hpp): a 27 x 2 x 3 mm bar
// lying on its 27 x 3 mm face on the floor (Table I's particle-wall material, with
// memory), against closed forms, and the energy balance of a bar that spins, slides
// and hops at once.
//
// Why the last one: a patch's point is the centroid of the penetration, and for a bar
// at rest on the floor (overlap m g / k_n = 2.7e-9 m) a tilt of 1e-7 rad moves it by a
// sixth of the bar. A bar that spins at 190 rad/s while it hops by 1e-8 m has its
// contact point sweep from end to end within tens of steps, so the slip velocity at the
// point jumps by w x (r - r') ~ 1 m/s between steps. With eq. (8)'s saturated spring,
// which keeps the dashpot's memory of the last slip, that jump times eta_t (Table I:
// eta_t / k_t = 330 steps) set the friction's direction at random, and the twisting
// spring returned eta_t (rho^2 - rho'^2) w_n with the spin's sign: measured, this bar
// spun up from 190 to 245 rad/s and gained half its energy in 0.3 s (two bars of the
// pile of CrossSettling.PileOfSixBarsComesToRest reached 280 rad/s and slid 0.4 m
// when a round-off change of 1e-15 sent the pile along another path). A patch's twisting
// spring now keeps the capped torque alone when it saturates, and the patch's force and
// twisting torque share one Coulomb bound (kernels/contact_law.hpp, PatchTwist).
#include <gtest/gtest.h>
#include <omp.h>

#include <cmath>
#include <cstdio>
#include <numbers>
#include <vector>

#include "solver/scenes.hpp"
#include "support/floor.hpp"

namespace tangle {
namespace {

constexpr double kG = 9.81;
constexpr double kMuWall = 0.62;  // Table I, particle-wall

// One arm of the paper's cross (27 x 2 x 3 mm, 770 kg/m^3) lying on its 27 x 3 mm
// face: the body's 2 mm axis (y) vertical, at its resting height, the arm along x.
System bar_on_floor() {
  System sys;
  use_paper_crosses(sys);
  sys.types[0] = make_composite_type("arm", {sys.types[0].pieces[0]}, 770.0);
  test::floor_only(sys);
  const Quat q(Eigen::AngleAxisd(std::numbers::pi / 2, Vec3::UnitX()));
  const double m = sys.types[0].mass;
  sys.store.add(0, Vec3(0, 0, 0.001 - m * kG / 4.5e5), q);
  sys.prepare();
  return sys;
}

double energy(const System& sys) {
  const Diagnostics d = sys.diagnostics();
  return d.ke_trans + d.ke_rot + sys.types[0].mass * kG * sys.store.x[0].z();
}

TEST(PatchFriction, SlidingBarStopsAfterTheCoulombDistance) {
  omp_set_num_threads(1);
  System sys = bar_on_floor();
  const double v0 = 0.2;
  sys.store.v[0] = Vec3(v0, 0, 0);
  const double x0 = sys.store.x[0].x();
  double t_stop = -1.0;
  while (sys.time < 0.1) {
    sys.step();
    if (t_stop < 0 && sys.store.v[0].x() <= 0.0) t_stop = sys.time;
  }
  // Coulomb: deceleration mu g, time v0 / (mu g) = 32.9 ms, distance v0^2 / (2 mu g) =
  // 3.29 mm, within 1 %: the tangential spring (k_t = 300 N/m) stretches by
  // mu m g / k_t = 2.5 um before it slips and gives part of it back after the stop. The
  // stop comes later by up to eta_t / k_t = 0.83 ms: eq. (8)'s saturated spring holds
  // eta_t v_t / k_t, so the force desaturates as the slip slows, before it stops.
  const double a = kMuWall * kG;
  const double lag = 1000.0 * 2 * sys.types[0].mass / 300.0;  // eta_t / k_t, gamma_t = 1000 1/s
  std::printf("slide: stop after %.4f s (Coulomb %.4f), %.4f mm (Coulomb %.4f)\n", t_stop, v0 / a,
              1e3 * (sys.store.x[0].x() - x0), 1e3 * v0 * v0 / (2 * a));
  EXPECT_GT(t_stop, v0 / a - 0.01 * v0 / a);
  EXPECT_LT(t_stop, v0 / a + lag);
  EXPECT_NEAR(sys.store.x[0].x() - x0, v0 * v0 / (2 * a), 0.01 * v0 * v0 / (2 * a));
  EXPECT_LT(sys.diagnostics().max_speed, 1e-8);
  // It slid straight: no sideways drift, no spin.
  EXPECT_LT(std::abs(sys.store.x[0].y()), 1e-9);
  EXPECT_LT(sys.diagnostics().mean_omega, 1e-6);
}

TEST(PatchFriction, SpinningBarStopsAfterTheTwistingTime) {
  omp_set_num_threads(1);
  System sys = bar_on_floor();
  const double w0 = 100.0;
  sys.store.w[0] = Vec3(0, 0, w0);
  double t_stop = -1.0;
  while (sys.time < 0.3) {
    sys.step();
    if (t_stop < 0 && sys.store.w[0].z() <= 0.0) t_stop = sys.time;
  }
  // The patch's twisting torque saturates at mu m g rho, rho^2 = tr T the second
  // moment of the 27 x 3 mm face about its centre ((27^2 + 3^2) / 12 mm^2); the
  // bar's moment of inertia about the vertical is m (27^2 + 3^2) / 12 mm^2, so the
  // spin stops after w0 rho / (mu g) = 0.129 s. Within 2 %: the spring's give at the
  // stop and the torque's ramp over the first steps. (With two separate bounds for force
  // and twist the spinning bar hopped, its normal force between 0.2 and 2.7 m g, and
  // stopped after 0.1245 s: kernels/contact_law.hpp.)
  const double rho = std::sqrt((27.0 * 27.0 + 3.0 * 3.0) / 12.0) * 1e-3;
  const double t_closed = w0 * rho / (kMuWall * kG);
  std::printf("spin: stop after %.4f s (twisting bound %.4f)\n", t_stop, t_closed);
  EXPECT_NEAR(t_stop, t_closed, 0.02 * t_closed);
  EXPECT_LT(sys.diagnostics().mean_omega, 1e-6);
  EXPECT_LT(sys.diagnostics().max_speed, 1e-8);
}

// The bar of the header: spinning at 190 rad/s, sliding at 0.2 m/s and dropping onto the
// floor at 0.35 mm/s. Friction and the dashpots only take energy: the mechanical energy
// (kinetic plus potential; the contact's elastic energy, below 1e-9 J, is not in it)
// never rises above its start by more than that elastic store, and the bar stops.
TEST(PatchFriction, SpinningSlidingHoppingBarNeverGainsEnergyAndStops) {
  omp_set_num_threads(1);
  System sys = bar_on_floor();
  sys.store.v[0] = Vec3(0.2, 0, -3.5e-4);
  sys.store.w[0] = Vec3(0, 0, 190.0);
  const double e0 = energy(sys);
  double e_max = e0;
  while (sys.time < 0.4) {
    sys.step();
    if (sys.step_count % 100 == 0) e_max = std::max(e_max, energy(sys));
  }
  std::printf("spinning, sliding, hopping: E0 %.4e J, largest rise %.2e J, stopped %s\n", e0,
              e_max - e0, sys.diagnostics().max_speed < 1e-8 ? "yes" : "no");
  EXPECT_LT(e_max - e0, 1e-8) << "e0 = " << e0;
  const Diagnostics d = sys.diagnostics();
  EXPECT_LT(d.max_speed, 1e-8);
  EXPECT_LT(d.mean_omega, 1e-6);
  EXPECT_EQ(d.wall_contacts, 1u);
}

// The same bar standing on its 2 x 3 mm end, tilted by 0.05 rad about its 2 mm axis and
// let go with a slow spin about its long axis: it rocks from edge to edge of the end
// face, whose patch swings at every rock between a sliver along one edge and the whole
// face, while the twisting spring holds the spin's twist. A rocking block: half-width
// 1.5 mm, half-height 13.5 mm, slenderness alpha = atan(1.5 / 13.5) = 0.111 rad (above
// the tilt, so it falls back). Checked: the mechanical energy never rises above its
// start by more than the contact's elastic store (1e-9 J), it rocks, and it comes to
// rest standing. Measured: it gives up m g (R cos(alpha - tilt) - R cos(alpha)) =
// 7.11e-8 J (R = 13.58 mm: the closed form, 7.1e-8 J), rests (1e-9 m/s) after 0.583 s,
// and keeps 0.76-0.83 of its rocking energy per impact over the first five, 0.63-0.73
// over the next three. Housner's ratio for a rigid block, (1 - 3/2 sin^2 alpha)^2, is
// 0.963: the patch's rocking damper takes five times more per impact than a rigid
// block's plastic impact does. Traced (session 7): the damper uses the bed's whole-face
// area moments within the bed's tilt window (1e-3 to 2e-3 rad, system.cpp), where the
// overlap really covers the face only below 2 delta / b ~ 1e-6 rad; with the damper on
// the moments of the weights p+ it keeps 0.986-0.988 per impact (measured against the
// energy at rest, session 8; session 7's 0.951-0.955 took the energy at 3 s) and rests
// after 10.5 s, but a poured column (seed 9) still moved at 9e-5 m/s at 5 s: not kept
// (docs/validation.md). (A slender cross on two arm ends, point contacts, keeps
// about 0.98 per impact.) The same with the twisting spring's
// torque kept whole when the patch shrinks (the pump of kernels/contact_law.hpp,
// PatchTwist): the same figures, at rest at 1.4e-12 m/s: this test does not tell the
// two apart (ContactLaw.PatchTwistGainsNoEnergyWhenThePatchShrinks and the poured
// columns do).
TEST(PatchFriction, RockingSpinningBarGainsNoEnergyAndComesToRest) {
  omp_set_num_threads(1);
  System sys;
  use_paper_crosses(sys);
  sys.types[0] = make_composite_type("arm", {sys.types[0].pieces[0]}, 770.0);
  test::floor_only(sys);
  // The arm's long axis (body x) vertical, then tilted about the 2 mm axis (body y).
  const double tilt = 0.05;
  const Quat up(Eigen::AngleAxisd(-std::numbers::pi / 2, Vec3::UnitY()));
  const Quat q = Quat(Eigen::AngleAxisd(tilt, Vec3::UnitY())) * up;
  const Vec3 half(13.5e-3, 1e-3, 1.5e-3);
  double z_low = 0.0;
  for (int c = 0; c < 8; ++c) {
    const Vec3 corner((c & 1 ? 1 : -1) * half.x(), (c & 2 ? 1 : -1) * half.y(), (c & 4 ? 1 : -1) * half.z());
    z_low = std::min(z_low, (q * corner).z());
  }
  sys.store.add(0, Vec3(0, 0, -z_low), q);
  sys.prepare();
  sys.store.w[0] = q * Vec3(0.2, 0, 0);  // 0.2 rad/s about the long axis
  const double e0 = energy(sys);
  double e_max = e0, t_rest = -1.0;
  int rocks = 0;
  double last_wy = 0.0;
  std::vector<double> turns;  // mechanical energy where the rocking turns (w_y changes sign)
  while (sys.time < 3.0) {
    sys.step();
    if (sys.step_count % 100 != 0) continue;
    e_max = std::max(e_max, energy(sys));
    const double wy = sys.store.w[0].y();
    if (wy * last_wy < 0.0) {
      ++rocks;
      turns.push_back(energy(sys));
    }
    if (wy != 0.0) last_wy = wy;
    if (t_rest < 0.0 && sys.diagnostics().max_speed < 1e-9) t_rest = sys.time;
    if (t_rest >= 0.0 && sys.time > t_rest + 0.1) break;
  }
  const Diagnostics d = sys.diagnostics();
  const Vec3 axis = sys.store.q[0] * Vec3::UnitX();
  // The rocking energy left at each turn (the first turn is the twist's, at 1 ms), as a
  // ratio to the one before: what one impact keeps.
  const double e_rest = energy(sys);
  std::printf("rocking bar: rocking energy kept per impact:");
  for (std::size_t k = 1; k < turns.size() && k < 9; ++k)
    std::printf(" %.3f", (turns[k] - e_rest) / ((k == 1 ? e0 : turns[k - 1]) - e_rest));
  std::printf("\n");
  std::printf("rocking bar: E0 - E_rest %.3e J, largest rise %.2e J, %d turns, rest (1e-9 m/s) "
              "at %.3f s, then %.2e m/s, long axis %.2e rad off the vertical\n",
              e0 - energy(sys), e_max - e0, rocks, t_rest, d.max_speed,
              std::acos(std::min(1.0, std::abs(axis.z()))));
  EXPECT_LT(e_max - e0, 1e-9);
  EXPECT_GT(rocks, 4);  // it rocked
  ASSERT_GE(t_rest, 0.0);
  EXPECT_LT(d.max_speed, 1e-8);
  EXPECT_LT(d.mean_omega, 1e-6);
  EXPECT_GT(std::abs(axis.z()), 0.99);  // standing
}

}  // namespace
}  // namespace tangle

// Glued crosses (Section III B): resting flat, and the shared centre of the two boxes
// pushing a neighbour once, not twice.
#include <gtest/gtest.h>
#include <omp.h>

#include "solver/scenes.hpp"
#include "support/floor.hpp"

namespace tangle {
namespace {

using test::floor_only;

TEST(Cross, DroppedFlatComesToRestFlat) {
  omp_set_num_threads(1);
  System sys;
  use_paper_crosses(sys);
  floor_only(sys);
  const Quat q(Eigen::AngleAxisd(0.3, Vec3::UnitZ()));  // any heading, lying flat
  sys.store.add(0, Vec3(0.01, 0.02, 0.0015 + 2e-3), q);
  sys.prepare();
  while (sys.time < 0.6) sys.step();
  const Diagnostics d = sys.diagnostics();
  EXPECT_LT(d.mean_speed, 1e-8);
  EXPECT_LT(d.mean_omega, 1e-6);
  // Flat: the body z axis stays vertical, and it sits on its 3 mm thickness.
  const Vec3 up = sys.store.q[0] * Vec3::UnitZ();
  EXPECT_GT(std::abs(up.z()), 1.0 - 1e-9);
  const double sink = 0.0015 - sys.store.x[0].z();
  // Static overlap of the two arm contacts under the weight: m g / (2 k_n) = 2.6e-9 m.
  const double expected = 770.0 * 0.312e-6 * 9.81 / (2.0 * 4.5e5);
  EXPECT_NEAR(sink, expected, 0.05 * expected);
  EXPECT_EQ(d.wall_contacts, 2u);
  EXPECT_EQ(sys.narrow_stats.fallback, 0u);
}

// The normal force on `probe` (type 1) placed above the centre of a flat cross (type 0)
// with the overlap delta, from one force evaluation without gravity.
double force_on_probe(const ParticleType& probe, double probe_half_height, double delta,
                      const ParticleType& base, std::size_t* contacts) {
  System sys;
  sys.types.push_back(base);
  sys.types.push_back(probe);
  sys.particle_particle = table1_material(0.46);
  sys.particle_wall = table1_material(0.62);
  sys.params.dt = 2.5e-6;
  sys.params.gravity = Vec3::Zero();
  sys.params.allow_large_dt = true;  // one force evaluation: the time step plays no part
  sys.store.add(0, Vec3::Zero(), Quat::Identity());
  sys.store.add(1, Vec3(0.0, 0.0, 0.0015 + probe_half_height - delta), Quat::Identity());
  sys.prepare();
  if (contacts) *contacts = sys.contacts.active_pair_count();
  return sys.store.f[sys.store.index_of_id[1]].z();
}

TEST(Cross, SharedCentrePushesOnce) {
  const ParticleType cross = make_cross_type("cross", 0.027, 0.002, 0.003, 770.0);
  // The same single box (one arm alone) as the reference.
  const ParticleType arm = make_composite_type("arm", {cross.pieces[0]}, 770.0);
  const double delta = 2e-6;
  std::size_t n_cross = 0, n_arm = 0;

  const ParticleType sphere = make_sphere_type("sphere", 0.5e-3, 2500.0);
  const double f_cross = force_on_probe(sphere, 0.5e-3, delta, cross, &n_cross);
  const double f_arm = force_on_probe(sphere, 0.5e-3, delta, arm, &n_arm);
  // The two arm contacts at the centre are one contact, carried half by each (the
  // continuous merge of system.cpp): both touch, the force is that of one.
  EXPECT_EQ(n_cross, 2u);
  EXPECT_EQ(n_arm, 1u);
  EXPECT_NEAR(f_cross, f_arm, 1e-9 * f_arm);
  EXPECT_NEAR(f_arm, 4.5e5 * delta, 1e-6 * 4.5e5 * delta);  // k_n delta, nothing moves

  // A small box (1.6 x 1.6 x 1 mm) resting face down on the 2 x 2 mm centre square.
  Piece small = box_piece(Vec3(0.8e-3, 0.8e-3, 0.5e-3), 0.05e-3);
  const ParticleType box = make_composite_type("box", {small}, 2500.0);
  const double fb_cross = force_on_probe(box, 0.5e-3, delta, cross, &n_cross);
  const double fb_arm = force_on_probe(box, 0.5e-3, delta, arm, &n_arm);
  // A flat contact is a patch, and the second arm's broad faces leave out the centre
  // square the first arm's faces hold (FaceSplit): the box touches the first arm only.
  EXPECT_EQ(n_cross, 1u);
  EXPECT_NEAR(fb_cross, fb_arm, 1e-9 * fb_arm);
  EXPECT_NEAR(fb_arm, 4.5e5 * delta, 1e-6 * 4.5e5 * delta);
}

TEST(Cross, CrossLyingOnACrossInRegisterIsTwoBedsOfItsArms) {
  // One cross flat on another with the same heading, sunk by delta. The first arms lie
  // on each other: a bed of k_n delta (its mean overlap). The second arms' broad faces
  // leave the centre square to the first arms (FaceSplit), so theirs is the bed of the
  // two strips, with the whole face's stiffness per area: k_n delta 25.0 / 26.8 (core
  // faces 26.8 x 1.8 mm, centre 1.8 mm). The crossing arm pairs meet only on the
  // centre square's edges and carry nothing. The union's bed, the centre once.
  const ParticleType cross = make_cross_type("cross", 0.027, 0.002, 0.003, 770.0);
  const double delta = 2e-6;
  std::size_t n = 0;
  const double f = force_on_probe(cross, 0.0015, delta, cross, &n);
  EXPECT_NEAR(f, 4.5e5 * delta * (1.0 + 25.0 / 26.8), 1e-6 * 4.5e5 * delta);
}

TEST(Cross, TwoArmsAwayFromTheCentreAreTwoContacts) {
  // A bar laid across the two arms of a flat cross, away from the centre, touches
  // twice: the merge must not eat genuine contacts.
  const ParticleType cross = make_cross_type("cross", 0.027, 0.002, 0.003, 770.0);
  Piece bar = box_piece(Vec3(0.012, 0.001, 0.0005), 0.05e-3);
  ParticleType probe = make_composite_type("bar", {bar}, 2500.0);
  System sys;
  sys.types = {cross, probe};
  sys.particle_particle = table1_material(0.46);
  sys.particle_wall = table1_material(0.62);
  sys.params.dt = 2.5e-6;
  sys.params.gravity = Vec3::Zero();
  sys.params.allow_large_dt = true;
  sys.store.add(0, Vec3::Zero(), Quat::Identity());
  // Bar centre over the diagonal at (6, 6) mm, turned -45 degrees: it crosses arm x at
  // (12, 0) and arm y at (0, 12).
  sys.store.add(1, Vec3(0.006, 0.006, 0.0015 + 0.0005 - 1e-6),
                Quat(Eigen::AngleAxisd(-0.25 * 3.141592653589793, Vec3::UnitZ())));
  sys.prepare();
  EXPECT_EQ(sys.contacts.active_pair_count(), 2u);
}

}  // namespace
}  // namespace tangle

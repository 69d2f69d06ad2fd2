// The paper's point contact (ContactModel::Point, DESIGN.md decision 4) beside the default
// overlap patch: what the switch changes, what it keeps, and the defect that made the patch
// the default.
#include <gtest/gtest.h>
#include <omp.h>

#include "contacts/narrow_phase.hpp"
#include "solver/scenes.hpp"
#include "support/floor.hpp"
#include "support/probe_system.hpp"

namespace tangle {
namespace {

// Two arms (27 x 2 x 3 mm, the cross's crust) face on face, B sunk into A's crust by
// about delta and tilted by `tilt` about its long axis.
struct ArmPair {
  Piece a, b;
  Pose xa, xb;
};
ArmPair arm_pair(double delta, double tilt) {
  const ParticleType cross = make_cross_type("cross", 0.027, 0.002, 0.003, 770.0);
  ArmPair p{cross.pieces[0], cross.pieces[0], Pose{}, Pose{}};
  const Mat3 turn = Eigen::AngleAxisd(0.4, Vec3::UnitZ()).toRotationMatrix() *
                    Eigen::AngleAxisd(tilt, Vec3::UnitX()).toRotationMatrix();
  p.xa = Pose{Vec3::Zero(), Mat3::Identity()};
  p.xb = Pose{Vec3(1e-3, 0.5e-3, 0.003 - delta), turn};
  return p;
}

TEST(PointModel, BoxFacesKeepGjksPointContact) {
  // Point: the crust rule of decision 4 from the exact core distance (GJK cold here):
  // overlap r_a + r_b - d, normal along the closest points, no patch moments. Patch: the
  // same pair is a bed, its overlap the mean over the faces' overlap, not the deepest.
  for (double tilt : {0.0, 2e-4, 0.05}) {
    const ArmPair p = arm_pair(4e-6, tilt);
    NarrowStats st;
    std::int8_t axis = -1;
    std::uint32_t simplex = 0;
    const CrustContact point = piece_contact(p.a, p.xa, p.b, p.xb, axis, simplex, st, false);
    axis = -1;
    simplex = 0;
    const CrustContact patch = piece_contact(p.a, p.xa, p.b, p.xb, axis, simplex, st, true);
    const GjkResult g = gjk_distance(p.a.shape, p.xa, p.b.shape, p.xb);
    ASSERT_FALSE(g.intersecting);
    const double reach = p.a.shape.crust + p.b.shape.crust;
    ASSERT_EQ(point.status, ContactStatus::Contact) << tilt;
    EXPECT_FALSE(point.patch);
    EXPECT_EQ(point.face_a, -1);
    EXPECT_EQ(point.moments.trace(), 0.0);
    EXPECT_NEAR(point.delta, reach - g.distance, 1e-12) << tilt;
    EXPECT_GT(point.normal.dot(g.normal), 1.0 - 1e-12) << tilt;
    ASSERT_EQ(patch.status, ContactStatus::Contact) << tilt;
    EXPECT_TRUE(patch.patch);
    EXPECT_GT(patch.moments.trace(), 0.0);
    // Faces tilted within the bed's band (1e-3 rad): the bed's mean overlap lies below the
    // deepest corner's, by about the tilt times half the 2 mm width (2e-7 m at 2e-4 rad).
    // At 0.05 rad the patch is the line bed of the deepest edge, whose overlap is that
    // edge's.
    if (tilt > 0.0 && tilt < 1e-3) EXPECT_LT(patch.delta, point.delta - 0.5e-7) << tilt;
    if (tilt > 1e-3) EXPECT_NEAR(patch.delta, point.delta, 1e-6) << tilt;
  }
}

// A flat cross (type 0) at the origin and `probe` (type 1) pressed onto its centre by
// delta, without gravity: the vertical force on the probe after one force evaluation.
double force_on_probe(const ParticleType& base, const ParticleType& probe, double probe_half_height,
                      double delta, ContactModel model, std::size_t* contacts) {
  const System sys = test::probe_system(base, probe, Vec3(0.0, 0.0, 0.0015 + probe_half_height - delta),
                                        Quat::Identity(), model);
  *contacts = sys.contacts.active_pair_count();
  return sys.store.f[sys.store.index_of_id[1]].z();
}

TEST(PointModel, SharedCentrePushesOnce) {
  // The merge of duplicates (system.cpp) holds without patches: a sphere or a box on the
  // centre square touches both arms, and the two contacts are one, carried half by each.
  const ParticleType cross = make_cross_type("cross", 0.027, 0.002, 0.003, 770.0);
  const ParticleType arm = make_composite_type("arm", {cross.pieces[0]}, 770.0);
  const double delta = 2e-6, kn_delta = 4.5e5 * delta;
  const ParticleType sphere = make_sphere_type("sphere", 0.5e-3, 2500.0);
  const ParticleType box =
      make_composite_type("box", {box_piece(Vec3(0.8e-3, 0.8e-3, 0.5e-3), 0.05e-3)}, 2500.0);
  for (const auto& [probe, half] : {std::pair{&sphere, 0.5e-3}, std::pair{&box, 0.5e-3}}) {
    std::size_t n_cross = 0, n_arm = 0;
    const double f_cross = force_on_probe(cross, *probe, half, delta, ContactModel::Point, &n_cross);
    const double f_arm = force_on_probe(arm, *probe, half, delta, ContactModel::Point, &n_arm);
    EXPECT_EQ(n_cross, 2u) << probe->name;  // no FaceSplit band without a patch
    EXPECT_EQ(n_arm, 1u) << probe->name;
    EXPECT_NEAR(f_cross, f_arm, 1e-9 * f_arm) << probe->name;
    EXPECT_NEAR(f_arm, kn_delta, 1e-6 * kn_delta) << probe->name;
  }
}

TEST(PointModel, CrossOnACrossIsFourContacts) {
  // A cross lying flat on a cross (in register, or turned by 0.3 rad), sunk by delta:
  // with points each of the four arm pairs is a contact of its own, k_n delta each; the
  // patch makes the faces in one plane one bed, k_n delta in all
  // (Cross.CrossLyingOnACrossInRegisterIsOneBed).
  const ParticleType cross = make_cross_type("cross", 0.027, 0.002, 0.003, 770.0);
  const double delta = 2e-6, kn_delta = 4.5e5 * delta;
  for (double turn : {0.0, 0.3}) {
    const Quat q(Eigen::AngleAxisd(turn, Vec3::UnitZ()));
    const Vec3 at(0.0, 0.0, 0.003 - delta);
    const System point = test::probe_system(cross, cross, at, q, ContactModel::Point);
    const System patch = test::probe_system(cross, cross, at, q, ContactModel::Patch);
    EXPECT_EQ(point.contacts.active_pair_count(), 4u) << turn;
    EXPECT_NEAR(point.store.f[point.store.index_of_id[1]].z(), 4.0 * kn_delta, 1e-6 * kn_delta) << turn;
    EXPECT_NEAR(patch.store.f[patch.store.index_of_id[1]].z(), kn_delta, 1e-6 * kn_delta) << turn;
  }
}

// The largest mean speed over [t0, t1] of a cross dropped from 1.5 cm onto the floor,
// tilted by 0.05 rad, with the given contact model.
double speed_after_drop(ContactModel model, double t0, double t1) {
  omp_set_num_threads(1);
  System sys;
  use_paper_crosses(sys);
  test::floor_only(sys);
  sys.params.contact_model = model;
  const Quat q = Quat(Eigen::AngleAxisd(0.3, Vec3::UnitZ())) *
                 Quat(Eigen::AngleAxisd(0.05, Vec3(1.0, 1.0, 0.0).normalized()));
  sys.store.add(0, Vec3(0.01, 0.02, 0.016), q);
  sys.prepare();
  while (sys.time < t0) sys.step();
  double fastest = 0.0;
  while (sys.time < t1) {
    sys.step();
    fastest = std::max(fastest, sys.diagnostics().mean_speed);
  }
  return fastest;
}

TEST(PointModel, CrossOnTheFloorRocksWhereThePatchRests) {
  // The point law's defect on flat faces: each arm touches the floor at its deepest
  // corner only, so the cross stands on two corners, tips over the line between them
  // until two others are deepest, and keeps rocking (measured: a limit cycle of period
  // 0.75 s, mean speed up to 9.6e-6 m/s and 8e-3 rad/s from 2 s to 6 s at least). The
  // patch's bed over each face rests it within 0.2 s at ~4e-14 m/s. Between 1 and 1.5 s:
  EXPECT_GT(speed_after_drop(ContactModel::Point, 1.0, 1.5), 1e-7);
  EXPECT_LT(speed_after_drop(ContactModel::Patch, 1.0, 1.5), 1e-8);
}

}  // namespace
}  // namespace tangle

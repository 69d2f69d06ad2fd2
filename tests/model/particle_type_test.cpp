// Mass properties of particle types: closed forms for single pieces, exact
// inclusion-exclusion for the cross (Section III B: 0.312 cm^3), and the grid
// integration against them.
#include <gtest/gtest.h>

#include <numbers>

#include "model/particle_type.hpp"

namespace tangle {
namespace {

constexpr double kPi = std::numbers::pi;

TEST(ParticleType, SphereClosedForm) {
  const ParticleType t = make_sphere_type("s", 1e-3, 2500.0);
  EXPECT_NEAR(t.mass, 2500.0 * 4.0 / 3.0 * kPi * 1e-9, 1e-20);
  EXPECT_DOUBLE_EQ(t.inertia[0], 0.4 * t.mass * 1e-6);
  EXPECT_TRUE(t.isotropic);
  EXPECT_TRUE(t.single_sphere);
  EXPECT_DOUBLE_EQ(t.bounding_radius, 1e-3);
  EXPECT_EQ(t.rotation_arm, 0.0);
}

TEST(ParticleType, CrossOfThePaper) {
  // Two 27 x 2 x 3 mm boxes glued at their centres, density 770 kg/m^3.
  const ParticleType t = make_cross_type("cross", 0.027, 0.002, 0.003, 770.0);
  EXPECT_TRUE(t.exact_mass);
  EXPECT_NEAR(t.volume, 0.312e-6, 1e-18);  // 2 x 27 x 2 x 3 - 2 x 2 x 3 mm^3
  EXPECT_NEAR(t.mass, 770.0 * 0.312e-6, 1e-15);
  // Inertia by hand: arm A (along x) + arm B (along y) - the shared 2 x 2 x 3 centre.
  const double rho = 770.0;
  auto box = [&](double a, double b, double c) {
    const double m = rho * a * b * c;
    return Vec3(m * (b * b + c * c) / 12, m * (a * a + c * c) / 12, m * (a * a + b * b) / 12);
  };
  const Vec3 expected = box(0.027, 0.002, 0.003) + box(0.002, 0.027, 0.003) - box(0.002, 0.002, 0.003);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(t.inertia[i], expected[i], 1e-12 * expected[i]);
  EXPECT_NEAR(t.inertia[0], t.inertia[1], 1e-15 * t.inertia[0]);  // square symmetry
  EXPECT_FALSE(t.isotropic);
  // Bounding radius: the far corner of an arm, |(13.5, 1, 1.5)| mm.
  EXPECT_NEAR(t.bounding_radius, std::sqrt(13.5 * 13.5 + 1.0 + 2.25) * 1e-3, 1e-12);
  EXPECT_NEAR(t.pieces[0].shape.crust, 1e-4, 1e-15);  // default: 5 % of the 2 mm arm width
  EXPECT_EQ(t.pieces.size(), 2u);
}

TEST(ParticleType, CrossSecondArmLeavesTheCentreSquareToTheFirst) {
  // The broad faces of the two arms are coplanar and share the 2 x 2 mm centre: the
  // second arm's broad faces count as the two strips beside it (FaceSplit), in core
  // coordinates (the first arm's core is 0.9 mm wide with the 0.1 mm crust).
  const ParticleType t = make_cross_type("cross", 0.027, 0.002, 0.003, 770.0);
  EXPECT_FALSE(t.pieces[0].has_face_split);
  for (const FaceSplit& f : t.pieces[0].face_split) EXPECT_EQ(f.along, -1);
  const Piece& b = t.pieces[1];
  ASSERT_TRUE(b.has_face_split);
  for (int face = 0; face < 6; ++face) {
    const FaceSplit& f = b.face_split[face];
    if (face / 2 != 2) {  // ends and long sides: whole
      EXPECT_EQ(f.along, -1) << face;
      continue;
    }
    EXPECT_EQ(f.along, 0) << face;  // along the second arm's own length
    EXPECT_NEAR(f.lo, -0.9e-3, 1e-15) << face;
    EXPECT_NEAR(f.hi, 0.9e-3, 1e-15) << face;
  }
  // A thicker first arm: the faces are no longer coplanar, nothing is split.
  Piece a = box_piece(Vec3(13.5e-3, 1e-3, 2e-3), 1e-4);
  Piece c = box_piece(Vec3(13.5e-3, 1e-3, 1.5e-3), 1e-4);
  c.rotation = Eigen::AngleAxisd(0.5 * kPi, Vec3::UnitZ()).toRotationMatrix().array().round().matrix();
  const ParticleType u = make_composite_type("uneven", {a, c}, 770.0);
  EXPECT_FALSE(u.pieces[1].has_face_split);
}

TEST(ParticleType, CrossBroadFacesShareAPlane) {
  // Piece::face_plane: the two arms' broad faces (core faces 4 and 5, -z and +z) lie in
  // one plane each and share its id (the lowest piece * 6 + face); every other face has
  // its own. A thicker first arm: its broad faces leave the second arm's planes.
  const ParticleType t = make_cross_type("cross", 0.027, 0.002, 0.003, 770.0);
  for (int f = 0; f < 6; ++f) EXPECT_EQ(t.pieces[0].face_plane[f], f);
  for (int f = 0; f < 4; ++f) EXPECT_EQ(t.pieces[1].face_plane[f], 6 + f) << f;
  EXPECT_EQ(t.pieces[1].face_plane[4], 4);
  EXPECT_EQ(t.pieces[1].face_plane[5], 5);
  Piece a = box_piece(Vec3(13.5e-3, 1e-3, 2e-3), 1e-4);
  Piece c = box_piece(Vec3(13.5e-3, 1e-3, 1.5e-3), 1e-4);
  c.rotation = Eigen::AngleAxisd(0.5 * kPi, Vec3::UnitZ()).toRotationMatrix().array().round().matrix();
  const ParticleType u = make_composite_type("uneven", {a, c}, 770.0);
  for (int f = 0; f < 6; ++f) EXPECT_EQ(u.pieces[1].face_plane[f], 6 + f) << f;
  // A sphere has no faces.
  const ParticleType s = make_sphere_type("sphere", 1e-3, 2500.0);
  for (int f = 0; f < 6; ++f) EXPECT_EQ(s.pieces[0].face_plane[f], -1);
}

TEST(ParticleType, OffCentreCompositeMovesToPrincipalFrame) {
  // A sphere and a box side by side, the box turned: no closed form, the grid.
  Piece s = sphere_piece(1e-3);
  s.position = Vec3(2e-3, 0, 0);
  Piece b = box_piece(Vec3(1e-3, 0.5e-3, 0.25e-3), 1e-5);
  b.rotation = Eigen::AngleAxisd(0.3, Vec3(1, 1, 0).normalized()).toRotationMatrix();
  const ParticleType t = make_composite_type("pair", {s, b}, 1000.0);
  EXPECT_FALSE(t.exact_mass);
  const double v_expected = 4.0 / 3.0 * kPi * 1e-9 + 8.0 * 1e-3 * 0.5e-3 * 0.25e-3;
  EXPECT_NEAR(t.volume, v_expected, 1e-3 * v_expected);  // only the small overlap is on the grid
  // The pieces' centroid is now the origin: the mass-weighted piece positions cancel.
  const double ms = 4.0 / 3.0 * kPi * 1e-9, mb = 8.0 * 1e-3 * 0.5e-3 * 0.25e-3;
  const Vec3 c = ms * t.pieces[0].position + mb * t.pieces[1].position;
  EXPECT_LT(c.norm() / (ms + mb), 5e-6);
  EXPECT_LE(t.inertia[0], t.inertia[1]);
  EXPECT_LE(t.inertia[1], t.inertia[2]);
}

TEST(ParticleType, GridAgreesWithInclusionExclusionOnTheCross) {
  // The same cross, with one arm turned by a hair so the exact path is not taken.
  const ParticleType exact = make_cross_type("cross", 0.027, 0.002, 0.003, 770.0);
  std::vector<Piece> pieces = exact.pieces;
  pieces[1].rotation = pieces[1].rotation * Eigen::AngleAxisd(1e-9, Vec3::UnitZ()).toRotationMatrix();
  const ParticleType grid = make_composite_type("cross_grid", pieces, 770.0);
  EXPECT_FALSE(grid.exact_mass);
  EXPECT_NEAR(grid.volume, exact.volume, 1e-3 * exact.volume);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(grid.inertia[i], exact.inertia[i], 1e-3 * exact.inertia[i]);
}

TEST(ParticleType, CylinderClosedForm) {
  const ParticleType t = make_composite_type("coin", {cylinder_piece(0.0135, 0.0015, 1e-4)}, 770.0);
  const double v = kPi * 0.0135 * 0.0135 * 0.003;
  EXPECT_NEAR(t.volume, v, 1e-12 * v);
  const double m = 770.0 * v;
  const Vec3 i(m * (3 * 0.0135 * 0.0135 + 0.003 * 0.003) / 12, m * (3 * 0.0135 * 0.0135 + 0.003 * 0.003) / 12,
               m * 0.0135 * 0.0135 / 2);
  EXPECT_NEAR(t.inertia.maxCoeff(), i.z(), 1e-12 * i.z());
  EXPECT_NEAR(t.inertia.minCoeff(), i.x(), 1e-12 * i.x());
}

}  // namespace
}  // namespace tangle

// The flat-contact patch (src/contacts/contact_patch.hpp): where it puts the point,
// that the point and the overlap move continuously through flat, that a tilted corner
// keeps the paper's point contact, and that the elastic part conserves energy.
#include <gtest/gtest.h>
#include <cstdio>
#include <omp.h>

#include "contacts/narrow_phase.hpp"
#include "solver/scenes.hpp"
#include "support/body_energy.hpp"
#include "support/contact_load.hpp"

namespace tangle {
namespace {

const Piece kArm = box_piece(Vec3(0.0135, 0.001, 0.0015), 1e-4);

Wall floor_wall() {
  Wall f;
  f.point = Vec3::Zero();
  f.normal = Vec3::UnitZ();
  return f;
}

// The arm lying on the floor with overlap `delta` at its centre, tilted by `tilt` about
// an axis at 30 degrees to its width.
CrustContact arm_on_floor(double delta, double tilt) {
  const Mat3 r = Eigen::AngleAxisd(tilt, Vec3(std::sin(0.5), std::cos(0.5), 0.0)).toRotationMatrix();
  const Pose x{Vec3(0.01, 0.02, 0.0015 - delta), r};
  NarrowStats st;
  const ConvexPiece plate = make_box(Vec3(0, 1, 1), 0.0);
  return wall_contact(kArm, x, floor_wall(), plate, Pose{}, st);
}

TEST(ContactPatch, FaceOnFloorIsPushedAtItsCentreWithItsOverlap) {
  const CrustContact c = arm_on_floor(2e-9, 0.0);
  ASSERT_EQ(c.status, ContactStatus::Contact);
  EXPECT_NEAR(c.point.x(), 0.01, 1e-12);
  EXPECT_NEAR(c.point.y(), 0.02, 1e-12);
  EXPECT_NEAR(c.delta, 2e-9, 1e-15);
  // The bed's second moments: those of the 26.8 x 1.8 mm core face about its centre.
  EXPECT_NEAR(c.moments.xx, 0.0268 * 0.0268 / 12.0, 1e-12);
  EXPECT_NEAR(c.moments.yy, 0.0018 * 0.0018 / 12.0, 1e-12);
  EXPECT_NEAR(c.moments.zz, 0.0, 1e-18);
}

TEST(ContactPatch, PointAndOverlapAreContinuousThroughFlat) {
  // The deepest corner (the previous rule) jumps 27 mm as the tilt changes sign; the
  // patch point moves by a tilt step times L^2 / (3 delta) at most.
  const double delta = 1e-6, step = 1e-7;
  CrustContact prev = arm_on_floor(delta, -2e-4);
  double max_jump = 0.0, max_ddelta = 0.0;
  for (int i = 1; i <= 4000; ++i) {
    const CrustContact c = arm_on_floor(delta, -2e-4 + i * step);
    ASSERT_EQ(c.status, ContactStatus::Contact);
    max_jump = std::max(max_jump, (c.point - prev.point).norm());
    max_ddelta = std::max(max_ddelta, std::abs(c.delta - prev.delta));
    prev = c;
  }
  EXPECT_LT(max_jump, 0.0134 * 0.0134 / (3.0 * delta) * step * 1.5);
  EXPECT_LT(max_ddelta, 0.0134 * step * 1.5);
}

TEST(ContactPatch, BoxOnBoxFacesShareTheirOverlapCentre) {
  // A 6 x 6 mm plate flat on the arm, across it and off-centre: the point is the centre
  // of the 1.8 mm x 5.8 mm overlap of the cores, both ways round.
  const Piece plate = box_piece(Vec3(0.003, 0.003, 0.0005), 1e-4);
  const double delta = 3e-9;
  const Pose xa{Vec3(0.004, 0.0005, 0.0015 + 0.0005 - delta), Mat3::Identity()};
  const Pose xb{Vec3::Zero(), Mat3::Identity()};
  for (bool swap : {false, true}) {
    std::int8_t axis = -1;
    std::uint32_t simplex = 0;
    NarrowStats st;
    const CrustContact c = swap ? piece_contact(kArm, xb, plate, xa, axis, simplex, st)
                                : piece_contact(plate, xa, kArm, xb, axis, simplex, st);
    ASSERT_EQ(c.status, ContactStatus::Contact);
    EXPECT_NEAR(c.point.x(), 0.004, 1e-12);
    EXPECT_NEAR(c.point.y(), 0.0, 1e-12);  // the arm's core spans y in [-0.9, 0.9] mm
    EXPECT_NEAR(c.point.z(), 0.0015 - 0.5 * delta, 1e-12);
    EXPECT_NEAR(c.delta, delta, 1e-15);
  }
}

TEST(ContactPatch, TiltedCornerKeepsThePointContact) {
  // Beyond 2e-3 rad between the faces the overlap is GJK's deepest one (the paper's
  // rule), and the point sits within a few overlaps of the deepest corner.
  const double tilt = 0.05;
  const Mat3 r = Eigen::AngleAxisd(tilt, Vec3(1, 1, 0).normalized()).toRotationMatrix();
  const Vec3 h = kArm.shape.core_half_extents;
  const Vec3 corner = r * Vec3(h.x(), -h.y(), -h.z());
  const double delta = 1e-6;
  const Pose x{Vec3(0.0, 0.0, kArm.shape.crust - delta - corner.z()), r};
  NarrowStats st;
  const ConvexPiece plate = make_box(Vec3(0, 1, 1), 0.0);
  const CrustContact c = wall_contact(kArm, x, floor_wall(), plate, Pose{}, st);
  ASSERT_EQ(c.status, ContactStatus::Contact);
  EXPECT_NEAR(c.delta, delta, 1e-15);
  const Vec3 deepest = x.position + corner;
  EXPECT_LT((c.point - deepest).head<2>().norm(), 10.0 * delta / tilt);
}

// The arm balanced on a long bottom edge (its faces 0.5 rad from the floor, so no face
// bed), the edge sloped by `slope` along its length, the overlap `p_mid` at the edge's
// middle; rotated by `extra` about the horizontal axis across the edge.
struct EdgeOnFloor {
  Pose x;
  Vec3 mid;  // the edge's middle, world (at extra = 0)
  CrustContact c;
};
EdgeOnFloor arm_on_edge(double p_mid, double slope, double extra = 0.0) {
  auto rot = [](double about_y) {
    return Mat3((Eigen::AngleAxisd(about_y, Vec3::UnitY()) * Eigen::AngleAxisd(0.5, Vec3::UnitX()))
                    .toRotationMatrix());
  };
  // The lowest long edge is y = -hy, z = -hz of the core.
  const Vec3 h = kArm.shape.core_half_extents;
  const Vec3 mid0 = rot(slope) * Vec3(0.0, -h.y(), -h.z());
  EdgeOnFloor e;
  e.x = Pose{Vec3(0.01, 0.02, kArm.shape.crust - p_mid - mid0.z()), rot(slope + extra)};
  e.mid = e.x.position + mid0;
  NarrowStats st;
  const ConvexPiece plate = make_box(Vec3(0, 1, 1), 0.0);
  e.c = wall_contact(kArm, e.x, floor_wall(), plate, Pose{}, st);
  return e;
}

TEST(ContactPatch, EdgeOnFloorIsALineBedThroughLevel) {
  // Within 1e-3 rad of level an edge on a face is a bed of springs along it: the
  // overlap is the mean along the edge, the point the p-weighted centroid, which moves
  // continuously through level (the deepest point jumps 27 mm there).
  const double p = 1e-6, len = 2.0 * kArm.shape.core_half_extents.x();
  const EdgeOnFloor level = arm_on_edge(p, 0.0);
  ASSERT_EQ(level.c.status, ContactStatus::Contact);
  EXPECT_NEAR(level.c.delta, p, 1e-15);
  EXPECT_NEAR(level.c.point.x(), level.mid.x(), 1e-12);
  for (double slope : {-5e-5, 5e-5}) {
    // Fully in contact (slope L / 2 < p): mean = p_mid, centroid at slope L^2 / (12 p).
    const EdgeOnFloor e = arm_on_edge(p, slope);
    ASSERT_EQ(e.c.status, ContactStatus::Contact);
    EXPECT_NEAR(e.c.delta, p, 1e-12);
    const double sc = std::sin(slope) * len * len / (12.0 * p);  // along the edge
    EXPECT_NEAR(e.c.point.x(), e.mid.x() + sc * std::cos(slope), 1e-12);
  }
  double max_jump = 0.0;
  CrustContact prev = arm_on_edge(p, -4e-4).c;
  for (int i = 1; i <= 800; ++i) {
    const CrustContact c = arm_on_edge(p, -4e-4 + i * 1e-6).c;
    max_jump = std::max(max_jump, (c.point - prev.point).norm());
    prev = c;
  }
  // Partly in contact the centroid moves ~ (L / slope)' : bounded by 1 mm per 1e-6 rad.
  EXPECT_LT(max_jump, 1e-3);
}

TEST(ContactPatch, LineBedCarriesTheEdgesMoments) {
  // A line bed is a row of springs and dashpots along the edge: its moments are the
  // p-weighted second moment along the edge about its point (the patch torques of the
  // force loop, system.cpp: the rocking dashpots and the twisting spring). Before, a line
  // bed whose face was tilted beyond the alignment band (0.2 rad, as here) had none, and
  // a cross resting on a corner and on such an edge rocked about the line through the two
  // for 10 s and more (the dashpots of its two points lie on that line).
  const double p = 1e-6, len = 2.0 * kArm.shape.core_half_extents.x();
  const EdgeOnFloor level = arm_on_edge(p, 0.0);
  ASSERT_EQ(level.c.status, ContactStatus::Contact);
  const double j0 = len * len / 12.0;  // uniform p along the edge
  EXPECT_NEAR(level.c.moments.xx, j0, 1e-9 * j0);
  for (double m : {level.c.moments.xy, level.c.moments.xz, level.c.moments.yy,
                   level.c.moments.yz, level.c.moments.zz})
    EXPECT_NEAR(m, 0.0, 1e-9 * j0);
  for (double slope : {-5e-5, 5e-5}) {
    // p = p_mid + slope s along the edge (s in [-L/2, L/2]): the centroid at
    // c = slope L^2 / (12 p), the variance L^2 / 12 - c^2; the moments are taken in the
    // reference plane (as a face's), along the edge's projection (cos slope, 0, 0).
    const EdgeOnFloor e = arm_on_edge(p, slope);
    ASSERT_EQ(e.c.status, ContactStatus::Contact);
    const double c = std::sin(slope) * len * len / (12.0 * p);
    const double j = (j0 - c * c) * std::cos(slope) * std::cos(slope);
    EXPECT_NEAR(e.c.moments.xx, j, 1e-9 * j0);
    EXPECT_NEAR(e.c.moments.trace(), j, 1e-9 * j0);
    EXPECT_NEAR(e.c.moments.xz, 0.0, 1e-9 * j0);
  }
}

TEST(ContactPatch, LiftedLineBedKeepsItsWeight) {
  // The line bed's weight is a function of the tilts alone (its edge's slope and the
  // rises' fade): an edge over the reference face but out of reach (p+ = 0 all along it)
  // keeps it, with no overlap and no energy, so the energy k_n (wd U_bed + wl U_line +
  // wc U_point) stays continuous as the edge lifts off. Before, its weight dropped to 0
  // and the point rule took it: a bar rocking on a bar, undamped, gained 2.3e-9 J in one
  // step where the edge lifted off while the point rule's overlap (7e-7 m, at a corner
  // elsewhere) was 100 times the bed's.
  using patch_detail::PVert;
  const Vec3 o = Vec3::Zero(), eu = Vec3::UnitX(), ev = Vec3::UnitY(), e = Vec3::UnitZ();
  const double reach = 2e-4, slope = 1.5e-3;
  // An edge 27 mm long along u at v = 0, its low end 1 um out of reach, rising at `slope`;
  // the face's other edge at its low end rises steeply (the face tilted 0.05 rad).
  const PVert a{-0.0135, 0.0, reach + 1e-6}, b{0.0135, 0.0, reach + 1e-6 + 0.027 * slope};
  const PVert other{-0.0135, 0.002, reach + 1e-6 + 0.002 * 0.05};
  LineSums lifted;
  line_add(a, b, -0.02, 0.02, -0.01, 0.01, true, reach, lifted);
  ASSERT_GT(lifted.len, 0.0);
  ASSERT_EQ(lifted.ip, 0.0);
  const LinePart l = line_part(lifted, lifted.len, slope, a, b, other, o, eu, ev, e, reach, 1e-4, 1e-4);
  EXPECT_NEAR(l.w, bed_weight(slope), 1e-12);  // the fade is 1: the other edge rises 33 times more
  EXPECT_EQ(l.delta, 0.0);
  EXPECT_EQ(l.energy, 0.0);
  // Lowered by 2 um into reach: the same weight, and an overlap and energy from zero.
  const PVert a2{a.u, a.v, a.g - 2e-6}, b2{b.u, b.v, b.g - 2e-6}, o2{other.u, other.v, other.g - 2e-6};
  LineSums touching;
  line_add(a2, b2, -0.02, 0.02, -0.01, 0.01, true, reach, touching);
  const LinePart l2 = line_part(touching, touching.len, slope, a2, b2, o2, o, eu, ev, e, reach, 1e-4, 1e-4);
  EXPECT_EQ(l2.w, l.w);
  EXPECT_GT(l2.delta, 0.0);
  // p = 1 um - slope s on the edge's first 1 um / slope: int p^2 ds = (1 um)^3 / (3 slope),
  // over 2 l.
  const double expected = 1e-18 / (3.0 * slope) / (2.0 * 0.027);
  EXPECT_NEAR(l2.energy, expected, 1e-6 * expected);
}

// The line bed's energy per k_n, U = (1 / 2 l) int p+^2 ds along the lowest core edge
// (l its length), computed here from the edge's two ends (p is affine along it).
double line_energy(const EdgeOnFloor& e) {
  const Vec3 h = kArm.shape.core_half_extents;
  const double p0 = kArm.shape.crust - (e.x.position + e.x.rotation * Vec3(-h.x(), -h.y(), -h.z())).z();
  const double p1 = kArm.shape.crust - (e.x.position + e.x.rotation * Vec3(h.x(), -h.y(), -h.z())).z();
  double lo = p0, hi = p1, frac = 1.0;  // the part with p > 0, as a fraction of the edge
  if (lo > hi) std::swap(lo, hi);
  if (hi <= 0.0) return 0.0;
  if (lo < 0.0) {
    frac = hi / (hi - lo);
    lo = 0.0;
  }
  return frac * (lo * lo + lo * hi + hi * hi) / 6.0;  // (1 / 2l) * l frac (...) / 3
}

TEST(ContactPatch, LineBedForceDerivesFromItsEnergy) {
  // The line bed is conservative: its force k_n delta n at C is the gradient of
  // k_n U, U = (1 / 2 l) int p+^2 ds, so for a rotation theta about an axis a through
  // the centre x, dU / d theta = -delta ((C - x) x n) . a. Measured before the line
  // bed: the sliver centroid with the deepest overlap missed this by the lever of the
  // half edge (a bar leaning on an edge kept rocking at 1e-5 m/s). Full and partial
  // contact along the edge; tolerance 1e-6 relative (central difference, h = 1e-8 rad).
  const Vec3 a = Vec3::UnitY();
  for (double slope : {0.0, 2e-5, -6e-5, 3e-4, -8e-4}) {
    const double p = 1e-6, h = 1e-8;
    const EdgeOnFloor e = arm_on_edge(p, slope);
    ASSERT_EQ(e.c.status, ContactStatus::Contact);
    const double du = (line_energy(arm_on_edge(p, slope, h)) - line_energy(arm_on_edge(p, slope, -h))) / (2.0 * h);
    const double work = -e.c.delta * ((e.c.point - e.x.position).cross(e.c.normal)).dot(a);
    EXPECT_NEAR(du, work, 1e-6 * std::abs(work) + 1e-18) << "slope " << slope;
  }
}

// The overlap of the lowest core edge's deepest end (the point rule's delta).
double deepest_overlap(const EdgeOnFloor& e) {
  const Vec3 h = kArm.shape.core_half_extents;
  const double p0 = kArm.shape.crust - (e.x.position + e.x.rotation * Vec3(-h.x(), -h.y(), -h.z())).z();
  const double p1 = kArm.shape.crust - (e.x.position + e.x.rotation * Vec3(h.x(), -h.y(), -h.z())).z();
  return std::max(p0, p1);
}

TEST(ContactPatch, LineBedBlendIntoThePointRuleDerivesFromItsEnergy) {
  // Between slopes of 1e-3 and 2e-3 rad an edge's line bed gives way to the point rule
  // by a weight w of the slope. The energy is then k_n (w U + (1 - w) delta_c^2 / 2),
  // delta_c the deepest end's overlap: each part pushes at its own point, and w's
  // gradient adds a torque (CrustContact::blend_torque). Measured without them: a cross
  // on two corners, an arm end's edge on the floor sweeping these slopes, rocked at
  // 1.3e-4 m/s with a steady amplitude. Here dE / d theta against the contact's torque
  // about the axis across the edge (as LineBedForceDerivesFromItsEnergy below the band),
  // the deepest end 1 um in. Tolerance 2 % (relative): the point rule pushes at the
  // centroid of p+, about 0.1 mm from the corner at these slopes, not at the corner
  // (measured 0.7-1.1 %, also at 2.5e-3 rad, past the band); the blend's torque is 4-31 %
  // of the total, so without it this fails.
  const Vec3 a = Vec3::UnitY();
  const double p_end = 1e-6, h = 1e-8, hx = kArm.shape.core_half_extents.x();
  for (double slope : {1.1e-3, 1.5e-3, -1.8e-3, 2.5e-3}) {
    const double p = p_end - hx * std::abs(std::sin(slope));
    auto blended_energy = [&](double extra) {
      const EdgeOnFloor e = arm_on_edge(p, slope, extra);
      const double w = bed_weight(std::abs(std::tan(slope + extra)));
      const double dc = deepest_overlap(e);
      return w * line_energy(e) + (1.0 - w) * 0.5 * dc * dc;
    };
    const EdgeOnFloor e = arm_on_edge(p, slope);
    ASSERT_EQ(e.c.status, ContactStatus::Contact);
    const double du = (blended_energy(h) - blended_energy(-h)) / (2.0 * h);
    const double work = -(e.c.delta * ((e.c.point - e.x.position).cross(e.c.normal)) + e.c.blend_torque).dot(a);
    EXPECT_NEAR(du, work, 2e-2 * std::abs(du)) << "slope " << slope;
    std::printf("slope %g: dE/dtheta %.6e, -torque %.6e (of it the blend %.6e), relative %.2e\n", slope, du, work, -e.c.blend_torque.dot(a), (work - du) / du);
  }
}

// The elastic force of a contact derives from a potential if it does no work around a
// closed loop of poses. The arm's deepest core corner is held p_end = 1 um inside the
// crust (of the floor, or of a 60 x 60 x 2 mm plate: the box-box patch), and its
// rotation R = R_x(t1) R_y(t2) R_x(roll0) runs around t1 = c1 + a1 cos s,
// t2 = c2 + a2 sin s. The work per unit k_n of delta n at C and the blend's torque,
// midpoint rule over 4000 steps, against the loop's gross work sum |dW|.
struct LoopWork {
  double net = 0.0, gross = 0.0;
};

using test::elastic_load_on_a;  // support/contact_load.hpp

// The work of load(pose) -> (force, torque about the body's centre) on a body moved once
// around pose(s), s from 0 to 2 pi, by the midpoint rule in n steps.
template <class PoseAt, class Load>
LoopWork work_around(PoseAt pose, Load load, int n) {
  LoopWork w;
  const double ds = 2.0 * 3.14159265358979323846 / n;
  for (int i = 0; i < n; ++i) {
    const Pose x0 = pose(i * ds), x1 = pose((i + 1) * ds), xm = pose((i + 0.5) * ds);
    Vec3 f, t;
    load(xm, f, t);
    const Eigen::AngleAxisd d(x1.rotation * x0.rotation.transpose());
    const double dw = f.dot(x1.position - x0.position) + t.dot(d.angle() * d.axis());
    w.net += dw;
    w.gross += std::abs(dw);
  }
  return w;
}

LoopWork loop_work(bool plate, double roll0, double c1, double a1, double c2, double a2) {
  const Vec3 h = kArm.shape.core_half_extents;
  const double p_end = 1e-6, r = kArm.shape.crust;
  const Piece slab = box_piece(Vec3(0.03, 0.03, 0.001), r);
  const Pose xs{Vec3(0.01, 0.02, -0.001), Mat3::Identity()};  // its surface at z = 0
  auto pose = [&](double s) {
    const Mat3 rot = (Eigen::AngleAxisd(c1 + a1 * std::cos(s), Vec3::UnitX()) *
                      Eigen::AngleAxisd(c2 + a2 * std::sin(s), Vec3::UnitY()) *
                      Eigen::AngleAxisd(roll0, Vec3::UnitX())).toRotationMatrix();
    double low = 1e300;
    for (int k = 0; k < 8; ++k) {
      const Vec3 c((k & 1) ? h.x() : -h.x(), (k & 2) ? h.y() : -h.y(), (k & 4) ? h.z() : -h.z());
      low = std::min(low, (rot * c).z());
    }
    return Pose{Vec3(0.01, 0.02, r - p_end - low), rot};
  };
  auto load = [&](const Pose& x, Vec3& f, Vec3& t) {
    NarrowStats st;
    CrustContact c;
    if (plate) {
      std::int8_t axis = -1;
      std::uint32_t simplex = 0;
      c = piece_contact(kArm, x, slab, xs, axis, simplex, st);
    } else {
      const ConvexPiece wall_plate = make_box(Vec3(0, 1, 1), 0.0);
      c = wall_contact(kArm, x, floor_wall(), wall_plate, Pose{}, st);
    }
    EXPECT_EQ(c.status, ContactStatus::Contact);
    elastic_load_on_a(c, x.position, f, t);
  };
  return work_around(pose, load, 4000);
}

TEST(ContactPatch, BlendedBedsDoNoWorkAroundALoop) {
  // Where the bed (faces within 1e-3 to 2e-3 rad) gives way to the line bed, and the
  // line bed (an edge sloped 1e-3 to 2e-3 rad) to the point rule, the contact blends them
  // by weights of the tilts; its elastic force must still derive from one energy.
  // Loops: the line band (the arm on a long edge, its faces 0.5 rad from the floor, the
  // edge's slope over 0.3e-3 to 2.7e-3 rad), the same through level (the deepest corner
  // switching ends), the bed band (a face over 0.3e-3 to 2.7e-3 rad, the long edge's
  // slope over -0.3e-3 to 0.9e-3), both bands at once (in these two the deepest edge
  // switches between the long and the short edge), both with the short edge deepest
  // throughout; on the floor and on a plate (the box-box patch).
  // Measured before, net over gross work, with session 11's blend (the floor's line bed
  // blended by energies but the point rule pushing at the centroid of p+; the bed's
  // weight, and every weight of the box-box patch, blending overlaps and points): 4.4 %,
  // 13 % and 63 % on the floor (line, bed, both bands), 13 % and 10 % on the plate (line,
  // bed band); then with all the energies blended but one deepest edge chosen by its
  // ends' depths: 0.25 % and 34 % (bed, both bands: the line bed's energy jumps where
  // that edge switches), 3e-8 with the short edge deepest throughout. Now (the line bed fading out where the deepest
  // corner points down, kLineRiseFull) at most 1.3e-6. Tolerance 1e-4 of the gross work:
  // the midpoint rule's error over the contact's kinks (where the p+ boundary crosses a
  // corner, where a band begins).
  struct Loop {
    const char* name;
    double roll0, c1, a1, c2, a2;
  };
  const Loop loops[] = {{"line band", 0.5, 0.0, 0.05, 1.5e-3, 1.2e-3},
                        {"line band through level", 0.5, 0.0, 0.05, 0.5e-3, 1.5e-3},
                        {"bed band", 0.0, 1.5e-3, 1.2e-3, 0.3e-3, 0.6e-3},
                        {"both bands", 0.0, 1.6e-3, 1.3e-3, 1.2e-3, 1.1e-3},
                        {"both bands, short edge deepest", 0.0, 1.5e-3, 0.4e-3, 1.0e-3, 0.5e-3}};
  for (bool plate : {false, true})
    for (const Loop& l : loops) {
      const LoopWork w = loop_work(plate, l.roll0, l.c1, l.a1, l.c2, l.a2);
      std::printf("%s, %s: net work %.3e, gross %.3e (per unit k_n, m^2), ratio %.2e\n",
                  plate ? "plate" : "floor", l.name, w.net, w.gross, w.net / w.gross);
      EXPECT_GT(w.gross, 0.0);
      EXPECT_LT(std::abs(w.net), 1e-4 * w.gross) << (plate ? "plate, " : "floor, ") << l.name;
    }
}

// The elastic work on a bar lying over a fixed bar (at the origin) around a loop of its
// poses: turned by `cross` about z, its bottom tilted by `tilt` toward the direction phi,
// phi going once around, its centre `shift` along x and as high as puts its lowest core
// corner `sink` into the reach of the fixed bar's top. By the midpoint rule in n steps.
LoopWork tilt_loop_work(double cross, double tilt, double sink, double shift, int n) {
  const Pose fixed{Vec3::Zero(), Mat3::Identity()};
  const Vec3 h = kArm.shape.core_half_extents;
  const double reach = 2.0 * kArm.shape.crust;
  auto pose = [&](double phi) {
    const Mat3 r = (Eigen::AngleAxisd(tilt, Vec3(std::cos(phi), std::sin(phi), 0.0)) *
                    Eigen::AngleAxisd(cross, Vec3::UnitZ())).toRotationMatrix();
    double low = 1e300;
    for (int k = 0; k < 8; ++k)
      low = std::min(low, (r * Vec3(k & 1 ? h.x() : -h.x(), k & 2 ? h.y() : -h.y(),
                                    k & 4 ? h.z() : -h.z())).z());
    return Pose{Vec3(shift, 0.0, h.z() + reach - sink - low), r};
  };
  auto load = [&](const Pose& x, Vec3& f, Vec3& t) {
    std::int8_t axis = -1;
    std::uint32_t simplex = 0;
    NarrowStats st;
    const CrustContact c = piece_contact(kArm, x, kArm, fixed, axis, simplex, st);
    f = t = Vec3::Zero();
    if (c.status == ContactStatus::Contact) elastic_load_on_a(c, x.position, f, t);
  };
  return work_around(pose, load, n);
}

TEST(ContactPatch, ReferenceSwitchDoesNoWorkAroundALoop) {
  // Where the bed does not take all, the box-box patch seen from A's face and seen from
  // B's differ (the line bed and the point rule of the other box's edges and corners), so
  // a reference switching sides at one pose made the elastic energy jump there. Now both
  // views are blended where their separating-axis gaps tie (box_box_patch). Loops: a bar
  // over a bar nearly parallel (turned 0.02 to 0.1 rad), shifted 0.5 to 6 mm along it,
  // tilted 1.2e-3 to 1.8e-3 rad (in the bed's band) toward a direction that turns once
  // around, so that the reference switches four times. Measured, net over gross work,
  // with one view at a time: 2.8e-3 to 5.5e-2 (the same at 4000 and 16000 steps); blended:
  // 1.0e-5 to 1.1e-4 at 16000 steps (7.3e-4 at most at 4000: the midpoint rule over the
  // blend's kinks). Tolerance 5e-4.
  struct Loop {
    double cross, tilt, sink, shift;
  };
  const Loop loops[] = {{0.05, 1.2e-3, 2e-6, 1e-3}, {0.05, 1.5e-3, 2e-6, 1e-3}, {0.1, 1.2e-3, 2e-6, 2e-3},
                        {0.02, 1.5e-3, 1e-6, 3e-3}, {0.05, 1.8e-3, 3e-6, 0.5e-3},
                        {0.1, 1.5e-3, 5e-6, 4e-3}, {0.03, 1.3e-3, 2e-6, 6e-3}};
  for (const Loop& l : loops) {
    const LoopWork w = tilt_loop_work(l.cross, l.tilt, l.sink, l.shift, 16000);
    std::printf("turned %.2f, tilted %.1e, shifted %.1e: net work %.3e, gross %.3e (per unit k_n, "
                "m^2), ratio %.2e\n", l.cross, l.tilt, l.shift, w.net, w.gross, w.net / w.gross);
    EXPECT_GT(w.gross, 0.0);
    EXPECT_LT(std::abs(w.net), 5e-4 * w.gross) << "turned " << l.cross << ", tilted " << l.tilt;
  }
}


// A bar lying across a fixed bar (at the origin) with its end over it: turned by `cross`
// about z, its bottom tilted by `tilt` about the horizontal axis at `tdir`, its +x end's
// middle at (ex, ey) seen from above, plus the in-plane offset `shift`, and as high as puts
// the lowest core corner of that end `sink` into the reach of the fixed bar's top.
// `roll`: turned first by that about its own long axis (an edge of its bottom lowest).
Pose bar_end_over_bar(double cross, double tilt, double tdir, double ex, double ey,
                      const Vec3& shift, double sink, double roll = 0.0) {
  const Vec3 h = kArm.shape.core_half_extents;
  const double reach = 2.0 * kArm.shape.crust;
  const Mat3 r = (Eigen::AngleAxisd(tilt, Vec3(std::cos(tdir), std::sin(tdir), 0.0)) *
                  Eigen::AngleAxisd(cross, Vec3::UnitZ()) * Eigen::AngleAxisd(roll, Vec3::UnitX()))
                     .toRotationMatrix();
  double low = 1e300;
  for (int k = 0; k < 4; ++k)
    low = std::min(low, (r * Vec3(h.x(), k & 1 ? h.y() : -h.y(), k & 2 ? h.z() : -h.z())).z());
  const Vec3 end = r * Vec3(h.x(), 0.0, 0.0);
  return Pose{Vec3(ex - end.x() + shift.x(), ey - end.y() + shift.y(),
                   h.z() + reach - sink - low + shift.z()), r};
}

TEST(ContactPatch, BedForceIsTheGradientOfItsEnergyAsTheFacesSlide) {
  // A face lying on a face is a bed of energy U = (k_n / 2A) int p+^2 dA over their
  // overlap (area A). Where the overlap ends at the other face's edge its area and its
  // gaps change as the faces slide and turn in their plane, so U has in-plane gradients:
  // the bed's tangential force (ref_edges_add). Checked: the elastic load on a bar lying
  // across a bar with its end over it, tilted within the bed (2e-4 to 8e-4 rad), against
  // central differences of U = bed_ipp / (2 bed_area) in the three translations and the
  // three rotations about its centre (steps 1e-8 m, 1e-6 rad), eight poses (either bar the
  // reference, the moving bar's end over the other's middle or over its end). Measured:
  // every component agrees to 4 or 5 digits; the normal force alone (before) gave in-plane
  // components of the wrong size or sign (-3.8e-10 for -2.4e-10, 0 for 1.5e-10, 5.7e-10 for
  // -3.9e-11 per unit k_n). Tolerance 1e-3 of each component plus 1e-8 of the load (the
  // differences' truncation).
  struct Case {
    double cross, tilt, tdir, ex, ey, sink;
  };
  const Case cases[] = {{0.5236, 2e-4, 0.0, 0.0, 0.0, 2e-6},       {0.5236, 2e-4, 0.7, 0.0, 0.4e-3, 2e-6},
                        {1.2, 4e-4, 2.0, 0.005, -0.3e-3, 3e-6},    {0.3, 8e-4, 2.5, -0.004, 0.6e-3, 4e-6},
                        {0.9, 5e-4, -1.0, 0.002, 0.9e-3, 2e-6},    {2.6, 3e-4, 0.4, 0.0138, 0.2e-3, 2e-6},
                        {0.7, 6e-4, -2.2, -0.0125, -0.5e-3, 3e-6}, {0.5236, 2e-4, 1.5708, 0.0, 0.0, 2e-6}};
  const Pose fixed{Vec3::Zero(), Mat3::Identity()};
  for (const Case& k : cases) {
    auto contact_at = [&](const Pose& x) {
      std::int8_t axis = -1;
      std::uint32_t simplex = 0;
      NarrowStats st;
      return piece_contact(kArm, x, kArm, fixed, axis, simplex, st);
    };
    const Pose x0 = bar_end_over_bar(k.cross, k.tilt, k.tdir, k.ex, k.ey, Vec3::Zero(), k.sink);
    const CrustContact c0 = contact_at(x0);
    ASSERT_EQ(c0.status, ContactStatus::Contact);
    ASSERT_EQ(c0.w_bed, 1.0);
    const test::LoadAndGradient lg = test::load_and_bed_gradient(contact_at, x0);
    const Vec3 &f = lg.f, &t = lg.t, &gf = lg.gf, &gt = lg.gt;
    const Vec3 f_normal = c0.delta * c0.normal;  // the load without the tangential force
    const double scale = f.cwiseAbs().maxCoeff(), tscale = t.cwiseAbs().maxCoeff();
    std::printf("turned %.2f, tilted %.1e, reference %s: force %.4e %.4e %.4e, -grad U %.4e %.4e "
                "%.4e (normal force alone: in-plane %.4e %.4e); torque %.4e %.4e %.4e, -grad U %.4e "
                "%.4e %.4e (per unit k_n)\n", k.cross, k.tilt, c0.ref_b ? "fixed bar" : "moving bar",
                f.x(), f.y(), f.z(), gf.x(), gf.y(), gf.z(), f_normal.x(), f_normal.y(), t.x(), t.y(),
                t.z(), gt.x(), gt.y(), gt.z());
    for (int d = 0; d < 3; ++d) {
      EXPECT_NEAR(f[d], gf[d], 1e-3 * std::abs(gf[d]) + 1e-8 * scale) << "force " << d << ", turned " << k.cross;
      EXPECT_NEAR(t[d], gt[d], 1e-3 * std::abs(gt[d]) + 1e-8 * tscale) << "torque " << d << ", turned " << k.cross;
    }
  }
}


TEST(ContactPatch, LineBedForceIsTheGradientOfItsEnergyAsTheEdgeSlides) {
  // An edge lying on a face (a bar rolled 0.05 rad about its long axis, its lowest edge
  // level to 2e-4 rad) is a line bed of energy U = (k_n / 2l) int p+^2 ds over the part l
  // of the edge over the face. Where the face's outline cuts the edge, l and the p+^2 at
  // the cut change as the edge slides: the line bed's tangential force (line_end_add).
  // The load on the rolled bar lying across the fixed bar with its end over it, against
  // central differences of U (box_box_patch_view's energy, the fixed bar's face the
  // reference: the line weight 1, the bed's 0), five poses. Measured: every component
  // agrees to 4 digits or better; the normal force alone (before) gave in-plane components
  // of twice the size or none (-1.78e-10 for -8.9e-11, 0 for 7.5e-11, 3.8e-10 for 1.9e-10
  // per unit k_n). Tolerance 1e-3 of each component plus 1e-8 of the load.
  struct Case {
    double cross, tilt, tdir, ex, ey;
  };
  const Case cases[] = {{0.5236, 2e-4, 0.3, 0.0, 0.0},  {1.2, 1e-4, 2.0, 0.004, 0.5e-3},
                        {0.3, 3e-4, -1.0, -0.003, 0.0}, {2.6, 2e-4, 0.4, 0.0128, 0.0},
                        {0.9, 1e-4, 1.3, 0.006, 0.2e-3}};
  const Pose fixed{Vec3::Zero(), Mat3::Identity()};
  const Vec3 h = kArm.shape.core_half_extents;
  const double r = kArm.shape.crust;
  for (const Case& k : cases) {
    auto contact_at = [&](const Pose& x, bool patch) {
      std::int8_t axis = -1;
      std::uint32_t simplex = 0;
      NarrowStats st;
      return piece_contact(kArm, x, kArm, fixed, axis, simplex, st, patch);
    };
    auto energy = [&](const Pose& x) {
      CrustContact c = contact_at(x, false);
      EXPECT_EQ(c.status, ContactStatus::Contact);
      const Vec3 db = fixed.rotation.transpose() * c.normal;
      return box_box_patch_view(h, x, r, h, fixed, r, c, nullptr, nullptr, true, db,
                                patch_detail::largest_abs(db));
    };
    const Pose x0 = bar_end_over_bar(k.cross, k.tilt, k.tdir, k.ex, k.ey, Vec3::Zero(), 2e-6, 0.05);
    const CrustContact c0 = contact_at(x0, true);
    ASSERT_EQ(c0.status, ContactStatus::Contact);
    ASSERT_EQ(c0.ref_b, 1);
    ASSERT_EQ(c0.w_bed, 0.0);
    Vec3 f, t, gf, gt;
    elastic_load_on_a(c0, x0.position, f, t);
    test::energy_gradient(energy, x0, gf, gt);
    const Vec3 alone = c0.delta * c0.normal;
    std::printf("turned %.2f: force %.4e %.4e %.4e, -grad U %.4e %.4e %.4e (alone: in-plane %.4e %.4e); "
                "torque %.4e %.4e %.4e, -grad U %.4e %.4e %.4e (per unit k_n)\n", k.cross, f.x(), f.y(),
                f.z(), gf.x(), gf.y(), gf.z(), alone.x(), alone.y(), t.x(), t.y(), t.z(), gt.x(), gt.y(),
                gt.z());
    const double fs = f.cwiseAbs().maxCoeff(), ts = t.cwiseAbs().maxCoeff();
    for (int d = 0; d < 3; ++d) {
      EXPECT_NEAR(f[d], gf[d], 1e-3 * std::abs(gf[d]) + 1e-8 * fs) << "force " << d << ", turned " << k.cross;
      EXPECT_NEAR(t[d], gt[d], 1e-3 * std::abs(gt[d]) + 1e-8 * ts) << "torque " << d << ", turned " << k.cross;
    }
  }
}

TEST(ContactPatch, BedSlidingOverAnEndDoesNoWorkAroundALoop) {
  // The same bars: the moving bar's end slid to and fro over the fixed bar (or past its
  // end) by 0.3 mm while pressed from 1 to 3 um and back, around a loop; tilted within
  // the bed. Its overlap's area changes as it slides, so the bed's energy has in-plane
  // gradients. Measured with the normal force alone (printed as "before"): net over gross
  // work 2.4e-4 to 4.6e-2; with the tangential force at most 1e-9 (the midpoint rule over
  // 4000 steps, across the contact's opening). Tolerance 1e-6. (A corner just past the
  // other bar's corner, 0.3 mm beyond its end, is a point contact whose patch appears and
  // vanishes, 0.3 x 0.3 um, the force jumping as it does: there the loop's ratio fell only
  // as 1 / steps, 3.4e-5 at 4000 steps.)
  // The last two: the bar rolled 0.05 rad about its long axis, its lowest edge a line bed
  // (line_end_add). Measured before: 2.6e-3 and -8.0e-3; now -5.7e-12 and -3.4e-6, the
  // second (the edge's end 0.7 mm from the fixed bar's end, the cut passing its corner)
  // falling to -8.4e-7 and -5.3e-7 at 16000 and 64000 steps: a residual not traced, bounded
  // by 1e-5 there.
  struct Loop {
    double cross, tilt, tdir, ex, ey, slide_dir, roll;
  };
  const Loop loops[] = {{0.5236, 2e-4, 0.0, 0.0, 0.0, 0.5236, 0.0},   {1.2, 4e-4, 2.0, 0.004, 0.0, 1.2, 0.0},
                        {0.5236, 2e-4, 0.7, 0.002, 0.3e-3, 0.2, 0.0}, {2.6, 3e-4, 0.4, 0.0128, 0.2e-3, 0.0, 0.0},
                        {0.7, 6e-4, -2.2, -0.0125, -0.5e-3, 2.0, 0.0}, {0.5236, 2e-4, 0.3, 0.0, 0.0, 0.5236, 0.05},
                        {2.6, 2e-4, 0.4, 0.0128, 0.0, 0.0, 0.05}};
  const Pose fixed{Vec3::Zero(), Mat3::Identity()};
  for (const Loop& l : loops) {
    auto pose = [&](double s) {
      const double d = 0.3e-3 * std::cos(s);
      return bar_end_over_bar(l.cross, l.tilt, l.tdir, l.ex, l.ey,
                              Vec3(d * std::cos(l.slide_dir), d * std::sin(l.slide_dir), 0.0),
                              2e-6 + 1e-6 * std::sin(s), l.roll);
    };
    auto load = [&](bool tangential) {
      return [&, tangential](const Pose& x, Vec3& f, Vec3& t) {
        std::int8_t axis = -1;
        std::uint32_t simplex = 0;
        NarrowStats st;
        const CrustContact c = piece_contact(kArm, x, kArm, fixed, axis, simplex, st);
        f = t = Vec3::Zero();
        if (c.status != ContactStatus::Contact) return;
        elastic_load_on_a(c, x.position, f, t);
        if (!tangential) {
          f = c.delta * c.normal;
          t = (c.point - x.position).cross(f);
        }
      };
    };
    const LoopWork w = work_around(pose, load(true), 4000);
    const LoopWork w0 = work_around(pose, load(false), 4000);
    std::printf("turned %.2f, rolled %.2f, tilted %.1e, end at (%.4f, %.4f): net work %.3e, gross "
                "%.3e (per unit k_n, m^3), ratio %.2e; before %.2e\n", l.cross, l.roll, l.tilt, l.ex,
                l.ey, w.net, w.gross, w.net / w.gross, w0.net / w0.gross);
    EXPECT_GT(w.gross, 0.0);
    EXPECT_LT(std::abs(w.net), (l.roll > 0.0 ? 1e-5 : 1e-6) * w.gross) << "turned " << l.cross << ", tilted " << l.tilt;
  }
}


// Single arms (27 x 2 x 3 mm bars) on the floor with no damping and no friction.
System elastic_arms_on_the_floor() {
  System sys;
  use_paper_crosses(sys);
  sys.types[0] = make_composite_type("arm", {sys.types[0].pieces[0]}, 770.0);
  sys.particle_particle = sys.particle_wall = test::elastic_frictionless();
  sys.walls.push_back(floor_wall());
  return sys;
}

TEST(ContactPatch, ElasticBarRockingOnTheFloorConservesEnergy) {
  // Without damping or friction the flat contact's elastic force must derive from a
  // potential: measured, the deepest-corner point and the patch centre with the
  // deepest overlap both pumped ~1e-10 J (a speed of ~1 mm/s) into a bar laid on the
  // floor within 0.02 s. Here the energy stays within the elastic energy's swing
  // (k_n delta^2 / 2 ~ 1e-11 J).
  omp_set_num_threads(1);
  System sys = elastic_arms_on_the_floor();
  const Quat q = Quat(Eigen::AngleAxisd(1e-6, Vec3(1, 0.3, 0).normalized())) *
                 Quat(Eigen::AngleAxisd(0.4, Vec3::UnitZ()));
  sys.store.add(0, Vec3(0.02, 0.02, 0.0015 - 5.2e-9 + 1e-8), q);
  sys.prepare();
  const double worst = test::max_energy_rise(sys, 0.02);
  EXPECT_LT(worst, 3e-11);
}

TEST(ContactPatch, ElasticBarRockingInTheBedBandConservesEnergyEitherWayUp) {
  // The bar tilted by 1.5e-3 rad (the bed's band: bed and line bed blended by the face's
  // tilt, with the weight's torque) and let fall on the floor, the right way up and upside
  // down (turned by pi about its long axis: its +z face down, which winds the other way in
  // the plane's axes). Measured before the bed's energy took the size of its fan sum
  // (face_patch_finish): upside down, E - E0 rose by 2.7e-10, 2.0e-10 and 2.0e-10 J at dt,
  // dt / 2 and dt / 4 (the weight's torque pushing the wrong way); the right way up
  // 1.4e-11 J at dt and nothing at dt / 2. Now the same either way up. Bound 5e-11 J.
  omp_set_num_threads(1);
  for (bool upside_down : {false, true}) {
    System sys = elastic_arms_on_the_floor();
    const Quat q = Quat(Eigen::AngleAxisd(1.5e-3, Vec3(1, 0.3, 0).normalized())) *
                   (upside_down ? Quat(Eigen::AngleAxisd(M_PI, Vec3::UnitX())) : Quat::Identity());
    const Vec3 h(0.0135, 0.001, 0.0015);
    double low = 0.0;
    for (int k = 0; k < 8; ++k)
      low = std::max(low, -(q * Vec3((k & 1) ? h.x() : -h.x(), (k & 2) ? h.y() : -h.y(),
                                     (k & 4) ? h.z() : -h.z())).z());
    sys.store.add(0, Vec3(0.0, 0.0, low + 1e-8), q);
    sys.prepare();
    const double worst = test::max_energy_rise(sys, 0.02);
    std::printf("bar %s in the bed band: energy rise <= %.3e J\n", upside_down ? "upside down" : "upright", worst);
    EXPECT_LT(worst, 5e-11) << (upside_down ? "upside down" : "upright");
  }
}

TEST(ContactPatch, ElasticBarRockingOnABarConservesEnergy) {
  // The box-box patch's blends through the bands, in the force loop (system.cpp: the
  // blend's torque on the incident core, its opposite on the reference core): a bar laid
  // along another bar lying on the floor, tilted by 1.5e-3 rad about its long axis and
  // 1e-3 about its width, so it lands and rocks through both bands (the faces' tilt and
  // its edges' slopes within 1e-3 to 2e-3 rad). Without damping or friction its rocking
  // (the tilt's 8e-9 J) is not pumped: E - E0 (kinetic and gravitational) rises only by
  // work done on the bars. Measured over its first 0.01 s (the landing and the first
  // rocks): at most 1.1e-10 J (6.6e-12 J before the reference's two views were blended,
  // box_box_patch); with the pair's blend torque left out 1.3e-8 J (over 0.02 s
  // 2.8e-8 J; with the torque's sign flipped 7.4e-7 J). Bound 2e-10 J. Not longer: from
  // 0.013 s on both bars rock edge to edge at up to 9 rad/s and E - E0 wanders by up to
  // 5e-9 J by 0.05 s, most of it the contacts' elastic energy, which E leaves out. With it
  // added (probe etot.cpp, branch session13-probes) the total stays within -2.5e-10 to
  // +2.6e-9 J over 0.06 s, its largest steps where the bars' long edges lie in register
  // (this test lays them so; still open, docs/validation.md).
  omp_set_num_threads(1);
  System sys = elastic_arms_on_the_floor();
  sys.store.add(0, Vec3(0.02, 0.02, 0.0015 - 5.2e-9), Quat::Identity());
  const Quat q = Quat(Eigen::AngleAxisd(1.5e-3, Vec3::UnitX())) *
                 Quat(Eigen::AngleAxisd(1e-3, Vec3::UnitY()));
  // Its lowest point 0.1 um above the lower bar's top (z = 3 mm).
  const Vec3 h(0.0135, 0.001, 0.0015);
  double low = 1e300;
  for (int k = 0; k < 8; ++k)
    low = std::min(low, (q * Vec3((k & 1) ? h.x() : -h.x(), (k & 2) ? h.y() : -h.y(),
                                  (k & 4) ? h.z() : -h.z())).z());
  sys.store.add(0, Vec3(0.02, 0.02, 0.003 - low + 1e-7), q);
  sys.prepare();
  const double e0 = test::body_energy(sys);
  double worst = 0.0;
  std::size_t steps_touching = 0;
  while (sys.time < 0.01) {
    sys.step();
    worst = std::max(worst, test::body_energy(sys) - e0);
    steps_touching += sys.diagnostics().contacts > 0;
  }
  std::printf("bar on a bar: energy rise <= %.3e J, the bars touching in %zu of %llu steps\n",
              worst, steps_touching, static_cast<unsigned long long>(sys.step_count));
  EXPECT_GT(steps_touching, sys.step_count / 10);  // it hops: touching in about a quarter
  EXPECT_LT(worst, 2e-10);
}

}  // namespace
}  // namespace tangle

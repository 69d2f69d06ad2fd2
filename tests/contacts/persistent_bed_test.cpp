// Persistent beds (contact_patch.hpp, box_bed_patch): a piece pair whose contact was a bed
// that took all is taken up next step straight from the poses, without the distance. These
// tests hold it to the full narrow phase (the face test or GJK, then box_box_patch) on the
// same poses: the same patch (delta, point and moments to the bit, the reference face being
// the one the full path chose), the same elastic load up to the normals' angle (the full
// path's normal, from an edge-edge witness or GJK, may lie off the reference face's by up to
// the faces' tilt over the sine of the edges' angle, and the bed's force across the
// reference normal is taken back, set_bed_edges: the loads differ by delta (1 - cos angle)),
// and, where the bed no longer holds, the full path's result itself.
#include <gtest/gtest.h>

#include <random>

#include "contacts/narrow_phase.hpp"
#include "model/particle_type.hpp"
#include "support/contact_load.hpp"

namespace tangle {
namespace {

const ParticleType& cross() {
  static const ParticleType t = make_cross_type("cross", 0.027, 0.002, 0.003, 770.0);
  return t;
}

// Cross A over cross B (at the origin, lying flat): A turned by `turn` about z, its centre
// at (dx, dy) and its lower broad cores' faces `gap` above B's upper ones (the sharp faces
// 3 mm apart less the two crusts), then tilted by `tilt` rad about the horizontal axis at
// angle `tilt_dir`.
struct TwoCrosses {
  Vec3 xa = Vec3::Zero(), xb = Vec3::Zero();
  Mat3 ra = Mat3::Identity(), rb = Mat3::Identity();
};

TwoCrosses two_crosses(double dx, double dy, double turn, double gap, double tilt, double tilt_dir) {
  TwoCrosses s;
  const Vec3 axis(std::cos(tilt_dir), std::sin(tilt_dir), 0.0);
  s.ra = (Eigen::AngleAxisd(tilt, axis) * Eigen::AngleAxisd(turn, Vec3::UnitZ())).toRotationMatrix();
  s.xa = Vec3(dx, dy, 0.003 - 2.0 * cross().pieces[0].shape.crust + gap);
  return s;
}

struct PairResult {
  CrustContact c;
  std::int8_t axis;
  std::uint32_t simplex;
  NarrowStats st;
};

PairResult contact(const TwoCrosses& s, int ia, int ib, std::int8_t axis, std::uint32_t simplex) {
  const Piece& pa = cross().pieces[ia];
  const Piece& pb = cross().pieces[ib];
  PairResult r{CrustContact{}, axis, simplex, NarrowStats{}};
  r.c = piece_contact(pa, piece_pose(s.xa, s.ra, pa), pb, piece_pose(s.xb, s.rb, pb), r.axis, r.simplex,
                      r.st, true);
  return r;
}

// The elastic loads of the full path's contact f and the bed path's b (per unit k_n), on A:
// the same to delta (1 - cos angle), angle the normals' (and rounding).
void expect_same_load(const CrustContact& f, const CrustContact& b, const Vec3& xa) {
  Vec3 ff, tf, fb, tb;
  test::elastic_load_on_a(f, xa, ff, tf);
  test::elastic_load_on_a(b, xa, fb, tb);
  const double scale = ff.norm();
  const double angle = std::acos(std::min(1.0, f.normal.dot(b.normal)));
  const double bound = (0.5 * angle * angle * 1.01 + 1e-12) * scale;
  EXPECT_LE((ff - fb).norm(), bound);
  EXPECT_LE((tf - tb).norm(), bound * 0.03);  // lever arms within a cross (27 mm)
}

TEST(PersistentBed, SameBedAsTheFullNarrowPhase) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double reach = 2.0 * cross().pieces[0].shape.crust;
  int beds = 0, contacts = 0;
  double worst_normal = 0.0;
  for (int trial = 0; trial < 400; ++trial) {
    const double tilt = 9e-4 * u(rng);
    const TwoCrosses s = two_crosses(0.02 * (u(rng) - 0.5), 0.02 * (u(rng) - 0.5), 3.2 * u(rng),
                                     reach - 3e-6 * u(rng), tilt, 6.3 * u(rng));
    for (int ia = 0; ia < 2; ++ia)
      for (int ib = 0; ib < 2; ++ib) {
        const PairResult full = contact(s, ia, ib, -1, 0u);
        if (full.c.status != ContactStatus::Contact) continue;
        ++contacts;
        if (!is_bed_code(full.simplex)) continue;  // not a bed that takes all
        ++beds;
        const PairResult bed = contact(s, ia, ib, full.axis, full.simplex);
        ASSERT_EQ(bed.st.bed, 1u) << "trial " << trial;
        EXPECT_EQ(bed.st.face + bed.st.gjk, 0u);
        EXPECT_EQ(bed.simplex, full.simplex);  // still the same bed
        ASSERT_EQ(bed.c.status, ContactStatus::Contact);
        // The same reference face, so the same patch, bit for bit.
        EXPECT_EQ(bed.c.ref_b, full.c.ref_b);
        EXPECT_EQ(bed.c.face_a, full.c.face_a);
        EXPECT_EQ(bed.c.face_b, full.c.face_b);
        EXPECT_EQ(bed.c.delta, full.c.delta);
        EXPECT_EQ(bed.c.point, full.c.point);
        EXPECT_EQ(bed.c.moments.xx, full.c.moments.xx);
        EXPECT_EQ(bed.c.moments.yz, full.c.moments.yz);
        EXPECT_EQ(bed.c.bed_area, full.c.bed_area);
        EXPECT_EQ(bed.c.bed_ipp, full.c.bed_ipp);
        // The normal: the reference face's, exactly; the full path's lies within the bed's
        // band of it (0.1 rad: a bed takes all only there).
        const Mat3 rr = bed.c.ref_b ? s.rb : s.ra;
        const Vec3 face_n = (bed.c.ref_b ? 1.0 : -1.0) *
                            (rr * cross().pieces[bed.c.ref_b ? ib : ia].rotation).col(
                                (bed.c.ref_b ? bed.c.face_b : bed.c.face_a) >> 1) *
                            (((bed.c.ref_b ? bed.c.face_b : bed.c.face_a) & 1) ? 1.0 : -1.0);
        EXPECT_LE((bed.c.normal - face_n).norm(), 1e-15);
        const double angle = std::acos(std::min(1.0, bed.c.normal.dot(full.c.normal)));
        worst_normal = std::max(worst_normal, angle);
        EXPECT_LE(angle, 0.1);
        expect_same_load(full.c, bed.c, s.xa);
      }
  }
  std::printf("[persistent bed] %d contacts, %d beds that take all; the full path's normal within "
              "%.2e rad of the reference face's\n",
              contacts, beds, worst_normal);
  EXPECT_GT(beds, 200);
}

// Where the bed no longer holds, the pair goes through the full narrow phase as if fresh:
// tilted past 1e-3 rad (the bed no longer takes all), lifted out of reach, slid off.
TEST(PersistentBed, WhereTheBedEndsTheResultIsTheFullPathsFromScratch) {
  const double reach = 2.0 * cross().pieces[0].shape.crust;
  // A bed: A's arm 0 across B's arm 0 at 0.7 rad, pressed 1 um, tilted 5e-4 rad.
  const TwoCrosses bed_pose = two_crosses(0.001, -0.002, 0.7, reach - 1e-6, 5e-4, 0.3);
  const PairResult first = contact(bed_pose, 0, 0, -1, 0u);
  ASSERT_EQ(first.c.status, ContactStatus::Contact);
  ASSERT_TRUE(is_bed_code(first.simplex));
  const TwoCrosses next[] = {
      two_crosses(0.001, -0.002, 0.7, reach - 1e-6, 1.5e-3, 0.3),   // tilted past the bed
      two_crosses(0.001, -0.002, 0.7, reach + 2e-5, 5e-4, 0.3),     // lifted out of reach
      two_crosses(0.001, 0.02, 0.0, reach - 1e-6, 5e-4, 0.3),       // slid off B's arm 0
      two_crosses(0.001, -0.002, 0.7, 0.4 * reach, 5e-4, 0.3),      // pressed past half the reach
  };
  for (const TwoCrosses& s : next) {
    const PairResult cached = contact(s, 0, 0, first.axis, first.simplex);
    const PairResult fresh = contact(s, 0, 0, -1, 0u);
    EXPECT_EQ(cached.st.bed, 0u);
    EXPECT_EQ(cached.c.status, fresh.c.status);
    EXPECT_EQ(cached.c.delta, fresh.c.delta);
    EXPECT_EQ(cached.c.normal, fresh.c.normal);
    EXPECT_EQ(cached.c.point, fresh.c.point);
    EXPECT_EQ(cached.simplex, fresh.simplex);
    EXPECT_EQ(cached.axis, fresh.axis);
  }
}

// A cross sliding and turning over another for 3000 steps while its tilt goes through the
// bed's band and back (0 -> 1.6e-3 -> 0 rad) and it presses and eases: the cached path
// (its axis and simplex carried from step to step, as the force loop does) against the
// full narrow phase from scratch every step. The same contact decision in every step, the
// same elastic load (to the normal's tilt), and both the persistent beds and their ends
// exercised.
TEST(PersistentBed, MovingPairMatchesRecomputingEveryStep) {
  const double reach = 2.0 * cross().pieces[0].shape.crust;
  std::int8_t axis[2][2] = {{-1, -1}, {-1, -1}};
  std::uint32_t simplex[2][2] = {{0u, 0u}, {0u, 0u}};
  std::uint64_t beds = 0, ends = 0, touching = 0, other_view = 0;
  const int n = 3000;
  for (int step = 0; step < n; ++step) {
    const double t = static_cast<double>(step) / n;
    const double tilt = 1.6e-3 * std::sin(3.14159265358979 * t);
    const TwoCrosses s = two_crosses(-0.004 + 0.008 * t, 0.003 * std::sin(6.0 * t), 0.4 + 0.5 * t,
                                     reach - 2e-6 * (0.5 + 0.5 * std::cos(9.0 * t)), tilt, 1.0 + 2.0 * t);
    for (int ia = 0; ia < 2; ++ia)
      for (int ib = 0; ib < 2; ++ib) {
        const bool was_bed = is_bed_code(simplex[ia][ib]);
        const PairResult cached = contact(s, ia, ib, axis[ia][ib], simplex[ia][ib]);
        const PairResult fresh = contact(s, ia, ib, -1, 0u);
        axis[ia][ib] = cached.axis;
        simplex[ia][ib] = cached.simplex;
        beds += cached.st.bed;
        ends += was_bed && cached.st.bed == 0;
        ASSERT_EQ(cached.c.status, fresh.c.status) << "step " << step << " pair " << ia << ib;
        if (fresh.c.status != ContactStatus::Contact) continue;
        ++touching;
        if (cached.c.ref_b == fresh.c.ref_b && cached.c.face_a == fresh.c.face_a &&
            cached.c.face_b == fresh.c.face_b) {
          EXPECT_EQ(cached.c.delta, fresh.c.delta) << "step " << step;
          EXPECT_EQ(cached.c.point, fresh.c.point) << "step " << step;
          if (cached.st.bed) expect_same_load(fresh.c, cached.c, s.xa);
        } else {
          // The bed kept its reference where the full path took the other face: both views
          // take all there and agree to the faces' tilt (their overlaps are the same faces
          // projected along normals 1e-3 rad apart: the patch shifts by up to the gap times
          // the tilt, 0.5 um, over a pressure field sloped by the tilt).
          ++other_view;
          ASSERT_TRUE(cached.st.bed);
          EXPECT_NEAR(cached.c.delta, fresh.c.delta, 2e-3 * fresh.c.delta) << "step " << step;
          EXPECT_LE((cached.c.point - fresh.c.point).norm(), 2.0 * reach * std::abs(tilt) + 1e-9)
              << "step " << step;
        }
      }
  }
  std::printf("[persistent bed] %llu touching piece-pair steps: %llu persistent beds (%llu on the "
              "other face than the full path's), %llu ends\n",
              static_cast<unsigned long long>(touching), static_cast<unsigned long long>(beds),
              static_cast<unsigned long long>(other_view), static_cast<unsigned long long>(ends));
  EXPECT_GT(beds, touching / 4);
  EXPECT_GT(ends, 0u);
}

}  // namespace
}  // namespace tangle

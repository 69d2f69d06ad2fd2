// Glued crosses (Section III B): resting flat, and the shared centre of the two boxes
// pushing a neighbour once, not twice.
#include <gtest/gtest.h>
#include <omp.h>

#include "solver/scenes.hpp"
#include "support/floor.hpp"
#include "support/probe_system.hpp"

namespace tangle {
namespace {

using test::floor_only;
using test::probe_system;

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

// The normal force on `probe` placed above the centre of a flat cross with the overlap
// delta.
double force_on_probe(const ParticleType& probe, double probe_half_height, double delta,
                      const ParticleType& base, std::size_t* contacts) {
  const System sys =
      probe_system(base, probe, Vec3(0.0, 0.0, 0.0015 + probe_half_height - delta), Quat::Identity());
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

TEST(Cross, CrossLyingOnACrossInRegisterIsOneBed) {
  // One cross flat on another with the same heading, sunk by delta. Both crosses' broad
  // faces lie in one plane each, so their contacts are one bed (system.cpp, one bed
  // per plane): the first arms' bed and the second arms' strips (FaceSplit leaves the
  // centre square to the first arms) share the stiffness per area k_n / A, A the
  // union's overlap (the cross's area, the centre once); the crossing arm pairs meet
  // only on the centre square's edges, an empty patch, and carry nothing. The force is
  // k_n delta, as for one arm on one arm.
  const ParticleType cross = make_cross_type("cross", 0.027, 0.002, 0.003, 770.0);
  const double delta = 2e-6;
  std::size_t n = 0;
  const double f = force_on_probe(cross, 0.0015, delta, cross, &n);
  EXPECT_NEAR(f, 4.5e5 * delta, 1e-6 * 4.5e5 * delta);
}

TEST(Cross, TwoArmsAwayFromTheCentreAreTwoContacts) {
  // A bar laid across the two arms of a flat cross, away from the centre, touches
  // twice: the merge must not eat genuine contacts.
  const ParticleType cross = make_cross_type("cross", 0.027, 0.002, 0.003, 770.0);
  Piece bar = box_piece(Vec3(0.012, 0.001, 0.0005), 0.05e-3);
  ParticleType probe = make_composite_type("bar", {bar}, 2500.0);
  // Bar centre over the diagonal at (6, 6) mm, turned -45 degrees: it crosses arm x at
  // (12, 0) and arm y at (0, 12).
  const System sys =
      probe_system(cross, probe, Vec3(0.006, 0.006, 0.0015 + 0.0005 - 1e-6),
                   Quat(Eigen::AngleAxisd(-0.25 * 3.141592653589793, Vec3::UnitZ())));
  EXPECT_EQ(sys.contacts.active_pair_count(), 2u);
}

// The force and torque on `probe` (type 1, pose (y along the cross's second arm, the
// overlap delta, tilt about x)) above a flat cross (type 0), from one force evaluation
// without gravity or motion: the elastic part of the contact alone.
struct ProbeLoad {
  Vec3 f, t;  // force on the probe, torque about its centre
};
ProbeLoad load_on_probe(const ParticleType& probe, double probe_half_height, double y,
                        double delta, double tilt, const ParticleType& base) {
  const System sys = probe_system(base, probe, Vec3(0.0, y, 0.0015 + probe_half_height - delta),
                                  Quat(Eigen::AngleAxisd(tilt, Vec3::UnitX())));
  const std::size_t i = sys.store.index_of_id[1];
  return ProbeLoad{sys.store.f[i], sys.store.t[i]};
}

TEST(Cross, FaceSlidingOverTheSeamFeelsOneBed) {
  // A 1.6 x 1.6 mm box face pressed by delta onto the cross's top and slid along the
  // second arm, across the centre square the first arm holds (FaceSplit) and out the
  // other side. The top of the cross is one flat face: the elastic force must be
  // k_n delta wherever the box lies on it, or the force field is not conservative and
  // a body rocking on the seam gains energy (measured in a poured column: one contact
  // on a cross's centre did +5.5e-9 J in 0.05 s). Sampled every 5 um, finer (0.25 um)
  // within 25 um of the band's edges, where the first arm's edge lies buried under the
  // second arm's face.
  const ParticleType cross = make_cross_type("cross", 0.027, 0.002, 0.003, 770.0);
  Piece small = box_piece(Vec3(0.8e-3, 0.8e-3, 0.5e-3), 0.05e-3);
  const ParticleType box = make_composite_type("box", {small}, 2500.0);
  const double delta = 2e-6, kd = 4.5e5 * delta;
  std::vector<double> ys;
  for (double y = -3e-3; y <= 3e-3 + 1e-12; y += 5e-6) ys.push_back(y);
  for (double e : {-0.9e-3 - 0.8e-3, -0.9e-3 + 0.8e-3, 0.9e-3 - 0.8e-3, 0.9e-3 + 0.8e-3})
    for (double d = -25e-6; d <= 25e-6; d += 0.25e-6) ys.push_back(e + d);
  double worst = 0.0, worst_y = 0.0, worst_t = 0.0;
  for (double y : ys) {
    const ProbeLoad l = load_on_probe(box, 0.5e-3, y, delta, 0.0, cross);
    const double err = std::abs(l.f.z() / kd - 1.0);
    if (err > worst) worst = err, worst_y = y;
    worst_t = std::max(worst_t, std::abs(l.t.x()));
  }
  EXPECT_LT(worst, 1e-6) << "at y = " << worst_y;
  // Lying flat, the bed's point is the overlap's centroid, the box's centre's foot:
  // no torque.
  EXPECT_LT(worst_t, 1e-6 * kd * 0.8e-3);
}

// The work of the elastic force on the box around a loop: slid from the arm (y = -3 mm)
// to straddle the centre square's edge (y = -1.2 mm) at the overlap 1 um, pressed to
// 3 um, slid back, released. By the midpoint rule, 400 steps a side.
double seam_loop_work(double tilt) {
  const ParticleType cross = make_cross_type("cross", 0.027, 0.002, 0.003, 770.0);
  Piece small = box_piece(Vec3(0.8e-3, 0.8e-3, 0.5e-3), 0.05e-3);
  const ParticleType box = make_composite_type("box", {small}, 2500.0);
  const int n = 400;
  double work = 0.0;
  auto leg = [&](double ya, double da, double yb, double db) {
    for (int i = 0; i < n; ++i) {
      const double s = (i + 0.5) / n;
      const ProbeLoad l =
          load_on_probe(box, 0.5e-3, ya + s * (yb - ya), da + s * (db - da), tilt, cross);
      work += l.f.y() * (yb - ya) / n - l.f.z() * (db - da) / n;  // dz = -d delta
    }
  };
  const double y0 = -3e-3, y1 = -1.2e-3;
  leg(y0, 1e-6, y1, 1e-6);
  leg(y1, 1e-6, y1, 3e-6);
  leg(y1, 3e-6, y0, 3e-6);
  leg(y0, 3e-6, y0, 1e-6);
  return work;
}

TEST(Cross, PressingAndSlidingOverTheSeamDoesNoWork) {
  // Forces from one potential do no net work around a closed loop. Scale: the bed's
  // energy at 3 um, k_n (3 um)^2 / 2 = 2.0e-6 J. Measured with each contact the bed of
  // its own piece's face (before one bed per plane): 5.3e-7 J flat, 6.1e-7 J tilted.
  const double scale = 4.5e5 * 9e-12 / 2.0;
  std::printf("seam loop: net work %.3e J flat, %.3e J tilted 8e-4 rad (scale %.3e J)\n",
              seam_loop_work(0.0), seam_loop_work(8e-4), scale);
  EXPECT_LT(std::abs(seam_loop_work(0.0)), 1e-9 * scale);
  // Tilted by 8e-4 rad about x (within the bed's tilt window). Before the bed's tangential
  // force (session 17) 4.9e-8 J was left: each contact pushed along GJK's normal, the two
  // faces' normals differ by the tilt, and the one over the first arm (whose edge lies
  // buried under the box) took the box face's, a tangential force up to F theta, while the
  // bed's energy changed as the box slid off the arm's edge. Now the bed pushes along its
  // reference face's normal plus its tangential force (contact_patch.hpp, ref_edges_add):
  // 4.2e-11 J (2e-5 of the scale). Bounded by 1e-4 of the scale.
  EXPECT_LT(std::abs(seam_loop_work(8e-4)), 1e-4 * scale);
}

// The work of the elastic force on a cross lying on a cross (at the origin, flat) around a
// loop: turned by `turn` about z, its bottom tilted by `tilt` about the horizontal axis at
// `tdir`, its first arm's +x end over (ex, ey) plus 0.3 mm cos s along `slide_dir`, and as
// low as sinks its lowest point (2 + sin s) um into the other's top, s once around. By the
// midpoint rule in n steps, each a fresh force evaluation (no friction history).
double cross_loop_work(double turn, double tilt, double tdir, double ex, double ey, double slide_dir,
                       int n, double& gross) {
  const ParticleType ct = make_cross_type("cross", 0.027, 0.002, 0.003, 770.0);
  const Quat q = Quat(Eigen::AngleAxisd(tilt, Vec3(std::cos(tdir), std::sin(tdir), 0.0))) *
                 Quat(Eigen::AngleAxisd(turn, Vec3::UnitZ()));
  const Mat3 r = q.toRotationMatrix();
  double low = 1e300;
  for (const Piece& p : ct.pieces) {
    const Vec3 h = p.shape.core_half_extents + Vec3::Constant(p.shape.crust);
    for (int k = 0; k < 8; ++k)
      low = std::min(low, (r * (p.position + p.rotation * Vec3(k & 1 ? h.x() : -h.x(), k & 2 ? h.y() : -h.y(),
                                                               k & 4 ? h.z() : -h.z()))).z());
  }
  const Piece& arm = ct.pieces[0];
  const Vec3 end = r * (arm.position + arm.rotation * Vec3(arm.shape.core_half_extents.x() + arm.shape.crust, 0, 0));
  auto pose = [&](double s) {
    const double d = 0.3e-3 * std::cos(s);
    return Vec3(ex - end.x() + d * std::cos(slide_dir), ey - end.y() + d * std::sin(slide_dir),
                0.0015 - low - (2e-6 + 1e-6 * std::sin(s)));
  };
  double net = 0.0;
  gross = 0.0;
  const double ds = 2.0 * 3.14159265358979323846 / n;
  for (int i = 0; i < n; ++i) {
    const System sys = probe_system(ct, ct, pose((i + 0.5) * ds), q);
    const double dw = sys.store.f[sys.store.index_of_id[1]].dot(pose((i + 1) * ds) - pose(i * ds));
    net += dw;
    gross += std::abs(dw);
  }
  return net;
}

TEST(Cross, CrossSlidingOnACrossDoesNoWorkAroundALoop) {
  // Two crosses face on face, their arms crossing at 30 to 60 degrees, tilted within the bed
  // (2e-4, 3e-4 rad): the plane's one bed over the union of their arm pairs' overlaps (the
  // idle pairs' too). As an arm's end slides over the other cross the union's area changes,
  // and with it the bed's energy: its tangential force (contact_patch.hpp, ref_edges_add)
  // must account for that. Measured with the normal force alone (before; seed 1 of the poured
  // column kept a limit cycle, two crosses face on face doing +1.8e-11 J per 2.25 s): net
  // over gross work -0.96, -3.2e-2 and -2.7e-2 (800 steps); now 2.3e-7 (the contact opening
  // and closing: 7e-6 at 800 steps), 1.4e-10 and 1.2e-9. Tolerance 1e-5, 3200 steps.
  struct Loop {
    double turn, tilt, tdir, ex, ey, slide_dir;
  };
  const Loop loops[] = {{0.5236, 2e-4, 0.0, 0.006, 0.0, 0.5236},
                        {0.5236, 2e-4, 1.0, 0.006, 0.0005, 2.0},
                        {1.0, 3e-4, 2.0, 0.0, 0.004, 1.0}};
  for (const Loop& l : loops) {
    double gross = 0.0;
    const double net = cross_loop_work(l.turn, l.tilt, l.tdir, l.ex, l.ey, l.slide_dir, 3200, gross);
    std::printf("turned %.2f, tilted %.1e: net work %.3e J, gross %.3e J, ratio %.2e\n", l.turn, l.tilt,
                net, gross, net / gross);
    EXPECT_GT(gross, 0.0);
    EXPECT_LT(std::abs(net), 1e-5 * gross) << "turned " << l.turn << ", tilted " << l.tilt;
  }
}

TEST(Cross, TiltedEdgeCrossingTheSeamFeelsOneContact) {
  // The same box tilted by 0.03 rad about x (beyond the bed's tilt window: its lowest
  // edge, level, is a line bed), that edge sunk by 2 um into the cross's top and slid
  // from the second arm over the edge of the centre square into it. The force is k_n
  // delta wherever the edge lies, as over one box, to 1e-6. Within 0.7 um of the
  // square's edge the box's edge meets the first arm's buried edge: that row is GJK's
  // point there, and its point rule's part yields to the second arm's line bed
  // (system.cpp, one_bed_per_plane's `covered`), which the merge no longer shares as a
  // point. Measured before (session 18), when a row with a patch never yielded and the
  // merge shared line beds as points: a spike up to 1.21 k_n delta there (the two
  // contacts shared by the merge's normal-agreement weight only as GJK's normal came
  // upright). Measured before one bed per plane and the burial of buried edges: 1.97 k_n
  // delta within 70 um of the square's edge (each piece pushed with the whole overlap).
  const ParticleType cross = make_cross_type("cross", 0.027, 0.002, 0.003, 770.0);
  Piece small = box_piece(Vec3(0.8e-3, 0.8e-3, 0.5e-3), 0.05e-3);
  const ParticleType box = make_composite_type("box", {small}, 2500.0);
  const double tilt = 0.03, delta = 2e-6, kd = 4.5e5 * delta;
  // Lowest core edge (local y = -0.75 mm, z = -0.45 mm) 2 um into the reach of the top.
  const double below = 0.45e-3 * std::cos(tilt) + 0.75e-3 * std::sin(tilt);
  // Centre at 1.45 mm (the core's top) + 0.1 mm (the two crusts) - delta + below;
  // load_on_probe puts it at 1.5 mm + 0.5 mm - its overlap argument.
  const double arg = 0.45e-3 + delta - below;
  double lo = 1e300, hi = -1e300, lo_y = 0, hi_y = 0;
  for (double y = -1.4e-3; y <= 0.4e-3; y += 2e-6) {
    const double edge_y = y - 0.75e-3 * std::cos(tilt) + 0.45e-3 * std::sin(tilt);
    const ProbeLoad l = load_on_probe(box, 0.5e-3, y, arg, tilt, cross);
    if (l.f.z() < lo) lo = l.f.z(), lo_y = edge_y;
    if (l.f.z() > hi) hi = l.f.z(), hi_y = edge_y;
  }
  std::printf("tilted edge: F_z / k_n delta from %.6f (edge at y = %.4e) to %.6f (%.4e)\n",
              lo / kd, lo_y, hi / kd, hi_y);
  EXPECT_NEAR(lo / kd, 1.0, 1e-5);
  EXPECT_NEAR(hi / kd, 1.0, 1e-5);
}

TEST(Cross, EdgeLyingAcrossTheCentreSquareFeelsOneContact) {
  // An arm-sized bar (27 x 2 x 3 mm) turned by 0.05 rad about its long axis, so that its
  // lowest long edge lies level on the cross's top (beyond the bed's tilt window: a
  // line bed), along the first arm over the centre square (y = 0), sunk 2 um, and slid
  // along x. The edge feels one line contact, k_n delta (the line bed's overlap is its
  // mean over the edge), wherever it lies. The second arm's row sees the edge over the
  // band of its face that the first arm covers: its patch is empty and GJK's point
  // contact there is the first arm's contact again. Measured before that row yielded
  // (system.cpp, one_bed_per_plane): k_n delta while the line bed's centroid lay in the
  // centre square (the merge halved the two), 2 k_n delta once it left it (slid by more
  // than ~2 mm), a force field with no potential: a pile with such a contact (seed 2 of
  // PouredColumn under this session's rounding) crept at 9e-8 m/s for ever.
  const ParticleType cross = make_cross_type("cross", 0.027, 0.002, 0.003, 770.0);
  const ParticleType bar = make_composite_type("bar", {cross.pieces[0]}, 770.0);
  const double tilt = 0.05, delta = 2e-6, kd = 4.5e5 * delta;
  const Quat q(Eigen::AngleAxisd(tilt, Vec3::UnitX()));
  // The lowest core edge: local (y, z) = (-0.9, -1.4) mm (crust 0.1 mm).
  const double ey = -0.9e-3 * std::cos(tilt) + 1.4e-3 * std::sin(tilt);
  const double ez = -0.9e-3 * std::sin(tilt) - 1.4e-3 * std::cos(tilt);
  double lo = 1e300, hi = -1e300, lo_s = 0, hi_s = 0;
  for (double shift = 0.0; shift <= 8e-3 + 1e-12; shift += 0.25e-3) {
    // The edge at y = 0, its core delta into the reach of the cross's core top (1.4 mm
    // + the two crusts).
    const System sys = probe_system(cross, bar, Vec3(shift, -ey, 1.6e-3 - delta - ez), q);
    const double fz = sys.store.f[sys.store.index_of_id[1]].z();
    if (fz < lo) lo = fz, lo_s = shift;
    if (fz > hi) hi = fz, hi_s = shift;
  }
  std::printf("edge across the centre square: F_z / k_n delta from %.6f (slid %.2e) to %.6f "
              "(%.2e)\n", lo / kd, lo_s, hi / kd, hi_s);
  EXPECT_NEAR(lo / kd, 1.0, 1e-3);
  EXPECT_NEAR(hi / kd, 1.0, 1e-3);
}

TEST(Cross, BedOfATurnedCrossGrowsWithoutJumpsAsItsArmsTouch) {
  // A cross face down on a flat cross, turned by 0.3 rad and tilted by 4e-4 rad, lowered
  // through contact: its four arm pairs touch one after the other, and their beds are one
  // bed over the faces' whole overlap (system.cpp, one bed per plane). Its area must not
  // depend on which arm pairs touch, or the force jumps as one comes into contact and
  // the field has no potential (measured: the bed's area grew by 62 % as a third arm pair
  // touched, and a cross lying so in a poured column chattered at 8e-5 m/s for good).
  // Sampled every 2 nm of height over 12 um: between two samples the force may change by
  // no more than the bed's stiffness k_n allows (k_n 2 nm), twice that for the tolerance.
  const ParticleType cross = make_cross_type("cross", 0.027, 0.002, 0.003, 770.0);
  const Quat q = Quat(Eigen::AngleAxisd(4e-4, Vec3(0.6, 0.8, 0.0))) *
                 Quat(Eigen::AngleAxisd(0.3, Vec3::UnitZ()));
  const double kn = 4.5e5, dz = 2e-9;
  // The probe's centre 3 mm above the base's (the two cores' half thicknesses and crusts)
  // less the sink; from 6 um above first contact to 6 um into it.
  double prev = 0.0, worst = 0.0, worst_z = 0.0;
  std::size_t most = 0;
  for (int i = 0; i <= 6000; ++i) {
    const double sink = -6e-6 + i * dz;
    const System sys = probe_system(cross, cross, Vec3(0.0005, -0.0003, 0.003 - sink), q);
    const double fz = sys.store.f[sys.store.index_of_id[1]].z();
    most = std::max(most, sys.contacts.active_pair_count());
    if (i > 0 && std::abs(fz - prev) > worst) worst = std::abs(fz - prev), worst_z = sink;
    prev = fz;
  }
  std::printf("turned cross lowered onto a cross: largest force step %.3e N (k_n dz = %.3e N) "
              "at a sink of %.3e m; up to %zu piece pairs touching; final force %.3e N\n",
              worst, kn * dz, worst_z, most, prev);
  EXPECT_GE(most, 3u);
  EXPECT_LT(worst, 2.0 * kn * dz) << "at a sink of " << worst_z;
}

TEST(Cross, EdgeOnTheSeamKeepsItsYieldAsItsPatchAppears) {
  // Seed 21 of CrossSettling/PouredColumn at 5.141 s: cross 9 (the probe) under cross 3
  // (the base), in their relative pose from that checkpoint, its arm 1 tilted 0.11 rad
  // from cross 3's bottom with an edge on the seam of cross 3's centre square. The row of
  // the two arms 1 is a point contact there, which yields to the row of cross 3's arm 0
  // (system.cpp, one_bed_per_plane's `covered`). As its overlap passes 6.1 nm the row
  // grows a patch of 7.3e-8 m^2 with bed weight 0. Pressed along that row's normal from
  // 6 nm out to 6 nm in, in steps of 0.05 nm, the force may change between two steps by
  // no more than the two rows' stiffness allows (2 k_n ds), with 1.5 x slack. Measured
  // before, when only rows with an empty patch yielded: a step of 4.4 nm k_n (88 k_n ds)
  // as the patch appeared, and that pile vibrated at about 40 kHz for ever; now 1.0 k_n ds.
  const ParticleType cross = make_cross_type("cross", 0.027, 0.002, 0.003, 770.0);
  const Vec3 at(-0.0079734110249650349, 0.00069254141942604996, -0.0030366317360672611);
  const Quat q = Quat(-0.68361356890974845, -0.037475731426247154, -0.04045305480677544,
                      0.72775793249771226).normalized();
  const Vec3 n = Vec3(0.00766, 0.0, 1.0).normalized();  // the row's normal, cross 3's frame
  const double kn = 4.5e5, ds = 5e-11;
  double prev = 0.0, worst = 0.0, worst_s = 0.0, f_in = 0.0;
  std::size_t most = 0;
  for (int i = 0; i <= 240; ++i) {
    const double s = -6e-9 + i * ds;
    const System sys = probe_system(cross, cross, at + s * n, q);
    const double fz = sys.store.f[sys.store.index_of_id[1]].z();
    most = std::max(most, sys.contacts.active_pair_count());
    if (i > 0 && std::abs(fz - prev) > worst) worst = std::abs(fz - prev), worst_s = s;
    prev = f_in = fz;
  }
  std::printf("edge on the seam pressed in: largest force step %.3e N (k_n ds = %.3e N) at %.3e m; "
              "up to %zu piece pairs touching; final force %.3e N\n",
              worst, kn * ds, worst_s, most, f_in);
  EXPECT_EQ(most, 2u);
  EXPECT_LT(f_in, 0.0);  // pushed away from cross 3, downwards
  EXPECT_LT(worst, 3.0 * kn * ds) << "at " << worst_s << " m";
}

// The elastic work on a cross (the probe) over a cross (the base, at the origin, flat)
// around a loop of poses: at `at`, turned by q0, then sunk by sink cos s along z and tilted
// by tilt sin s about the base's `axis`, s once around, by the midpoint rule in n steps,
// each a fresh force evaluation (no friction history). Returns the net work; gross: the
// sum of its steps' magnitudes.
double pose_loop_work(const Vec3& at, const Quat& q0, double sink, double tilt, const Vec3& axis,
                      int n, double& gross) {
  const ParticleType cross = make_cross_type("cross", 0.027, 0.002, 0.003, 770.0);
  const double ds = 2.0 * 3.14159265358979323846 / n;
  auto offset = [&](double s) { return std::pair{sink * std::cos(s), tilt * std::sin(s)}; };
  double net = 0.0;
  gross = 0.0;
  for (int i = 0; i < n; ++i) {
    const auto [z, a] = offset((i + 0.5) * ds);
    const System sys = probe_system(cross, cross, at + Vec3(0.0, 0.0, z),
                                    Quat(Eigen::AngleAxisd(a, axis)) * q0);
    const std::size_t k = sys.store.index_of_id[1];
    const auto [z0, a0] = offset(i * ds);
    const auto [z1, a1] = offset((i + 1) * ds);
    const double dw = sys.store.f[k].z() * (z1 - z0) + sys.store.t[k].dot(axis) * (a1 - a0);
    net += dw;
    gross += std::abs(dw);
  }
  return net;
}

TEST(Cross, FaceOnFaceWithACornerRowDoesNoWorkAroundALoop) {
  // Seed 1 of CrossSettling/PouredColumn at 5.09 s (with session 19's yield): cross 17 (the
  // probe) face down on cross 5 (the base), turned 0.07 rad, in their relative pose from
  // that checkpoint. Three arm pairs hold one bed; the fourth touches at a corner, 1.5 nm
  // deep, with an empty patch, and yields to its neighbour as the two overlaps cross
  // (system.cpp, one_bed_per_plane's `covered`). Its faces' overlap must count in the bed's
  // area whether it touches or not (idle_overlap), or the bed's force jumps by the area's
  // change. The elastic work around loops of sink (0.1 nm) and tilt (1e-8 rad) about
  // either axis, by the midpoint rule in 400 steps, each a fresh force evaluation: net over
  // gross below 1e-6. Measured before: 1.6e-2 and 2.6e-2 (a 20 % force step as the corner
  // row came and went), and that pile vibrated at 1e-7 m/s for ever; now 2e-11 and 4e-10.
  const Vec3 at(-0.0018082906460166212, 0.0012608300556180084, 0.0029999956267827586);
  const Quat q0 = Quat(-8.55253302647907e-06, 0.99935307301899923, -0.035964362556587887,
                       4.8515130604553924e-07).normalized();
  for (const Vec3& axis : {Vec3(Vec3::UnitX()), Vec3(Vec3::UnitY())}) {
    double gross = 0.0;
    const double net = pose_loop_work(at, q0, 1e-10, 1e-8, axis, 400, gross);
    std::printf("face on face, corner row, tilt about (%g, %g): net work %.3e J, gross %.3e J, "
                "ratio %.2e\n", axis.x(), axis.y(), net, gross, net / gross);
    EXPECT_GT(gross, 0.0);
    EXPECT_LT(std::abs(net), 1e-6 * gross);
  }
}

TEST(Cross, EdgeLevelAcrossACentreDoesNoWorkAroundALoop) {
  // Seed 44 of CrossSettling/PouredColumn at 5.13 s (under a first version of session 19's
  // yield): cross 24 (the probe) lying on the long top edge of cross 0's first arm (the
  // base), in their relative pose from that checkpoint, that edge level across cross 24's
  // centre square, its faces 0.31 rad from cross 24's. Two line beds: over cross 24's first
  // arm (the centre square included) and over its second arm's strips beside it. The
  // elastic work around a loop of sink (10 nm) and tilt about the base's y axis (1e-5 rad,
  // the edge's slope over the face), midpoint rule in 1600 steps, each a fresh force
  // evaluation: net over gross below 1e-5. Measured before, when the merge shared the two
  // line beds as points by where their centroids lay: 0.14, and that cross rocked on the
  // edge at 3e-5 m/s for ever; now 1e-7 (a single arm on either arm alone: 1e-7 too).
  const Vec3 at(0.0086730710540410105, -0.0013696976374820281, 0.0029296580501509202);
  const Quat q0 = Quat(0.81388187253543842, 0.12813744774511898, -0.088141002410707034,
                       0.55982877358850647).normalized();
  double gross = 0.0;
  const double net = pose_loop_work(at, q0, 1e-8, 1e-5, Vec3::UnitY(), 1600, gross);
  std::printf("edge level across a centre: net work %.3e J, gross %.3e J, ratio %.2e\n", net, gross,
              net / gross);
  EXPECT_GT(gross, 0.0);
  EXPECT_LT(std::abs(net), 1e-5 * gross);
}

}  // namespace
}  // namespace tangle

// Flat contacts of cylinder pieces (contact_patch.hpp: cylinder_plane_patch,
// round_pair_patch): a cap lying on the floor, on a cap or on a box's face is a bed, and a
// side lying on the floor or on a face a line bed, as a box's face and edge are. Without
// them a coin's flat cap touched at one rim point (the support point): it spun on it for
// ever, and a cylinder on its side rocked from one end's rim to the other's.
#include <gtest/gtest.h>
#include <omp.h>

#include <cmath>
#include <random>

#include "contacts/narrow_phase.hpp"
#include "solver/scenes.hpp"
#include "support/body_energy.hpp"
#include "support/contact_load.hpp"
#include "support/floor.hpp"
#include "support/probe_system.hpp"

namespace tangle {
namespace {

constexpr double kKn = 4.5e5;  // Table I's k_n (table1_material) [N/m]

// The paper's coin (Fig. 17): the cross's thickness (3 mm) and circumscribed diameter.
ParticleType coin_type() {
  const double r = 0.5 * std::hypot(0.027, 0.002), h = 0.003;
  return make_composite_type("coin", {cylinder_piece(r, 0.5 * h, default_crust(h))}, 770.0);
}

// A rod, 6 mm across and 20 mm long.
ParticleType rod_type() {
  return make_composite_type("rod", {cylinder_piece(0.003, 0.01, default_crust(0.006))}, 770.0);
}

// One body of type t on the floor z = 0 (Table I's materials), without gravity unless asked.
System on_the_floor(const ParticleType& t, const Vec3& at, const Quat& q, bool gravity,
                    ContactModel model = ContactModel::Patch) {
  System sys;
  use_paper_crosses(sys);
  sys.types = {t};
  test::floor_only(sys);
  sys.params.contact_model = model;
  if (!gravity) {
    sys.params.gravity = Vec3::Zero();
    sys.params.allow_large_dt = true;
  }
  sys.store.add(0, at, q);
  sys.prepare();
  return sys;
}

// Steps until the body rests (mean speed below 1e-8 m/s and spin below 1e-6 rad/s over
// 0.05 s) or t_max; returns the time it came to rest, -1 if it did not.
double time_to_rest(System& sys, double t_max) {
  double since = -1.0;
  while (sys.time < t_max) {
    for (int k = 0; k < 400; ++k) sys.step();
    const Diagnostics d = sys.diagnostics();
    if (d.mean_speed < 1e-8 && d.mean_omega < 1e-6) {
      if (since < 0.0) since = sys.time;
      if (sys.time - since >= 0.05) return since;
    } else {
      since = -1.0;
    }
  }
  return -1.0;
}

TEST(CylinderPatch, AxisRejectNeverHidesAContact) {
  // The exact reject of a pair with a cylinder on the cylinder's axis (narrow_phase.hpp,
  // cylinder_axis_separates) against GJK's crust contact, on 40000 random pairs of a coin or
  // a rod with a coin, a rod, a slab or a sphere, their centres within the bounding spheres'
  // reach: wherever it rejects, the cores are at least r_a + r_b apart. It rejects a fifth
  // of these pairs (8242; the rest go to GJK as before); in a stack of coins, most.
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const Piece coin = coin_type().pieces[0], rod = rod_type().pieces[0];
  const Piece slab = box_piece(Vec3(0.006, 0.004, 0.0015), default_crust(0.003));
  const Piece bead = sphere_piece(0.002);
  const Piece* firsts[] = {&coin, &rod};
  const Piece* seconds[] = {&coin, &rod, &slab, &bead};
  long rejected = 0, pairs = 0;
  for (int k = 0; k < 40000; ++k) {
    const Piece& a = *firsts[k % 2];
    const Piece& b = *seconds[(k / 2) % 4];
    auto random_rotation = [&] {
      return Quat(u(rng), u(rng), u(rng), u(rng)).normalized().toRotationMatrix();
    };
    const Pose xa{Vec3::Zero(), random_rotation()};
    const Vec3 dir = Vec3(u(rng), u(rng), u(rng)).normalized();
    const Pose xb{(a.radius + b.radius) * std::abs(u(rng)) * dir, random_rotation()};
    ++pairs;
    if (!cylinder_axis_separates(a, xa, b, xb)) continue;
    ++rejected;
    const GjkResult g = gjk_distance(a.shape, xa, b.shape, xb);
    ASSERT_FALSE(g.intersecting) << k;
    ASSERT_GE(g.distance, a.shape.crust + b.shape.crust) << k;
  }
  std::printf("axis reject: %ld of %ld pairs\n", rejected, pairs);
  EXPECT_GT(rejected, pairs / 10);
}

TEST(CylinderPatch, CapFlatOnTheFloorFeelsKnDeltaAtItsCentre) {
  // A coin lying flat, sunk delta into the floor, turned any way about its axis: the bed of
  // its cap gives k_n delta at the cap's centre (no torque), with the polygon's isotropic
  // second moment. The paper's point law (ContactModel::Point) takes the rim point that
  // the support mapping returns: the same force, off the centre by the radius.
  const ParticleType coin = coin_type();
  const double h = 0.0015, delta = 2e-6, kn_delta = kKn * delta;
  const double rc = coin.pieces[0].shape.core_radius;
  // Exactly flat the support point is the cap's centre; tilted by a hair (1e-9 rad, a
  // change of 1.3e-11 m across the cap) it is a rim point.
  for (double turn : {0.0, 0.1, 0.7})
    for (double tilt : {0.0, 1e-9}) {
      const Quat q = Quat(Eigen::AngleAxisd(tilt, Vec3::UnitX())) * Quat(Eigen::AngleAxisd(turn, Vec3::UnitZ()));
      const System patch = on_the_floor(coin, Vec3(0.01, -0.02, h - delta), q, false);
      EXPECT_NEAR(patch.store.f[0].z(), kn_delta, 1e-6 * kn_delta) << turn;
      // The bed's centroid moves by J tilt / delta (2.3e-8 m here): 2e-6 of the radius.
      EXPECT_LT(patch.store.t[0].norm(), 1e-5 * kn_delta * rc) << turn;
      // The point law's rim point lies deeper by rc sin(tilt): 6.7e-6 of delta.
      const System point = on_the_floor(coin, Vec3(0.01, -0.02, h - delta), q, false, ContactModel::Point);
      EXPECT_NEAR(point.store.f[0].z(), kn_delta, 1e-5 * kn_delta) << turn;
      if (tilt > 0.0) EXPECT_GT(point.store.t[0].norm(), 0.9 * kn_delta * rc) << turn;
    }
}

TEST(CylinderPatch, SideOnTheFloorFeelsItsLine) {
  // A rod lying on its side, sunk delta at its middle and sloped by s along its length
  // (below 1e-3 rad: the line bed takes all): U = (k_n / 2 l) int p^2 ds over the lowest
  // generator gives k_n times the mean overlap (delta) at the p-weighted centroid, a
  // distance s l^2 / (12 delta) from the middle towards the deeper end; level, at the
  // middle, no torque. The point rule takes the deeper end's rim point.
  const ParticleType rod = rod_type();
  const Piece& p = rod.pieces[0];
  const double r = 0.003, delta = 2e-6, rc = p.shape.core_radius;
  const double l = 2.0 * p.shape.core_half_height;
  for (double slope : {0.0, 2e-5, 1e-4}) {
    const Quat q = Quat(Eigen::AngleAxisd(slope, Vec3::UnitY())) * Quat(Eigen::AngleAxisd(0.5 * M_PI, Vec3::UnitY()));
    const System sys = on_the_floor(rod, Vec3(0.0, 0.0, r - delta), q, false);
    // Turned about its centre, the generator's middle rises by rc (1 - cos(slope)).
    const double kn_delta = kKn * (delta - rc * (1.0 - std::cos(slope)));
    EXPECT_NEAR(sys.store.f[0].z(), kn_delta, 1e-9 * kn_delta) << slope;
    // Turned by +slope about y, the +x end is the deeper: the point lies at +offset along
    // x, and the torque about y is -F offset.
    const double offset = slope * l * l / (12.0 * delta);
    const double lever = -sys.store.t[0].y() / sys.store.f[0].z();
    EXPECT_NEAR(lever, offset, 1e-6 * l + 1e-3 * offset) << slope;
  }
}

TEST(CylinderPatch, CoinDroppedOnTheFloorComesToRestFlat) {
  // Measured before: dropped 0.05 rad from flat it spun on its rim point at 2.3e-2 rad/s
  // for as long as it was run.
  const ParticleType coin = coin_type();
  const double r = 0.5 * std::hypot(0.027, 0.002), h = 0.003;
  omp_set_num_threads(1);
  for (double tilt : {0.05, 0.3, 1.0}) {
    const Quat q(Eigen::AngleAxisd(tilt, Vec3(1.0, 0.3, 0.0).normalized()));
    System sys = on_the_floor(coin, Vec3(0.0, 0.0, r * std::sin(tilt) + 0.5 * h * std::cos(tilt) + 0.002),
                              q, true);
    const double t_rest = time_to_rest(sys, 1.0);
    EXPECT_GT(t_rest, 0.0) << tilt;
    const Vec3 axis = sys.store.q[0] * Vec3::UnitZ();
    EXPECT_GT(std::abs(axis.z()), 1.0 - 1e-9) << tilt;
    std::printf("coin dropped %.2f rad from flat: at rest after %.3f s\n", tilt, t_rest);
  }
}

TEST(CylinderPatch, RodDroppedOnItsSideComesToRest) {
  // Measured before: it rocked from one end's rim point to the other's, 1.5e-7 m/s at 3 s.
  const ParticleType rod = rod_type();
  omp_set_num_threads(1);
  const Quat q = Quat(Eigen::AngleAxisd(0.05, Vec3::UnitZ())) * Quat(Eigen::AngleAxisd(0.5 * M_PI + 0.05, Vec3::UnitX()));
  System sys = on_the_floor(rod, Vec3(0.0, 0.0, 0.006), q, true);
  const double t_rest = time_to_rest(sys, 1.0);
  EXPECT_GT(t_rest, 0.0);
  const Vec3 axis = sys.store.q[0] * Vec3::UnitZ();
  EXPECT_LT(std::abs(axis.z()), 1e-9);
  std::printf("rod dropped on its side: at rest after %.3f s\n", t_rest);
}

TEST(CylinderPatch, CapOnACapAndOnABoxFeelKnDelta) {
  // A coin lying on a coin (off centre, turned), a box face down on a coin, and a coin on
  // a box: the bed of the overlap gives k_n delta whatever the overlap's area, at its
  // centroid; the point law takes one rim point or corner.
  const ParticleType coin = coin_type();
  const ParticleType slab =
      make_composite_type("slab", {box_piece(Vec3(0.006, 0.004, 0.0015), default_crust(0.003))}, 770.0);
  const double delta = 2e-6, kn_delta = kKn * delta, h = 0.0015;
  struct Case {
    const ParticleType *base, *probe;
    Vec3 at;
    double turn;
  };
  const Case cases[] = {{&coin, &coin, Vec3(0.004, -0.003, 2 * h - delta), 0.3},
                        {&coin, &coin, Vec3(0.02, 0.0, 2 * h - delta), 0.0},
                        {&coin, &slab, Vec3(0.005, 0.002, 2 * h - delta), 0.4},
                        {&slab, &coin, Vec3(0.003, 0.001, 2 * h - delta), 0.2}};
  for (const Case& c : cases) {
    const System sys = test::probe_system(*c.base, *c.probe, c.at, Quat(Eigen::AngleAxisd(c.turn, Vec3::UnitZ())));
    const std::size_t j = sys.store.index_of_id[1];
    EXPECT_NEAR(sys.store.f[j].z(), kn_delta, 1e-6 * kn_delta) << c.base->name << " under " << c.probe->name;
    EXPECT_NEAR(sys.store.f[j].x(), 0.0, 1e-9 * kn_delta);
    EXPECT_NEAR(sys.store.f[j].y(), 0.0, 1e-9 * kn_delta);
    EXPECT_EQ(sys.contacts.active_pair_count(), 1u);
  }
}

TEST(CylinderPatch, BedForceIsTheGradientOfItsEnergyAsTheFacesSlide) {
  // A cap lying on a cap or on a box's face over the other's edge: the overlap is bounded
  // by the reference's outline (the cap's 16-gon, the face's rectangle), so the bed's
  // energy has in-plane gradients, its tangential force (contact_patch.hpp, ref_edges_add).
  // The force on the upper piece against central differences of the bed's energy in the
  // three translations, tilted within the bed (2e-4 to 6e-4 rad). The cap polygons turn
  // with the contact (orient_cap: the reference cap's toward the contact point, the
  // incident's toward the tilt), so the energy also changes by their turning, which no
  // force accounts for; only a box's face as the reference holds still. Measured: over a
  // slab's edge (the slab the reference) the force agrees to 5 digits; with a cap the
  // reference the in-plane components within 0.1 to 6 % (the polygons' turning), the
  // normal to 5 digits; the normal force alone gave in-plane components off by up to 55 %,
  // or none where the gradient is 5e-10 per unit k_n (printed as "alone"). Tolerances: 1e-3
  // of each component plus 1e-8 of the force, 10 % in-plane where a cap is the reference.
  const Piece coin = coin_type().pieces[0];
  const Piece slab = box_piece(Vec3(0.01, 0.008, 0.0015), default_crust(0.003));
  struct Case {
    const char* name;
    const Piece *upper, *lower;
    double dx, dy, tilt, tdir;
  };
  const Case cases[] = {{"coin on a coin", &coin, &coin, 0.012, 0.008, 3e-4, 0.4},
                        {"coin on a coin, nearly over it", &coin, &coin, 0.002, -0.001, 2e-4, 2.0},
                        {"coin over a slab's edge", &coin, &slab, 0.016, 0.003, 4e-4, -1.0},
                        {"slab over a coin's rim", &slab, &coin, -0.015, 0.006, 6e-4, 1.1}};
  const Pose fixed{Vec3::Zero(), Mat3::Identity()};
  for (const Case& k : cases) {
    const double top = k.lower->kind == PieceKind::Box ? k.lower->shape.core_half_extents.z()
                                                       : k.lower->shape.core_half_height;
    const double half = k.upper->kind == PieceKind::Box ? k.upper->shape.core_half_extents.z()
                                                        : k.upper->shape.core_half_height;
    const double reach = k.upper->shape.crust + k.lower->shape.crust;
    const Mat3 r = Eigen::AngleAxisd(k.tilt, Vec3(std::cos(k.tdir), std::sin(k.tdir), 0.0)).toRotationMatrix();
    // The upper core's bottom face centre 1 um inside the reach of the lower's top, over
    // (dx, dy); tilted about it.
    const Vec3 foot(k.dx, k.dy, top + reach - 1e-6);
    const Pose x0{foot - r * Vec3(0.0, 0.0, -half), r};
    auto contact_at = [&](const Pose& x) {
      std::int8_t axis = -1;
      std::uint32_t simplex = 0;
      NarrowStats st;
      return piece_contact(*k.upper, x, *k.lower, fixed, axis, simplex, st);
    };
    const CrustContact c0 = contact_at(x0);
    ASSERT_EQ(c0.status, ContactStatus::Contact) << k.name;
    ASSERT_EQ(c0.w_bed, 1.0) << k.name;
    const test::LoadAndGradient lg = test::load_and_bed_gradient(contact_at, x0);
    const Vec3 alone = c0.delta * c0.normal;
    const bool cap_ref = (c0.ref_b ? k.lower : k.upper)->kind == PieceKind::Cylinder;
    std::printf("%s (reference: %s): force %.4e %.4e %.4e, -grad U %.4e %.4e %.4e, alone %.4e %.4e "
                "(per unit k_n)\n", k.name, cap_ref ? "a cap" : "the slab", lg.f.x(), lg.f.y(), lg.f.z(),
                lg.gf.x(), lg.gf.y(), lg.gf.z(), alone.x(), alone.y());
    const double fs = lg.f.cwiseAbs().maxCoeff();
    for (int d = 0; d < 3; ++d) {
      const double rel = d < 2 && cap_ref ? 0.1 : 1e-3;
      EXPECT_NEAR(lg.f[d], lg.gf[d], rel * std::abs(lg.gf[d]) + 1e-8 * fs) << k.name << ", force " << d;
    }
  }
}

TEST(CylinderPatch, CoinsStackedComeToRest) {
  // A coin dropped on a coin lying on the floor. Measured before (point contacts):
  // still at 2.9e-5 m/s and 3.2e-2 rad/s after 3 s.
  const ParticleType coin = coin_type();
  const double r = 0.5 * std::hypot(0.027, 0.002), h = 0.003;
  omp_set_num_threads(1);
  for (double tilt : {0.02, 0.05}) {
    System sys;
    use_paper_crosses(sys);
    sys.types = {coin};
    test::floor_only(sys);
    const double z0 = r * std::sin(tilt) + 0.5 * h * std::cos(tilt) + 0.002;
    sys.store.add(0, Vec3::Zero(), Quat(Eigen::AngleAxisd(tilt, Vec3(1.0, 0.3, 0.0).normalized())));
    sys.store.x[0].z() = z0;
    sys.store.add(0, Vec3(0.005, 0.002, z0 + 2.0 * (r * std::sin(tilt) + h) + 0.002),
                  Quat(Eigen::AngleAxisd(tilt, Vec3(0.2, 1.0, 0.0).normalized())));
    sys.prepare();
    const double t_rest = time_to_rest(sys, 2.0);
    EXPECT_GT(t_rest, 0.0) << tilt;
    EXPECT_GT(sys.diagnostics().contacts, 0u) << tilt;
    std::printf("coin dropped on a coin, tilted %.2f rad: at rest after %.3f s\n", tilt, t_rest);
  }
}

TEST(CylinderPatch, ElasticCoinRockingOnTheFloorConservesEnergy) {
  // Without damping or friction the contact's force derives from a potential: a coin laid
  // on the floor tilted by up to 1.5e-3 rad (into the bed's band, where the bed and the
  // point rule are blended by the tilt) rocks and hops, and its total energy (kinetic,
  // gravitational and the contact's elastic, cylinder_plane_patch's) does not rise. Its
  // rocking holds 2.6e-7 J. Measured: rises of at most 4e-11 J (the time step's error,
  // falling with it); 1.5e-9 J, whatever the step, with the cap's polygon fixed in the
  // coin (it took up spin from its lopsided sliver of overlap) or with the bed's energy
  // signed by the polygon's winding (face_patch_finish). The paper's point law (the rim
  // point jumping across the coin as the tilt passes level): 1e-8 to 6e-8 J. Bound 1e-10 J.
  omp_set_num_threads(1);
  const ParticleType coin = coin_type();
  const Piece& piece = coin.pieces[0];
  for (double tilt : {1e-6, 7e-4, 1.5e-3}) {
    System sys;
    use_paper_crosses(sys);
    sys.types = {coin};
    sys.particle_particle = sys.particle_wall = test::elastic_frictionless();
    test::floor_only(sys);
    const double rc = coin.pieces[0].shape.core_radius;
    sys.store.add(0, Vec3(0.0, 0.0, 0.0015 + rc * std::sin(tilt) + 1e-8),
                  Quat(Eigen::AngleAxisd(tilt, Vec3(1.0, 0.3, 0.0).normalized())));
    sys.prepare();
    auto elastic = [&] {
      NarrowStats st;
      const Pose x{sys.store.x[0], sys.store.q[0].toRotationMatrix()};
      CrustContact c = wall_contact(piece, x, sys.walls[0], make_box(Vec3(0, 1, 1), 0.0), Pose{}, st, false);
      if (c.status != ContactStatus::Contact) return 0.0;
      return kKn * cylinder_plane_patch(piece.shape, x, sys.walls[0].point, sys.walls[0].normal, c);
    };
    const double worst = test::max_energy_rise(sys, 0.02, elastic);
    std::printf("elastic coin tilted %.1e rad: energy rise <= %.3e J\n", tilt, worst);
    EXPECT_LT(worst, 1e-10) << tilt;
  }
}

}  // namespace
}  // namespace tangle

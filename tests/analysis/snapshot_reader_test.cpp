// The snapshot reader against the writer (io/snapshot.cpp): a column of crosses written
// and read back, pieces posed where the writer's render corners are, contacts intact.
#include <gtest/gtest.h>

#include <filesystem>
#include <random>

#include "analysis/network.hpp"
#include "analysis/snapshot_reader.hpp"
#include "io/h5.hpp"
#include "io/snapshot.hpp"
#include "solver/scenes.hpp"
#include "solver/system.hpp"

using namespace tangle;
using namespace tangle::analysis;

namespace {

std::filesystem::path temp_dir(const std::string& name) {
  const auto d = std::filesystem::temp_directory_path() / ("tangle_reader_test_" + name);
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d / "snapshots");
  return d;
}

// 40 crosses dropped behind a gate and stepped 60 ms or more, until they touch.
System crosses() {
  System sys;
  use_paper_crosses(sys);
  add_box_walls(sys, 0.2, 0.03, 0.2);
  add_gate(sys, 0.03, 0.03, 0.2, true);
  std::mt19937_64 rng(5);
  fill_lattice(sys, 0, 40, Vec3::Zero(), Vec3(0.03, 0.03, 0), 0.1, 0.0, rng);
  sys.prepare();
  for (int s = 0; s < 24000; ++s) sys.step();
  // Then on until both particle and wall contacts exist at this instant (bouncing
  // crosses may be in the air at any one step).
  for (int k = 0; k < 40; ++k) {
    const Diagnostics d = sys.diagnostics();
    if (d.contacts > 0 && d.wall_contacts > 0) break;
    for (int s = 0; s < 1000; ++s) sys.step();
  }
  return sys;
}

}  // namespace

TEST(SnapshotReader, RoundTripThroughTheWriter) {
  const System sys = crosses();
  const auto dir = temp_dir("roundtrip");
  const auto path = dir / "snapshots" / "snap_000000.h5";
  write_snapshot(path, sys, SnapshotMeta{"crosses", "settle", "before_gate", 0.0}, true);
  const Frame f = read_snapshot(path);
  ASSERT_EQ(f.size(), sys.store.size());
  EXPECT_EQ(f.label, "before_gate");
  EXPECT_EQ(f.case_name, "crosses");
  ASSERT_EQ(f.types.size(), 1u);
  ASSERT_EQ(f.types[0].pieces.size(), 2u);
  EXPECT_NEAR(f.types[0].mass, sys.types[0].mass, 1e-15);
  for (std::size_t k = 0; k < 2; ++k) {
    EXPECT_EQ(f.types[0].pieces[k].kind, PieceKind::Box);
    EXPECT_NEAR((f.types[0].pieces[k].half_extents - sys.types[0].pieces[k].half_extents).norm(), 0, 1e-15);
    EXPECT_NEAR((f.types[0].pieces[k].rotation - sys.types[0].pieces[k].rotation).norm(), 0, 1e-15);
  }
  for (std::size_t i = 0; i < sys.store.size(); ++i) {
    const std::uint32_t id = sys.store.id[i];
    EXPECT_EQ(f.id[id], id);
    EXPECT_NEAR((f.x[id] - sys.store.x[i]).norm(), 0.0, 1e-15);
    EXPECT_NEAR(std::abs(f.q[id].dot(sys.store.q[i])), 1.0, 1e-12);
  }
  ASSERT_EQ(f.walls.size(), sys.walls.size());
  EXPECT_EQ(f.walls.back().name, "gate");
  EXPECT_EQ(wall_role(f.walls.back()), WallRole::Gate);
  const Channel c = channel_of(f);
  EXPECT_NEAR(c.y_hi, 0.03, 1e-15);
  EXPECT_NEAR(c.x_gate, 0.03, 1e-15);

  // The writer's render corners are the sharp boxes the rasterizer projects.
  const h5::File h = h5::File::open(path);
  const std::vector<double> hp = h.group("render").read<double>("hex_points");
  const std::vector<std::uint32_t> hid = h.group("render").read<std::uint32_t>("hex_id");
  ASSERT_EQ(hid.size(), 2 * f.size());
  for (std::size_t b = 0; b < hid.size(); ++b) {
    const std::size_t i = hid[b], k = b % 2;
    const Piece& p = f.types[0].pieces[k];
    const Mat3 r = f.q[i].toRotationMatrix();
    const Vec3 corner0 = f.x[i] + r * (p.position + p.rotation * Vec3(-p.half_extents));
    EXPECT_NEAR((corner0 - Vec3(hp[24 * b], hp[24 * b + 1], hp[24 * b + 2])).norm(), 0.0, 1e-12) << b;
  }

  ASSERT_TRUE(f.has_contacts);
  EXPECT_GT(f.contacts.size(), 0u);
  std::size_t walls = 0;
  for (const FrameContact& e : f.contacts) {
    walls += e.is_wall();
    EXPECT_LT(e.id_a, f.size());
    if (!e.is_wall()) {
      EXPECT_LT(e.id_b, f.size());
    }
    EXPECT_NEAR(e.fn, e.force.dot(e.normal), 1e-9 * (1 + e.force.norm()));
  }
  EXPECT_GT(walls, 0u);  // the bottom layer has reached the floor
  // Each particle's contact count (/particles/contacts) agrees with the network.
  const std::vector<std::uint32_t> per = h.group("particles").read<std::uint32_t>("contacts");
  std::size_t sum = 0;
  for (std::uint32_t n : per) sum += n;
  EXPECT_EQ(sum, 2 * (f.contacts.size() - walls) + walls);
  EXPECT_GT(force_pdf(f, 0.1, true).mean_force, 0.0);
}

TEST(SnapshotReader, FindsSnapshotsByLabelAndNumber) {
  const System sys = crosses();
  const auto dir = temp_dir("find");
  write_snapshot(dir / "snapshots" / "snap_000000.h5", sys, {"c", "settle", "", -0.1}, false);
  write_snapshot(dir / "snapshots" / "snap_000001.h5", sys, {"c", "settle", "before_gate", 0.0}, true);
  write_snapshot(dir / "snapshots" / "snap_000002.h5", sys, {"c", "run", "", 0.2}, false);
  write_snapshot(dir / "snapshots" / "snap_000003.h5", sys, {"c", "done", "final", 0.5}, true);
  const auto all = list_snapshots(dir);
  ASSERT_EQ(all.size(), 4u);
  EXPECT_EQ(find_snapshot(all, "before_gate")->number, 1u);
  EXPECT_EQ(find_snapshot(all, "final")->number, 3u);
  EXPECT_EQ(find_snapshot(all, "2")->number, 2u);
  EXPECT_EQ(find_snapshot(all, "last")->number, 3u);
  EXPECT_TRUE(find_snapshot(all, "1")->has_contacts);
  EXPECT_FALSE(find_snapshot(all, "7").has_value());
  // Without labels: final is the last, before_gate the last at t <= 0.
  std::vector<SnapshotInfo> plain = all;
  for (auto& s : plain) s.label.clear();
  EXPECT_EQ(find_snapshot(plain, "final")->number, 3u);
  EXPECT_EQ(find_snapshot(plain, "before_gate")->number, 1u);
}

TEST(SnapshotReader, NotASnapshotNamesTheFile) {
  const auto dir = temp_dir("bad");
  const auto path = dir / "x.h5";
  {
    h5::File f = h5::File::create(path);
    f.set_attr("format", "something-else");
    f.close();
  }
  try {
    read_snapshot(path);
    FAIL();
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("x.h5"), std::string::npos) << e.what();
  }
}

TEST(SnapshotReader, PolyhedronPiecesKeepTheirVertices) {
  // A tetrahedron glued to a box: the reader rebuilds the polyhedron, not a sphere.
  System sys;
  use_paper_crosses(sys);
  sys.types.clear();
  Piece box = box_piece(Vec3(0.004, 0.002, 0.002), 1e-4);
  Piece tet = polyhedron_piece({Vec3(0, 0, 0), Vec3(0.004, 0, 0), Vec3(0, 0.004, 0), Vec3(0, 0, 0.004)}, 1e-4);
  tet.position = Vec3(0.0, 0.0, 0.003);
  sys.types.push_back(make_composite_type("tetbox", {box, tet}, 1000.0));
  add_box_walls(sys, 0.1, 0.1, 0.1);
  sys.store.add(0, Vec3(0.05, 0.05, 0.02), Quat::Identity());
  sys.prepare();
  const auto dir = temp_dir("poly");
  const auto path = dir / "snapshots" / "snap_000000.h5";
  write_snapshot(path, sys, SnapshotMeta{"poly", "settle", "", 0.0}, false);
  std::size_t approximated = 0;
  const Frame f = read_snapshot(path, {}, &approximated);
  EXPECT_EQ(approximated, 0u);
  ASSERT_EQ(f.types.size(), 1u);
  ASSERT_EQ(f.types[0].pieces.size(), 2u);
  const Piece& in = sys.types[0].pieces[1];
  const Piece& out = f.types[0].pieces[1];
  ASSERT_EQ(out.kind, PieceKind::Polyhedron);
  ASSERT_EQ(out.shape.polyhedron.count, in.shape.polyhedron.count);
  for (int k = 0; k < in.shape.polyhedron.count; ++k)
    EXPECT_EQ(out.shape.polyhedron.vertices[k], in.shape.polyhedron.vertices[k]);
  EXPECT_EQ(out.position, in.position);
}

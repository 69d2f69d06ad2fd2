// The HDF5 wrapper (io/h5.hpp) and the snapshots with their XDMF sidecar
// (io/snapshot.hpp, docs/output.md).
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <random>

#include "io/h5.hpp"
#include "io/snapshot.hpp"
#include "solver/contact_network.hpp"
#include "solver/scenes.hpp"

namespace tangle {
namespace {

std::filesystem::path temp_dir(const std::string& name) {
  const auto d = std::filesystem::temp_directory_path() / ("tangle_snapshot_test_" + name);
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d;
}

TEST(H5, RoundTripOfAttributesAndDatasets) {
  const auto path = temp_dir("h5") / "a.h5";
  {
    h5::File f = h5::File::create(path, {.checksum = true});
    f.set_attr("format", "x");
    f.set_attr("version", 1);
    f.set_attr("n", std::uint64_t{1} << 40);
    f.set_attr("t", -0.25);
    const std::vector<double> g{0.0, 0.0, -9.81};
    f.set_attr("gravity", std::span<const double>(g));
    h5::Group p = f.create_group("particles");
    const std::vector<double> x{1, 2, 3, 4, 5, 6};
    p.write<double>("x", std::span<const double>(x), {2, 3});
    p.write<std::uint16_t>("type", std::vector<std::uint16_t>{7, 8});
    p.write<std::int64_t>("empty", std::vector<std::int64_t>{});
    f.write_string("text", std::string(100000, 'a') + "\nend");
    f.close();
  }
  h5::File f = h5::File::open(path);
  EXPECT_EQ(f.attr_string("format"), "x");
  EXPECT_EQ(f.attr_i64("version"), 1);
  EXPECT_EQ(f.attr_u64("n"), std::uint64_t{1} << 40);
  EXPECT_EQ(f.attr_double("t"), -0.25);
  EXPECT_EQ(f.attr_doubles("gravity"), (std::vector<double>{0.0, 0.0, -9.81}));
  EXPECT_TRUE(f.exists("particles/x"));
  EXPECT_FALSE(f.exists("particles/y"));
  EXPECT_FALSE(f.exists("nothing/y"));
  EXPECT_EQ(f.group("particles").members(), (std::vector<std::string>{"empty", "type", "x"}));
  h5::Dims d;
  EXPECT_EQ(f.read<double>("particles/x", &d), (std::vector<double>{1, 2, 3, 4, 5, 6}));
  EXPECT_EQ(d, (h5::Dims{2, 3}));
  EXPECT_EQ(f.read<double>("particles/x", {h5::kAny, 3}).size(), 6u);
  // Widening is allowed, a float read as an integer or a wrong shape is not.
  EXPECT_EQ(f.read<std::uint32_t>("particles/type"), (std::vector<std::uint32_t>{7, 8}));
  EXPECT_TRUE(f.read<std::int64_t>("particles/empty", {0}).empty());
  EXPECT_EQ(f.read_string("text").size(), 100004u);
  try {
    f.read<double>("particles/x", {2, 4});
    FAIL() << "shape mismatch not detected";
  } catch (const H5Error& e) {
    EXPECT_NE(std::string(e.what()).find("a.h5: /particles/x: shape [2, 3], expected [2, 4]"),
              std::string::npos)
        << e.what();
  }
  EXPECT_THROW(f.read<std::int32_t>("particles/x"), H5Error);
  EXPECT_THROW(f.read<std::uint8_t>("particles/type"), H5Error);
  EXPECT_THROW(f.attr_double("format"), H5Error);
  EXPECT_THROW(f.attr_string("missing"), H5Error);
  EXPECT_THROW(f.group("nothing"), H5Error);
}

TEST(H5, OpeningSomethingElseIsAnError) {
  const auto dir = temp_dir("h5_bad");
  EXPECT_THROW(h5::File::open(dir / "missing.h5"), H5Error);
  {
    std::ofstream(dir / "text.h5") << "not an hdf5 file\n";
  }
  try {
    h5::File::open(dir / "text.h5");
    FAIL();
  } catch (const H5Error& e) {
    EXPECT_NE(std::string(e.what()).find("not an HDF5 file"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(h5::is_hdf5(dir / "text.h5"));
}

// Crosses and spheres in one box: towers of crosses dropped onto each other, columns
// of balls at their static overlaps; stored in a shuffled order (as a re-sort by cell
// leaves them), with the forces of a step.
System mixed_scene() {
  System s;
  use_paper_crosses(s);
  s.types.push_back(make_sphere_type("ball", 3e-3, 2500.0));
  add_box_walls(s, 0.1, 0.06, 0.3);
  add_gate(s, 0.095, 0.06, 0.1, true);
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int t = 0; t < 3; ++t)
    for (int j = 0; j < 4; ++j) {
      const Quat q = Quat(Eigen::AngleAxisd(0.3 * j + 0.5 * t, Vec3::UnitZ())) *
                     Quat(Eigen::AngleAxisd(0.0005 * u(rng), Vec3::UnitX()));
      s.store.add(0, Vec3(0.02 + 0.028 * t, 0.02, 1.5e-3 + 3.02e-3 * j + 1e-5), q);
    }
  const double r = 3e-3, mg = s.types[1].mass * 9.81, kn = 4.5e5;
  for (int c = 0; c < 10; ++c) {
    double z = r - 4.0 * mg / kn;
    for (int j = 0; j < 3; ++j) {
      s.store.add(1, Vec3(0.01 + 0.008 * c, 0.045, z), Quat::Identity());
      z += 2.0 * r - (2 - j) * mg / kn;
    }
  }
  s.prepare();
  for (int k = 0; k < 3000; ++k) s.step();
  const std::vector<KeyedHistory> hist = s.history();
  std::vector<std::uint32_t> perm(s.store.size());
  std::iota(perm.begin(), perm.end(), 0u);
  std::shuffle(perm.begin(), perm.end(), rng);
  s.store.permute(perm);
  s.contacts = ContactSet{};
  s.prepare(hist, true);
  s.step();
  return s;
}

TEST(Snapshot, RoundTripInIdOrder) {
  const System s = mixed_scene();
  const std::size_t n = s.store.size();
  ASSERT_NE(s.store.id[0], 0u) << "the store should be out of id order";
  const auto path = temp_dir("roundtrip") / "snap_000000.h5";
  write_snapshot(path, s, SnapshotMeta{"mixed", "run", "final", 0.25}, true);
  EXPECT_FALSE(std::filesystem::exists(path.string() + ".tmp"));

  h5::File f = h5::File::open(path);
  EXPECT_EQ(f.attr_string("format"), "tangle-snapshot");
  EXPECT_EQ(f.attr_i64("version"), 1);
  EXPECT_EQ(f.attr_string("case"), "mixed");
  EXPECT_EQ(f.attr_string("phase"), "run");
  EXPECT_EQ(f.attr_string("label"), "final");
  EXPECT_EQ(f.attr_double("t"), 0.25);
  EXPECT_EQ(f.attr_double("sim_time"), s.time);
  EXPECT_EQ(f.attr_u64("step"), s.step_count);
  EXPECT_EQ(f.attr_u64("N"), n);
  EXPECT_EQ(f.attr_doubles("gravity"), (std::vector<double>{0.0, 0.0, -9.81}));

  const auto id = f.read<std::uint32_t>("particles/id", {n});
  const auto type = f.read<std::uint16_t>("particles/type", {n});
  const auto x = f.read<double>("particles/x", {n, 3});
  const auto q = f.read<double>("particles/q", {n, 4});
  const auto v = f.read<double>("particles/v", {n, 3});
  const auto w = f.read<double>("particles/omega", {n, 3});
  const auto speed = f.read<double>("particles/speed", {n});
  const auto contacts = f.read<std::uint32_t>("particles/contacts", {n});
  const auto radius = f.read<double>("particles/radius", {n});
  const std::vector<std::uint32_t> count = contacts_per_particle(s);
  std::size_t touching = 0;
  for (std::uint32_t k = 0; k < n; ++k) {
    ASSERT_EQ(id[k], k);
    const std::size_t i = s.store.index_of_id[k];
    EXPECT_EQ(type[k], s.store.type[i]);
    for (int a = 0; a < 3; ++a) {
      EXPECT_EQ(x[3 * k + a], s.store.x[i][a]);
      EXPECT_EQ(v[3 * k + a], s.store.v[i][a]);
      EXPECT_EQ(w[3 * k + a], s.store.w[i][a]);
    }
    EXPECT_EQ(q[4 * k], s.store.q[i].w());
    EXPECT_EQ(q[4 * k + 1], s.store.q[i].x());
    EXPECT_EQ(q[4 * k + 3], s.store.q[i].z());
    EXPECT_EQ(speed[k], s.store.v[i].norm());
    EXPECT_EQ(radius[k], s.types[s.store.type[i]].bounding_radius);
    EXPECT_EQ(contacts[k], count[k]);
    touching += contacts[k];
  }

  // The contact network: the touching contacts of the step, each counted by both sides.
  const Diagnostics d = s.diagnostics();
  ASSERT_GT(d.contacts, 0u);
  ASSERT_GT(d.wall_contacts, 0u);
  const std::size_t m = d.contacts + d.wall_contacts;
  EXPECT_EQ(touching, 2 * d.contacts + d.wall_contacts);
  const auto wall = f.read<std::int32_t>("contacts/wall", {m});
  const auto ia = f.read<std::uint32_t>("contacts/id_a", {m});
  const auto ib = f.read<std::uint32_t>("contacts/id_b", {m});
  const auto fn = f.read<double>("contacts/fn", {m});
  const auto force = f.read<double>("contacts/force", {m, 3});
  const auto normal = f.read<double>("contacts/normal", {m, 3});
  f.read<std::uint16_t>("contacts/piece_a", {m});
  f.read<std::uint16_t>("contacts/piece_b", {m});
  f.read<double>("contacts/point", {m, 3});
  f.read<double>("contacts/overlap", {m});
  f.read<double>("contacts/ft", {m, 3});
  for (std::size_t k = 0; k < m; ++k) {
    EXPECT_EQ(wall[k] < 0, k < d.contacts);
    if (wall[k] < 0) {
      EXPECT_LT(ia[k], ib[k]);
    }
    const double dot = force[3 * k] * normal[3 * k] + force[3 * k + 1] * normal[3 * k + 1] +
                       force[3 * k + 2] * normal[3 * k + 2];
    EXPECT_NEAR(fn[k], dot, 1e-15);
  }

  // Types and walls.
  EXPECT_EQ(f.group("types").members(), (std::vector<std::string>{"0", "1"}));
  EXPECT_EQ(f.group("types/0").attr_string("name"), "cross");
  EXPECT_EQ(f.group("types/0").attr_string("shape"), "composite");
  EXPECT_EQ(f.group("types/1").attr_string("shape"), "sphere");
  EXPECT_EQ(f.group("types/0").attr_double("mass"), s.types[0].mass);
  EXPECT_EQ(f.read<std::uint8_t>("types/0/kind", {2}), (std::vector<std::uint8_t>{1, 1}));
  f.read<double>("types/0/rotation", {2, 3, 3});
  EXPECT_EQ(f.group("walls").members().size(), 6u);
  EXPECT_EQ(f.group("walls/5").attr_string("name"), "gate");
  EXPECT_EQ(f.group("walls/5").attr_string("kind"), "rectangle");
  EXPECT_EQ(f.group("walls/0").attr_doubles("normal"), (std::vector<double>{0, 0, 1}));

  // Render arrays: a hexahedron per cross arm, a point per ball.
  EXPECT_EQ(f.shape("render/hex_cells"), (h5::Dims{24, 8}));
  EXPECT_EQ(f.shape("render/hex_points"), (h5::Dims{192, 3}));
  EXPECT_EQ(f.shape("render/sphere_points"), (h5::Dims{30, 3}));
  EXPECT_EQ(f.read<double>("render/sphere_radius", {30})[0], 3e-3);

  // Without the network.
  const auto path2 = path.parent_path() / "snap_000001.h5";
  write_snapshot(path2, s, SnapshotMeta{"mixed", "run", "", 0.5}, false);
  EXPECT_FALSE(h5::File::open(path2).exists("contacts"));
}

TEST(Snapshot, CrossIsTwoHexahedraOnItsBoxCorners) {
  System s;
  use_paper_crosses(s);
  const Vec3 x(0.01, 0.02, 0.03);
  const Quat q = Quat(Eigen::AngleAxisd(0.7, Vec3(1, 2, 3).normalized()));
  s.store.add(0, x, q);
  s.prepare();
  const auto path = temp_dir("cross") / "snap.h5";
  write_snapshot(path, s, SnapshotMeta{"c", "settle", "", -1.0}, true);
  h5::File f = h5::File::open(path);
  const auto pts = f.read<double>("render/hex_points", {16, 3});
  const auto cells = f.read<std::int64_t>("render/hex_cells", {2, 8});
  EXPECT_EQ(f.read<std::uint32_t>("render/hex_id", {2}), (std::vector<std::uint32_t>{0, 0}));
  EXPECT_EQ(f.shape("render/sphere_points"), (h5::Dims{0, 3}));
  const Mat3 rt = q.toRotationMatrix().transpose();
  for (int c = 0; c < 2; ++c) {
    // In the body frame every corner of arm c is (+-13.5, +-1, +-1.5) mm or
    // (+-1, +-13.5, +-1.5) mm, each sign combination once.
    std::vector<int> seen(8, 0);
    Vec3 p[8];
    for (int k = 0; k < 8; ++k) {
      const std::int64_t j = cells[8 * c + k];
      p[k] = Vec3(pts[3 * j], pts[3 * j + 1], pts[3 * j + 2]);
      const Vec3 b = rt * (p[k] - x);
      const Vec3 a = b.cwiseAbs();
      const bool along_x = a.x() > 0.01;
      const Vec3 h = along_x ? Vec3(0.0135, 0.001, 0.0015) : Vec3(0.001, 0.0135, 0.0015);
      EXPECT_LT((a - h).norm(), 1e-12) << "arm " << c << " corner " << k << ": " << b.transpose();
      ++seen[(b.x() > 0) + 2 * (b.y() > 0) + 4 * (b.z() > 0)];
    }
    EXPECT_EQ(seen, std::vector<int>(8, 1));
    // VTK order: the bottom face counter-clockwise seen from the top: positive volume.
    EXPECT_GT((p[1] - p[0]).cross(p[3] - p[0]).dot(p[4] - p[0]), 0.0);
    EXPECT_NEAR((p[6] - p[0]).norm(), std::sqrt(0.027 * 0.027 + 0.002 * 0.002 + 0.003 * 0.003), 1e-12);
  }
}

// The XDMF is well-formed and names existing datasets of the right shape and type
// (checked by Python's xml.etree and h5py where they exist).
TEST(Snapshot, XdmfSeriesNamesTheSnapshotsDatasets) {
  const auto run = temp_dir("xdmf");
  std::filesystem::create_directories(run / "snapshots");
  System s = mixed_scene();
  write_snapshot(run / "snapshots" / "snap_000000.h5", s, SnapshotMeta{"m", "settle", "", -0.1}, false);
  for (int k = 0; k < 100; ++k) s.step();
  write_snapshot(run / "snapshots" / "snap_000001.h5", s, SnapshotMeta{"m", "run", "before_gate", 0.0}, true);
  std::ofstream(run / "snapshots" / "snap_000002.h5.tmp") << "half written";
  std::ofstream(run / "snapshots" / "snap_000003.h5") << "damaged";
  EXPECT_EQ(write_xdmf_series(run), 2u);
  ASSERT_TRUE(std::filesystem::exists(run / "snapshots.xdmf"));
  EXPECT_FALSE(std::filesystem::exists(run / "snapshots.xdmf.tmp"));
  std::ifstream in(run / "snapshots.xdmf");
  const std::string xml((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(xml.find("snapshots/snap_000001.h5:/render/hex_points"), std::string::npos);
  EXPECT_EQ(xml.find("snap_000003"), std::string::npos);

  if (std::system("/usr/bin/python3 -c 'import h5py, xml.etree.ElementTree' > /dev/null 2>&1") != 0)
    GTEST_SKIP() << "no /usr/bin/python3 with h5py";
  const auto script = run / "check_xdmf.py";
  std::ofstream(script) << R"PY(
import sys, os, h5py, numpy as np
import xml.etree.ElementTree as ET
path = sys.argv[1]
base = os.path.dirname(path)
root = ET.parse(path).getroot()
assert root.tag == 'Xdmf' and root.get('Version') == '3.0', root.tag
temporal = root.find('Domain/Grid')
assert temporal.get('CollectionType') == 'Temporal'
steps = temporal.findall('Grid')
assert len(steps) == 2, len(steps)
times = [float(g.find('Time').get('Value')) for g in steps]
assert times == sorted(times) and times[0] == -0.1 and times[1] == 0.0, times
kinds = {('Float', '8'): 'f8', ('Int', '8'): 'i8', ('Int', '4'): 'i4', ('UInt', '4'): 'u4'}
items = 0
for step in steps:
    grids = {g.get('Name'): g for g in step.findall('Grid')}
    assert set(grids) == {'pieces', 'spheres'}, grids.keys()
    assert grids['pieces'].find('Topology').get('TopologyType') == 'Hexahedron'
    assert grids['spheres'].find('Topology').get('TopologyType') == 'Polyvertex'
    for name, g in grids.items():
        n = int(g.find('Topology').get('NumberOfElements'))
        names = {a.get('Name') for a in g.findall('Attribute')}
        assert {'id', 'type', 'speed', 'contacts'} <= names, names
        if name == 'spheres':
            assert 'radius' in names
        for a in g.findall('Attribute'):
            dims = a.find('DataItem').get('Dimensions')
            assert dims == str(n), (name, a.get('Name'), dims, n)
        for item in g.iter('DataItem'):
            f, ds = item.text.strip().split(':')
            with h5py.File(os.path.join(base, f), 'r') as h:
                d = h[ds]
                dims = tuple(int(x) for x in item.get('Dimensions').split())
                assert d.shape == dims, (ds, d.shape, dims)
                want = kinds[(item.get('NumberType'), item.get('Precision'))]
                assert d.dtype == np.dtype(want), (ds, d.dtype, want)
                items += 1
        geo = g.find('Geometry/DataItem')
        npts = int(geo.get('Dimensions').split()[0])
        top = g.find('Topology/DataItem')
        f, ds = top.text.strip().split(':')
        with h5py.File(os.path.join(base, f), 'r') as h:
            cells = h[ds][...]
            assert cells.min() >= 0 and cells.max() < npts
print('ok', items)
)PY";
  const std::string cmd = "/usr/bin/python3 " + script.string() + " " + (run / "snapshots.xdmf").string();
  EXPECT_EQ(std::system(cmd.c_str()), 0) << cmd;
}

TEST(Snapshot, TimeSeries) {
  const auto path = temp_dir("ts") / "timeseries.h5";
  write_timeseries_h5(path, {"t", "mean_speed"}, {{0.0, 1e-3, 2e-3}, {0.5, 0.25, 0.125}});
  h5::File f = h5::File::open(path);
  EXPECT_EQ(f.read<double>("timeseries/mean_speed", {3}), (std::vector<double>{0.5, 0.25, 0.125}));
  EXPECT_EQ(f.attr_string("columns"), "t,mean_speed");
  EXPECT_THROW(write_timeseries_h5(path, {"t"}, {{0.0}, {1.0}}), std::invalid_argument);
  EXPECT_THROW(write_timeseries_h5(path, {"t", "x"}, {{0.0}, {1.0, 2.0}}), std::invalid_argument);
}

}  // namespace
}  // namespace tangle

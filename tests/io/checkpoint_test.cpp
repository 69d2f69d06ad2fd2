// Checkpoints (io/checkpoint.hpp): a round trip gives the same bits, a damaged file is
// refused with a clear message and leaves the System as it was, and a restart steps
// to the same bits as the run that never stopped (DESIGN.md decision 3).
#include <gtest/gtest.h>
#include <hdf5.h>

#include <algorithm>
#include <bit>
#include <cstring>
#include <tuple>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include "support/state_by_id.hpp"
#include "io/checkpoint.hpp"
#include "io/h5.hpp"
#include "solver/scenes.hpp"

namespace tangle {
namespace {

namespace fs = std::filesystem;

fs::path temp_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("tangle_checkpoint_test_" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

// The case without its state: types, walls, materials, parameters, and a few particles
// (a state the checkpoint must overwrite).
System sphere_case() {
  System s;
  PackingSpec p;
  p.count = 400;
  p.radius = 1e-3;
  build_sphere_packing(s, p, false);
  s.particle_particle.mu_r = 0.1;  // rolling history (m_k) too
  s.particle_wall.mu_r = 0.1;
  return s;
}

// Three towers of four crosses, each layer turned, dropped from 10 um onto each other:
// lasting contacts between arms and with the floor, warm GJK simplices.
System cross_case() {
  System s;
  use_paper_crosses(s);
  add_box_walls(s, 0.1, 0.06, 0.3);
  add_gate(s, 0.095, 0.06, 0.1, true);
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int t = 0; t < 3; ++t)
    for (int j = 0; j < 4; ++j) {
      const Quat q = Quat(Eigen::AngleAxisd(0.3 * j + 0.5 * t, Vec3::UnitZ())) *
                     Quat(Eigen::AngleAxisd(0.0005 * u(rng), Vec3::UnitX()));
      const std::size_t i = s.store.add(0, Vec3(0.02 + 0.028 * t, 0.03, 1.5e-3 + 3.02e-3 * j + 1e-5), q);
      s.store.v[i] = Vec3(0.02 * u(rng), 0.02 * u(rng), 0.0);
    }
  return s;
}

// A case run until its contacts carry history.
const System& sphere_run() {
  static const System s = [] {
    System r = sphere_case();
    r.prepare();
    for (int k = 0; k < 3000; ++k) r.step();
    return r;
  }();
  return s;
}

const System& cross_run() {
  static const System s = [] {
    System r = cross_case();
    r.prepare();
    for (int k = 0; k < 8000; ++k) r.step();
    r.walls.back().velocity = Vec3(0.0, 0.0, 0.5);  // a moving gate: its state is in the checkpoint
    return r;
  }();
  return s;
}

RunState sample_run_state(std::size_t n) {
  RunState r;
  r.phase = static_cast<std::int64_t>(Phase::Run);
  r.phase_start = 0.125;
  r.t_open = 0.1 / 3.0;
  r.poured = 17;
  r.batches = 3;
  r.next_batch = -0.0;
  r.snapshots = 4;
  r.next_snapshot = 1e-300;
  r.checkpoints = 9;
  r.h0 = 0.1;
  r.l0 = 0.04;
  r.w0 = 0.02;
  r.wall_seconds = 12.5;
  r.quiet_since = 0.1 / 7.0;
  std::mt19937_64 g(42);
  g.discard(1000);
  std::ostringstream os;
  os << g;
  r.rng = os.str();
  for (std::size_t k = 0; k < n; ++k) r.x_open.push_back(std::sqrt(static_cast<double>(k)));
  return r;
}

template <class T>
bool same_bits(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0);
}

bool same_store(const ParticleStore& a, const ParticleStore& b) {
  bool same = true;
#define TANGLE_CMP(T, name, ckpt) \
  if constexpr (ckpt) same = same && same_bits(a.name, b.name);
  TANGLE_PARTICLE_FIELDS(TANGLE_CMP)
#undef TANGLE_CMP
  return same && a.index_of_id == b.index_of_id && a.next_id == b.next_id;
}

std::vector<KeyedHistory> sorted(std::vector<KeyedHistory> v) {
  std::sort(v.begin(), v.end(), [](const KeyedHistory& x, const KeyedHistory& y) {
    return std::tie(x.id_a, x.id_b, x.pa, x.pb) < std::tie(y.id_a, y.id_b, y.pa, y.pb);
  });
  return v;
}

bool same_history(const std::vector<KeyedHistory>& a, const std::vector<KeyedHistory>& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t k = 0; k < a.size(); ++k) {
    const KeyedHistory &x = a[k], &y = b[k];
    if (x.id_a != y.id_a || x.id_b != y.id_b || x.pa != y.pa || x.pb != y.pb || x.simplex != y.simplex ||
        x.active != y.active || std::memcmp(&x.h, &y.h, sizeof(ContactHistory)) != 0 ||
        std::bit_cast<std::uint64_t>(x.twist_value()) != std::bit_cast<std::uint64_t>(y.twist_value()))
      return false;
  }
  return true;
}

bool same_run_state(const RunState& a, const RunState& b) {
  bool same = true;
  std::size_t k = 0;
  std::vector<const void*> pb;
  b.visit([&](const char*, const auto& v) { pb.push_back(&v); });
  a.visit([&](const char* n, const auto& v) {
    using T = std::decay_t<decltype(v)>;
    const T& w = *static_cast<const T*>(pb[k++]);
    bool eq;
    if constexpr (std::is_same_v<T, double>) eq = std::memcmp(&v, &w, sizeof(double)) == 0;
    else if constexpr (std::is_same_v<T, std::vector<double>>) eq = same_bits(v, w);
    else eq = v == w;
    if (!eq) ADD_FAILURE() << "RunState." << n << " differs";
    same = same && eq;
  });
  return same;
}

// Everything read_checkpoint may change, to check that a refused file changed nothing.
struct Fingerprint {
  ParticleStore store;
  std::vector<Wall> walls;
  double time;
  std::uint64_t step, rebuilds;
  SimParams params;
  RunState run;
  std::size_t pairs;
};
Fingerprint fingerprint(const System& s, const RunState& r) {
  return {s.store, s.walls, s.time, s.step_count, s.rebuild_count, s.params, r, s.contacts.pairs.size()};
}
bool unchanged(const Fingerprint& f, const System& s, const RunState& r) {
  bool walls = f.walls.size() == s.walls.size();
  for (std::size_t k = 0; walls && k < f.walls.size(); ++k)
    walls = f.walls[k].point == s.walls[k].point && f.walls[k].velocity == s.walls[k].velocity &&
            f.walls[k].active == s.walls[k].active;
  return same_store(f.store, s.store) && walls && f.time == s.time && f.step == s.step_count &&
         f.rebuilds == s.rebuild_count && f.params.dt == s.params.dt && same_run_state(f.run, r) &&
         f.pairs == s.contacts.pairs.size();
}

TEST(Checkpoint, RoundTripGivesTheSameBits) {
  for (const System* src : {&sphere_run(), &cross_run()}) {
    const fs::path path = temp_dir("roundtrip") / "ckpt_000001.h5";
    const RunState run = sample_run_state(src->store.size());
    write_checkpoint(path, *src, run, "data/cases/x.toml", "[simulation]\ndt = 1e-6\n");
    EXPECT_TRUE(fs::exists(path));
    EXPECT_FALSE(fs::exists(path.string() + ".tmp"));

    const CheckpointInfo info = read_checkpoint_info(path);
    EXPECT_EQ(info.version, kCheckpointVersion);
    EXPECT_EQ(info.N, src->store.size());
    EXPECT_EQ(info.step, src->step_count);
    EXPECT_EQ(info.time, src->time);
    EXPECT_EQ(info.phase, "run");
    EXPECT_EQ(info.case_path, "data/cases/x.toml");
    EXPECT_EQ(info.case_text, "[simulation]\ndt = 1e-6\n");

    System dst = src == &sphere_run() ? sphere_case() : cross_case();
    dst.params.dt *= 0.5;  // restored from the checkpoint
    RunState back;
    const std::vector<KeyedHistory> carry = read_checkpoint(path, dst, back);
    EXPECT_TRUE(same_store(src->store, dst.store));
    const std::vector<KeyedHistory> hist = src->history();
    ASSERT_GT(std::count_if(hist.begin(), hist.end(), [](const KeyedHistory& h) { return h.active; }), 5);
    EXPECT_TRUE(same_history(hist, carry));
    EXPECT_TRUE(same_run_state(run, back));
    EXPECT_EQ(dst.time, src->time);
    EXPECT_EQ(dst.step_count, src->step_count);
    EXPECT_EQ(dst.rebuild_count, src->rebuild_count);
    EXPECT_EQ(dst.narrow_stats.gjk, src->narrow_stats.gjk);
    EXPECT_EQ(dst.narrow_stats.fallback, src->narrow_stats.fallback);
    EXPECT_EQ(dst.narrow_stats.bed, src->narrow_stats.bed);
    if (src == &cross_run()) {
      // The crosses lie flat on each other: persistent beds (their reference faces in the
      // cached words, box_bed_patch), which the round trip must carry.
      EXPECT_GT(src->narrow_stats.bed, 0u);
      ASSERT_GT(std::count_if(hist.begin(), hist.end(), [](const KeyedHistory& h) { return is_bed_code(h.simplex); }), 0);
    }
    EXPECT_EQ(dst.params.dt, src->params.dt);
    EXPECT_EQ(dst.params.gravity, src->params.gravity);
    for (std::size_t k = 0; k < src->walls.size(); ++k) {
      EXPECT_EQ(dst.walls[k].point, src->walls[k].point);
      EXPECT_EQ(dst.walls[k].velocity, src->walls[k].velocity);
      EXPECT_EQ(dst.walls[k].active, src->walls[k].active);
    }
  }
}

// Writes a valid checkpoint of the cross run into dir/name.
fs::path good_checkpoint(const fs::path& dir, const std::string& name) {
  const fs::path p = dir / name;
  write_checkpoint(p, cross_run(), sample_run_state(cross_run().store.size()), "c.toml", "text");
  return p;
}

// read_checkpoint must refuse `path` with a message naming it and containing each of
// `what`, leaving the System and the RunState as they were.
void expect_refused(const fs::path& path, const std::vector<std::string>& what) {
  System s = cross_case();
  s.prepare();
  RunState r = sample_run_state(3);
  const Fingerprint before = fingerprint(s, r);
  try {
    read_checkpoint(path, s, r);
    ADD_FAILURE() << path << ": accepted";
  } catch (const CheckpointError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find(path.string()), std::string::npos) << m;
    for (const std::string& w : what) EXPECT_NE(m.find(w), std::string::npos) << "message: " << m;
  }
  EXPECT_TRUE(unchanged(before, s, r));
}

// The same, and `tangle info` (read_checkpoint_info) refuses it too.
void expect_refused(const fs::path& path, const std::string& what) {
  expect_refused(path, std::vector<std::string>{what});
  EXPECT_THROW(read_checkpoint_info(path), CheckpointError);
}

TEST(Checkpoint, TruncatedFileIsRefused) {
  const fs::path dir = temp_dir("truncated");
  const fs::path good = good_checkpoint(dir, "good.h5");
  std::ifstream in(good, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const fs::path bad = dir / "ckpt_000002.h5";
  std::ofstream(bad, std::ios::binary) << bytes.substr(0, bytes.size() / 2);
  expect_refused(bad, "truncated");
}

TEST(Checkpoint, FlippedByteInADatasetIsRefused) {
  const fs::path dir = temp_dir("flipped");
  const fs::path p = good_checkpoint(dir, "ckpt_000003.h5");
  // Where the first chunk of /particles/x lies in the file.
  haddr_t addr = 0;
  hsize_t size = 0;
  {
    const hid_t f = H5Fopen(p.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
    const hid_t d = H5Dopen2(f, "particles/x", H5P_DEFAULT);
    hsize_t offset[2];
    unsigned mask = 0;
    const hid_t space = H5Dget_space(d);
    ASSERT_GE(H5Dget_chunk_info(d, space, 0, offset, &mask, &addr, &size), 0);
    H5Sclose(space);
    H5Dclose(d);
    H5Fclose(f);
  }
  ASSERT_GT(size, 100u);
  std::fstream io(p, std::ios::binary | std::ios::in | std::ios::out);
  io.seekg(static_cast<std::streamoff>(addr + size / 2));
  char c = 0;
  io.read(&c, 1);
  c = static_cast<char>(c ^ 0x10);
  io.seekp(static_cast<std::streamoff>(addr + size / 2));
  io.write(&c, 1);
  io.close();
  // The root attributes are intact: only the full read sees the damage.
  EXPECT_NO_THROW(read_checkpoint_info(p));
  System s = cross_case();
  s.prepare();
  RunState r;
  const Fingerprint before = fingerprint(s, r);
  try {
    read_checkpoint(p, s, r);
    ADD_FAILURE() << "a flipped byte was not detected";
  } catch (const CheckpointError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("/particles/x"), std::string::npos) << m;
    EXPECT_NE(m.find("Fletcher32"), std::string::npos) << m;
  }
  EXPECT_TRUE(unchanged(before, s, r));
  EXPECT_TRUE(latest_valid_checkpoint(dir).empty());
}

// The cross run's checkpoint, written by this build, marked as an older version (whose
// reader then leaves out the columns that version did not have).
fs::path cross_checkpoint_as_version(const char* dir_name, std::int64_t version) {
  const fs::path p = temp_dir(dir_name) / "ckpt_000001.h5";
  const System& src = cross_run();
  write_checkpoint(p, src, sample_run_state(src.store.size()), "data/cases/x.toml", "");
  h5::File f = h5::File::open(p, true);
  f.set_attr("version", version);
  f.close();
  return p;
}

// Version 3 has no run/quiet_since (the settle stage's quiet spell): read as -1, none
// (the rest window then starts at the next quiet check), everything else as written.
// The contact model is a parameter of the run: a run of the point model restarts as one; a
// file without the attribute (written before the point model) is read as the patch, all it
// could be; a value that names no model is refused.
TEST(Checkpoint, ContactModelIsKept) {
  System src = cross_run();
  src.params.contact_model = ContactModel::Point;
  const fs::path p = temp_dir("contact_model") / "point.h5";
  write_checkpoint(p, src, sample_run_state(src.store.size()), "c.toml", "text");
  System dst = cross_case();
  RunState back;
  read_checkpoint(p, dst, back);
  EXPECT_EQ(dst.params.contact_model, ContactModel::Point);
  {
    h5::File f = h5::File::open(p, true);
    const h5::Group pr = f.group("params");
    ASSERT_TRUE(pr.has_attr("contact_model"));
    ASSERT_GE(H5Adelete(pr.id(), "contact_model"), 0);
    f.close();
  }
  System old = cross_case();
  old.params.contact_model = ContactModel::Point;
  read_checkpoint(p, old, back);
  EXPECT_EQ(old.params.contact_model, ContactModel::Patch);
  {
    h5::File f = h5::File::open(p, true);
    f.group("params").set_attr("contact_model", std::int64_t{7});
    f.close();
  }
  expect_refused(p, std::vector<std::string>{"contact_model = 7"});  // (info does not read params)
}

TEST(Checkpoint, Version3IsRead) {
  const System& src = cross_run();
  const fs::path p = cross_checkpoint_as_version("version3", 3);
  {
    h5::File f = h5::File::open(p, true);
    const h5::Group r = f.group("run");
    ASSERT_TRUE(r.has_attr("quiet_since"));
    ASSERT_GE(H5Adelete(r.id(), "quiet_since"), 0);
    f.close();
  }
  System dst = cross_case();
  RunState back;
  const std::vector<KeyedHistory> carry = read_checkpoint(p, dst, back);
  EXPECT_TRUE(same_store(src.store, dst.store));
  EXPECT_TRUE(same_history(sorted(src.history()), sorted(carry)));
  RunState expected = sample_run_state(src.store.size());
  expected.quiet_since = -1.0;
  EXPECT_TRUE(same_run_state(expected, back));
}

// Version 2 has no history/rho2 column: read as 0, "not known" (the first step of a
// patch then does not scale its twisting spring), everything else as written.
TEST(Checkpoint, Version2IsRead) {
  const System& src = cross_run();
  const fs::path p = cross_checkpoint_as_version("version2", 2);
  std::vector<KeyedHistory> expected = src.history();
  std::size_t patches = 0;
  for (KeyedHistory& h : expected) {
    patches += h.h.rho2 > 0.0;
    h.h.rho2 = 0.0;
  }
  EXPECT_GT(patches, 0u);  // the written file had rho2 to leave out
  System dst = cross_case();
  RunState back;
  const std::vector<KeyedHistory> carry = read_checkpoint(p, dst, back);
  EXPECT_TRUE(same_store(src.store, dst.store));
  EXPECT_TRUE(same_history(sorted(expected), sorted(carry)));
}

// Version 1 has no history/twist column (its build kept the twist spring in m_k): the
// twist is m_k . n_prev, what that build read from m_k at the next step.
TEST(Checkpoint, Version1IsRead) {
  const System& src = cross_run();
  const fs::path p = cross_checkpoint_as_version("version1", 1);
  System dst = cross_case();
  RunState back;
  const std::vector<KeyedHistory> carry = read_checkpoint(p, dst, back);
  EXPECT_TRUE(same_store(src.store, dst.store));
  std::size_t twisted = 0;
  for (const KeyedHistory& h : carry) {
    EXPECT_TRUE(std::isnan(h.twist));
    EXPECT_EQ(h.twist_value(), h.h.m_k.dot(h.h.n_prev));
    twisted += h.active && h.twist_value() != 0.0;
  }
  EXPECT_GT(twisted, 0u);
}

// A negative patch moment (rho2) in the history is refused with the row it is in, and
// nothing is restored.
TEST(Checkpoint, NegativeRho2IsRefused) {
  const fs::path p = temp_dir("rho2") / "ckpt_000001.h5";
  const System& src = cross_run();
  write_checkpoint(p, src, sample_run_state(src.store.size()), "data/cases/x.toml", "");
  std::size_t row = 0;
  {
    h5::File f = h5::File::open(p, true);
    const h5::Group h = f.group("history");
    std::vector<double> rho2 = h.read<double>("rho2");
    row = static_cast<std::size_t>(std::find_if(rho2.begin(), rho2.end(), [](double v) { return v > 0.0; }) -
                                   rho2.begin());
    ASSERT_LT(row, rho2.size());  // a patch row to spoil
    rho2[row] = -rho2[row];
    ASSERT_GE(H5Ldelete(h.id(), "rho2", H5P_DEFAULT), 0);
    h.write("rho2", rho2);
    f.close();
  }
  expect_refused(p, {"history row " + std::to_string(row) + ":", "rho2 = -", "is negative"});
}

TEST(Checkpoint, UnknownVersionIsRefused) {
  const fs::path dir = temp_dir("version");
  const fs::path p = good_checkpoint(dir, "ckpt_000004.h5");
  {
    h5::File f = h5::File::open(p, true);
    f.set_attr("version", std::int64_t{99});
    f.close();
  }
  expect_refused(p, "version 99 is not supported");
}

TEST(Checkpoint, NonHdf5FileIsRefused) {
  const fs::path dir = temp_dir("text");
  const fs::path p = dir / "ckpt_000005.h5";
  std::ofstream(p) << "[simulation]\ndt = 1e-6\n";
  expect_refused(p, "not an HDF5 file");
  expect_refused(dir / "missing.h5", "no such file");
}

TEST(Checkpoint, WrongCaseIsRefused) {
  const fs::path dir = temp_dir("wrong_case");
  const fs::path p = good_checkpoint(dir, "ckpt_000006.h5");
  System s = sphere_case();  // 5 walls, not 6
  s.prepare();
  RunState r;
  const Fingerprint before = fingerprint(s, r);
  try {
    read_checkpoint(p, s, r);
    ADD_FAILURE();
  } catch (const CheckpointError& e) {
    EXPECT_NE(std::string(e.what()).find("6 walls in the checkpoint, 5 in the case"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(unchanged(before, s, r));
}

TEST(Checkpoint, LatestValidAndPrune) {
  const fs::path dir = temp_dir("latest");
  good_checkpoint(dir, "ckpt_000001.h5");
  good_checkpoint(dir, "ckpt_000002.h5");
  std::ofstream(dir / "ckpt_000003.h5") << "broken";
  std::ofstream(dir / "ckpt_000004.h5.tmp") << "half written";
  EXPECT_EQ(latest_valid_checkpoint(dir).filename(), "ckpt_000002.h5");
  prune_checkpoints(dir, 2);
  EXPECT_FALSE(fs::exists(dir / "ckpt_000001.h5"));
  EXPECT_TRUE(fs::exists(dir / "ckpt_000002.h5"));
  EXPECT_TRUE(fs::exists(dir / "ckpt_000003.h5"));
  EXPECT_FALSE(fs::exists(dir / "ckpt_000004.h5.tmp"));
  EXPECT_TRUE(latest_valid_checkpoint(dir / "none").empty());
}

TEST(Checkpoint, Describe) {
  const fs::path dir = temp_dir("describe");
  const fs::path p = good_checkpoint(dir, "ckpt_000007.h5");
  const std::string d = describe_h5(p);
  EXPECT_NE(d.find("tangle-checkpoint version 4"), std::string::npos) << d;
  EXPECT_NE(d.find("N         12"), std::string::npos) << d;
  EXPECT_NE(d.find("phase     run"), std::string::npos) << d;
  EXPECT_NE(d.find("c.toml"), std::string::npos) << d;
  std::ofstream(dir / "x.h5") << "x";
  EXPECT_ANY_THROW(describe_h5(dir / "x.h5"));
}

bool same_state(const test::StateById& a, const test::StateById& b) {
  return test::bit_differences(a, b) == 0;
}
using test::by_id;

TEST(Checkpoint, RestartGivesTheSameBitsAsTheUninterruptedRun) {
  for (const System* start : {&sphere_run(), &cross_run()}) {
    const bool spheres = start == &sphere_run();
    const int steps = spheres ? 1500 : 2000;
    const fs::path path = temp_dir("restart") / "ckpt_000001.h5";
    write_checkpoint(path, *start, RunState{}, "c.toml", "");

    System through = *start;
    for (int k = 0; k < steps; ++k) through.step();

    System resumed = spheres ? sphere_case() : cross_case();
    RunState run;
    const std::vector<KeyedHistory> carry = read_checkpoint(path, resumed, run);
    resumed.prepare(carry, /*forces_valid=*/true);
    for (int k = 0; k < steps; ++k) resumed.step();

    EXPECT_TRUE(same_state(by_id(through), by_id(resumed))) << (spheres ? "spheres" : "crosses");
    EXPECT_FALSE(same_state(by_id(through), by_id(*start)));
    EXPECT_EQ(through.time, resumed.time);
    EXPECT_EQ(through.step_count, resumed.step_count);
    EXPECT_TRUE(same_history(sorted(through.history()), sorted(resumed.history())));
  }
}

}  // namespace
}  // namespace tangle

// Exact restart (issue 4): a run of 2M steps and a run of M steps resumed for M more
// give the same bits, for spheres and for poured crosses, with 1 and 2 threads; a
// run killed with SIGKILL at a random moment resumes from its last complete
// checkpoint to the same bits; a broken newest checkpoint is skipped, and a broken
// checkpoint given by name is refused without touching the run directory.
#include <gtest/gtest.h>
#include <omp.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <thread>

#include "io/checkpoint.hpp"
#include "solver/dam_break.hpp"
#include "support/state_by_id.hpp"
#include "support/table1_case.hpp"

extern char** environ;

namespace tangle {
namespace {

namespace fs = std::filesystem;

fs::path scratch(const std::string& name) {
  const fs::path p = fs::temp_directory_path() / ("tangle_restart_" + name);
  fs::remove_all(p);
  fs::create_directories(p);
  return p;
}

const char* const kMaterials = test::kTable1Materials;

std::string fmt_case_tail(std::size_t n);

// Spheres on a lattice behind a gate removed at step 4000 (settle t_max 0.01 s).
std::string spheres_case(std::size_t n) {
  return std::string(R"([simulation]
dt = 2.5e-6
seed = 3

[[particles]]
name = "bead"
shape = "sphere"
radius = 3e-3
density = 2500.0
)") + kMaterials + fmt_case_tail(n);
}

std::string fmt_case_tail(std::size_t n) {
  std::ostringstream s;
  s << R"(
[box]
length = 0.3
width = 0.06
height = 0.2

[gate]
x = 0.06
motion = "instant"

[fill]
type = "bead"
count = )" << n << R"(
speed = 0.2

[settle]
rest_speed = 0.0
t_max = 0.01

[run]
t_max = 1.0

[output]
snapshot_interval = 0.004

[checkpoint]
every_steps = 400
every_seconds = 0
keep = 2
)";
  return s.str();
}

// Crosses poured in batches (the generator's state crosses the checkpoint) behind a
// gate lifted with the measured law.
std::string crosses_case() {
  return std::string(R"([simulation]
dt = 2.5e-6
seed = 11

[[particles]]
name = "cross"
shape = "cross"
density = 770.0
)") + kMaterials + R"(
[box]
length = 0.2
width = 0.06
height = 0.2

[gate]
x = 0.05
motion = "lift"

[fill]
type = "cross"
count = 40

[pour]
batch = 10
interval = 0.002
band = 0.03

[settle]
rest_speed = 0.0
t_max = 0.004

[run]
t_max = 1.0

[output]
snapshot_interval = 0.003
)";
}

CaseConfig write_case(const fs::path& dir, const std::string& text) {
  const fs::path p = dir / "case.toml";
  std::ofstream(p) << text;
  return load_case(p.string());
}

RunSummary run_to(CaseConfig c, const fs::path& out, std::uint64_t steps, int threads) {
  c.output_dir = out.string();
  omp_set_num_threads(threads);
  RunOptions opt;
  opt.max_steps = steps;
  opt.handle_signals = false;
  return run_case(c, opt);
}

RunSummary resume_to(const fs::path& from, std::uint64_t steps, int threads) {
  omp_set_num_threads(threads);
  RunOptions opt;
  opt.max_steps = steps;
  opt.handle_signals = false;
  return resume_case(from.string(), opt, "", threads);
}

// Compares the complete state of two checkpoints by particle id, bit for bit.
void expect_same_state(const std::string& a, const std::string& b) {
  System sa, sb;
  RunState ra, rb;
  load_checkpoint_system(a, sa, ra);
  load_checkpoint_system(b, sb, rb);
  ASSERT_EQ(sa.store.size(), sb.store.size());
  EXPECT_EQ(sa.step_count, sb.step_count);
  EXPECT_EQ(std::memcmp(&sa.time, &sb.time, sizeof(double)), 0);
  const std::size_t diff = test::bit_differences(test::by_id(sa), test::by_id(sb), true);
  EXPECT_EQ(diff, 0u) << "particles whose state differs in some bit";
  EXPECT_EQ(ra.phase, rb.phase);
  EXPECT_EQ(ra.poured, rb.poured);
  EXPECT_EQ(ra.snapshots, rb.snapshots);
  EXPECT_EQ(ra.rng, rb.rng);
  EXPECT_EQ(sa.history().size(), sb.history().size());
  for (std::size_t w = 0; w < sa.walls.size(); ++w) {
    EXPECT_EQ(sa.walls[w].active, sb.walls[w].active);
    EXPECT_EQ(std::memcmp(sa.walls[w].point.data(), sb.walls[w].point.data(), sizeof(Vec3)), 0);
  }
}

std::string read_file(const fs::path& p) {
  std::ifstream f(p);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

TEST(DamBreak, RunEndsAtRestOnlyAfterTheGateClearedTheColumn) {
  // The gate lifted at 43 m/s^2 up to 3 m/s is gone once its bottom is 1 cm above the
  // column: for H0 = 4.92 cm after sqrt(2 (0.0592 m) / 43) = 0.0525 s, then one collapse
  // time sqrt(H0 / g) = 0.0708 s more.
  CaseConfig c;
  c.gate = GateMotion::Lift;
  c.gate_acceleration = 43.0;
  c.gate_max_speed = 3.0;
  c.run_t_min = 0.05;
  EXPECT_NEAR(earliest_rest(c, 0.0492, 9.81),
              std::sqrt(2.0 * 0.0592 / 43.0) + std::sqrt(0.0492 / 9.81), 1e-12);
  // A column taller than the gate's acceleration run (3^2 / (2 43) = 0.105 m): then at 3 m/s.
  EXPECT_NEAR(earliest_rest(c, 0.2, 9.81),
              3.0 / 43.0 + (0.21 - 4.5 / 43.0) / 3.0 + std::sqrt(0.2 / 9.81), 1e-12);
  // A gate removed at once: the collapse time alone, or t_min where it is longer.
  c.gate = GateMotion::Instant;
  EXPECT_NEAR(earliest_rest(c, 0.0492, 9.81), std::sqrt(0.0492 / 9.81), 1e-12);
  EXPECT_DOUBLE_EQ(earliest_rest(c, 0.001, 9.81), 0.05);
  c.run_t_min = 1.0;
  c.gate = GateMotion::Lift;
  EXPECT_DOUBLE_EQ(earliest_rest(c, 0.0492, 9.81), 1.0);
}

// One bead dropped into an empty box (no gate: a settling case), e_n = 0.85, bouncing
// from about 1 cm for about half a second (t0 (1 + e) / (1 - e), t0 the first fall's
// 0.05 s). At the top of every bounce its speed passes through zero.
// In_run: behind a gate (removed at 0.01 s, before the first landing), the window the run's.
std::string bouncing_bead_case(double rest_window, bool in_run = false) {
  std::ostringstream s;
  s << R"([simulation]
dt = 2.5e-6

[[particles]]
name = "bead"
shape = "sphere"
radius = 3e-3
density = 2500.0
)" << kMaterials << R"(
[box]
length = 0.05
width = 0.05
height = 0.1

[fill]
type = "bead"
count = 1
gap = 10.0
)";
  if (in_run)
    s << "\n[gate]\nx = 0.04\nmotion = \"instant\"\n\n[settle]\nrest_speed = 0.0\nt_max = 0.01\n\n"
      << "[run]\nrest_speed = 0.02\nrest_window = " << rest_window << "\nt_max = 3.0\n";
  else
    s << "\n[settle]\nrest_speed = 0.02\nrest_window = " << rest_window << "\nt_max = 3.0\n";
  return s.str();
}

// The settle stage's rest holds over rest_window: a bead at the top of a bounce is not
// at rest. With rest_window = 0 (the mean speed at one check) the stage ends at the
// first bounce's top, 6 mm above the floor; with the default 0.05 s it ends with
// the bead on the floor (bounces below 0.02 m/s rise 20 um at most). A run stopped
// inside the quiet spell and resumed ends the stage at the same step (the spell's start
// is in the checkpoint, RunState::quiet_since).
TEST(DamBreak, SettleRestHoldsOverItsWindow) {
  const fs::path d = scratch("rest_window");
  omp_set_num_threads(1);
  auto bead_height = [](const RunSummary& s) {
    System sys;
    RunState r;
    load_checkpoint_system(s.checkpoint, sys, r);
    return sys.store.x[0].z() - 3e-3;
  };
  const RunSummary once = run_to(write_case(d, bouncing_bead_case(0.0)), d / "once", 0, 1);
  ASSERT_TRUE(once.reached_rest);
  EXPECT_GT(bead_height(once), 3e-3) << "at the first bounce's top";

  const CaseConfig c = write_case(d, bouncing_bead_case(0.05));
  const RunSummary whole = run_to(c, d / "whole", 0, 1);
  ASSERT_TRUE(whole.reached_rest);
  EXPECT_GT(whole.settle_time, once.settle_time + 0.3) << "the bounces take about half a second";
  EXPECT_LT(std::abs(bead_height(whole)), 2e-5);

  // Stopped 0.02 s before the stage ends, inside its quiet spell, and resumed.
  const auto mid = static_cast<std::uint64_t>((whole.settle_time - 0.02) / 2.5e-6);
  const RunSummary half = run_to(c, d / "split", mid, 1);
  ASSERT_FALSE(half.finished);
  {
    System sys;
    RunState r;
    load_checkpoint_system(half.checkpoint, sys, r);
    EXPECT_GE(r.quiet_since, 0.0) << "the checkpoint is inside a quiet spell";
    EXPECT_LT(r.quiet_since, sys.time);
  }
  const RunSummary rest = resume_to(half.checkpoint, 0, 1);
  ASSERT_TRUE(rest.reached_rest);
  EXPECT_EQ(rest.steps, whole.steps);
  EXPECT_EQ(std::memcmp(&rest.settle_time, &whole.settle_time, sizeof(double)), 0);
  expect_same_state(whole.checkpoint, rest.checkpoint);
}

// The run's rest likewise: behind a gate removed before it lands, the bead bounces in
// the run; with [run] rest_window = 0 the run ends at a bounce's top (the first after
// t_min = 0.05 s), with 0.05 s on the floor.
TEST(DamBreak, RunRestHoldsOverItsWindow) {
  const fs::path d = scratch("run_rest_window");
  auto bead_height = [](const RunSummary& s) {
    System sys;
    RunState r;
    load_checkpoint_system(s.checkpoint, sys, r);
    return sys.store.x[0].z() - 3e-3;
  };
  const RunSummary once = run_to(write_case(d, bouncing_bead_case(0.0, true)), d / "once", 0, 1);
  ASSERT_TRUE(once.reached_rest);
  EXPECT_GT(bead_height(once), 3e-3) << "at a bounce's top";
  const RunSummary held = run_to(write_case(d, bouncing_bead_case(0.05, true)), d / "held", 0, 1);
  ASSERT_TRUE(held.reached_rest);
  EXPECT_GT(held.run_time, once.run_time + 0.3);
  EXPECT_LT(std::abs(bead_height(held)), 2e-5);
}

TEST(Restart, SpheresResumeGivesTheSameBits) {
  const fs::path d = scratch("spheres");
  const CaseConfig c = write_case(d, spheres_case(300));
  // M = 3000 is inside the settling, 2M = 6000 after the gate opened at step 4000.
  const RunSummary whole = run_to(c, d / "whole", 6000, 2);
  ASSERT_FALSE(whole.finished);
  const RunSummary half = run_to(c, d / "split", 3000, 1);
  EXPECT_EQ(half.steps, 3000u);
  const RunSummary rest = resume_to(half.checkpoint, 6000, 2);
  EXPECT_EQ(rest.steps, 6000u);
  expect_same_state(whole.checkpoint, rest.checkpoint);
  EXPECT_EQ(read_file(d / "whole" / "timeseries.csv"), read_file(d / "split" / "timeseries.csv"));
  EXPECT_TRUE(fs::exists(d / "split" / "snapshots.xdmf"));
}

TEST(Restart, PouredCrossesResumeGivesTheSameBits) {
  const fs::path d = scratch("crosses");
  const CaseConfig c = write_case(d, crosses_case());
  // 2600 is between two checks (every 400 steps) and between two pouring batches.
  const RunSummary whole = run_to(c, d / "whole", 5200, 1);
  const RunSummary half = run_to(c, d / "split", 2600, 2);
  const RunSummary rest = resume_to(d / "split", 5200, 1);
  expect_same_state(whole.checkpoint, rest.checkpoint);
  EXPECT_EQ(read_file(d / "whole" / "timeseries.csv"), read_file(d / "split" / "timeseries.csv"));
  System s;
  RunState r;
  load_checkpoint_system(whole.checkpoint, s, r);
  EXPECT_GT(r.poured, 20u) << "pouring went on across the checkpoint";
}

TEST(Restart, KilledRunResumesFromItsLastCompleteCheckpoint) {
  const fs::path d = scratch("kill");
  const CaseConfig c = write_case(d, spheres_case(2000));
  const RunSummary whole = run_to(c, d / "whole", 6000, 2);

  const fs::path out = d / "killed";
  std::vector<std::string> args = {TANGLE_BINARY, "run", c.path, "-q", "-t", "2", "-o", out.string(),
                                   "--max-steps", "6000"};
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  pid_t pid = 0;
  ASSERT_EQ(posix_spawn(&pid, TANGLE_BINARY, nullptr, nullptr, argv.data(), environ), 0);
  // Kill it at a random moment once it has written a checkpoint or two.
  std::mt19937_64 rng(std::random_device{}());
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (!fs::exists(out / "checkpoints" / "ckpt_000002.h5") && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  std::this_thread::sleep_for(std::chrono::milliseconds(std::uniform_int_distribution<int>(0, 400)(rng)));
  kill(pid, SIGKILL);
  int status = 0;
  waitpid(pid, &status, 0);
  const RunSummary rest = resume_to(out, 6000, 2);
  EXPECT_EQ(rest.steps, 6000u);
  expect_same_state(whole.checkpoint, rest.checkpoint);
  EXPECT_EQ(read_file(d / "whole" / "timeseries.csv"), read_file(out / "timeseries.csv"));
}

TEST(Restart, AFreshRunClearsAnEarlierRunsOutputs) {
  const fs::path d = scratch("rerun");
  const CaseConfig c = write_case(d, spheres_case(300));
  run_to(c, d / "out", 2400, 1);   // snapshots at 0, 0.004 s; checkpoints every 400 steps
  const RunSummary second = run_to(c, d / "out", 400, 1);
  std::size_t snaps = 0, ckpts = 0;
  for (const auto& e : fs::directory_iterator(d / "out" / "snapshots")) snaps += e.path().extension() == ".h5";
  for (const auto& e : fs::directory_iterator(d / "out" / "checkpoints")) ckpts += e.path().extension() == ".h5";
  EXPECT_EQ(snaps, 1u) << "an earlier run's snapshots are left";
  EXPECT_EQ(ckpts, 1u) << "an earlier run's checkpoints are left";
  EXPECT_EQ(latest_valid_checkpoint(d / "out" / "checkpoints"), fs::path(second.checkpoint));
}

TEST(Restart, SigtermWritesACheckpointAndStops) {
  const fs::path d = scratch("term");
  const CaseConfig c = write_case(d, spheres_case(2000));
  const RunSummary whole = run_to(c, d / "whole", 6000, 2);
  const fs::path out = d / "stopped";
  std::vector<std::string> args = {TANGLE_BINARY, "run", c.path, "-q", "-t", "2", "-o", out.string(),
                                   "--max-steps", "6000", "--set", "checkpoint.every_steps=0"};
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  pid_t pid = 0;
  ASSERT_EQ(posix_spawn(&pid, TANGLE_BINARY, nullptr, nullptr, argv.data(), environ), 0);
  // SIGTERM once it is stepping (it has written its first snapshot).
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (!fs::exists(out / "snapshots" / "snap_000001.h5") && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  kill(pid, SIGTERM);
  int status = 0;
  waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 3) << "a run stopped by a signal exits with 3";
  const fs::path ck = latest_valid_checkpoint(out / "checkpoints");
  ASSERT_FALSE(ck.empty()) << "no checkpoint written on SIGTERM";
  const CheckpointInfo info = read_checkpoint_info(ck);
  EXPECT_LT(info.step, 6000u);
  const RunSummary rest = resume_to(out, 6000, 1);
  expect_same_state(whole.checkpoint, rest.checkpoint);
}

TEST(Restart, BrokenNewestCheckpointIsSkippedAndABrokenFileIsRefused) {
  const fs::path d = scratch("broken");
  const CaseConfig c = write_case(d, spheres_case(300));
  const RunSummary whole = run_to(c, d / "whole", 2400, 1);
  const RunSummary half = run_to(c, d / "split", 1600, 1);
  // Cut the newest checkpoint in half, as a crash while copying it would.
  const fs::path newest = half.checkpoint;
  const std::string bytes = read_file(newest);
  std::ofstream(newest, std::ios::binary | std::ios::trunc) << bytes.substr(0, bytes.size() / 2);
  const auto before = fs::last_write_time(d / "split" / "timeseries.csv");
  try {
    resume_to(newest, 2400, 1);
    ADD_FAILURE() << "a truncated checkpoint was accepted";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find(newest.filename().string()), std::string::npos) << e.what();
  }
  EXPECT_EQ(fs::last_write_time(d / "split" / "timeseries.csv"), before) << "the refused resume touched the run";
  const RunSummary rest = resume_to(d / "split", 2400, 1);  // falls back to the previous checkpoint
  expect_same_state(whole.checkpoint, rest.checkpoint);
}

}  // namespace
}  // namespace tangle

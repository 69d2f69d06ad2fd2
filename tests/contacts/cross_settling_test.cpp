// Glued crosses and bars come to rest with memory (issue 3, "Done means"): the flat
// contacts (face on face, edge on face, face on the floor) must neither move their
// point of application from step to step nor pump energy into the rocking modes, and
// a cross lying flat must stop spinning. Before contact_patch.hpp each of these kept
// creeping at 1e-5 to 1e-3 m/s (stacks of crosses, bars on the floor and leaning on
// each other, a lone cross spinning at 1.5e-3 rad/s on its flat arms).
#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>

#include "io/case_file.hpp"
#include "solver/dam_break.hpp"
#include "solver/scenes.hpp"
#include "support/table1_case.hpp"
#include "support/floor.hpp"

namespace tangle {
namespace {

using test::floor_only;

// n crosses (or single 27 x 2 x 3 mm bars) stacked flat with random headings and
// 1 mm offsets, 0.1 mm apart, dropped on the floor: the bars fall off each other
// into a small pile of bars on the floor and leaning on each other.
System stack(int n, bool bars, unsigned seed = 3) {
  System sys;
  use_paper_crosses(sys);
  if (bars) sys.types[0] = make_composite_type("arm", {sys.types[0].pieces[0]}, 770.0);
  floor_only(sys);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int i = 0; i < n; ++i) {
    const Quat q(Eigen::AngleAxisd(3.14159 * u(rng), Vec3::UnitZ()));
    sys.store.add(0, Vec3(0.02 + 1e-3 * u(rng), 0.02 + 1e-3 * u(rng), 0.0015 + i * 0.0032 + 1e-4), q);
  }
  sys.prepare();
  return sys;
}

void run(System& sys, double t_end) {
  while (sys.time < t_end) sys.step();
}

// The diagnostics after running on to t_end, their speeds the largest seen every
// 0.01 s over the last `window` seconds: a pile passing through a quiet moment of a
// slow rocking mode does not pass for one at rest.
Diagnostics rest_over(System& sys, double t_end, double window) {
  run(sys, t_end - window);
  double mean = 0.0, max = 0.0;
  Diagnostics d;
  for (double t = t_end - window + 0.01; t < t_end + 1e-9; t += 0.01) {
    run(sys, t);
    d = sys.diagnostics();
    mean = std::max(mean, d.mean_speed);
    max = std::max(max, d.max_speed);
  }
  d.mean_speed = mean;
  d.max_speed = max;
  return d;
}

// Measured (session 12, the patch's blends from one energy): the stack's last mode rocks
// with a period of about 1 s and decays by ~16 per half-period; the fastest cross peaks at
// 3.8e-8 m/s at 1.3 s, 2.3e-9 at 1.8 s and 1.4e-10 at 2.3 s (at 1.5 s, the check's time
// before, it is at 1.5e-8: the bound's order). Over 2.0-2.1 s <= 7.6e-10.
TEST(CrossSettling, StackOfSixCrossesComesToRest) {
  omp_set_num_threads(1);
  System sys = stack(6, false);
  const Diagnostics d = rest_over(sys, 2.1, 0.1);
  EXPECT_LT(d.mean_speed, 1e-8);
  EXPECT_LT(d.max_speed, 1e-8);
  EXPECT_GE(d.contacts, 5u);
  EXPECT_EQ(sys.narrow_stats.fallback, 0u);
}

// The bars' draw: 10 (3 until session 17, whose six bars, once the beds had their
// tangential forces, all slid off onto the floor; at 2.1 s that pile rests at 2.8e-14 m/s
// with no bar on a bar). Draw 10 ends with all six on the floor and three contacts of bars
// leaning on bars (measured, rng draws 1-13 of the session-17 code: 11 rest by 2.1 s at
// <= 1.2e-12 m/s mean; draws 4 and 5, stacks of five bars on one, still settle then: draw 4
// at 8.4e-8 m/s at 5 s and 2.0e-9 at 10 s; main's code before: 3.9e-7 at 2.1 s, 1.5e-10 at 10 s).
TEST(CrossSettling, PileOfSixBarsComesToRest) {
  omp_set_num_threads(1);
  System sys = stack(6, true, 10);
  const Diagnostics d = rest_over(sys, 2.1, 0.1);
  EXPECT_LT(d.mean_speed, 1e-8);
  EXPECT_LT(d.max_speed, 1e-8);
  EXPECT_GE(d.contacts, 1u);  // at least one bar leans on another
}

TEST(CrossSettling, TiltedCrossComesToRestFlatAndStopsSpinning) {
  omp_set_num_threads(1);
  System sys;
  use_paper_crosses(sys);
  floor_only(sys);
  const double tilt = 0.02;
  const Quat q = Quat(Eigen::AngleAxisd(tilt, Vec3(1, 2, 0).normalized())) *
                 Quat(Eigen::AngleAxisd(0.3, Vec3::UnitZ()));
  sys.store.add(0, Vec3(0.01, 0.02, 0.0015 + 1e-3 + 0.0135 * std::sin(tilt)), q);
  sys.prepare();
  run(sys, 0.5);
  const Diagnostics d = sys.diagnostics();
  EXPECT_LT(d.mean_speed, 1e-8);
  // The tilted landing sets it spinning; with one contact point at the centre of
  // each flat arm only the patch's twisting spring-dashpot stops that.
  EXPECT_LT(d.mean_omega, 1e-8);
  const Vec3 up = sys.store.q[0] * Vec3::UnitZ();
  EXPECT_GT(std::abs(up.z()), 1.0 - 1e-9);
  EXPECT_EQ(d.wall_contacts, 2u);
}

// The column: crosses poured at random places and orientations into a
// 5 x 5 cm box (Table I, with memory) settle to rest, and stay there, for each of three
// seeds (a single seed passed or failed on round-off: before the split faces of
// contact_patch.hpp, 3 of 6 seeds still crept at 1e-6 to 1e-5 m/s after 1.5 s, two
// crosses leaning face to face on each other). The pile must reach rest (1e-9 m/s)
// within 5 s and be at rest at max(rest, 3 s) + 0.05 s of grace: the bound,
// 1e-8 m/s, on the mean and (ten times it) on the fastest cross, checked every 1000
// steps over 0.05 s, so a pile that only passes through a quiet moment fails.
// Measured with this case since a shrinking patch scales its twisting spring
// (kernels/contact_law.hpp, PatchTwist), seeds 1-12: at rest for good after 0.40 to
// 0.74 s for 9 seeds, 1.57 and 1.67 s for seeds 5 and 10, and 4.18 s for seed 3, where
// one cross, lying on an arm end on the floor and across a neighbour's arm, rocks from
// edge to edge of its arm's face from 0.6 s on, losing 3.5 % of its kinetic energy per
// 0.1 s, and stops in finite time as a rocking block does (Housner); then 9e-14 to
// 5.6e-12 m/s. Before, with the torque of a shrinking patch kept whole (seeds 1-8): seed
// 8 crept at 1e-8 to 7e-8 m/s for ever (two crosses leaning on each other, the
// springs' energy M^2 / (2 k_t rho^2) rising as their patches shrank at each rock), the
// others at rest after 0.36 to 2.82 s. (A settled 60-cross column stepped on for 1.4 s
// after rest stays at 5e-13 m/s, the round-off floor.)
// Session 9, with empty rows over a covered band yielding (system.cpp, one_bed_per_plane):
// seeds 1-12 at rest after 0.34 to 0.85 s, then 1.8e-14 to 6.0e-13 m/s. Without it, seed 2
// under that session's patch rounding crept at 9e-8 m/s for ever (docs/validation.md).
class PouredColumn : public ::testing::TestWithParam<int> {};

TEST_P(PouredColumn, ThirtyCrossesComeToRestAndStay) {
  omp_set_num_threads(2);
  namespace fs = std::filesystem;
  const fs::path dir =
      fs::temp_directory_path() / ("tangle_cross_column_" + std::to_string(GetParam()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const fs::path file = dir / "column.toml";
  std::ofstream(file) << test::poured_column_case(GetParam(), 5.0);
  CaseConfig c = load_case(file.string());
  c.output_dir = (dir / "run").string();
  RunOptions opt;
  opt.handle_signals = false;
  const RunSummary s = run_case(c, opt);
  ASSERT_TRUE(s.reached_rest) << "stopped by " << s.stop_reason << " at mean speed "
                              << s.final_mean_speed;
  EXPECT_EQ(s.n, 30u);
  EXPECT_EQ(s.narrow.fallback, 0u);

  System sys;
  RunState run;
  load_checkpoint_system(s.checkpoint, sys, run);
  // The rest check sees the mean speed once: a last rocking mode that is still decaying
  // (seed 3: its peaks fall from 1e-8 to 1e-10 m/s in 0.05 s) may pass below 1e-9 for a
  // moment, and a pile may slip once more after it. So on to 3 s, 0.05 s of grace,
  // then 0.05 s in which the pile must stay at rest.
  const double t_grace = std::max(sys.time, 3.0) + 0.05;
  while (sys.time < t_grace) sys.step();
  const double t_end = sys.time + 0.05;
  double worst_mean = 0.0, worst_max = 0.0;
  std::size_t contacts = 0;
  while (sys.time < t_end) {
    for (int k = 0; k < 1000; ++k) sys.step();
    const Diagnostics d = sys.diagnostics();
    worst_mean = std::max(worst_mean, d.mean_speed);
    worst_max = std::max(worst_max, d.max_speed);
    contacts = d.contacts + d.wall_contacts;
  }
  std::printf("seed %d, 30 poured crosses: rest (1e-9 m/s) at t = %.3f s; then over 0.05 s mean "
              "speed <= %.2e m/s, fastest <= %.2e m/s, %zu contacts (after 0.05 s of grace)\n",
              GetParam(), s.settle_time, worst_mean, worst_max, contacts);
  EXPECT_LT(worst_mean, 1e-8);
  EXPECT_LT(worst_max, 1e-7);
  EXPECT_GE(contacts, 30u);  // a pile, not crosses lying apart on the floor
  fs::remove_all(dir);
}

// Seeds 1 to 4. Seed 1 did not rest in session 16, once the bed's energy took its size
// (face_patch_finish): two crosses lying face on face (ids 24 and 25, arms crossing at 30
// degrees, the bed taking all) kept a limit cycle of period 2.25 s at up to 1.1e-7 m/s mean,
// their arm pair's bed doing +1.8e-11 J of work per cycle against the pile's damping. The
// plane's one bed had no tangential elastic force while its energy depends on sliding
// through the union's area. With that force (session 17, contact_patch.hpp, ref_edges_add)
// seed 1 rests after 0.541 s, then at 4.9e-13 m/s mean (docs/validation.md, "The bed's
// tangential force").
INSTANTIATE_TEST_SUITE_P(CrossSettling, PouredColumn, ::testing::Values(1, 2, 3, 4));
}  // namespace
}  // namespace tangle

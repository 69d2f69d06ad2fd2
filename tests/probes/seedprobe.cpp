// The CrossSettling/PouredColumn case for one seed: rest time, then the test's check.
// seedprobe SEED [T_MAX [T_END]]: with T_END, instead stepped on from the rest (or T_MAX)
// checkpoint to T_END, the mean and fastest speeds every 0.1 s and the fastest cross's id.
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <omp.h>
#include "io/case_file.hpp"
#include "io/checkpoint.hpp"
#include "solver/dam_break.hpp"
#include "support/table1_case.hpp"
#include "probe_util.hpp"
using namespace tangle;
int main(int argc, char** argv) {
  const int seed = atoi(argv[1]);
  const double tmax = argc > 2 ? atof(argv[2]) : 5.0;
  omp_set_num_threads(1);
  namespace fs = std::filesystem;
  const fs::path dir = fs::path("/tmp") / ("seedprobe_" + std::to_string(seed));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const fs::path file = dir / "column.toml";
  std::ofstream(file) << test::poured_column_case(seed, tmax);
  CaseConfig c = load_case(file.string());
  c.output_dir = (dir / "run").string();
  RunOptions opt;
  opt.handle_signals = false;
  const RunSummary s = run_case(c, opt);
  System sys = probe::load(s.checkpoint);
  const double t_rest = sys.time;
  if (argc > 3) {
    const double t_stop = atof(argv[3]);
    std::printf("checkpoint %s at %.3f s\n", s.checkpoint.c_str(), sys.time);
    probe::speed_tail(sys, t_stop);
    return 0;
  }
  const double t_grace = std::max(sys.time, 3.0) + 0.05;
  while (sys.time < t_grace) sys.step();
  const double t_end = sys.time + 0.05;
  double wm = 0, wx = 0;
  while (sys.time < t_end) {
    for (int k = 0; k < 1000; ++k) sys.step();
    const Diagnostics d = sys.diagnostics();
    wm = std::max(wm, d.mean_speed);
    wx = std::max(wx, d.max_speed);
  }
  std::printf("seed %d rest %d at %.3f s (final mean %.2e); after: mean %.2e max %.2e fallback %zu\n", seed,
              (int)s.reached_rest, t_rest, s.final_mean_speed, wm, wx, (size_t)s.narrow.fallback);
}

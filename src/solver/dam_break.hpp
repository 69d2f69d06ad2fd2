// The dam-break schedule of Section III C: fill the column behind the gate,
// settle to rest, remove the gate at t = 0 (at once, or lifted with the measured
// law: 43 m/s^2 up to 3 m/s), and run until the mean speed falls below the rest
// threshold or t_max. Writes a time series and a summary.
#pragma once
#include <functional>
#include <random>
#include <string>

#include "io/case_file.hpp"
#include "solver/system.hpp"

namespace tangle {

struct RunSummary {
  std::string case_name;
  std::size_t n = 0;
  double h0 = 0, l0 = 0, w0 = 0;     // column before the gate opens [m]
  double h_inf = 0, l_inf = 0;       // final height and front position [m]
  std::string regime;                // stable, collapsed, fractured
  double settle_time = 0, run_time = 0;  // simulated [s]
  std::uint64_t steps = 0, rebuilds = 0;
  double wall_seconds = 0;
  double particle_steps_per_second = 0;
  double final_mean_speed = 0;
  std::size_t final_contacts = 0;
  NarrowStats narrow;                // how the narrow phase resolved piece pairs
  bool reached_rest = false;
  std::string to_json() const;
  std::string to_text() const;
};

struct RunOptions {
  bool progress = false;  // a progress line on stderr
};

// Builds the system of a case (walls, gate, particles), without running it.
void build_case(const CaseConfig& c, System& sys, std::mt19937_64& rng);

// Runs the whole schedule; writes <output_dir>/timeseries.csv and summary.json.
RunSummary run_case(const CaseConfig& c, const RunOptions& opt);

// Height of the pile: the 99th percentile of the particles' top points, and the
// front: the 99th percentile of their x + r. Percentiles ignore a few strays.
double pile_height(const System& sys);
double pile_front(const System& sys);

}  // namespace tangle

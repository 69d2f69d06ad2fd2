// The dam-break schedule of Section III: pour (or fill) the column behind the gate,
// settle it to rest, remove the gate at t = 0 (at once, or lifted with the measured
// law: 43 m/s^2 up to 3 m/s), and run until the mean speed falls below the rest
// threshold or t_max. Writes a time series, snapshots with an XDMF sidecar for
// ParaView, checkpoints, and a summary (docs/output.md).
//
// The schedule is a state machine over (System, RunState): every decision is taken
// at a step count that is a multiple of the check interval, and the whole state is in
// the checkpoint, so a run stopped at any step (SIGINT, SIGTERM, a step limit) and
// resumed gives the same bits as one that never stopped.
#pragma once
#include <cstdint>
#include <random>
#include <string>

#include "io/case_file.hpp"
#include "solver/run_state.hpp"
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
  std::string contact_model = "patch";  // of faces touching faces: "patch" or "point"
  bool reached_rest = false;
  bool finished = false;             // false: stopped early (signal or step limit), resumable
  std::string stop_reason;           // "rest", "t_max", "signal", "step limit"
  std::string checkpoint;            // the last checkpoint written
  std::string output_dir;
  std::string to_json() const;
  std::string to_text() const;
};

struct RunOptions {
  bool progress = false;           // a progress line on stderr
  std::uint64_t max_steps = 0;     // stop with a checkpoint when System::step_count reaches it; 0: none
  bool handle_signals = true;      // SIGINT / SIGTERM: checkpoint and stop
};

// Builds the system of a case (walls, gate, and the lattice fill unless it pours).
void build_case(const CaseConfig& c, System& sys, std::mt19937_64& rng);

// Runs the whole schedule from the start; writes into c.output_dir.
RunSummary run_case(const CaseConfig& c, const RunOptions& opt);

// The earliest time after the gate opens [s] at which the run may end at rest: [run]
// t_min, and not before a lifted gate has cleared the column of height h0 [m] (it is
// gone once its bottom is 1 cm above it) and the column has had one collapse time
// sqrt(h0 / g) to start moving. (With t_min alone, 0.05 s, a demo column 4.9 cm high was
// declared at rest at 0.05 s, its gate just gone and its crosses not yet moving; given
// the time it fractured, (L_inf - L0)/L0 = 1.1.) g: the gravity's magnitude [m/s^2].
double earliest_rest(const CaseConfig& c, double h0, double g);

// Continues a run from a checkpoint file, or from the newest valid checkpoint of a run
// directory. `output_dir` empty: the run directory the checkpoint belongs to.
// `threads` > 0 overrides the case's thread count (the bits do not depend on it).
RunSummary resume_case(const std::string& checkpoint_or_dir, const RunOptions& opt,
                       const std::string& output_dir = "", int threads = 0);

// The System and RunState a checkpoint holds, built from the case embedded in it
// (types, materials, walls) and its state; prepared with the checkpoint's history, so
// it can be stepped, analysed or compared. Throws on a bad checkpoint.
void load_checkpoint_system(const std::string& path, System& sys, RunState& run);

// Height of the pile: the 99th percentile of the particles' top points, and the
// front: the 99th percentile of their largest x. Both from each particle's
// world-aligned box. Percentiles ignore a few strays.
double pile_height(const System& sys);
double pile_front(const System& sys);

}  // namespace tangle

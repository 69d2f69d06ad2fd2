// The state of a dam-break run beyond the System: which phase it is in, what the
// pouring and the snapshots have done so far, and the generator. Together with the
// System and the case text it is everything a checkpoint holds, so a resumed run
// continues with the same bits as one that never stopped.
//
// Every field is listed once in visit(); the checkpoint writer and reader go through
// that list, so a new field cannot be forgotten by one of them. Field types are
// limited to double, std::uint64_t, std::int64_t, std::string and std::vector<double>.
#pragma once
#include <cstdint>
#include <utility>
#include <string>
#include <vector>

namespace tangle {

enum class Phase : std::int64_t { Pour = 0, Settle = 1, Run = 2, Done = 3 };

inline const char* phase_name(Phase p) {
  switch (p) {
    case Phase::Pour: return "pour";
    case Phase::Settle: return "settle";
    case Phase::Run: return "run";
    case Phase::Done: return "done";
  }
  return "?";
}

struct RunState {
  std::int64_t phase = 0;             // Phase
  double phase_start = 0.0;           // System::time when the current phase began [s]
  double t_open = 0.0;                // System::time when the gate opened (t = 0 of the paper) [s]
  std::uint64_t poured = 0;           // particles inserted so far
  std::uint64_t batches = 0;          // pouring batches inserted so far
  double next_batch = 0.0;            // System::time of the next pouring batch [s]
  std::uint64_t snapshots = 0;        // snapshots written so far
  double next_snapshot = 0.0;         // System::time of the next snapshot [s]
  std::uint64_t checkpoints = 0;      // checkpoints written so far
  double h0 = 0.0, l0 = 0.0, w0 = 0.0;  // the column when the gate opened [m]
  double wall_seconds = 0.0;          // wall time of the earlier segments of the run [s]
  double particle_steps = 0.0;        // sum over the steps done of the particles stepped
  std::uint64_t checked_step = ~0ull; // System::step_count of the last schedule check done
  std::uint64_t pour_done = 0;        // 1 once pouring has stopped
  // System::time of the first check of the stage's current quiet spell (at rest by the
  // stage's rule at every check since), -1 outside one [s]; checkpoint version 4
  double quiet_since = -1.0;
  std::string rng;                    // std::mt19937_64 state, as its operator<< writes it
  std::vector<double> x_open;         // x of each particle (by id) when the gate opened [m]

  template <class F>
  void visit(F&& f) {
    f("phase", phase);
    f("phase_start", phase_start);
    f("t_open", t_open);
    f("poured", poured);
    f("batches", batches);
    f("next_batch", next_batch);
    f("snapshots", snapshots);
    f("next_snapshot", next_snapshot);
    f("checkpoints", checkpoints);
    f("h0", h0);
    f("l0", l0);
    f("w0", w0);
    f("wall_seconds", wall_seconds);
    f("particle_steps", particle_steps);
    f("checked_step", checked_step);
    f("pour_done", pour_done);
    f("quiet_since", quiet_since);
    f("rng", rng);
    f("x_open", x_open);
  }
  template <class F>
  void visit(F&& f) const {
    const_cast<RunState*>(this)->visit([&](const char* n, auto& v) { f(n, std::as_const(v)); });
  }
};

}  // namespace tangle

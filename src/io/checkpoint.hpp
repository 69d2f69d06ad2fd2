// Checkpoints: the complete state of a run in one HDF5 file (format
// "tangle-checkpoint", version 2; version 1 files are read too), so that a resumed run
// continues with the same bits as one that never stopped (DESIGN.md decisions 3 and 8).
//
// Held: the particles (every checkpointed field of TANGLE_PARTICLE_FIELDS, in storage
// order, with their ids), the contact history (every KeyedHistory, GJK simplex and,
// since version 2, the twist spring m_k . n_prev included), the walls' dynamic state
// (point, velocity, active), System::time, step_count, rebuild_count, narrow_stats,
// SimParams, the case path and text, the RunState (every field of RunState::visit) and
// the build. Every dataset is chunked with the Fletcher32 checksum, so a damaged byte
// is a read error, not a silent change.
// 10^6 crosses: 664 MB, written in ~2 s and read back in ~1 s on the 2-core VM of
// bench/RESULTS.md ("Checkpoint at 10^6"; bench/checkpoint_bench.cpp measures it).
//
// Resuming: build the System's types, walls, materials and params from the case text
// (CheckpointInfo::case_text), then
//   std::vector<KeyedHistory> carry = read_checkpoint(path, sys, run);
//   sys.prepare(carry, /*forces_valid=*/true);
#pragma once
#include <cstdint>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include "solver/run_state.hpp"
#include "solver/system.hpp"

namespace tangle {

inline constexpr const char* kCheckpointFormat = "tangle-checkpoint";
// Version 2 adds history/twist (KeyedHistory::twist), version 3 history/rho2 (a patch's
// last second moment, ContactHistory::rho2), version 4 run/quiet_since (RunState); versions
// 1 to 3 are read too.
inline constexpr std::int64_t kCheckpointVersion = 4;

// A checkpoint that cannot be used: the message names the file and what is wrong.
struct CheckpointError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Wall-clock seconds of the phases of one write_checkpoint or read_checkpoint, for
// bench/checkpoint_bench.cpp.
struct CheckpointTimes {
  double gather = 0;  // write: the contact history and the arrays to write, in memory
  double hdf5 = 0;    // write: datasets written and the file closed (checksums included)
                      // read: the file opened, the particle and history datasets read
                      // into the new arrays (checksums verified)
  double fsync = 0;   // write: fsync of the file, rename, fsync of the directory
  double check = 0;   // read: the rest: checks against the file and the case, index_of_id,
                      // x_ref and q_ref, walls, clocks, RunState
  double total = 0;
};

// Writes path atomically: path.tmp, flushed, closed and fsync'ed, renamed over path,
// then the directory fsync'ed. Throws CheckpointError (the .tmp is removed). With
// times, the phases' durations are stored there.
void write_checkpoint(const std::filesystem::path& path, const System& sys, const RunState& run,
                      const std::string& case_path, const std::string& case_text,
                      CheckpointTimes* times = nullptr);

struct CheckpointInfo {
  std::int64_t version = 0;
  std::uint64_t N = 0;          // particles
  std::uint64_t contacts = 0;   // history records
  std::uint64_t walls = 0;
  double time = 0.0;            // System::time [s]
  std::uint64_t step = 0;       // System::step_count
  std::string phase;            // phase_name of RunState::phase
  std::string case_path;
  std::string case_text;
  std::string build;            // the tangle version and build that wrote it
  std::string created;          // wall-clock date of writing (UTC, ISO 8601)
};

// Opens the file and validates its format, version and root attributes (not the
// datasets: read_checkpoint does that). Throws CheckpointError.
CheckpointInfo read_checkpoint_info(const std::filesystem::path& path);

// Restores the store (size, checkpointed fields, index_of_id, next_id), the walls'
// dynamic state, time, step_count, rebuild_count, narrow_stats and params into sys,
// and run; returns the contact history to pass to sys.prepare(carry, true). sys must
// already hold the case's types, walls (same count and names) and materials. Everything
// is read and validated into temporaries first: on a CheckpointError sys and run are
// unchanged.
std::vector<KeyedHistory> read_checkpoint(const std::filesystem::path& path, System& sys,
                                          RunState& run, CheckpointTimes* times = nullptr);

// The newest (highest-numbered) dir/ckpt_*.h5 that opens and validates completely
// (read into a scratch copy of nothing: datasets are read and checked); *.tmp and
// broken files are skipped. Empty path when there is none.
std::filesystem::path latest_valid_checkpoint(const std::filesystem::path& dir);

// Removes all but the `keep` newest dir/ckpt_*.h5 (keep = 0: keeps all), and stale
// ckpt_*.h5.tmp files.
void prune_checkpoints(const std::filesystem::path& dir, std::size_t keep);

// For `tangle info FILE.h5`: the format, version, N, time, step, phase, case name or
// path of a snapshot or a checkpoint, one item per line. Throws H5Error or
// CheckpointError for a file that is neither.
std::string describe_h5(const std::filesystem::path& path);

}  // namespace tangle

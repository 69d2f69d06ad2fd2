#include "solver/dam_break.hpp"

#include <fmt/format.h>
#include <omp.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <array>
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>

#include "io/checkpoint.hpp"
#include "io/h5.hpp"
#include "io/snapshot.hpp"
#include "solver/pour.hpp"
#include "solver/scenes.hpp"

namespace tangle {

namespace fs = std::filesystem;

namespace {

std::atomic<int> g_signal{0};
extern "C" void on_stop_signal(int s) { g_signal.store(s); }

// SIGINT and SIGTERM set a flag the run loop reads between steps; the previous
// handlers come back when the run ends.
class SignalGuard {
 public:
  explicit SignalGuard(bool on) : on_(on) {
    if (!on_) return;
    g_signal.store(0);
    struct sigaction sa {};
    sa.sa_handler = on_stop_signal;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, &old_int_);
    sigaction(SIGTERM, &sa, &old_term_);
  }
  ~SignalGuard() {
    if (!on_) return;
    sigaction(SIGINT, &old_int_, nullptr);
    sigaction(SIGTERM, &old_term_, nullptr);
  }
  SignalGuard(const SignalGuard&) = delete;
  SignalGuard& operator=(const SignalGuard&) = delete;

 private:
  bool on_;
  struct sigaction old_int_ {}, old_term_ {};
};

double percentile_of(std::vector<double>& v, double p) {
  if (v.empty()) return 0.0;
  const std::size_t k = std::min(v.size() - 1, static_cast<std::size_t>(p * (v.size() - 1)));
  std::nth_element(v.begin(), v.begin() + static_cast<long>(k), v.end());
  return v[k];
}

class Clock {
 public:
  double seconds() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
  }

 private:
  std::chrono::steady_clock::time_point t0_ = std::chrono::steady_clock::now();
};

// The columns of timeseries.csv / timeseries.h5 (docs/output.md).
constexpr std::array<const char*, 17> kColumns = {
    "phase", "step", "sim_time", "t", "mean_speed", "max_speed", "mean_omega", "ke_trans",
    "ke_rot", "contacts", "wall_contacts", "com_x", "com_y", "com_z", "front", "height", "N"};
using Row = std::array<double, kColumns.size()>;

std::string row_csv(const Row& r) {
  return fmt::format(
      "{},{},{:.9e},{:.9e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{},{},{:.6e},{:.6e},{:.6e},{:.6e},"
      "{:.6e},{}\n",
      phase_name(static_cast<Phase>(static_cast<int>(r[0]))), static_cast<std::uint64_t>(r[1]),
      r[2], r[3], r[4], r[5], r[6], r[7], r[8], static_cast<std::uint64_t>(r[9]),
      static_cast<std::uint64_t>(r[10]), r[11], r[12], r[13], r[14], r[15],
      static_cast<std::uint64_t>(r[16]));
}

// Smallest dimension of a type (its thickness for a cross, the diameter of a sphere).
double thickness_of(const ParticleType& t) {
  return 2.0 * particle_half_extent(t, Quat::Identity()).minCoeff();
}

}  // namespace

double pile_height(const System& sys) {
  std::vector<double> z(sys.store.size());
  for (std::size_t i = 0; i < z.size(); ++i)
    z[i] = sys.store.x[i].z() + particle_half_extent(sys.types[sys.store.type[i]], sys.store.q[i]).z();
  return percentile_of(z, 0.99);
}

double pile_front(const System& sys) {
  std::vector<double> x(sys.store.size());
  for (std::size_t i = 0; i < x.size(); ++i)
    x[i] = sys.store.x[i].x() + particle_half_extent(sys.types[sys.store.type[i]], sys.store.q[i]).x();
  return percentile_of(x, 0.99);
}

namespace {

void build_geometry(const CaseConfig& c, System& sys) {
  sys.params = c.sim;
  for (const TypeSpec& t : c.types) sys.types.push_back(make_type(t));
  sys.particle_particle = c.particle_particle;
  sys.particle_wall = c.particle_wall;
  add_box_walls(sys, c.box_length, c.box_width, c.box_height);
  if (c.gate != GateMotion::None) add_gate(sys, c.gate_x, c.box_width, c.box_height, c.gate_friction);
}

std::uint16_t fill_type_of(const CaseConfig& c) {
  for (std::size_t i = 0; i < c.types.size(); ++i)
    if (c.types[i].name == c.fill_type) return static_cast<std::uint16_t>(i);
  return 0;
}

}  // namespace

void build_case(const CaseConfig& c, System& sys, std::mt19937_64& rng) {
  build_geometry(c, sys);
  if (c.pour) return;
  fill_lattice(sys, fill_type_of(c), c.fill_count, Vec3::Zero(), Vec3(c.fill_length, c.fill_width, 0.0),
               c.fill_gap, c.fill_speed, rng);
}

std::string RunSummary::to_json() const {
  return fmt::format(
      "{{\n  \"case\": \"{}\",\n  \"N\": {},\n  \"H0\": {:.6g},\n  \"L0\": {:.6g},\n  \"W0\": {:.6g},\n"
      "  \"H_inf\": {:.6g},\n  \"L_inf\": {:.6g},\n  \"regime\": \"{}\",\n  \"settle_time\": {:.6g},\n"
      "  \"run_time\": {:.6g},\n  \"steps\": {},\n  \"rebuilds\": {},\n  \"wall_seconds\": {:.4g},\n"
      "  \"particle_steps_per_second\": {:.4g},\n  \"threads\": {},\n  \"final_mean_speed\": {:.4g},\n"
      "  \"final_contacts\": {},\n  \"reached_rest\": {},\n  \"finished\": {},\n"
      "  \"stop_reason\": \"{}\",\n  \"checkpoint\": \"{}\",\n  \"contact_model\": \"{}\",\n"
      "  \"narrow_phase\": {{\"sat_cached\": {}, \"sat_full\": {}, \"face\": {}, \"gjk_warm\": {}, "
      "\"gjk_cold\": {}, \"fallbacks\": {}, \"persistent_beds\": {}}}\n}}\n",
      case_name, n, h0, l0, w0, h_inf, l_inf, regime, settle_time, run_time, steps, rebuilds,
      wall_seconds, particle_steps_per_second, omp_get_max_threads(), final_mean_speed,
      final_contacts, reached_rest ? "true" : "false", finished ? "true" : "false", stop_reason,
      checkpoint, contact_model, narrow.sat_cached, narrow.sat_full, narrow.face, narrow.gjk_warm, narrow.gjk_cold,
      narrow.fallback, narrow.bed);
}

std::string RunSummary::to_text() const {
  std::string s = fmt::format(
      "case {}: N = {}\n"
      "  column    H0 = {:.2f} cm, L0 = {:.2f} cm, W0 = {:.2f} cm (a = H0/L0 = {:.2f})\n",
      case_name, n, 100 * h0, 100 * l0, 100 * w0, l0 > 0 ? h0 / l0 : 0.0);
  if (finished)
    s += fmt::format("  deposit   H_inf = {:.2f} cm, L_inf = {:.2f} cm, (L_inf - L0)/L0 = {:.3f}, regime {}\n",
                     100 * h_inf, 100 * l_inf, l0 > 0 ? (l_inf - l0) / l0 : 0.0, regime);
  s += fmt::format(
      "  time      settle {:.3f} s, run {:.3f} s simulated ({}); {} steps, {} list rebuilds\n"
      "  speed     {:.1f} s wall, {:.3g} particle-steps/s ({:.0f} ns per particle-step, {} threads)\n"
      "  narrow    {} persistent beds, {} face tests, {} GJK ({} warm), {} separating-axis rejects ({} cached),"
      " {} libccd fallbacks; contact model {}\n",
      settle_time, run_time, stop_reason, steps, rebuilds, wall_seconds, particle_steps_per_second,
      1e9 / std::max(1.0, particle_steps_per_second), omp_get_max_threads(),
      narrow.bed, narrow.face, narrow.gjk_warm + narrow.gjk_cold, narrow.gjk_warm,
      narrow.sat_full + narrow.sat_cached, narrow.sat_cached, narrow.fallback, contact_model);
  if (!finished)
    s += fmt::format("  stopped   at step {}; continue with: tangle resume {}\n", steps, checkpoint);
  return s;
}

namespace {

class Runner {
 public:
  Runner(CaseConfig c, fs::path out) : c_(std::move(c)), out_(std::move(out)) {
    c_.output_dir = out_.string();
    if (c_.threads > 0) omp_set_num_threads(c_.threads);
    fs::create_directories(out_);
    fill_type_ = fill_type_of(c_);
  }

  void start_fresh() {
    clear_outputs();
    rng_.seed(c_.seed);
    build_case(c_, sys_, rng_);
    sys_.prepare();
    st_ = RunState{};
    st_.phase = static_cast<std::int64_t>(c_.pour ? Phase::Pour : Phase::Settle);
    st_.phase_start = sys_.time;
    st_.next_batch = sys_.time;
    st_.next_snapshot = sys_.time;
    st_.poured = c_.pour ? 0 : sys_.store.size();
    st_.pour_done = c_.pour ? 0 : 1;
    init();
    rows_.clear();
    write_csv_all();
  }

  // A fresh run into a directory that holds an earlier run's outputs: those files
  // (and only those: our own names) go, so that the XDMF series and `resume DIR` can
  // never pick up a snapshot or a checkpoint of the earlier run.
  void clear_outputs() {
    auto remove_matching = [](const fs::path& dir, const std::string& prefix) {
      if (!fs::is_directory(dir)) return;
      for (const auto& e : fs::directory_iterator(dir)) {
        const std::string n = e.path().filename().string();
        if (n.rfind(prefix, 0) == 0 && n.find(".h5") != std::string::npos) fs::remove(e.path());
      }
    };
    remove_matching(out_ / "snapshots", "snap_");
    remove_matching(out_ / "checkpoints", "ckpt_");
    for (const char* f : {"snapshots.xdmf", "timeseries.csv", "timeseries.h5", "summary.json", "analysis.json"})
      fs::remove(out_ / f);
  }

  void restore(const fs::path& ckpt) {
    build_geometry(c_, sys_);
    const std::vector<KeyedHistory> carry = read_checkpoint(ckpt, sys_, st_);
    sys_.prepare(carry, true);
    std::istringstream is(st_.rng);
    is >> rng_;
    if (is.fail())
      throw std::runtime_error(fmt::format("{}: the generator state in the checkpoint is unreadable", ckpt.string()));
    init();
    read_csv();
    write_csv_all();
    last_ckpt_ = ckpt;
  }

  RunSummary run(const RunOptions& opt) {
    SignalGuard signals(opt.handle_signals);
    const bool tty = opt.progress && isatty(STDERR_FILENO);
    double last_print = -1.0;
    std::string stop;
    for (;;) {
      if (st_.checked_step != sys_.step_count && sys_.step_count % check_steps_ == 0) {
        check();
        st_.checked_step = sys_.step_count;
        maybe_checkpoint();
      }
      if (phase() == Phase::Done) break;
      if (const int s = g_signal.load(); s != 0 && opt.handle_signals) {
        stop = s == SIGINT ? "signal (SIGINT)" : "signal (SIGTERM)";
        break;
      }
      if (opt.max_steps > 0 && sys_.step_count >= opt.max_steps) {
        stop = "step limit";
        break;
      }
      move_gate();
      sys_.step();
      st_.particle_steps += static_cast<double>(sys_.store.size());
      if (tty) {
        const double now = clock_.seconds();
        if (now - last_print >= 0.5) {
          last_print = now;
          progress(now);
        }
      }
    }
    if (tty) std::fprintf(stderr, "\n");
    csv_.flush();
    if (phase() == Phase::Done) stop = stop_reason_.empty() ? "done" : stop_reason_;
    if (last_ckpt_.empty() || last_ckpt_step_ != sys_.step_count) write_checkpoint_now();
    write_timeseries_h5(out_ / "timeseries.h5", names(), columns());
    RunSummary sum = summary(stop);
    std::ofstream js(out_ / "summary.json");
    js << sum.to_json();
    return sum;
  }

 private:
  Phase phase() const { return static_cast<Phase>(st_.phase); }

  void init() {
    check_steps_ = std::max<std::uint64_t>(
        1, static_cast<std::uint64_t>(c_.check_interval / sys_.params.dt + 0.5));
    gate_ = sys_.walls.size();
    for (std::size_t w = 0; w < sys_.walls.size(); ++w)
      if (sys_.walls[w].name == "gate") gate_ = w;
    base_wall_ = st_.wall_seconds;
    base_particle_steps_ = st_.particle_steps;
    last_ckpt_step_ = sys_.step_count;
    last_ckpt_wall_ = 0.0;
    fs::create_directories(out_ / "snapshots");
    fs::create_directories(out_ / "checkpoints");
  }

  double t_paper() const {
    return phase() >= Phase::Run ? sys_.time - st_.t_open : std::numeric_limits<double>::quiet_NaN();
  }

  // Whether the stage has been quiet (`now` at every check) for `window` seconds: the
  // quiet spell's start is RunState::quiet_since (in the checkpoint), -1 outside one.
  bool quiet(bool now, double window) {
    if (!now) {
      st_.quiet_since = -1.0;
      return false;
    }
    if (!(st_.quiet_since >= 0.0)) st_.quiet_since = sys_.time;
    return sys_.time - st_.quiet_since >= window;
  }

  // The schedule's decisions at a check step: sample, pour, change phase, snapshot.
  void check() {
    const Diagnostics d = sys_.diagnostics();
    sample(d);
    const double tp = sys_.time - st_.phase_start;
    switch (phase()) {
      case Phase::Pour:
        pour();
        break;
      case Phase::Settle:
        // At rest: the mean speed below rest_speed at every check over rest_window
        // (measured: with the mean speed seen at one check, a 30-cross column "rested"
        // at a turning point of one cross rocking on two corners, period 0.02 s, and
        // moved on at 2.4e-7 m/s).
        if (quiet(tp > c_.run_t_min && d.mean_speed < c_.settle_rest_speed, c_.settle_rest_window))
          open_gate("rest");
        else if (tp >= c_.settle_t_max) open_gate("t_max");
        break;
      case Phase::Run:
        // At rest: the mean speed below rest_speed and no particle faster than ten times
        // it (measured: a demo column fracturing had its mean speed dip below 2e-3 m/s at
        // 0.16 s while crosses still slid at 6 cm/s; it went on to (L_inf - L0)/L0 = 1.1).
        // Over rest_window as the settle stage's.
        if (quiet(tp > earliest_rest(c_, st_.h0, sys_.params.gravity.norm()) &&
                      d.mean_speed < c_.run_rest_speed && d.max_speed < 10.0 * c_.run_rest_speed,
                  c_.run_rest_window))
          finish("rest");
        else if (tp >= c_.run_t_max) finish("t_max");
        break;
      case Phase::Done:
        break;
    }
    if (c_.snapshot_interval > 0.0 && sys_.time >= st_.next_snapshot && phase() != Phase::Done) {
      snapshot("", false);
      while (st_.next_snapshot <= sys_.time) st_.next_snapshot += c_.snapshot_interval;
    }
  }

  void sample(const Diagnostics& d) {
    Row r{};
    r[0] = static_cast<double>(st_.phase);
    r[1] = static_cast<double>(sys_.step_count);
    r[2] = sys_.time;
    r[3] = t_paper();
    r[4] = d.mean_speed;
    r[5] = d.max_speed;
    r[6] = d.mean_omega;
    r[7] = d.ke_trans;
    r[8] = d.ke_rot;
    r[9] = static_cast<double>(d.contacts);
    r[10] = static_cast<double>(d.wall_contacts);
    r[11] = d.com.x();
    r[12] = d.com.y();
    r[13] = d.com.z();
    r[14] = sys_.store.size() ? pile_front(sys_) : 0.0;
    r[15] = sys_.store.size() ? pile_height(sys_) : 0.0;
    r[16] = static_cast<double>(sys_.store.size());
    rows_.push_back(r);
    csv_ << row_csv(r);
  }

  void pour() {
    if (st_.pour_done == 0 && sys_.time >= st_.next_batch) {
      // The settled part of the pile: particles slower than slow_speed.
      std::vector<double> top;
      std::size_t slow = 0;
      for (std::size_t i = 0; i < sys_.store.size(); ++i) {
        if (sys_.store.v[i].norm() >= c_.pour_slow_speed) continue;
        ++slow;
        top.push_back(sys_.store.x[i].z() +
                      particle_half_extent(sys_.types[sys_.store.type[i]], sys_.store.q[i]).z());
      }
      const double h_slow = percentile_of(top, 0.99);
      const std::size_t n = sys_.store.size();
      std::size_t want = std::min<std::size_t>(c_.pour_batch, c_.fill_count - st_.poured);
      if (c_.fill_height > 0.0) {
        // Target height. While particles still fall, the settled part's height scaled
        // by all particles over the settled ones (the same bulk solid fraction for those
        // still falling) says when to stop pouring. Once (nearly) all have settled, the
        // measured height decides: top it up with as many particles as the deficit
        // asks for, until the column is within one particle thickness of H0.
        const bool settled = n > 0 && static_cast<double>(slow) >= 0.99 * static_cast<double>(n);
        if (settled) {
          const double tol = thickness_of(sys_.types[fill_type_]);
          if (h_slow >= c_.fill_height - tol) {
            st_.pour_done = 1;
            want = 0;
          } else if (h_slow > 0.0) {
            const double more = std::ceil((c_.fill_height - h_slow) / h_slow * static_cast<double>(n));
            want = std::min<std::size_t>(want, std::max<std::size_t>(1, static_cast<std::size_t>(more)));
          }
        } else if (slow > 0 && h_slow * static_cast<double>(n) / static_cast<double>(slow) >= c_.fill_height) {
          want = 0;  // enough is on its way: wait for it to settle
        }
      }
      if (want > 0) {
        const double z0 = h_slow + c_.pour_drop;
        const std::size_t got =
            pour_batch(sys_, fill_type_, want, Vec3(0.0, 0.0, z0),
                       Vec3(c_.fill_length, c_.fill_width, z0 + c_.pour_band), c_.pour_speed, rng_);
        st_.poured += got;
        ++st_.batches;
        if (got > 0) sys_.prepare({}, true);
      }
      st_.next_batch += c_.pour_interval;
      if (st_.poured >= c_.fill_count) st_.pour_done = 1;
    }
    if (st_.pour_done) {
      st_.phase = static_cast<std::int64_t>(Phase::Settle);
      st_.phase_start = sys_.time;
    }
  }

  // `why` the settling ended, the stop reason of a case without a gate.
  void open_gate(const char* why) {
    st_.h0 = pile_height(sys_);
    st_.l0 = c_.fill_length;
    st_.w0 = c_.fill_width;
    st_.x_open.assign(sys_.store.size(), 0.0);
    for (std::size_t i = 0; i < sys_.store.size(); ++i) st_.x_open[sys_.store.id[i]] = sys_.store.x[i].x();
    st_.t_open = sys_.time;
    st_.phase_start = sys_.time;
    st_.quiet_since = -1.0;  // the run's quiet spell starts afresh
    if (gate_ == sys_.walls.size()) {  // no gate: a settling case
      finish(why);
      return;
    }
    st_.phase = static_cast<std::int64_t>(Phase::Run);
    // The rows before t = 0 get their (negative) t now that t = 0 is known.
    for (Row& r : rows_) r[3] = r[2] - st_.t_open;
    write_csv_all();
    for (std::uint64_t k = 0; k < st_.snapshots; ++k) {  // and so do the snapshots
      const fs::path p = out_ / "snapshots" / fmt::format("snap_{:06d}.h5", k);
      if (!fs::exists(p)) continue;
      h5::File f = h5::File::open(p, true);
      f.set_attr("t", f.attr_double("sim_time") - st_.t_open);
      f.close();
    }
    snapshot("before_gate", true);
    if (c_.gate == GateMotion::Instant) sys_.walls[gate_].active = false;
  }

  // Measured gate law, Section III A: constant acceleration up to the top speed; the
  // gate is gone once its bottom edge is 1 cm above the column.
  void move_gate() {
    if (phase() != Phase::Run || gate_ == sys_.walls.size() || c_.gate != GateMotion::Lift) return;
    Wall& g = sys_.walls[gate_];
    if (!g.active) return;
    const double tg = sys_.time - st_.t_open;
    g.velocity = Vec3(0, 0, std::min(c_.gate_acceleration * tg, c_.gate_max_speed));
    if (g.point.z() - g.half_v > st_.h0 + 0.01) g.active = false;
  }

  void finish(const std::string& why) {
    stop_reason_ = why;
    st_.phase = static_cast<std::int64_t>(Phase::Done);
    snapshot("final", true);
  }

  void snapshot(const std::string& label, bool with_contacts) {
    const fs::path p = out_ / "snapshots" / fmt::format("snap_{:06d}.h5", st_.snapshots);
    SnapshotMeta m;
    m.case_name = c_.name;
    m.phase = phase_name(phase());
    m.label = label;
    m.t = label == "before_gate" ? 0.0 : t_paper();
    write_snapshot(p.string(), sys_, m, with_contacts);
    ++st_.snapshots;
    write_xdmf_series(out_);
    csv_.flush();
  }

  void maybe_checkpoint() {
    const bool by_steps =
        c_.checkpoint_steps > 0 && sys_.step_count - last_ckpt_step_ >= c_.checkpoint_steps;
    const double now = clock_.seconds();
    const bool by_time = c_.checkpoint_seconds > 0.0 && now - last_ckpt_wall_ >= c_.checkpoint_seconds;
    if (by_steps || by_time) write_checkpoint_now();
  }

  void write_checkpoint_now() {
    std::ostringstream os;
    os << rng_;
    st_.rng = os.str();
    st_.wall_seconds = base_wall_ + clock_.seconds();
    ++st_.checkpoints;
    const fs::path p = out_ / "checkpoints" / fmt::format("ckpt_{:06d}.h5", st_.checkpoints);
    csv_.flush();
    write_checkpoint(p, sys_, st_, c_.path, c_.text);
    prune_checkpoints(out_ / "checkpoints", c_.checkpoint_keep);
    last_ckpt_ = p;
    last_ckpt_step_ = sys_.step_count;
    last_ckpt_wall_ = clock_.seconds();
  }

  void progress(double now) {
    const double rate = (st_.particle_steps - base_particle_steps_) / std::max(now, 1e-9);
    const double tp = sys_.time - st_.phase_start;
    const double t_max = phase() == Phase::Run ? c_.run_t_max : c_.settle_t_max;
    const double eta = phase() == Phase::Pour ? 0.0
                       : (t_max - tp) / sys_.params.dt * sys_.store.size() / std::max(rate, 1.0);
    std::fprintf(stderr, "\r%-6s N %7zu  step %9llu  t = %8.4f s  %9.3g particle-steps/s  ETA %6.0f s ",
                 phase_name(phase()), sys_.store.size(), static_cast<unsigned long long>(sys_.step_count),
                 phase() >= Phase::Run ? sys_.time - st_.t_open : sys_.time, rate, eta);
    std::fflush(stderr);
  }

  std::vector<std::string> names() const { return {kColumns.begin(), kColumns.end()}; }
  std::vector<std::vector<double>> columns() const {
    std::vector<std::vector<double>> cols(kColumns.size());
    for (const Row& r : rows_)
      for (std::size_t k = 0; k < r.size(); ++k) cols[k].push_back(r[k]);
    return cols;
  }

  void write_csv_all() {
    csv_.close();
    {
      std::ofstream f(out_ / "timeseries.csv", std::ios::trunc);
      if (!f) throw std::runtime_error(fmt::format("{}: cannot write timeseries.csv", out_.string()));
      for (std::size_t k = 0; k < kColumns.size(); ++k) f << (k ? "," : "") << kColumns[k];
      f << "\n";
      for (const Row& r : rows_) f << row_csv(r);
    }
    csv_.open(out_ / "timeseries.csv", std::ios::app);
  }

  // The rows a resumed run keeps: those of the checks done before its checkpoint.
  void read_csv() {
    rows_.clear();
    std::ifstream f(out_ / "timeseries.csv");
    std::string line;
    if (!std::getline(f, line)) return;
    while (std::getline(f, line)) {
      std::istringstream ls(line);
      std::string cell;
      Row r{};
      std::size_t k = 0;
      bool ok = true;
      while (k < r.size() && std::getline(ls, cell, ',')) {
        if (k == 0) {
          int code = -1;
          for (int p = 0; p <= 3; ++p)
            if (cell == phase_name(static_cast<Phase>(p))) code = p;
          ok = ok && code >= 0;
          r[k++] = code;
        } else {
          try {
            r[k++] = std::stod(cell);
          } catch (const std::exception&) {
            ok = false;
            break;
          }
        }
      }
      if (!ok || k != r.size()) continue;  // a line cut by a kill
      const auto step = static_cast<std::uint64_t>(r[1]);
      if (step < sys_.step_count || (step == sys_.step_count && st_.checked_step == step))
        rows_.push_back(r);
    }
  }

  RunSummary summary(const std::string& stop) const {
    RunSummary sum;
    sum.case_name = c_.name;
    sum.n = sys_.store.size();
    sum.h0 = st_.h0;
    sum.l0 = st_.l0 > 0 ? st_.l0 : c_.fill_length;
    sum.w0 = st_.w0 > 0 ? st_.w0 : c_.fill_width;
    sum.finished = phase() == Phase::Done;
    sum.stop_reason = stop;
    sum.reached_rest = sum.finished && stop == "rest";
    sum.settle_time = phase() >= Phase::Run ? st_.t_open : sys_.time;
    sum.run_time = phase() >= Phase::Run ? sys_.time - st_.t_open : 0.0;
    sum.steps = sys_.step_count;
    sum.rebuilds = sys_.rebuild_count;
    sum.wall_seconds = base_wall_ + clock_.seconds();
    sum.particle_steps_per_second = st_.particle_steps / std::max(sum.wall_seconds, 1e-9);
    const Diagnostics d = sys_.diagnostics();
    sum.final_mean_speed = d.mean_speed;
    sum.final_contacts = d.contacts;
    sum.narrow = sys_.narrow_stats;
    sum.contact_model = sys_.params.contact_model == ContactModel::Point ? "point" : "patch";
    sum.checkpoint = last_ckpt_.string();
    sum.output_dir = out_.string();
    if (sum.finished) {
      sum.h_inf = pile_height(sys_);
      sum.l_inf = pile_front(sys_);
      // Regimes of Section IV A: stable (nothing passed the gate), collapsed (the top
      // came down by more than one particle thickness), fractured (particles left but
      // the column kept its height). "Nothing" is at most 0.5 % of the particles, so a
      // few rolling off the top do not count as a flow.
      std::size_t passed = 0;
      for (std::size_t i = 0; i < sys_.store.size(); ++i) {
        const std::uint32_t id = sys_.store.id[i];
        if (id < st_.x_open.size() && sys_.store.x[i].x() > c_.fill_length && st_.x_open[id] <= c_.fill_length)
          ++passed;
      }
      if (gate_ == sys_.walls.size()) sum.regime = "no gate";
      else if (static_cast<double>(passed) <= 0.005 * static_cast<double>(sum.n)) sum.regime = "stable";
      else if (sum.h_inf < sum.h0 - thickness_of(sys_.types[fill_type_])) sum.regime = "collapsed";
      else sum.regime = "fractured";
    }
    return sum;
  }

  CaseConfig c_;
  fs::path out_;
  System sys_;
  RunState st_;
  std::mt19937_64 rng_;
  std::vector<Row> rows_;
  std::ofstream csv_;
  std::uint16_t fill_type_ = 0;
  std::size_t gate_ = 0;
  std::uint64_t check_steps_ = 1;
  Clock clock_;
  double base_wall_ = 0.0;
  double base_particle_steps_ = 0.0;
  std::uint64_t last_ckpt_step_ = 0;
  double last_ckpt_wall_ = 0.0;
  fs::path last_ckpt_;
  std::string stop_reason_;
};

}  // namespace

double earliest_rest(const CaseConfig& c, double h0, double g) {
  double clear = 0.0;  // the gate gone: instantly removed, or lifted past h0 + 1 cm
  if (c.gate == GateMotion::Lift && c.gate_acceleration > 0.0 && c.gate_max_speed > 0.0) {
    const double rise = h0 + 0.01;
    const double t_acc = c.gate_max_speed / c.gate_acceleration;
    const double z_acc = 0.5 * c.gate_acceleration * t_acc * t_acc;
    clear = rise <= z_acc ? std::sqrt(2.0 * rise / c.gate_acceleration)
                          : t_acc + (rise - z_acc) / c.gate_max_speed;
  }
  const double collapse = g > 0.0 && h0 > 0.0 ? std::sqrt(h0 / g) : 0.0;
  return std::max(c.run_t_min, clear + collapse);
}

RunSummary run_case(const CaseConfig& c, const RunOptions& opt) {
  Runner r(c, c.output_dir);
  r.start_fresh();
  return r.run(opt);
}

void load_checkpoint_system(const std::string& path, System& sys, RunState& run) {
  const CheckpointInfo info = read_checkpoint_info(path);
  const CaseConfig c = load_case_text(info.case_text, path + " (its case)",
                                      fs::path(info.case_path).stem().string());
  build_geometry(c, sys);
  const std::vector<KeyedHistory> carry = read_checkpoint(path, sys, run);
  sys.prepare(carry, true);
}

RunSummary resume_case(const std::string& checkpoint_or_dir, const RunOptions& opt,
                       const std::string& output_dir, int threads) {
  fs::path ck = checkpoint_or_dir;
  if (fs::is_directory(ck)) {
    const fs::path dir = fs::is_directory(ck / "checkpoints") ? ck / "checkpoints" : ck;
    ck = latest_valid_checkpoint(dir);
    if (ck.empty())
      throw std::runtime_error(fmt::format("{}: no valid checkpoint (ckpt_*.h5) found", dir.string()));
  } else if (!fs::exists(ck)) {
    throw std::runtime_error(fmt::format("{}: no such file", ck.string()));
  }
  const CheckpointInfo info = read_checkpoint_info(ck);
  CaseConfig c = load_case_text(info.case_text, ck.string() + " (its case)",
                                fs::path(info.case_path).stem().string());
  c.path = info.case_path;
  if (threads > 0) c.threads = threads;
  fs::path out = output_dir;
  if (out.empty()) {
    const fs::path parent = fs::absolute(ck).parent_path();
    out = parent.filename() == "checkpoints" ? parent.parent_path() : parent;
  }
  Runner r(c, out);
  r.restore(ck);
  return r.run(opt);
}

}  // namespace tangle

#include "solver/dam_break.hpp"

#include <fmt/format.h>
#include <omp.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "solver/scenes.hpp"

namespace tangle {

namespace {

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

}  // namespace

double pile_height(const System& sys) {
  std::vector<double> z(sys.store.size());
  for (std::size_t i = 0; i < z.size(); ++i)
    z[i] = sys.store.x[i].z() + sys.types[sys.store.type[i]].bounding_radius;
  return percentile_of(z, 0.99);
}

double pile_front(const System& sys) {
  std::vector<double> x(sys.store.size());
  for (std::size_t i = 0; i < x.size(); ++i)
    x[i] = sys.store.x[i].x() + sys.types[sys.store.type[i]].bounding_radius;
  return percentile_of(x, 0.99);
}

void build_case(const CaseConfig& c, System& sys, std::mt19937_64& rng) {
  sys.params = c.sim;
  for (const TypeSpec& t : c.types) sys.types.push_back(make_type(t));
  sys.particle_particle = c.particle_particle;
  sys.particle_wall = c.particle_wall;
  add_box_walls(sys, c.box_length, c.box_width, c.box_height);
  if (c.gate != GateMotion::None) add_gate(sys, c.gate_x, c.box_width, c.box_height, c.gate_friction);
  std::uint16_t type = 0;
  for (std::size_t i = 0; i < c.types.size(); ++i)
    if (c.types[i].name == c.fill_type) type = static_cast<std::uint16_t>(i);
  fill_lattice(sys, type, c.fill_count, Vec3::Zero(), Vec3(c.fill_length, c.fill_width, 0.0),
               c.fill_gap, c.fill_speed, rng);
}

std::string RunSummary::to_json() const {
  return fmt::format(
      "{{\n  \"case\": \"{}\",\n  \"N\": {},\n  \"H0\": {:.6g},\n  \"L0\": {:.6g},\n  \"W0\": {:.6g},\n"
      "  \"H_inf\": {:.6g},\n  \"L_inf\": {:.6g},\n  \"regime\": \"{}\",\n  \"settle_time\": {:.6g},\n"
      "  \"run_time\": {:.6g},\n  \"steps\": {},\n  \"rebuilds\": {},\n  \"wall_seconds\": {:.4g},\n"
      "  \"particle_steps_per_second\": {:.4g},\n  \"final_mean_speed\": {:.4g},\n"
      "  \"final_contacts\": {},\n  \"reached_rest\": {},\n"
      "  \"narrow_phase\": {{\"sat_cached\": {}, \"sat_full\": {}, \"gjk_warm\": {}, "
      "\"gjk_cold\": {}, \"fallbacks\": {}}}\n}}\n",
      case_name, n, h0, l0, w0, h_inf, l_inf, regime, settle_time, run_time, steps, rebuilds,
      wall_seconds, particle_steps_per_second, final_mean_speed, final_contacts,
      reached_rest ? "true" : "false", narrow.sat_cached, narrow.sat_full, narrow.gjk_warm,
      narrow.gjk_cold, narrow.fallback);
}

std::string RunSummary::to_text() const {
  return fmt::format(
      "case {}: N = {}\n"
      "  column    H0 = {:.2f} cm, L0 = {:.2f} cm, W0 = {:.2f} cm (a = H0/L0 = {:.2f})\n"
      "  deposit   H_inf = {:.2f} cm, L_inf = {:.2f} cm, (L_inf - L0)/L0 = {:.3f}, regime {}\n"
      "  time      settle {:.3f} s, run {:.3f} s simulated{}; {} steps, {} list rebuilds\n"
      "  speed     {:.1f} s wall, {:.3g} particle-steps/s ({:.0f} ns per particle-step, {} threads)\n"
      "  narrow    {} GJK ({} warm), {} separating-axis rejects ({} cached), {} libccd fallbacks\n",
      case_name, n, 100 * h0, 100 * l0, 100 * w0, l0 > 0 ? h0 / l0 : 0.0, 100 * h_inf, 100 * l_inf,
      l0 > 0 ? (l_inf - l0) / l0 : 0.0, regime, settle_time, run_time,
      reached_rest ? " (to rest)" : " (t_max reached)", steps, rebuilds, wall_seconds,
      particle_steps_per_second, 1e9 / std::max(1.0, particle_steps_per_second),
      omp_get_max_threads(), narrow.gjk_warm + narrow.gjk_cold, narrow.gjk_warm,
      narrow.sat_full + narrow.sat_cached, narrow.sat_cached, narrow.fallback);
}

RunSummary run_case(const CaseConfig& c, const RunOptions& opt) {
  if (c.threads > 0) omp_set_num_threads(c.threads);
  std::filesystem::create_directories(c.output_dir);
  std::ofstream ts(std::filesystem::path(c.output_dir) / "timeseries.csv");
  if (!ts) throw std::runtime_error(fmt::format("{}: cannot write timeseries.csv", c.output_dir));
  ts << "phase,t,mean_speed,max_speed,mean_omega,ke_trans,ke_rot,contacts,wall_contacts,"
        "com_x,com_y,com_z,front,height\n";

  System sys;
  std::mt19937_64 rng(c.seed);
  build_case(c, sys, rng);
  sys.prepare();

  RunSummary sum;
  sum.case_name = c.name;
  sum.n = sys.store.size();
  Clock clock;
  const bool tty = opt.progress && isatty(STDERR_FILENO);
  double last_print = -1.0;
  const std::size_t check_steps =
      std::max<std::size_t>(1, static_cast<std::size_t>(c.check_interval / sys.params.dt + 0.5));

  auto sample = [&](const char* phase, double t, const Diagnostics& d) {
    ts << fmt::format("{},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{},{},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e}\n",
                      phase, t, d.mean_speed, d.max_speed, d.mean_omega, d.ke_trans, d.ke_rot,
                      d.contacts, d.wall_contacts, d.com.x(), d.com.y(), d.com.z(),
                      pile_front(sys), pile_height(sys));
  };
  auto progress = [&](const char* phase, double t, double t_max) {
    if (!tty) return;
    const double now = clock.seconds();
    if (now - last_print < 0.5) return;
    last_print = now;
    const double rate = static_cast<double>(sys.step_count) * sys.store.size() / std::max(now, 1e-9);
    const double steps_left = (t_max - t) / sys.params.dt;
    const double eta = steps_left * sys.store.size() / std::max(rate, 1.0);
    std::fprintf(stderr, "\r%-7s step %9llu  t = %8.4f s  %9.3g particle-steps/s  ETA %6.0f s ",
                 phase, static_cast<unsigned long long>(sys.step_count), t, rate, eta);
    std::fflush(stderr);
  };

  // Settle the poured column behind the gate.
  const double t_settle0 = sys.time;
  for (;;) {
    for (std::size_t s = 0; s < check_steps; ++s) sys.step();
    const Diagnostics d = sys.diagnostics();
    const double t = sys.time - t_settle0;
    sample("settle", t, d);
    progress("settle", t, c.settle_t_max);
    if (t > c.run_t_min && d.mean_speed < c.settle_rest_speed) {
      sum.reached_rest = true;
      break;
    }
    if (t >= c.settle_t_max) break;
  }
  sum.settle_time = sys.time - t_settle0;
  sum.h0 = pile_height(sys);
  sum.l0 = c.fill_length;
  sum.w0 = c.fill_width;

  // t = 0: open the gate.
  std::size_t gate = sys.walls.size();
  for (std::size_t w = 0; w < sys.walls.size(); ++w)
    if (sys.walls[w].name == "gate") gate = w;
  const double t_open = sys.time;
  if (gate < sys.walls.size() && c.gate == GateMotion::Instant) sys.walls[gate].active = false;
  std::vector<double> x_before(sys.store.size());
  for (std::size_t i = 0; i < sys.store.size(); ++i) x_before[sys.store.id[i]] = sys.store.x[i].x();

  Diagnostics d = sys.diagnostics();
  // Without a gate the case is a settling run: nothing to release.
  for (; c.gate != GateMotion::None;) {
    for (std::size_t s = 0; s < check_steps; ++s) {
      if (gate < sys.walls.size() && sys.walls[gate].active && c.gate == GateMotion::Lift) {
        // Measured gate law, Section III A: constant acceleration up to the top speed.
        const double tg = sys.time - t_open;
        sys.walls[gate].velocity = Vec3(0, 0, std::min(c.gate_acceleration * tg, c.gate_max_speed));
        const double bottom = sys.walls[gate].point.z() - sys.walls[gate].half_v;
        if (bottom > sum.h0 + 0.01) sys.walls[gate].active = false;
      }
      sys.step();
    }
    d = sys.diagnostics();
    const double t = sys.time - t_open;
    sample("run", t, d);
    progress("run", t, c.run_t_max);
    sum.reached_rest = false;
    if (t > c.run_t_min && d.mean_speed < c.run_rest_speed) {
      sum.reached_rest = true;
      break;
    }
    if (t >= c.run_t_max) break;
  }
  if (tty) std::fprintf(stderr, "\n");
  sum.run_time = sys.time - t_open;
  sum.h_inf = pile_height(sys);
  sum.l_inf = pile_front(sys);
  std::size_t passed = 0;
  for (std::size_t i = 0; i < sys.store.size(); ++i)
    if (sys.store.x[i].x() > c.fill_length && x_before[sys.store.id[i]] <= c.fill_length) ++passed;
  // Regimes of Section IV A: stable (nothing passed the gate), collapsed (the top came
  // down), fractured (particles left but the column kept its height).
  // "Nothing" means at most 0.5 % of the particles, so a few rolling off the top
  // do not count as a collapse.
  if (c.gate == GateMotion::None) sum.regime = "no gate";
  else if (static_cast<double>(passed) <= 0.005 * static_cast<double>(sum.n)) sum.regime = "stable";
  else if (sum.h_inf < sum.h0 - sys.types[0].bounding_radius) sum.regime = "collapsed";
  else sum.regime = "fractured";
  sum.steps = sys.step_count;
  sum.rebuilds = sys.rebuild_count;
  sum.wall_seconds = clock.seconds();
  sum.particle_steps_per_second =
      static_cast<double>(sum.steps) * sum.n / std::max(sum.wall_seconds, 1e-9);
  sum.final_mean_speed = d.mean_speed;
  sum.final_contacts = d.contacts;
  sum.narrow = sys.narrow_stats;
  std::ofstream js(std::filesystem::path(c.output_dir) / "summary.json");
  js << sum.to_json();
  return sum;
}

}  // namespace tangle

// Benchmarks of the sphere engine (issue 2), stage by stage and whole:
//   BM_ContactForce  the contact law kernel on a stream of real contacts [ns/contact]
//   BM_CellList      CellGrid::sort + store permutation + find_pairs [ns/particle]
//   BM_HistoryCarry  ContactSet::collect_carry + ContactSet::rebuild [ns/particle]
//   BM_Forces        System::compute_forces (narrow phase + law + gather) [ns/particle]
//   BM_Integrate     the rigid-body kernels of both Verlet halves, serial [ns/particle]
//   BM_Step          System::step [ns/particle-step]
// on dense packings of 2 mm spheres settled under gravity, at 1 and 2 OpenMP threads.
// Figures, the machine and the commands: bench/RESULTS.md.
//
// The packings (bench_packings.hpp: the settled 10^4 box, 10^5 = 5 x 2 compartments of
// it) are built once per N and copied into each benchmark run (System is copyable), so
// every run starts from the same state. TANGLE_BENCH_CACHE and
// TANGLE_BENCH_SETUP_THREADS: see bench_packings.hpp.
#include <benchmark/benchmark.h>
#include <omp.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "broadphase/cell_grid.hpp"
#include "contacts/contact_set.hpp"
#include "kernels/contact_law.hpp"
#include "kernels/rigid_body.hpp"
#include "model/material.hpp"
#include "solver/scenes.hpp"
#include "solver/system.hpp"
#include "bench_packings.hpp"

namespace {

using namespace tangle;
using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

using bench::kBase;
using bench::Packing;

// The packing of n spheres (bench_packings.hpp), built on first use.
const Packing& packing(std::size_t n) {
  static std::map<std::size_t, std::unique_ptr<Packing>> cache;
  auto it = cache.find(n);
  if (it == cache.end()) {
    it = cache.emplace(n, bench::make_packing(bench::Shape::Sphere, n)).first;
    bench::report(*it->second);
  }
  return *it->second;
}

// Common counters of a benchmark on a packing.
void packing_counters(benchmark::State& state, const System& sys) {
  const Diagnostics d = sys.diagnostics();
  const double n = static_cast<double>(sys.store.size());
  state.counters["contacts_per_sphere"] = (2.0 * d.contacts + d.wall_contacts) / n;
  state.counters["threads"] = omp_get_max_threads();
}

// --- 1. contact law on a stream of real contacts -----------------------------------

// What the force loop hands the law for one contact.
struct ContactInput {
  Vec3 n;
  double delta;
  Vec3 v_rel, w_rel;
};

struct ContactStream {
  ContactCoeffs coeffs;
  double r_eff = 0, dt = 0;
  std::vector<ContactInput> in;
  std::vector<ContactHistory> hist;  // last step's history of each contact
};

// The touching pair contacts of the settled 10^4 box, with rolling friction switched on
// (mu_r = 0.05) and run for 500 steps so that the rolling springs are loaded. The
// geometry is one step later than the history, as in the engine (n_prev != n).
const ContactStream& contact_stream() {
  static const ContactStream stream = [] {
    System sys = packing(kBase).sys;
    sys.particle_particle.mu_r = 0.05;
    sys.particle_wall.mu_r = 0.05;
    sys.prepare();
    for (int s = 0; s < 500; ++s) sys.step();
    std::uint64_t rebuilds;
    std::vector<ContactHistory> hist;
    std::vector<std::uint8_t> active;
    do {  // one step without a rebuild, so the pair list stays aligned with `hist`
      hist = sys.contacts.pair_hist;
      active = sys.contacts.pair_active;
      rebuilds = sys.rebuild_count;
      sys.step();
    } while (sys.rebuild_count != rebuilds);

    ContactStream cs;
    const ParticleType& t = sys.types[0];
    const double r = t.pieces[0].radius;
    cs.r_eff = 0.5 * r;
    cs.dt = sys.params.dt;
    cs.coeffs = resolve_material(sys.particle_particle, 0.5 * t.mass, 2.0 * cs.r_eff);
    const ParticleStore& s = sys.store;
    for (std::size_t k = 0; k < sys.contacts.pairs.size(); ++k) {
      const PairContact& pc = sys.contacts.pairs[k];
      const Vec3 d = s.x[pc.a] - s.x[pc.b];
      const double dist2 = d.squaredNorm();
      if (dist2 >= 4.0 * r * r) continue;
      const double dist = std::sqrt(dist2);
      const Vec3 n = d / dist;
      const double delta = 2.0 * r - dist;
      const Vec3 pt = s.x[pc.a] - (r - 0.5 * delta) * n;
      const Vec3 la = pt - s.x[pc.a], lb = pt - s.x[pc.b];
      const Vec3 v_rel = (s.v[pc.a] + s.w[pc.a].cross(la)) - (s.v[pc.b] + s.w[pc.b].cross(lb));
      cs.in.push_back({n, delta, v_rel, s.w[pc.a] - s.w[pc.b]});
      cs.hist.push_back(active[k] ? hist[k] : ContactHistory{Vec3::Zero(), n, Vec3::Zero()});
    }
    return cs;
  }();
  return stream;
}

// Reads last step's history, writes this step's into a second buffer (the double
// buffer of STYLE.md), so that every iteration sees the same stream.
template <bool Rolling>
void BM_ContactForce(benchmark::State& state) {
  const ContactStream& cs = contact_stream();
  const std::size_t m = cs.in.size();
  std::vector<ContactHistory> next(m);
  std::vector<ContactForceOut> out(m);
  std::size_t saturated = 0;
  const Clock::time_point t0 = Clock::now();
  for (auto _ : state) {
    for (std::size_t k = 0; k < m; ++k) {
      ContactHistory h = cs.hist[k];
      const ContactInput& c = cs.in[k];
      out[k] = contact_force<true, Rolling>(cs.coeffs, c.n, c.delta, c.v_rel, c.w_rel, cs.r_eff,
                                            cs.dt, h);
      next[k] = h;
    }
    benchmark::DoNotOptimize(out.data());
    benchmark::DoNotOptimize(next.data());
    benchmark::ClobberMemory();
  }
  const double elapsed = seconds_since(t0);
  for (std::size_t k = 0; k < m; ++k) {
    const double ft = (out[k].force - out[k].fn * cs.in[k].n).norm();
    saturated += ft >= cs.coeffs.mu * out[k].fn * (1.0 - 1e-9) && out[k].fn > 0.0;
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * m));
  state.counters["contacts"] = static_cast<double>(m);
  state.counters["sliding_fraction"] = static_cast<double>(saturated) / static_cast<double>(m);
  state.counters["ns_per_contact"] = 1e9 * elapsed / (static_cast<double>(state.iterations()) * m);
}
BENCHMARK_TEMPLATE(BM_ContactForce, false)->Name("BM_ContactForce<true,false>");
BENCHMARK_TEMPLATE(BM_ContactForce, true)->Name("BM_ContactForce<true,true>");

// --- 2. cell-list build --------------------------------------------------------------

// What System::rebuild does before the contact set: sort by cell, permute the store,
// refresh the reference positions and radii, find the candidate pairs. The store is
// re-sorted in place, as in the engine, where it is nearly in cell order already.
void BM_CellList(benchmark::State& state) {
  const std::size_t n = static_cast<std::size_t>(state.range(0));
  const System& sys = packing(n).sys;
  omp_set_num_threads(static_cast<int>(state.range(1)));
  ParticleStore store = sys.store;
  const double rb = sys.types[0].bounding_radius;
  const double skin = sys.skin();
  std::vector<double> radius(n);
  std::vector<std::uint32_t> perm;
  std::vector<IndexPair> cand;
  CellGrid grid;
  double t_sort = 0, t_perm = 0, t_pairs = 0;
  const Clock::time_point t0 = Clock::now();
  for (auto _ : state) {
    const Clock::time_point a = Clock::now();
    grid.sort(store.x, 2.0 * rb + skin, perm);
    const Clock::time_point b = Clock::now();
    store.permute(perm);
#pragma omp parallel for schedule(static)
    for (std::size_t i = 0; i < n; ++i) {
      radius[i] = rb;
      store.x_ref[i] = store.x[i];
      store.q_ref[i] = store.q[i];
    }
    const Clock::time_point c = Clock::now();
    grid.find_pairs(store.x, radius, skin, cand);
    const Clock::time_point d = Clock::now();
    t_sort += std::chrono::duration<double>(b - a).count();
    t_perm += std::chrono::duration<double>(c - b).count();
    t_pairs += std::chrono::duration<double>(d - c).count();
    benchmark::DoNotOptimize(cand.data());
  }
  const double elapsed = seconds_since(t0);
  const double per = 1e9 / (static_cast<double>(state.iterations()) * n);
  state.counters["ns_per_particle"] = elapsed * per;
  state.counters["sort_ns"] = t_sort * per;
  state.counters["permute_ns"] = t_perm * per;
  state.counters["pairs_ns"] = t_pairs * per;
  state.counters["candidates_per_sphere"] = static_cast<double>(cand.size()) / n;
  state.counters["threads"] = omp_get_max_threads();
}
BENCHMARK(BM_CellList)
    ->ArgNames({"N", "threads"})
    ->Args({10000, 1})
    ->Args({10000, 2})
    ->Args({100000, 1})
    ->Args({100000, 2})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// --- 3. history carry at a rebuild ---------------------------------------------------

// collect_carry (snapshot keyed by ids) then ContactSet::rebuild (new lists, carry
// looked up per contact, transposed list). The store is not moved between iterations,
// so every rebuild carries the same contacts.
void BM_HistoryCarry(benchmark::State& state) {
  const std::size_t n = static_cast<std::size_t>(state.range(0));
  System sys = packing(n).sys;
  omp_set_num_threads(static_cast<int>(state.range(1)));
  const double rb = sys.types[0].bounding_radius;
  const double skin = sys.skin();
  ContactSet::Carry carry;
  std::vector<std::uint32_t> perm;
  std::vector<IndexPair> cand;
  CellGrid grid;
  // One rebuild as System::rebuild does it, so the lists match the store.
  sys.contacts.collect_carry(sys.store, carry);
  grid.sort(sys.store.x, 2.0 * rb + skin, perm);
  sys.store.permute(perm);
  grid.find_pairs(sys.store.x, std::vector<double>(n, rb), skin, cand);
  sys.contacts.rebuild(sys.store, sys.types, sys.walls, cand, skin, carry, sys.contacts.layout());
  double t_collect = 0, t_rebuild = 0, carried = 0;
  const Clock::time_point t0 = Clock::now();
  for (auto _ : state) {
    const Clock::time_point a = Clock::now();
    sys.contacts.collect_carry(sys.store, carry);
    carried += static_cast<double>(carry.keyed.size() + carry.spheres.size() + carry.pieces.size());
    const Clock::time_point b = Clock::now();
    sys.contacts.rebuild(sys.store, sys.types, sys.walls, cand, skin, carry, sys.contacts.layout());
    const Clock::time_point c = Clock::now();
    t_collect += std::chrono::duration<double>(b - a).count();
    t_rebuild += std::chrono::duration<double>(c - b).count();
    benchmark::DoNotOptimize(sys.contacts.pair_hist.data());
  }
  const double elapsed = seconds_since(t0);
  const double per = 1e9 / (static_cast<double>(state.iterations()) * n);
  state.counters["ns_per_particle"] = elapsed * per;
  state.counters["collect_ns"] = t_collect * per;
  state.counters["rebuild_ns"] = t_rebuild * per;
  state.counters["carried_per_sphere"] = carried / (static_cast<double>(std::max<benchmark::IterationCount>(state.iterations(), 1)) * n);
  state.counters["pair_rows_per_sphere"] = static_cast<double>(sys.contacts.pairs.size()) / n;
  state.counters["threads"] = omp_get_max_threads();
}
BENCHMARK(BM_HistoryCarry)
    ->ArgNames({"N", "threads"})
    ->Args({10000, 1})
    ->Args({10000, 2})
    ->Args({100000, 1})
    ->Args({100000, 2})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// --- 4. force stage and whole step ---------------------------------------------------

// System::compute_forces alone: pair geometry, the law with its history, wall
// contacts, the deterministic gather. Repeated on one state (the springs keep
// integrating, as in a step).
void BM_Forces(benchmark::State& state) {
  const std::size_t n = static_cast<std::size_t>(state.range(0));
  System sys = packing(n).sys;
  omp_set_num_threads(static_cast<int>(state.range(1)));
  const Clock::time_point t0 = Clock::now();
  for (auto _ : state) {
    sys.compute_forces();
    benchmark::DoNotOptimize(sys.store.f.data());
  }
  const double elapsed = seconds_since(t0);
  state.counters["ns_per_particle"] = 1e9 * elapsed / (static_cast<double>(state.iterations()) * n);
  state.counters["pair_rows_per_sphere"] = static_cast<double>(sys.contacts.pairs.size()) / n;
  packing_counters(state, sys);
}
BENCHMARK(BM_Forces)
    ->ArgNames({"N", "threads"})
    ->Args({10000, 1})
    ->Args({10000, 2})
    ->Args({100000, 1})
    ->Args({100000, 2})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// The integrator kernels as System::step calls them (both half steps), in one serial
// loop over a copy of the store, forces frozen: the integration share of a step.
void BM_Integrate(benchmark::State& state) {
  const std::size_t n = static_cast<std::size_t>(state.range(0));
  const System& src = packing(n).sys;
  ParticleStore s = src.store;
  const ParticleType& t = src.types[0];
  const double inv_m = 1.0 / t.mass, dt = src.params.dt;
  const Clock::time_point t0 = Clock::now();
  for (auto _ : state) {
    for (std::size_t i = 0; i < n; ++i) {
      kick_drift(s.x[i], s.v[i], s.f[i], inv_m, dt);
      rotate_kick_drift(s.q[i], s.w[i], s.t[i], t.inertia, dt, t.isotropic);
      kick(s.v[i], s.f[i], inv_m, dt);
      rotate_kick(s.q[i], s.w[i], s.t[i], t.inertia, dt, t.isotropic);
    }
    benchmark::DoNotOptimize(s.q.data());
    benchmark::ClobberMemory();
  }
  const double elapsed = seconds_since(t0);
  state.counters["ns_per_particle"] = 1e9 * elapsed / (static_cast<double>(state.iterations()) * n);
}
BENCHMARK(BM_Integrate)->ArgNames({"N"})->Arg(10000)->Arg(100000)->Unit(benchmark::kMillisecond);

// The whole step on the settled packing; with rolling friction (BM_StepRolling: mu_r =
// 0.05 for both materials, the full history rows with their rolling spring, 200 steps to
// load the springs first) or without (BM_Step: the lean rows).
void step_bench(benchmark::State& state, bool rolling) {
  const std::size_t n = static_cast<std::size_t>(state.range(0));
  System sys = packing(n).sys;
  if (rolling) {
    sys.particle_particle.mu_r = 0.05;
    sys.particle_wall.mu_r = 0.05;
    sys.prepare();
    for (int s = 0; s < 200; ++s) sys.step();
  }
  omp_set_num_threads(static_cast<int>(state.range(1)));
  const std::uint64_t rebuilds0 = sys.rebuild_count;
  const Diagnostics d0 = sys.diagnostics();
  const Clock::time_point t0 = Clock::now();
  for (auto _ : state) sys.step();
  const double elapsed = seconds_since(t0);
  const double steps = static_cast<double>(state.iterations());
  state.counters["ns_per_particle_step"] = 1e9 * elapsed / (steps * n);
  state.counters["rebuilds_per_step"] = static_cast<double>(sys.rebuild_count - rebuilds0) / steps;
  state.counters["mean_speed"] = d0.mean_speed;
  packing_counters(state, sys);
}
void BM_Step(benchmark::State& state) { step_bench(state, false); }
void BM_StepRolling(benchmark::State& state) { step_bench(state, true); }
// Fixed step counts (about 3 ms and 3e-4 s simulated) so the rebuild count is over a
// known stretch: a settled packing rebuilds rarely.
void dense_10k(benchmark::internal::Benchmark* b) {
  b->ArgNames({"N", "threads"})
      ->Args({10000, 1})
      ->Args({10000, 2})
      ->Iterations(1500)
      ->Unit(benchmark::kMillisecond)
      ->UseRealTime();
}
BENCHMARK(BM_Step)->Apply(dense_10k);
BENCHMARK(BM_StepRolling)->Apply(dense_10k);
BENCHMARK(BM_Step)
    ->ArgNames({"N", "threads"})
    ->Args({100000, 1})
    ->Args({100000, 2})
    ->Iterations(150)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace

BENCHMARK_MAIN();

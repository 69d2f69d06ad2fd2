// Benchmarks of the sphere engine (issue 2), stage by stage and whole:
//   BM_ContactForce  the contact law kernel on a stream of real contacts [ns/contact]
//   BM_CellList      CellGrid::sort + store permutation + find_pairs [ns/particle]
//   BM_HistoryCarry  ContactSet::collect_history + ContactSet::rebuild [ns/particle]
//   BM_Forces        System::compute_forces (narrow phase + law + gather) [ns/particle]
//   BM_Integrate     the rigid-body kernels of both Verlet halves, serial [ns/particle]
//   BM_Step          System::step [ns/particle-step]
// on dense packings of 2 mm spheres settled under gravity, at 1 and 2 OpenMP threads.
// Figures, the machine and the commands: bench/RESULTS.md.
//
// The packings are built once per N and copied into each benchmark run (System is
// copyable), so every run starts from the same state. 10^4 spheres come from
// build_sphere_packing; 10^5 spheres are 5 x 2 copies of the settled 10^4 box side by
// side, each in its own compartment (see tile()): settling 10^5 spheres from the
// lattice takes ~0.15 s of simulated time, 7 10^9 particle-steps, far too long for a
// benchmark set-up.
//
// Environment:
//   TANGLE_BENCH_CACHE=dir   store the settled packings there and reuse them
//                            (keyed by N and the time step; delete to rebuild)
//   TANGLE_BENCH_SETUP_THREADS=k  OpenMP threads for building the packings
//                            (default: all; 1 is faster on a machine shared with builds)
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

namespace {

using namespace tangle;
using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

constexpr std::size_t kBase = 10000;  // spheres of the settled base box
constexpr int kTileX = 5, kTileY = 2;  // 10^5 = 5 x 2 base boxes

PackingSpec base_spec() {
  PackingSpec spec;
  spec.count = kBase;
  spec.radius = 1e-3;  // 2 mm spheres, as the reference figures
  spec.aspect = 1.0;
  // 1e-2 m/s stops at ~0.08 s, mid-collapse (2.9 contacts per sphere); 5e-4 m/s is
  // reached at ~0.15 s with ~4.0 pair contacts per sphere, the reference's packing.
  spec.rest_speed = 5e-4;
  spec.t_max = 0.15;
  spec.seed = 1;
  return spec;
}

// --- settled packings, built once per N -------------------------------------------

struct Packing {
  System sys;
  double setup_s = 0;   // wall-clock time to build (or load) it
  double settle_t = 0;  // simulated time of settling / relaxing [s]
  bool from_cache = false;
};

std::size_t wall_index(const System& sys, const char* name) {
  for (std::size_t w = 0; w < sys.walls.size(); ++w)
    if (sys.walls[w].name == name) return w;
  std::fprintf(stderr, "sphere_bench: no wall '%s'\n", name);
  std::abort();
}

// tx x ty copies of `base`, each in its own compartment of one box: the inner walls
// are two-sided rectangles where the copies' walls were, so every copy keeps its
// settled state and its contact history exactly (without them the seams slump and
// the packing needs ~0.05 s, 10^10 particle-steps, to settle again). Copy c holds ids
// c N .. c N + N - 1 in the base's id order.
System tile(const System& base, int tx, int ty) {
  System sys;
  sys.params = base.params;
  sys.types = base.types;
  sys.particle_particle = base.particle_particle;
  sys.particle_wall = base.particle_wall;
  const double len = base.walls[wall_index(base, "end")].point.x();
  const double wid = base.walls[wall_index(base, "side_high")].point.y();
  const double height = 10.0 * len;
  add_box_walls(sys, tx * len, ty * wid, height);
  auto partition = [&](const Vec3& centre, const Vec3& normal, const Vec3& u, double half_u) {
    Wall w;
    w.name = "partition";
    w.kind = WallKind::Rectangle;
    w.point = centre;
    w.normal = normal;
    w.u = u;
    w.v = Vec3::UnitZ();
    w.half_u = half_u;
    w.half_v = 0.5 * height;
    sys.walls.push_back(w);
    return static_cast<std::uint32_t>(sys.walls.size() - 1);
  };
  std::vector<std::uint32_t> x_wall(tx + 1), y_wall(ty + 1);  // wall at x = ix len, y = iy wid
  x_wall[0] = static_cast<std::uint32_t>(wall_index(sys, "back"));
  x_wall[tx] = static_cast<std::uint32_t>(wall_index(sys, "end"));
  y_wall[0] = static_cast<std::uint32_t>(wall_index(sys, "side_low"));
  y_wall[ty] = static_cast<std::uint32_t>(wall_index(sys, "side_high"));
  for (int ix = 1; ix < tx; ++ix)
    x_wall[ix] = partition(Vec3(ix * len, 0.5 * ty * wid, 0.5 * height), Vec3::UnitX(),
                           Vec3::UnitY(), 0.5 * ty * wid);
  for (int iy = 1; iy < ty; ++iy)
    y_wall[iy] = partition(Vec3(0.5 * tx * len, iy * wid, 0.5 * height), Vec3::UnitY(),
                           Vec3::UnitX(), 0.5 * tx * len);
  const std::size_t b_back = wall_index(base, "back"), b_end = wall_index(base, "end");
  const std::size_t b_low = wall_index(base, "side_low"), b_high = wall_index(base, "side_high");

  const std::size_t n = base.store.size();
  const std::vector<KeyedHistory> hist = base.history();
  std::vector<KeyedHistory> carry;
  carry.reserve(hist.size() * tx * ty);
  sys.store.reserve(n * tx * ty);
  for (int iy = 0; iy < ty; ++iy) {
    for (int ix = 0; ix < tx; ++ix) {
      const Vec3 off(ix * len, iy * wid, 0.0);
      const auto id0 = static_cast<std::uint32_t>(sys.store.size());
      for (std::size_t id = 0; id < n; ++id) {
        const std::size_t k = base.store.index_of_id[id];
        const std::size_t j =
            sys.store.add(base.store.type[k], base.store.x[k] + off, base.store.q[k]);
        sys.store.v[j] = base.store.v[k];
        sys.store.w[j] = base.store.w[k];
      }
      for (KeyedHistory h : hist) {
        h.id_a += id0;
        if (h.pb == ContactSet::kWallFlag) {
          if (h.id_b == b_back) h.id_b = x_wall[ix];
          else if (h.id_b == b_end) h.id_b = x_wall[ix + 1];
          else if (h.id_b == b_low) h.id_b = y_wall[iy];
          else if (h.id_b == b_high) h.id_b = y_wall[iy + 1];
        } else {
          h.id_b += id0;
        }
        carry.push_back(h);
      }
    }
  }
  sys.prepare(carry);
  return sys;
}

// Skeleton of the N-sphere system: types, materials, walls, time step and N particles
// (their state to be overwritten by a cached one).
System skeleton(std::size_t n) {
  System base;
  build_sphere_packing(base, base_spec(), false);
  return n == kBase ? base : tile(base, kTileX, kTileY);
}

std::string cache_path(std::size_t n) {
  const char* dir = std::getenv("TANGLE_BENCH_CACHE");
  if (!dir || !*dir) return {};
  return std::string(dir) + "/sphere_packing_" + std::to_string(n) + ".bin";
}

template <class T>
void write_vec(std::ofstream& f, const std::vector<T>& v) {
  const std::uint64_t n = v.size();
  f.write(reinterpret_cast<const char*>(&n), sizeof n);
  f.write(reinterpret_cast<const char*>(v.data()), static_cast<std::streamsize>(n * sizeof(T)));
}
template <class T>
bool read_vec(std::ifstream& f, std::vector<T>& v) {
  std::uint64_t n = 0;
  if (!f.read(reinterpret_cast<char*>(&n), sizeof n)) return false;
  v.resize(n);
  return static_cast<bool>(
      f.read(reinterpret_cast<char*>(v.data()), static_cast<std::streamsize>(n * sizeof(T))));
}

// The cached state: the particles' ids, types and kinematics, and every touching
// contact's history with its key. Written field by field, so a KeyedHistory that grows
// new members does not change the format; the header names the format and the sizes.
struct CachedContact {
  std::uint32_t id_a, id_b;
  std::uint16_t pa, pb;
  ContactHistory h;
};
constexpr double kCacheFormat = 2.0;

void save_packing(const Packing& p, const std::string& path) {
  const std::string tmp = path + ".tmp";
  std::ofstream f(tmp, std::ios::binary);
  const double head[5] = {kCacheFormat, static_cast<double>(sizeof(CachedContact)),
                          static_cast<double>(p.sys.store.size()), p.sys.params.dt, p.settle_t};
  f.write(reinterpret_cast<const char*>(head), sizeof head);
  const ParticleStore& s = p.sys.store;
  write_vec(f, s.id);
  write_vec(f, s.type);
  write_vec(f, s.x);
  write_vec(f, s.v);
  write_vec(f, s.q);
  write_vec(f, s.w);
  std::vector<CachedContact> contacts;
  for (const KeyedHistory& k : p.sys.history()) contacts.push_back({k.id_a, k.id_b, k.pa, k.pb, k.h});
  write_vec(f, contacts);
  f.close();
  if (f) std::rename(tmp.c_str(), path.c_str());
}

bool load_packing(Packing& p, std::size_t n, const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) return false;
  double head[5];
  if (!f.read(reinterpret_cast<char*>(head), sizeof head)) return false;
  if (head[0] != kCacheFormat || head[1] != static_cast<double>(sizeof(CachedContact)) ||
      head[2] != static_cast<double>(n))
    return false;
  p.sys = skeleton(n);
  if (head[3] != p.sys.params.dt) return false;
  ParticleStore& s = p.sys.store;
  std::vector<CachedContact> contacts;
  if (!read_vec(f, s.id) || !read_vec(f, s.type) || !read_vec(f, s.x) || !read_vec(f, s.v) ||
      !read_vec(f, s.q) || !read_vec(f, s.w) || !read_vec(f, contacts) || s.id.size() != n ||
      s.type.size() != n || s.x.size() != n || s.v.size() != n || s.q.size() != n ||
      s.w.size() != n)
    return false;
  std::vector<KeyedHistory> carry(contacts.size());
  for (std::size_t k = 0; k < contacts.size(); ++k) {
    carry[k].id_a = contacts[k].id_a;
    carry[k].id_b = contacts[k].id_b;
    carry[k].pa = contacts[k].pa;
    carry[k].pb = contacts[k].pb;
    carry[k].h = contacts[k].h;
  }
  s.x_ref = s.x;
  s.q_ref = s.q;
  s.f.assign(n, Vec3::Zero());
  s.t.assign(n, Vec3::Zero());
  for (std::size_t k = 0; k < n; ++k) s.index_of_id[s.id[k]] = static_cast<std::uint32_t>(k);
  p.sys.prepare(carry);
  p.sys.time = p.settle_t = head[4];
  return true;
}

void report(const char* what, const Packing& p) {
  const Diagnostics d = p.sys.diagnostics();
  const double n = static_cast<double>(p.sys.store.size());
  std::fprintf(stderr,
               "# packing N=%zu (%s): %.1f s set-up, %.4f s simulated, dt %.3g s, skin %.3g m\n"
               "#   mean speed %.3g m/s, max speed %.3g m/s, pair contacts %zu (%.2f per sphere),"
               " wall contacts %zu (%.3f per sphere), %.2f contacts per sphere in all\n",
               p.sys.store.size(), what, p.setup_s, p.settle_t, p.sys.params.dt, p.sys.skin(),
               d.mean_speed, d.max_speed, d.contacts, 2.0 * d.contacts / n, d.wall_contacts,
               d.wall_contacts / n, (2.0 * d.contacts + d.wall_contacts) / n);
}

const Packing& packing(std::size_t n);

std::unique_ptr<Packing> make_packing(std::size_t n) {
  auto p = std::make_unique<Packing>();
  const Clock::time_point t0 = Clock::now();
  const std::string path = cache_path(n);
  if (!path.empty() && load_packing(*p, n, path)) {
    p->from_cache = true;
    p->setup_s = seconds_since(t0);
    report("from the cache", *p);
    return p;
  }
  if (n == kBase) {
    build_sphere_packing(p->sys, base_spec(), true);
    p->settle_t = p->sys.time;
  } else {
    const System& base = packing(kBase).sys;
    p->sys = tile(base, kTileX, kTileY);
    p->settle_t = p->sys.time = base.time;
  }
  p->setup_s = seconds_since(t0);
  report(n == kBase ? "build_sphere_packing" : "5 x 2 compartments of the 10^4 box", *p);
  if (!path.empty()) save_packing(*p, path);
  return p;
}

// The packing of n spheres, built on first use.
const Packing& packing(std::size_t n) {
  static std::map<std::size_t, std::unique_ptr<Packing>> cache;
  auto it = cache.find(n);
  if (it == cache.end()) {
    const int saved = omp_get_max_threads();
    const char* t = std::getenv("TANGLE_BENCH_SETUP_THREADS");
    omp_set_num_threads(t && std::atoi(t) > 0 ? std::atoi(t) : omp_get_num_procs());
    it = cache.emplace(n, make_packing(n)).first;
    omp_set_num_threads(saved);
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

// collect_history (snapshot keyed by ids) then ContactSet::rebuild (new lists, carry
// looked up per contact, transposed list). The store is not moved between iterations,
// so every rebuild carries the same contacts.
void BM_HistoryCarry(benchmark::State& state) {
  const std::size_t n = static_cast<std::size_t>(state.range(0));
  System sys = packing(n).sys;
  omp_set_num_threads(static_cast<int>(state.range(1)));
  const double rb = sys.types[0].bounding_radius;
  const double skin = sys.skin();
  std::vector<KeyedHistory> carry;
  std::vector<std::uint32_t> perm;
  std::vector<IndexPair> cand;
  CellGrid grid;
  // One rebuild as System::rebuild does it, so the lists match the store.
  sys.contacts.collect_history(sys.store, carry);
  grid.sort(sys.store.x, 2.0 * rb + skin, perm);
  sys.store.permute(perm);
  grid.find_pairs(sys.store.x, std::vector<double>(n, rb), skin, cand);
  sys.contacts.rebuild(sys.store, sys.types, sys.walls, cand, skin, carry);
  double t_collect = 0, t_rebuild = 0;
  const Clock::time_point t0 = Clock::now();
  for (auto _ : state) {
    const Clock::time_point a = Clock::now();
    sys.contacts.collect_history(sys.store, carry);
    const Clock::time_point b = Clock::now();
    sys.contacts.rebuild(sys.store, sys.types, sys.walls, cand, skin, carry);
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
  state.counters["carried_per_sphere"] = static_cast<double>(carry.size()) / n;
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

void BM_Step(benchmark::State& state) {
  const std::size_t n = static_cast<std::size_t>(state.range(0));
  System sys = packing(n).sys;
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
// Fixed step counts (about 3 ms and 3e-4 s simulated) so the rebuild count is over a
// known stretch: a settled packing rebuilds rarely.
BENCHMARK(BM_Step)
    ->ArgNames({"N", "threads"})
    ->Args({10000, 1})
    ->Args({10000, 2})
    ->Iterations(1500)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_Step)
    ->ArgNames({"N", "threads"})
    ->Args({100000, 1})
    ->Args({100000, 2})
    ->Iterations(150)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace

BENCHMARK_MAIN();

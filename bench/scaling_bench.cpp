// Thread scaling of the whole step on the dense packings of bench_packings.hpp, split
// by stage, with the memory it takes (issue 5).
//
//   scaling_bench [--shape sphere|cross|both] [--n 100000,1000000] [--threads 1,2,...]
//                 [--steps S] [--warmup W] [--reps R] [--csv FILE] [--quick]
//                 [--interleave]
//
// For every shape and N one packing is built (or loaded) and stepped: W warm-up
// steps, then for every thread count R repetitions of S steps, the best repetition
// kept (the machine is shared: the best is the least disturbed). All thread counts
// step the same system one after the other, so only one copy of it is in memory.
// Stages are System::stage_times: integrate (the first Verlet half, walls, the
// displacement check), rebuild (re-sort, cell grid, lists, history carry: the
// neighbour-list rebuild, whenever the displacement trigger fires) and forces
// (narrow phase, law, accumulation and the second half kick, which the gather does);
// "other" is the rest of the wall time.
//
// Also reported per (shape, N): the process's peak resident memory from the moment
// the packing is ready (/proc/self/clear_refs, so the set-up's transient copies do
// not count), over one forced neighbour-list rebuild and all the timed steps, its resident memory at the end, and a breakdown of what the arrays hold
// (capacities of the store and contact set; the System's private arrays from their
// sizes); the heap allocations counted per step (operator new: std::vector and
// friends) outside and inside rebuilds; whether the store is in cell order after
// the run (the locality the re-sort keeps).
//
// --interleave compares the sizes under the same machine load instead: all packings of
// a shape are held at once and every repetition steps each of them in turn (a shared
// machine's load drifts over minutes); it prints the best ns per particle-step and its
// ratio to the smallest N, no memory figures.
//
// Table on stdout, CSV with one row per (shape, N, threads) to --csv;
// scripts/plot_scaling.py turns the CSV into a speed-up figure.
#include <omp.h>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <new>
#include <sstream>
#include <string>
#include <vector>

#include "bench_packings.hpp"
#include "broadphase/cell_grid.hpp"

// --- allocation counter --------------------------------------------------------------

namespace {
std::atomic<std::uint64_t> g_allocs{0};
}

void* operator new(std::size_t n) {
  g_allocs.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n) { return operator new(n); }
void* operator new(std::size_t n, std::align_val_t a) {
  g_allocs.fetch_add(1, std::memory_order_relaxed);
  const std::size_t al = static_cast<std::size_t>(a);
  if (void* p = std::aligned_alloc(al, (n + al - 1) / al * al)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n, std::align_val_t a) { return operator new(n, a); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }

namespace {

using namespace tangle;
using bench::Shape;

// --- memory -------------------------------------------------------------------------

// VmHWM / VmRSS of this process [bytes] (0 where /proc is missing).
std::size_t proc_status_kb(const char* key) {
  std::ifstream f("/proc/self/status");
  std::string line;
  const std::size_t kl = std::strlen(key);
  while (std::getline(f, line))
    if (line.compare(0, kl, key) == 0) return std::strtoull(line.c_str() + kl + 1, nullptr, 10);
  return 0;
}
std::size_t peak_rss() { return proc_status_kb("VmHWM") * 1024; }
std::size_t current_rss() { return proc_status_kb("VmRSS") * 1024; }
// Resets VmHWM to the current RSS (Linux >= 4.0); false where that is not possible.
bool reset_peak_rss() {
  std::ofstream f("/proc/self/clear_refs");
  if (!f) return false;
  f << "5";
  return static_cast<bool>(f);
}

template <class V>
std::size_t bytes(const V& v) {
  return v.capacity() * sizeof(typename V::value_type);
}

struct MemoryLine {
  std::string what;
  double bytes;
};

// What the arrays of a stepping System hold. The store and the contact set are
// measured (capacities); System's private arrays are computed from their element
// counts (radius, permutation, piece offsets and poses, candidate pairs, carried
// history, cell grid), with the candidates and cells counted by a grid of our own.
std::vector<MemoryLine> memory_breakdown(const System& sys) {
  std::vector<MemoryLine> out;
  const ParticleStore& s = sys.store;
  const std::size_t n = s.size();
  std::size_t store_bytes = bytes(s.index_of_id);
#define TANGLE_FIELD_BYTES(T, name, ckpt) store_bytes += bytes(s.name);
  TANGLE_PARTICLE_FIELDS(TANGLE_FIELD_BYTES)
#undef TANGLE_FIELD_BYTES
  out.push_back({"particle store (SoA fields + index_of_id)", static_cast<double>(store_bytes)});
  const ContactSet& c = sys.contacts;
  out.push_back({"pair rows: PairContact + axis + simplex + group_start",
                 static_cast<double>(bytes(c.pairs) + bytes(c.pair_axis) + bytes(c.pair_simplex) +
                                     bytes(c.group_start))});
  out.push_back({"pair history (Contact 72 B, Piece 56 B or TangentialHistory 48 B) + flag",
                 static_cast<double>(bytes(c.pair_hist) + bytes(c.piece_hist) + bytes(c.sphere_hist) +
                                     bytes(c.pair_active))});
  // pair_out is address space for every row; the force loop writes the touching rows'
  // slots from the front (and at most a block per thread more): what is resident.
  const double out_written =
      std::min<double>(static_cast<double>(c.pair_out.size()),
                       static_cast<double>(c.active_pair_count()) +
                           static_cast<double>(ContactSet::kSlotBlock) * omp_get_max_threads());
  out.push_back({"pair outputs (ContactOutput 72 B, touching rows' slots written; or SphereOutput 56 B)",
                 (c.pair_out.empty() ? 0.0 : out_written * sizeof(ContactOutput)) +
                     static_cast<double>(bytes(c.pair_slot) + bytes(c.sphere_out))});
  out.push_back({"transposed list (inc, inc_start)",
                 static_cast<double>(bytes(c.inc) + bytes(c.inc_start))});
  out.push_back({"wall rows (contact, history, flag, output, start)",
                 static_cast<double>(bytes(c.walls) + bytes(c.wall_hist) + bytes(c.wall_active) +
                                     bytes(c.wall_out) + bytes(c.wall_start))});
  // Private arrays, from their sizes.
  std::size_t pieces = 0;
  bool spheres = true;
  for (std::size_t i = 0; i < n; ++i) pieces += sys.types[s.type[i]].pieces.size();
  for (const ParticleType& t : sys.types) spheres = spheres && t.single_sphere;
  CellGrid grid;
  std::vector<std::uint32_t> perm;
  std::vector<IndexPair> cand;
  std::vector<double> radius(n);
  double max_b = 0;
  for (const ParticleType& t : sys.types) max_b = std::max(max_b, t.bounding_radius);
  for (std::size_t i = 0; i < n; ++i) radius[i] = sys.types[s.type[i]].bounding_radius;
  grid.sort(s.x, 2.0 * max_b + sys.skin(), perm);
  // find_pairs needs the store in the grid's order: a sorted copy of x and r.
  std::vector<Vec3> xs(n);
  std::vector<double> rs(n);
  for (std::size_t k = 0; k < n; ++k) {
    xs[k] = s.x[perm[k]];
    rs[k] = radius[perm[k]];
  }
  grid.find_pairs(xs, rs, sys.skin(), cand);
  // What a rebuild carries: the snapshot System::step takes.
  ContactSet::Carry carry;
  sys.contacts.collect_carry(s, carry);
  const std::size_t carried = carry.keyed.size() + carry.spheres.size() + carry.pieces.size();
  out.push_back({"System: radius, perm, piece offsets (12 B + 4 B per particle)",
                 static_cast<double>(n * (8 + 4 + 4))});
  if (!spheres) out.push_back({"System: piece poses (96 B per piece)", static_cast<double>(pieces * sizeof(Pose))});
  // The list, plus the buffers of threads 1.. (their share, (T - 1) / T of it); only
  // the lean layout holds one (the others stream them, a block of cells at a time).
  const double t = omp_get_max_threads();
  out.push_back({"candidate pairs: list + thread buffers (8 B x (2 - 1/T)), lean layout only",
                 sys.contacts.lean() ? static_cast<double>(cand.size() * sizeof(IndexPair)) * (2.0 - 1.0 / t)
                                     : 0.0});
  out.push_back({"cell grid: cell of each particle + cell starts",
                 static_cast<double>(n * 4 + (grid.cell_count() + 1) * 4)});
  out.push_back({"during a rebuild: carry (KeyedHistory 104 B, SphereCarry 56 B, PieceCarry 72 B) + index",
                 static_cast<double>(bytes(carry.keyed) + bytes(carry.spheres) + bytes(carry.pieces) +
                                     carried * 4 + (n + 2) * 4)});
  return out;
}

// Fraction of consecutive storage indices whose cells are in non-decreasing order in
// the grid's (z, y, x) cell numbering: 1 after a re-sort.
double cell_order_fraction(const System& sys) {
  const ParticleStore& s = sys.store;
  const std::size_t n = s.size();
  if (n < 2) return 1.0;
  CellGrid grid;
  std::vector<std::uint32_t> perm;
  double max_b = 0;
  for (const ParticleType& t : sys.types) max_b = std::max(max_b, t.bounding_radius);
  grid.sort(s.x, 2.0 * max_b + sys.skin(), perm);
  std::size_t in_place = 0;
  for (std::size_t k = 0; k < n; ++k) in_place += perm[k] == k;
  return static_cast<double>(in_place) / static_cast<double>(n);
}

// --- runs -----------------------------------------------------------------------------

struct Row {
  std::string shape;
  std::size_t n = 0;
  int threads = 0;
  int steps = 0;
  double total = 0, integrate = 0, rebuild = 0, forces = 0;  // ns per particle-step
  double rebuilds = 0;              // in the best repetition
  double allocs_per_step = 0;       // in steps without a rebuild
  double allocs_per_rebuild = 0;
  double contacts = 0;              // per particle
  double rss_bytes = 0, peak_bytes = 0;
};

struct Options {
  std::vector<Shape> shapes = {Shape::Sphere, Shape::Cross};
  std::vector<std::size_t> ns = {100000, 1000000};
  std::vector<int> threads;
  int steps = 0, warmup = 0, reps = 3;
  std::string csv;
  bool quick = false;
  bool interleave = false;
};

std::vector<std::string> split(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) out.push_back(item);
  return out;
}

int steps_for(std::size_t n) { return n >= 1000000 ? 20 : n >= 100000 ? 50 : 200; }

[[noreturn]] void usage(const char* msg) {
  std::fprintf(stderr,
               "scaling_bench: %s\nusage: scaling_bench [--shape sphere|cross|both] [--n N,N,...]"
               " [--threads T,T,...] [--steps S] [--warmup W] [--reps R] [--csv FILE] [--quick]"
               " [--interleave]\n",
               msg);
  std::exit(2);
}

Options parse(int argc, char** argv) {
  Options o;
  for (int t = 1; t <= omp_get_num_procs(); t = t < 4 ? t + 1 : t * 2) o.threads.push_back(t);
  if (o.threads.back() != omp_get_num_procs()) o.threads.push_back(omp_get_num_procs());
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) usage((a + " needs a value").c_str());
      return argv[++i];
    };
    if (a == "--shape") {
      const std::string v = value();
      if (v == "sphere") o.shapes = {Shape::Sphere};
      else if (v == "cross") o.shapes = {Shape::Cross};
      else if (v == "both") o.shapes = {Shape::Sphere, Shape::Cross};
      else usage(("--shape " + v + ": expected sphere, cross or both").c_str());
    } else if (a == "--n") {
      o.ns.clear();
      for (const std::string& v : split(value())) o.ns.push_back(std::stoull(v));
    } else if (a == "--threads") {
      o.threads.clear();
      for (const std::string& v : split(value())) o.threads.push_back(std::stoi(v));
    } else if (a == "--steps") {
      o.steps = std::stoi(value());
    } else if (a == "--warmup") {
      o.warmup = std::stoi(value());
    } else if (a == "--reps") {
      o.reps = std::stoi(value());
    } else if (a == "--csv") {
      o.csv = value();
    } else if (a == "--interleave") {
      o.interleave = true;
    } else if (a == "--quick") {  // the CI version: 10^4 barely relaxed, a few steps
      o.ns = {10000};
      o.steps = 5;
      o.warmup = 2;
      o.reps = 1;
      o.quick = true;
    } else {
      usage(("unknown argument " + a).c_str());
    }
  }
  for (int t : o.threads)
    if (t < 1) usage("thread counts must be >= 1");
  if (o.reps < 1) usage("--reps must be >= 1");
  return o;
}

void print_header() {
  std::printf("%-6s %8s %3s %5s | %9s %9s %9s %9s %9s | %7s %5s | %6s %9s %9s | %8s %8s\n",
              "shape", "N", "thr", "steps", "step", "integr.", "rebuild", "forces", "other",
              "speedup", "eff.", "rebld", "alloc/st", "alloc/rb", "RSS B/p", "peak B/p");
  std::printf("%-6s %8s %3s %5s | %9s %9s %9s %9s %9s | %7s %5s | %6s %9s %9s | %8s %8s\n", "", "",
              "", "", "ns/p-st", "ns/p-st", "ns/p-st", "ns/p-st", "ns/p-st", "", "", "", "", "",
              "", "");
}

// The sizes of a shape under the same load: every repetition steps each in turn.
void run_interleaved(const Options& opt) {
  for (Shape shape : opt.shapes) {
    std::vector<std::unique_ptr<bench::Packing>> pks;
    for (std::size_t n : opt.ns) {
      pks.push_back(opt.quick ? bench::make_quick_packing(shape, n) : bench::make_packing(shape, n));
      bench::report(*pks.back());
    }
    std::printf("%-6s %8s %3s %5s | %12s %12s %12s %12s | %8s\n", "shape", "N", "thr", "steps",
                "step ns/p-st", "integrate", "rebuild", "forces", "vs first N");
    for (int threads : opt.threads) {
      omp_set_num_threads(threads);
      std::vector<Row> best(pks.size());
      for (Row& b : best) b.total = 1e300;
      for (auto& pk : pks)
        for (int k = 0; k < std::max(2, opt.warmup); ++k) pk->sys.step();
      for (int r = 0; r < opt.reps; ++r)
        for (std::size_t p = 0; p < pks.size(); ++p) {
          System& sys = pks[p]->sys;
          const std::size_t n = sys.store.size();
          const int steps = opt.steps > 0 ? opt.steps : steps_for(n);
          const StageTimes st0 = sys.stage_times;
          const double t0 = omp_get_wtime();
          for (int k = 0; k < steps; ++k) sys.step();
          const double per = 1e9 / (static_cast<double>(n) * steps);
          const double total = (omp_get_wtime() - t0) * per;
          if (total < best[p].total) {
            best[p].total = total;
            best[p].steps = steps;
            best[p].integrate = (sys.stage_times.integrate - st0.integrate) * per;
            best[p].rebuild = (sys.stage_times.rebuild - st0.rebuild) * per;
            best[p].forces = (sys.stage_times.forces - st0.forces) * per;
          }
        }
      for (std::size_t p = 0; p < pks.size(); ++p)
        std::printf("%-6s %8zu %3d %5d | %12.1f %12.1f %12.1f %12.1f | %8.3f\n",
                    bench::shape_name(shape), pks[p]->sys.store.size(), threads, best[p].steps,
                    best[p].total, best[p].integrate, best[p].rebuild, best[p].forces,
                    best[p].total / best[0].total);
      std::fflush(stdout);
    }
  }
}

}  // namespace

int main(int argc, char** argv) {
  const Options opt = parse(argc, argv);
  if (opt.interleave) {
    run_interleaved(opt);
    return 0;
  }
  std::vector<Row> rows;
  std::FILE* csv = nullptr;
  if (!opt.csv.empty()) {
    csv = std::fopen(opt.csv.c_str(), "w");
    if (!csv) {
      std::fprintf(stderr, "scaling_bench: cannot write %s\n", opt.csv.c_str());
      return 1;
    }
    std::fprintf(csv,
                 "shape,n,threads,steps,ns_step,ns_integrate,ns_rebuild,ns_forces,ns_other,"
                 "rebuilds,allocs_per_step,allocs_per_rebuild,contacts_per_particle,"
                 "rss_bytes_per_particle,peak_bytes_per_particle\n");
  }
  const bool hwm = reset_peak_rss();
  print_header();
  for (Shape shape : opt.shapes) {
    for (std::size_t n : opt.ns) {
      std::unique_ptr<bench::Packing> pk =
          opt.quick ? bench::make_quick_packing(shape, n) : bench::make_packing(shape, n);
      bench::report(*pk);
      System& sys = pk->sys;
      reset_peak_rss();
      const double rss_ready = static_cast<double>(current_rss());
      // One neighbour-list rebuild inside the measured window, so that the peak
      // includes a rebuild's transient arrays (carried history, candidates) even when
      // the timed steps trigger none (a settled packing rebuilds rarely).
      sys.prepare({}, /*forces_valid=*/true);
      const double rss_rebuilt = static_cast<double>(current_rss()), peak_rebuilt = static_cast<double>(peak_rss());
      const int steps = opt.steps > 0 ? opt.steps : steps_for(n);
      const int warmup = opt.warmup > 0 ? opt.warmup : std::max(2, steps / 5);
      omp_set_num_threads(opt.threads.front());
      for (int k = 0; k < warmup; ++k) sys.step();
      // How the narrow phase resolves the piece pairs of the timed steps.
      const NarrowStats ns0 = sys.narrow_stats;
      const std::uint64_t steps0 = sys.step_count;
      double listed = 0.0;  // piece pairs in the list, summed over the timed steps
      double base_total = 0;
      for (int threads : opt.threads) {
        omp_set_num_threads(threads);
        Row best;
        best.total = 1e300;
        std::uint64_t allocs_plain = 0, steps_plain = 0, allocs_rb = 0, rebuilds = 0;
        for (int r = 0; r < opt.reps; ++r) {
          const StageTimes st0 = sys.stage_times;
          const std::uint64_t rb0 = sys.rebuild_count;
          const double t0 = omp_get_wtime();
          for (int k = 0; k < steps; ++k) {
            const std::uint64_t a0 = g_allocs.load(), b0 = sys.rebuild_count;
            sys.step();
            listed += static_cast<double>(sys.contacts.pairs.size());
            const std::uint64_t da = g_allocs.load() - a0;
            if (sys.rebuild_count != b0) {
              allocs_rb += da;
              ++rebuilds;
            } else {
              allocs_plain += da;
              ++steps_plain;
            }
          }
          const double wall = omp_get_wtime() - t0;
          const double per = 1e9 / (static_cast<double>(n) * steps);
          if (wall * per < best.total) {
            best.total = wall * per;
            best.integrate = (sys.stage_times.integrate - st0.integrate) * per;
            best.rebuild = (sys.stage_times.rebuild - st0.rebuild) * per;
            best.forces = (sys.stage_times.forces - st0.forces) * per;
            best.rebuilds = static_cast<double>(sys.rebuild_count - rb0);
          }
        }
        const Diagnostics d = sys.diagnostics();
        best.shape = bench::shape_name(shape);
        best.n = n;
        best.threads = threads;
        best.steps = steps;
        best.allocs_per_step = steps_plain ? static_cast<double>(allocs_plain) / steps_plain : 0;
        best.allocs_per_rebuild = rebuilds ? static_cast<double>(allocs_rb) / rebuilds : 0;
        best.contacts = (2.0 * d.contacts + d.wall_contacts) / static_cast<double>(n);
        best.rss_bytes = static_cast<double>(current_rss()) / n;
        best.peak_bytes = hwm ? static_cast<double>(peak_rss()) / n : 0.0;
        if (threads == opt.threads.front()) base_total = best.total * threads / opt.threads.front();
        const double speedup = base_total / best.total;
        const double other = best.total - best.integrate - best.rebuild - best.forces;
        std::printf("%-6s %8zu %3d %5d | %9.1f %9.1f %9.1f %9.1f %9.1f | %7.2f %4.0f%% | %6.0f %9.2f %9.0f | %8.0f %8.0f\n",
                    best.shape.c_str(), n, threads, steps, best.total, best.integrate, best.rebuild,
                    best.forces, other, speedup,
                    100.0 * speedup * opt.threads.front() / threads, best.rebuilds,
                    best.allocs_per_step, best.allocs_per_rebuild, best.rss_bytes, best.peak_bytes);
        std::fflush(stdout);
        if (csv)
          std::fprintf(csv, "%s,%zu,%d,%d,%.3f,%.3f,%.3f,%.3f,%.3f,%.0f,%.3f,%.1f,%.4f,%.1f,%.1f\n",
                       best.shape.c_str(), n, threads, steps, best.total, best.integrate,
                       best.rebuild, best.forces, other, best.rebuilds, best.allocs_per_step,
                       best.allocs_per_rebuild, best.contacts, best.rss_bytes, best.peak_bytes);
        rows.push_back(best);
      }
      {
        const NarrowStats& a = sys.narrow_stats;
        const double sc = static_cast<double>(a.sat_cached - ns0.sat_cached);
        const double sf = static_cast<double>(a.sat_full - ns0.sat_full);
        const double gw = static_cast<double>(a.gjk_warm - ns0.gjk_warm);
        const double gc = static_cast<double>(a.gjk_cold - ns0.gjk_cold);
        const double gj = static_cast<double>(a.gjk - ns0.gjk);
        const double fc = static_cast<double>(a.face - ns0.face);
        const double fb = static_cast<double>(a.fallback - ns0.fallback);
        const double bs = std::max(0.0, listed - sc - sf - gj - fc);  // culled by the bounding spheres
        const double per = 1.0 / std::max(1.0, static_cast<double>(n) * (sys.step_count - steps0));
        if (listed > 0 && gj + fc + sc + sf > 0)
          std::printf("# %s N=%zu narrow phase per particle-step: %.2f piece pairs in the list: "
                      "%.1f %% bounding spheres, %.1f %% cached axis, %.1f %% full SAT, %.1f %% face test, %.1f %% warm "
                      "GJK, %.2f %% cold GJK (or not cacheable), %.4f %% libccd fallback\n",
                      bench::shape_name(shape), n, listed * per, 100 * bs / listed, 100 * sc / listed,
                      100 * sf / listed, 100 * fc / listed, 100 * gw / listed, 100 * gc / listed, 100 * fb / listed);
      }
      // After the timed runs: what the memory is made of, and the store's order.
      const double peak = hwm ? static_cast<double>(peak_rss()) : 0.0;
      const double order = cell_order_fraction(sys);
      std::printf("# %s N=%zu: %.2f contacts per particle, skin %.3g m, %llu rebuilds in all, "
                  "%.1f %% of the store in cell order; peak RSS while stepping %.0f B per "
                  "particle (%.1f MiB); resident when the packing was ready %.0f B, after the "
                  "forced rebuild %.0f B (peak until then %.0f B)\n",
                  bench::shape_name(shape), n, rows.back().contacts, sys.skin(),
                  static_cast<unsigned long long>(sys.rebuild_count), 100.0 * order,
                  peak / n, peak / 1048576.0, rss_ready / n, rss_rebuilt / n, peak_rebuilt / n);
      double sum = 0;
      for (const MemoryLine& m : memory_breakdown(sys)) {
        std::printf("#   %-72s %8.1f B per particle\n", m.what.c_str(), m.bytes / n);
        sum += m.bytes;
      }
      std::printf("#   %-72s %8.1f B per particle\n", "sum of the arrays above", sum / n);
      std::fflush(stdout);
    }
  }
  if (csv) std::fclose(csv);
  return 0;
}

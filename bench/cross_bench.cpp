// The whole step of the paper's crosses (Table I), 1 and 2 threads, with the
// narrow-phase levels counted:
//  - BM_CrossStep: a column, the flat lattice of fill_lattice after 0.1 s of fall and
//    impact (loose: ~3 contacts per cross);
//  - BM_DenseCrossStep: the dense settled 10^4 crosses every benchmark shares
//    (bench_packings.hpp: ~10 contacts per cross; set TANGLE_BENCH_CACHE to load it
//    instead of building it, which takes minutes), issue 3's benchmark;
//  - BM_DenseCrossStepPoint: the same with the paper's point contacts (no patch);
//  - BM_DenseFlatPatch: box_box_patch alone (contact_patch.hpp) on every touching box
//    piece pair of that packing, ns per touching pair: the flat contacts' own level.
#include <benchmark/benchmark.h>
#include <omp.h>

#include <map>
#include <memory>

#include "bench_packings.hpp"
#include "contacts/contact_patch.hpp"
#include "contacts/narrow_phase.hpp"
#include "solver/scenes.hpp"

namespace tangle {
namespace {

std::unique_ptr<System> make_column(std::size_t n) {
  auto s = std::make_unique<System>();
  use_paper_crosses(*s);
  const double side = std::sqrt(static_cast<double>(n) / 16.0) * 0.03;  // 16 layers
  add_box_walls(*s, side, side, 1.0);
  std::mt19937_64 rng(1);
  fill_lattice(*s, 0, n, Vec3::Zero(), Vec3(side, side, 0.0), 0.02, 0.0, rng);
  s->prepare();
  while (s->time < 0.1) s->step();
  return s;
}

const System& column(std::size_t n) {
  static std::map<std::size_t, std::unique_ptr<System>> cache;
  auto it = cache.find(n);
  if (it == cache.end()) it = cache.emplace(n, make_column(n)).first;
  return *it->second;
}

const System& dense(std::size_t n) {
  static std::map<std::size_t, std::unique_ptr<bench::Packing>> cache;
  auto it = cache.find(n);
  if (it == cache.end()) it = cache.emplace(n, bench::make_packing(bench::Shape::Cross, n)).first;
  return it->second->sys;
}

void step_and_count(benchmark::State& state, System sys, std::size_t n, int threads);

void BM_CrossStep(benchmark::State& state) {
  const std::size_t n = static_cast<std::size_t>(state.range(0));
  step_and_count(state, column(n), n, static_cast<int>(state.range(1)));
}
BENCHMARK(BM_CrossStep)->Args({3000, 1})->Args({3000, 2})->Iterations(300)->UseRealTime()->Unit(benchmark::kMillisecond);

void BM_DenseCrossStep(benchmark::State& state) {
  const std::size_t n = static_cast<std::size_t>(state.range(0));
  step_and_count(state, dense(n), n, static_cast<int>(state.range(1)));
}
BENCHMARK(BM_DenseCrossStep)->Args({10000, 1})->Args({10000, 2})->Iterations(30)->UseRealTime()->Unit(benchmark::kMillisecond);

// The same packing stepped with the paper's point contacts (ContactModel::Point: no
// overlap patch of touching faces). The packing was settled with patches, so its
// overlaps are those of the patch law; over 30 steps that changes the cost little.
void BM_DenseCrossStepPoint(benchmark::State& state) {
  const std::size_t n = static_cast<std::size_t>(state.range(0));
  System sys = dense(n);
  sys.params.contact_model = ContactModel::Point;
  step_and_count(state, std::move(sys), n, static_cast<int>(state.range(1)));
}
BENCHMARK(BM_DenseCrossStepPoint)->Args({10000, 1})->Args({10000, 2})->Iterations(30)->UseRealTime()->Unit(benchmark::kMillisecond);

// The touching box piece pairs of the dense packing: their pieces' poses and the narrow
// phase's point contact (GJK's or the face test's), which box_box_patch turns into the patch.
struct FlatPair {
  const Piece *pa, *pb;
  Pose xa, xb;
  CrustContact c;
};

const std::vector<FlatPair>& flat_pairs() {
  static const std::vector<FlatPair> out = [] {
    const System& s = dense(10000);
    std::vector<FlatPair> v;
    NarrowStats st;
    for (const PairContact& pc : s.contacts.pairs) {
      const Piece& pa = s.types[s.store.type[pc.a]].pieces[pc.pa];
      const Piece& pb = s.types[s.store.type[pc.b]].pieces[pc.pb];
      if (pa.kind != PieceKind::Box || pb.kind != PieceKind::Box) continue;
      const Pose xa = piece_pose(s.store.x[pc.a], s.store.q[pc.a].toRotationMatrix(), pa);
      const Pose xb = piece_pose(s.store.x[pc.b], s.store.q[pc.b].toRotationMatrix(), pb);
      std::int8_t axis = -1;
      std::uint32_t simplex = 0;
      const CrustContact c = piece_contact(pa, xa, pb, xb, axis, simplex, st, false);
      if (c.status == ContactStatus::Contact) v.push_back(FlatPair{&pa, &pb, xa, xb, c});
    }
    return v;
  }();
  return out;
}

void BM_DenseFlatPatch(benchmark::State& state) {
  const auto& ps = flat_pairs();
  std::size_t bed = 0;
  for (auto _ : state) {
    for (const FlatPair& p : ps) {
      CrustContact c = p.c;
      box_box_patch(p.pa->shape.core_half_extents, p.xa, p.pa->shape.crust,
                    p.pb->shape.core_half_extents, p.xb, p.pb->shape.crust, c,
                    p.pa->has_face_split ? p.pa->face_split.data() : nullptr,
                    p.pb->has_face_split ? p.pb->face_split.data() : nullptr);
      bed += c.w_bed == 1.0;
      benchmark::DoNotOptimize(c);
    }
  }
  const double calls = static_cast<double>(ps.size()) * static_cast<double>(state.iterations());
  state.counters["ns_per_pair"] =
      benchmark::Counter(calls / 1e9, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  state.counters["pairs"] = static_cast<double>(ps.size());
  state.counters["bed_fraction"] = static_cast<double>(bed) / calls;
}
BENCHMARK(BM_DenseFlatPatch)->UseRealTime()->Unit(benchmark::kMillisecond);

void step_and_count(benchmark::State& state, System sys, std::size_t n, int threads) {
  omp_set_num_threads(threads);
  sys.narrow_stats = {};
  for (auto _ : state) sys.step();
  const double ps = static_cast<double>(n) * static_cast<double>(state.iterations());
  // A rate of ps / 1e9 per second, inverted: nanoseconds per particle-step.
  state.counters["ns_per_particle_step"] =
      benchmark::Counter(ps / 1e9, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  const Diagnostics d = sys.diagnostics();
  state.counters["contacts_per_cross"] = (2.0 * d.contacts + d.wall_contacts) / n;
  state.counters["piece_pairs_per_cross"] = static_cast<double>(sys.contacts.pairs.size()) / n;
  state.counters["sat_cached"] = sys.narrow_stats.sat_cached / ps;
  state.counters["sat_full"] = sys.narrow_stats.sat_full / ps;
  state.counters["face"] = sys.narrow_stats.face / ps;
  state.counters["gjk_warm"] = sys.narrow_stats.gjk_warm / ps;
  state.counters["gjk_cold"] = sys.narrow_stats.gjk_cold / ps;
  state.counters["fallback"] = sys.narrow_stats.fallback / ps;
  state.counters["bed"] = sys.narrow_stats.bed / ps;
  state.counters["mean_speed"] = d.mean_speed;
}

}  // namespace
}  // namespace tangle

BENCHMARK_MAIN();

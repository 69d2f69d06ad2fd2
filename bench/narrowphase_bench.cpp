// Narrow-phase kernels on random pairs of the paper's spacer arms (27 x 2 x 3 mm boxes,
// crust 0.25 mm), one pair per benchmark iteration [ns/pair]:
//   BM_GjkCold          gjk_distance on the cores, cold
//   BM_GjkWarmSimplex   the same warm-started from the previous step's simplex
//   BM_BoxSat15         15-axis SAT on the sharp boxes (box_sat, margin 0)
//   BM_BoxSatCached     re-test of the previous step's separating axis
//   BM_FaceTest         box_face_distance (closed-form face / edge witness) on the pairs
//                       in crust contact, no hint; BM_FaceTestHinted with the axis that
//                       answered the previous step (the narrow phase's case)
//   BM_CcdMpr           libccd ccdMPRPenetration on the sharp boxes
//   BM_CcdGjkIntersect  libccd ccdGJKIntersect on the sharp boxes
//   BM_CcdFallback      ccd_crust_contact (EPA + polishing) on pairs whose cores intersect
// Pairs: centre distance uniform in [0, 2 x bounding radius] (the broad phase's
// candidates), random orientations, one in twenty with parallel faces; the previous
// step is the same pair moved by 1e-5 m and rotated by 1e-3 rad (1 m/s and 100 rad/s
// at dt = 1e-5 s). Counters: "contact" is the fraction of pairs in crust contact,
// "still_separated" the fraction the cached axis still separates.
#include <benchmark/benchmark.h>

#include <random>
#include <vector>

#include "kernels/box_distance.hpp"
#include "kernels/box_sat.hpp"
#include "kernels/ccd_fallback.hpp"
#include "kernels/convex_shapes.hpp"
#include "kernels/gjk.hpp"

namespace {

using namespace tangle;

struct Pair {
  Pose pa, pb;         // this step
  GjkSimplex simplex;  // from the previous step
  int sat_axis;        // previous step's separating axis, -1 if none
  int face_axis;       // previous step's answering axis of box_face_distance, -1 if none
};

const ConvexPiece& spacer() {
  static const ConvexPiece box = make_box(Vec3(13.5e-3, 1.0e-3, 1.5e-3), 0.25e-3);
  return box;
}

Mat3 random_rotation(std::mt19937_64& rng) {
  std::normal_distribution<double> n;
  return Quat(n(rng), n(rng), n(rng), n(rng)).normalized().toRotationMatrix();
}

Vec3 random_unit(std::mt19937_64& rng) {
  std::normal_distribution<double> n;
  return Vec3(n(rng), n(rng), n(rng)).normalized();
}

// 4096 pairs (a power of two for the index mask), fixed seed. deep = true keeps only
// pairs whose cores intersect.
std::vector<Pair> make_pairs(bool deep) {
  std::mt19937_64 rng(12345);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const ConvexPiece& box = spacer();
  const Vec3 half = sharp_half_extents(box);
  const double range = 2.0 * bounding_radius(box);
  std::vector<Pair> pairs;
  while (pairs.size() < 4096) {
    Pose prev_a{Vec3(unit(rng), unit(rng), unit(rng)), random_rotation(rng)};
    Pose prev_b;
    if (rng() % 20 == 0) {
      const Mat3 swap_xy = (Mat3() << 0, 1, 0, -1, 0, 0, 0, 0, 1).finished();
      prev_b.rotation = prev_a.rotation * swap_xy;
    } else {
      prev_b.rotation = random_rotation(rng);
    }
    prev_b.position = prev_a.position + range * unit(rng) * random_unit(rng);
    Pair p;
    p.pa = prev_a;
    p.pb = prev_b;
    p.pb.position += 1e-5 * random_unit(rng);
    p.pb.rotation = Eigen::AngleAxisd(1e-3, random_unit(rng)).toRotationMatrix() * prev_b.rotation;
    const GjkResult g = gjk_distance(box, prev_a, box, prev_b);
    p.simplex = g.simplex;
    const BoxSatResult s = box_sat(half, prev_a, half, prev_b, 0.0);
    p.sat_axis = s.separated ? s.axis : -1;
    GjkResult f;
    p.face_axis = -1;
    box_face_distance(box.core_half_extents, prev_a, box.core_half_extents, prev_b, f, p.face_axis);
    if (deep && !gjk_distance(box, p.pa, box, p.pb).intersecting) continue;
    pairs.push_back(p);
  }
  return pairs;
}

const std::vector<Pair>& pairs() {
  static const std::vector<Pair> p = make_pairs(false);
  return p;
}

constexpr std::size_t kMask = 4095;

void BM_GjkCold(benchmark::State& state) {
  const auto& ps = pairs();
  const ConvexPiece& box = spacer();
  std::size_t i = 0;
  long contacts = 0;
  for (auto _ : state) {
    const Pair& p = ps[i++ & kMask];
    const GjkResult g = gjk_distance(box, p.pa, box, p.pb);
    contacts += g.intersecting || g.distance < 2.0 * box.crust;
    benchmark::DoNotOptimize(g);
  }
  state.counters["contact"] = double(contacts) / double(state.iterations());
}
BENCHMARK(BM_GjkCold);

void BM_GjkWarmSimplex(benchmark::State& state) {
  const auto& ps = pairs();
  const ConvexPiece& box = spacer();
  std::size_t i = 0;
  for (auto _ : state) {
    const Pair& p = ps[i++ & kMask];
    benchmark::DoNotOptimize(gjk_distance(box, p.pa, box, p.pb, p.simplex));
  }
}
BENCHMARK(BM_GjkWarmSimplex);

void BM_BoxSat15(benchmark::State& state) {
  const auto& ps = pairs();
  const Vec3 half = sharp_half_extents(spacer());
  std::size_t i = 0;
  long separated = 0;
  for (auto _ : state) {
    const Pair& p = ps[i++ & kMask];
    const BoxSatResult s = box_sat(half, p.pa, half, p.pb, 0.0);
    separated += s.separated;
    benchmark::DoNotOptimize(s);
  }
  state.counters["separated"] = double(separated) / double(state.iterations());
}
BENCHMARK(BM_BoxSat15);

void BM_BoxSatCached(benchmark::State& state) {
  // Only pairs that had a separating axis last step: the others go straight to GJK.
  std::vector<Pair> cached;
  for (const Pair& p : pairs())
    if (p.sat_axis >= 0) cached.push_back(p);
  const Vec3 half = sharp_half_extents(spacer());
  std::size_t i = 0;
  long still = 0;
  for (auto _ : state) {
    const Pair& p = cached[i++ % cached.size()];
    const bool sep = box_separated_on_axis(half, p.pa, half, p.pb, p.sat_axis, 0.0);
    still += sep;
    benchmark::DoNotOptimize(sep);
  }
  state.counters["still_separated"] = double(still) / double(state.iterations());
}
BENCHMARK(BM_BoxSatCached);

// The pairs in crust contact whose cores do not intersect: where the face test runs.
const std::vector<Pair>& touching_pairs() {
  static const std::vector<Pair> t = [] {
    std::vector<Pair> out;
    const ConvexPiece& box = spacer();
    for (const Pair& p : pairs()) {
      const GjkResult g = gjk_distance(box, p.pa, box, p.pb);
      if (!g.intersecting && g.distance < 2.0 * box.crust) out.push_back(p);
    }
    return out;
  }();
  return t;
}

void face_test(benchmark::State& state, bool hinted) {
  const auto& ps = touching_pairs();
  const Vec3 h = spacer().core_half_extents;
  std::size_t i = 0;
  long answered = 0;
  for (auto _ : state) {
    const Pair& p = ps[i++ % ps.size()];
    GjkResult g;
    int axis = hinted ? p.face_axis : -1;
    answered += box_face_distance(h, p.pa, h, p.pb, g, axis);
    benchmark::DoNotOptimize(g);
  }
  state.counters["answered"] = double(answered) / double(state.iterations());
  state.counters["pairs"] = double(ps.size());
}
void BM_FaceTest(benchmark::State& state) { face_test(state, false); }
BENCHMARK(BM_FaceTest);
void BM_FaceTestHinted(benchmark::State& state) { face_test(state, true); }
BENCHMARK(BM_FaceTestHinted);

const ConvexPiece& sharp_spacer() {
  static const ConvexPiece box = make_box(Vec3(13.5e-3, 1.0e-3, 1.5e-3), 0.0);
  return box;
}

void BM_CcdMpr(benchmark::State& state) {
  const auto& ps = pairs();
  const ConvexPiece& box = sharp_spacer();
  std::size_t i = 0;
  for (auto _ : state) {
    const Pair& p = ps[i++ & kMask];
    benchmark::DoNotOptimize(ccd_mpr_penetration(box, p.pa, box, p.pb, false));
  }
}
BENCHMARK(BM_CcdMpr);

void BM_CcdGjkIntersect(benchmark::State& state) {
  const auto& ps = pairs();
  const ConvexPiece& box = sharp_spacer();
  std::size_t i = 0;
  for (auto _ : state) {
    const Pair& p = ps[i++ & kMask];
    benchmark::DoNotOptimize(ccd_gjk_intersect(box, p.pa, box, p.pb, false));
  }
}
BENCHMARK(BM_CcdGjkIntersect);

void BM_CcdFallback(benchmark::State& state) {
  static const std::vector<Pair> deep = make_pairs(true);
  const ConvexPiece& box = spacer();
  std::size_t i = 0;
  for (auto _ : state) {
    const Pair& p = deep[i++ & kMask];
    benchmark::DoNotOptimize(ccd_crust_contact(box, p.pa, box, p.pb));
  }
}
BENCHMARK(BM_CcdFallback);

}  // namespace

BENCHMARK_MAIN();

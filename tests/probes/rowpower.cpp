// rowpower CHECKPOINT STEPS: stepped on from a checkpoint (1 thread), the net work each
// contact row does on its two bodies (sum over the steps of F . v dt and the torques' T . w dt,
// after each step), the rows of largest net work first: where energy comes in.
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <omp.h>
#include <tuple>
#include "io/checkpoint.hpp"
#include "solver/dam_break.hpp"
#include "solver/system.hpp"
#include "probe_util.hpp"
using namespace tangle;
int main(int argc, char** argv) {
  if (argc < 3) return std::fprintf(stderr, "usage: rowpower CHECKPOINT STEPS\n"), 2;
  System sys = probe::load(argv[1]);
  const int steps = atoi(argv[2]);
  // key: (id a, id b, piece a, piece b) or (id, wall + 1000000, piece, 0)
  std::map<std::tuple<unsigned, unsigned, unsigned, unsigned>, std::pair<double, double>> work;  // net, gross
  const double dt = sys.params.dt;
  for (int s = 0; s < steps; ++s) {
    sys.step();
    const ContactSet& cs = sys.contacts;
    const auto& st = sys.store;
    for (std::size_t k = 0; k < cs.pairs.size(); ++k) {
      if (!cs.pair_active[k] || cs.pair_slot[k] == ContactSet::kZeroSlot) continue;
      const PairContact& pc = cs.pairs[k];
      const ContactOutput& o = cs.pair_out[cs.pair_slot[k]];
      const double p = (o.f.dot(st.v[pc.a]) + o.ta.dot(st.w[pc.a]) - o.f.dot(st.v[pc.b]) + o.tb.dot(st.w[pc.b])) * dt;
      auto& w = work[{st.id[pc.a], st.id[pc.b], pc.pa, pc.pb}];
      w.first += p;
      w.second += std::abs(p);
    }
    for (std::size_t i = 0; i < st.size(); ++i)
      for (std::uint32_t r = cs.wall_start[i]; r < cs.wall_start[i + 1]; ++r) {
        if (!cs.wall_active[r]) continue;
        const ContactOutput& o = cs.wall_out[r];
        const double p = (o.f.dot(st.v[i]) + o.ta.dot(st.w[i])) * dt;
        auto& w = work[{st.id[i], 1000000u + cs.walls[r].wall, cs.walls[r].piece, 0u}];
        w.first += p;
        w.second += std::abs(p);
      }
  }
  std::vector<std::pair<double, std::tuple<unsigned, unsigned, unsigned, unsigned>>> v;
  double total = 0;
  for (auto& [key, w] : work) {
    v.push_back({w.first, key});
    total += w.first;
  }
  std::sort(v.begin(), v.end(), [](auto& a, auto& b) { return a.first > b.first; });
  std::printf("from %.4f s, %d steps: total net work of the contacts %.3e J\n", sys.time, steps, total);
  for (std::size_t j = 0; j < v.size() && j < 12; ++j) {
    auto [a, b, pa, pb] = v[j].second;
    std::printf("  %+.3e J (gross %.3e) ids %u-%u pieces %u-%u\n", v[j].first, work[v[j].second].second, a, b, pa, pb);
  }
  for (std::size_t j = v.size() >= 4 ? v.size() - 4 : 0; j < v.size(); ++j) {
    auto [a, b, pa, pb] = v[j].second;
    std::printf("  %+.3e J (gross %.3e) ids %u-%u pieces %u-%u (most dissipative)\n", v[j].first, work[v[j].second].second, a, b, pa, pb);
  }
}

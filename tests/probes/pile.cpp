// The PileOfSixBars case for rng seeds: rest and contacts at 2.1 s.
#include <cstdio>
#include <cstdlib>
#include <random>
#include <omp.h>
#include "solver/scenes.hpp"
#include "support/floor.hpp"
using namespace tangle;
int main(int argc, char** argv) {
  omp_set_num_threads(1);
  const bool bars = argc > 2 ? atoi(argv[2]) : 1;
  for (int seed : {atoi(argv[1])}) {
    System sys;
    use_paper_crosses(sys);
    if (bars) sys.types[0] = make_composite_type("arm", {sys.types[0].pieces[0]}, 770.0);
    test::floor_only(sys);
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    for (int i = 0; i < 6; ++i) {
      const Quat q(Eigen::AngleAxisd(3.14159 * u(rng), Vec3::UnitZ()));
      sys.store.add(0, Vec3(0.02 + 1e-3 * u(rng), 0.02 + 1e-3 * u(rng), 0.0015 + i * 0.0032 + 1e-4), q);
    }
    sys.prepare();
    double mean = 0, mx = 0;
    Diagnostics d;
    const double tend = argc > 3 ? atof(argv[3]) : 2.1;
    while (sys.time < tend - 0.1) sys.step();
    for (double t = tend - 0.09; t < tend + 1e-9; t += 0.01) {
      while (sys.time < t) sys.step();
      d = sys.diagnostics();
      mean = std::max(mean, d.mean_speed);
      mx = std::max(mx, d.max_speed);
    }
    std::printf("seed %d: mean %.2e max %.2e contacts %zu wall %zu\n", seed, mean, mx, (size_t)d.contacts, (size_t)d.wall_contacts);
  }
}

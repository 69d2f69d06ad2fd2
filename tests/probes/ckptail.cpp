// ckptail CHECKPOINT T_END: stepped on from a checkpoint (1 thread), the mean and fastest
// speeds every 0.1 s and the fastest body's id.
#include <cstdio>
#include <cstdlib>
#include <omp.h>
#include "io/checkpoint.hpp"
#include "solver/dam_break.hpp"
#include "solver/system.hpp"
using namespace tangle;
int main(int argc, char** argv) {
  omp_set_num_threads(1);
  System sys;
  RunState run;
  load_checkpoint_system(argv[1], sys, run);
  const double t_stop = atof(argv[2]);
  std::printf("from %.3f s\n", sys.time);
  while (sys.time < t_stop) {
    double wm = 0, wx = 0;
    std::size_t imax = 0;
    const double te = sys.time + 0.1;
    while (sys.time < te) {
      for (int k = 0; k < 400; ++k) sys.step();
      const Diagnostics d = sys.diagnostics();
      wm = std::max(wm, d.mean_speed);
      if (d.max_speed > wx) {
        wx = d.max_speed;
        for (std::size_t i = 0; i < sys.store.size(); ++i)
          if (sys.store.v[i].norm() == d.max_speed) imax = sys.store.id[i];
      }
    }
    std::printf("t %.2f mean %.3e max %.3e (id %zu) beds %llu face %llu\n", sys.time, wm, wx, imax,
                (unsigned long long)sys.narrow_stats.bed, (unsigned long long)sys.narrow_stats.face);
    std::fflush(stdout);
  }
}

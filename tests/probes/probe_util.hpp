// What the probes share: a system loaded from a checkpoint (1 thread), and the speed tail
// (stepped on to t_stop, the largest mean and fastest speeds of every 0.1 s and the fastest
// body's id).
#pragma once
#include <algorithm>
#include <cstdio>
#include <omp.h>
#include <string>

#include "solver/dam_break.hpp"
#include "solver/system.hpp"

namespace tangle::probe {

inline System load(const std::string& checkpoint) {
  omp_set_num_threads(1);
  System sys;
  RunState run;
  load_checkpoint_system(checkpoint, sys, run);
  return sys;
}

inline void speed_tail(System& sys, double t_stop) {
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
    std::printf("t %.2f mean %.3e max %.3e (id %zu) persistent beds %llu face tests %llu\n", sys.time, wm,
                wx, imax, static_cast<unsigned long long>(sys.narrow_stats.bed),
                static_cast<unsigned long long>(sys.narrow_stats.face));
    std::fflush(stdout);
  }
}

}  // namespace tangle::probe

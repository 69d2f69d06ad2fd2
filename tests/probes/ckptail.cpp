// ckptail CHECKPOINT T_END: stepped on from a checkpoint (1 thread), the mean and fastest
// speeds every 0.1 s and the fastest body's id (probe_util.hpp, speed_tail).
#include <cstdlib>

#include "probe_util.hpp"
using namespace tangle;
int main(int argc, char** argv) {
  if (argc < 3) return std::fprintf(stderr, "usage: ckptail CHECKPOINT T_END\n"), 2;
  System sys = probe::load(argv[1]);
  std::printf("from %.3f s\n", sys.time);
  probe::speed_tail(sys, atof(argv[2]));
}

// relpose CHECKPOINT IDA IDB: body IDB's pose in body IDA's frame (position, quaternion w x y
// z), full precision: for a test or `pairloop` that puts the two at that relative pose.
#include <cstdio>
#include <cstdlib>
#include "probe_util.hpp"
using namespace tangle;
int main(int argc, char** argv) {
  if (argc < 4) return std::fprintf(stderr, "usage: relpose CHECKPOINT IDA IDB\n"), 2;
  System sys = probe::load(argv[1]);
  const std::size_t a = sys.store.index_of_id[atoi(argv[2])], b = sys.store.index_of_id[atoi(argv[3])];
  const Quat qa = sys.store.q[a], qb = sys.store.q[b];
  const Quat qr = qa.conjugate() * qb;
  const Vec3 xr = qa.conjugate() * (sys.store.x[b] - sys.store.x[a]);
  std::printf("x %.17g %.17g %.17g\nq w %.17g x %.17g y %.17g z %.17g\n", xr.x(), xr.y(), xr.z(), qr.w(), qr.x(), qr.y(), qr.z());
}

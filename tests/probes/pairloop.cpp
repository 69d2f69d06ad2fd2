// pairloop X Y Z QW QX QY QZ DIR1 DIR2 A1 A2 N [PRINT]: the elastic work of a cross (the
// probe) on a cross (the base, at the origin, flat) around a loop of poses: (X Y Z, Q) (relpose
// prints them from a checkpoint) plus A1 cos s along generalised direction DIR1 and A2 sin s
// along DIR2 (0-2: translation along the base's axes, 3-5: rotation about them), by the
// midpoint rule in N steps, each a fresh force evaluation (no friction history): net, gross
// and their ratio. PRINT: every sample's force and torque. BASE=arm0|arm1, PROBE=arm0|arm1:
// that arm alone as a box in place of the whole cross.
#include <cstdio>
#include <cstdlib>
#include "solver/scenes.hpp"
#include "support/probe_system.hpp"
using namespace tangle;
int main(int argc, char** argv) {
  const ParticleType cross = make_cross_type("cross", 0.027, 0.002, 0.003, 770.0);
  const ParticleType arm0 = make_composite_type("arm0", {cross.pieces[0]}, 770.0);
  const ParticleType arm1 = make_composite_type("arm1", {cross.pieces[1]}, 770.0);
  auto pick = [&](const char* e) { const char* v = std::getenv(e); return !v ? cross : std::string(v) == "arm0" ? arm0 : arm1; };
  const ParticleType base = pick("BASE"), probe = pick("PROBE");
  if (argc < 13) return std::fprintf(stderr, "usage: pairloop X Y Z QW QX QY QZ DIR1 DIR2 A1 A2 N [PRINT]\n"), 2;
  const Vec3 x0(atof(argv[1]), atof(argv[2]), atof(argv[3]));
  const Quat q0 = Quat(atof(argv[4]), atof(argv[5]), atof(argv[6]), atof(argv[7])).normalized();
  const int d1 = atoi(argv[8]), d2 = atoi(argv[9]);
  const double a1 = atof(argv[10]), a2 = atof(argv[11]);
  const int n = atoi(argv[12]);
  auto gen = [&](double s) {
    Eigen::Matrix<double, 6, 1> g = Eigen::Matrix<double, 6, 1>::Zero();
    g[d1] += a1 * std::cos(s);
    g[d2] += a2 * std::sin(s);
    return g;
  };
  auto pose = [&](const Eigen::Matrix<double, 6, 1>& g, Vec3& x, Quat& q) {
    x = x0 + g.head<3>();
    const Vec3 r = g.tail<3>();
    q = (r.norm() > 0 ? Quat(Eigen::AngleAxisd(r.norm(), r.normalized())) : Quat::Identity()) * q0;
  };
  double net = 0, gross = 0;
  const double ds = 2 * M_PI / n;
  for (int i = 0; i < n; ++i) {
    Vec3 x; Quat q;
    pose(gen((i + 0.5) * ds), x, q);
    const System sys = test::probe_system(base, probe, x, q);
    const std::size_t k = sys.store.index_of_id[1];
    const Eigen::Matrix<double, 6, 1> dg = gen((i + 1) * ds) - gen(i * ds);
    const double dw = sys.store.f[k].dot(dg.head<3>()) + sys.store.t[k].dot(dg.tail<3>());
    net += dw; gross += std::abs(dw);
    if (argc > 13) std::printf("s %.4f fz %.9e tx %.6e ty %.6e contacts %zu\n", (i + 0.5) * ds, sys.store.f[k].z(), sys.store.t[k].x(), sys.store.t[k].y(), sys.contacts.active_pair_count());
  }
  std::printf("dirs %d %d amp %.2e %.2e: net %.3e gross %.3e ratio %.3e\n", d1, d2, a1, a2, net, gross, net / gross);
}

// Loop work of the elastic force on a cross lying on a cross (System force loop).
#include <cstdio>
#include <cstdlib>
#include "support/probe_system.hpp"
using namespace tangle;
int main(int argc, char** argv) {
  const double cross = atof(argv[1]), tilt = atof(argv[2]), tdir = atof(argv[3]);
  const double ex = atof(argv[4]), ey = atof(argv[5]);  // where the probe's arm-0 end sits
  const double sa = atof(argv[6]), sdir = atof(argv[7]);
  const double k0 = atof(argv[8]), ka = atof(argv[9]);
  const int n = argc > 10 ? atoi(argv[10]) : 2000;
  const ParticleType ct = make_cross_type("cross", 0.027, 0.002, 0.003, 770.0);
  const Quat q = Quat(Eigen::AngleAxisd(tilt, Vec3(std::cos(tdir), std::sin(tdir), 0.0))) *
                 Quat(Eigen::AngleAxisd(cross, Vec3::UnitZ()));
  const Mat3 r = q.toRotationMatrix();
  double low = 1e300;
  for (const Piece& p : ct.pieces) {
    const Vec3 h = p.shape.core_half_extents + Vec3::Constant(p.shape.crust);
    for (int k = 0; k < 8; ++k) {
      const Vec3 c = p.position + p.rotation * Vec3(k & 1 ? h.x() : -h.x(), k & 2 ? h.y() : -h.y(), k & 4 ? h.z() : -h.z());
      low = std::min(low, (r * c).z());
    }
  }
  // the probe's arm 0 end: its local +x end at 13.5 mm (body frame may differ: find it)
  const Vec3 end_local = ct.pieces[0].position + ct.pieces[0].rotation * Vec3(ct.pieces[0].shape.core_half_extents.x() + ct.pieces[0].shape.crust, 0, 0);
  const Vec3 end_w = r * end_local;
  auto pose = [&](double ph) {
    const double s = sa * std::cos(ph), sink = k0 + ka * std::sin(ph);
    return Vec3(ex - end_w.x() + s * std::cos(sdir), ey - end_w.y() + s * std::sin(sdir), 0.0015 - low - sink);
  };
  double net = 0, gross = 0;
  const double ds = 2 * M_PI / n;
  int nc = 0;
  for (int i = 0; i < n; ++i) {
    const Vec3 x0 = pose(i * ds), x1 = pose((i + 1) * ds), xm = pose((i + 0.5) * ds);
    const System sys = test::probe_system(ct, ct, xm, q);
    const std::size_t j = sys.store.index_of_id[1];
    const Vec3 f = sys.store.f[j];
    if (f.norm() > 0) ++nc;
    const double dw = f.dot(x1 - x0);
    net += dw; gross += std::abs(dw);
    if (i % (n / 8) == 0) std::printf("  ph %.2f f %.4e %.4e %.4e\n", i * ds, f.x(), f.y(), f.z());
  }
  std::printf("loaded %d/%d net %.3e J gross %.3e ratio %.2e\n", nc, n, net, gross, net / gross);
}

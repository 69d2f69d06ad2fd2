// Loop work of the elastic force of a bar over a fixed bar: shift and sink around a loop
// (tests/probes/README.md).
#include <cstdio>
#include <cstdlib>
#include "contacts/narrow_phase.hpp"
using namespace tangle;
const Piece kArm = box_piece(Vec3(0.0135, 0.001, 0.0015), 1e-4);
struct LW { double net = 0, gross = 0; };
int main(int argc, char** argv) {
  const double cross = atof(argv[1]), tilt = atof(argv[2]), tdir = atof(argv[3]);
  const double s0 = atof(argv[4]), sa = atof(argv[5]), sdir = atof(argv[6]);
  const double k0 = atof(argv[7]), ka = atof(argv[8]);
  const int n = argc > 9 ? atoi(argv[9]) : 4000;
  const Pose fixed{Vec3::Zero(), Mat3::Identity()};
  const Vec3 h = kArm.shape.core_half_extents;
  const double reach = 2.0 * kArm.shape.crust;
  const Mat3 r = (Eigen::AngleAxisd(tilt, Vec3(std::cos(tdir), std::sin(tdir), 0.0)) *
                  Eigen::AngleAxisd(cross, Vec3::UnitZ())).toRotationMatrix();
  double low = 1e300;
  for (int k = 0; k < 8; ++k)
    low = std::min(low, (r * Vec3(k & 1 ? h.x() : -h.x(), k & 2 ? h.y() : -h.y(), k & 4 ? h.z() : -h.z())).z());
  auto pose = [&](double ph) {
    const double s = s0 + sa * std::cos(ph), sink = k0 + ka * std::sin(ph);
    return Pose{Vec3(s * std::cos(sdir), s * std::sin(sdir), h.z() + reach - sink - low), r};
  };
  LW w; double wt = 0, wn = 0;
  const double ds = 2 * M_PI / n;
  int nc = 0;
  for (int i = 0; i < n; ++i) {
    const Pose x0 = pose(i * ds), x1 = pose((i + 1) * ds), xm = pose((i + 0.5) * ds);
    std::int8_t axis = -1; std::uint32_t simplex = 0; NarrowStats st;
    const CrustContact c = piece_contact(kArm, xm, kArm, fixed, axis, simplex, st);
    Vec3 f = Vec3::Zero(), t = Vec3::Zero();
    if (c.status == ContactStatus::Contact) {
      ++nc;
      f = c.delta * c.normal + c.blend_force;
      const Vec3 fe = c.edge_force(), te = c.edge_torque();
      if (getenv("NOEDGE") == nullptr) f += fe;
      t = (c.point - xm.position).cross(f) + (c.ref_b ? 1.0 : -1.0) * c.blend_torque;
      if (getenv("NOEDGE") == nullptr) t += te;
      if (i % (n / 8) == 0) std::printf("  ph %.2f delta %.3e area %.3e ip %.3e n %.2e %.2e %.2e ref_b %d wbed %.2f fe %.3e %.3e %.3e te %.3e %.3e %.3e\n", i * ds, c.delta, c.bed_area, c.bed_ip, c.normal.x(), c.normal.y(), c.normal.z(), c.ref_b, c.w_bed, fe.x(), fe.y(), fe.z(), te.x(), te.y(), te.z());
    }
    const Vec3 dx = x1.position - x0.position;
    const double dw = f.dot(dx);
    w.net += dw; w.gross += std::abs(dw);
    wn += f.z() * dx.z(); wt += f.x() * dx.x() + f.y() * dx.y();
  }
  std::printf("contacts %d/%d net %.3e gross %.3e ratio %.2e (normal part %.3e, tangential %.3e)\n", nc, n, w.net, w.gross, w.net / w.gross, wn, wt);
}

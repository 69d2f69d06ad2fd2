// Writes the settled 10^4-sphere packing of BM_Step (bench_packings.hpp) as a LIGGGHTS
// case, so that the issue-2 comparison with LIGGGHTS runs on the same packing, in the
// same hour, on the same machine (scripts/liggghts_compare).
//
//   liggghts_export DIR [STEPS]
//
// DIR/pack.data: the spheres (atom_style granular: id, type, diameter, density, x, y, z),
// at rest. DIR/in.bench: hooke/stiffness with tangential history (LIGGGHTS's linear
// spring-dashpot with Coulomb-capped tangential spring, the closest to eq. (5)-(8)), the
// coefficients resolved from the packing's material for the pair's reduced mass (k_n,
// k_t; LIGGGHTS's gamman and gammat multiply the reduced mass: eta / m_eff), the box's
// floor and four side walls as wall/gran planes, gravity, nve/sphere, the packing's time
// step and its neighbour skin, then 500 steps to warm up and STEPS (default 3000) timed.
// LIGGGHTS prints "Loop time of T on P procs for STEPS steps": T / (STEPS x N) is the
// cost per particle-step. TANGLE_BENCH_CACHE: as for the benchmarks.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <numbers>
#include <stdexcept>
#include <string>

#include "bench_packings.hpp"
#include "model/material.hpp"

using namespace tangle;

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: liggghts_export DIR [STEPS]\n");
    return 2;
  }
  const std::string dir = argv[1];
  long steps = 3000;
  if (argc > 2) {
    char* end = nullptr;
    steps = std::strtol(argv[2], &end, 10);
    if (end == argv[2] || *end != '\0' || steps <= 0) {
      std::fprintf(stderr, "liggghts_export: STEPS must be a positive integer, got '%s'\n", argv[2]);
      return 2;
    }
  }
  auto p = bench::make_packing(bench::Shape::Sphere, bench::kBase);
  const System& s = p->sys;
  const ParticleType& t = s.types[0];
  const double r = t.pieces[0].radius, m = t.mass;
  const double rho = m / (4.0 / 3.0 * std::numbers::pi * r * r * r);
  const ContactCoeffs pp = resolve_material(s.particle_particle, 0.5 * m, r);
  const ContactCoeffs pw = resolve_material(s.particle_wall, m, r);

  Vec3 lo = s.store.x[0], hi = s.store.x[0];
  for (const Vec3& x : s.store.x) {
    lo = lo.cwiseMin(x);
    hi = hi.cwiseMax(x);
  }
  const std::string data = dir + "/pack.data";
  FILE* f = std::fopen(data.c_str(), "w");
  if (!f) throw std::runtime_error(data + ": cannot write");
  std::fprintf(f, "tangle BM_Step packing: %zu spheres of radius %g m\n\n%zu atoms\n1 atom types\n\n",
               s.store.size(), r, s.store.size());
  // The simulation box of LIGGGHTS (fixed boundaries) encloses the walls.
  std::fprintf(f, "%.9g %.9g xlo xhi\n%.9g %.9g ylo yhi\n%.9g %.9g zlo zhi\n\nAtoms\n\n",
               lo.x() - 2 * r, hi.x() + 2 * r, lo.y() - 2 * r, hi.y() + 2 * r, lo.z() - 2 * r,
               hi.z() + 10 * r);
  for (std::size_t i = 0; i < s.store.size(); ++i)
    std::fprintf(f, "%zu 1 %.9g %.9g %.9g %.9g %.9g\n", i + 1, 2 * r, rho, s.store.x[i].x(),
                 s.store.x[i].y(), s.store.x[i].z());
  std::fclose(f);

  const std::string in = dir + "/in.bench";
  f = std::fopen(in.c_str(), "w");
  if (!f) throw std::runtime_error(in + ": cannot write");
  std::fprintf(f,
               "# Written by liggghts_export: the packing of tangle's BM_Step/N:10000.\n"
               "atom_style granular\natom_modify map array\nboundary f f f\nnewton off\n"
               "communicate single vel yes\nunits si\nread_data pack.data\n"
               "neighbor %.9g bin\nneigh_modify delay 0\n"
               "pair_style gran model hooke/stiffness tangential history\npair_coeff * *\n"
               "fix m1 all property/global kn peratomtypepair 1 %.9g\n"
               "fix m2 all property/global kt peratomtypepair 1 %.9g\n"
               "fix m3 all property/global gamman peratomtypepair 1 %.9g\n"
               "fix m4 all property/global gammat peratomtypepair 1 %.9g\n"
               "fix m5 all property/global coefficientFriction peratomtypepair 1 %.9g\n",
               s.skin(), pp.kn, pp.kt, pp.eta_n / (0.5 * m), pp.eta_t / (0.5 * m), pp.mu);
  int k = 0;
  for (const Wall& w : s.walls) {
    const char* axis = std::abs(w.normal.z()) > 0.5 ? "zplane" : std::abs(w.normal.x()) > 0.5 ? "xplane" : "yplane";
    const double at = std::abs(w.normal.z()) > 0.5 ? w.point.z() : std::abs(w.normal.x()) > 0.5 ? w.point.x() : w.point.y();
    std::fprintf(f, "fix w%d all wall/gran model hooke/stiffness tangential history primitive type 1 %s %.9g\n",
                 k++, axis, at);
  }
  std::fprintf(f,
               "fix grav all gravity %.9g vector 0 0 -1\nfix integr all nve/sphere\ntimestep %.9g\n"
               "thermo 500\nrun 500\nrun %ld\n",
               -s.params.gravity.z(), s.params.dt, steps);
  std::fclose(f);
  std::printf("%s, %s: %zu spheres, r = %g m, k_n = %g N/m, k_t = %g N/m, dt = %g s, skin %g m; "
              "wall k_n %g (LIGGGHTS uses the pair's coefficients for walls)\n",
              data.c_str(), in.c_str(), s.store.size(), r, pp.kn, pp.kt, s.params.dt, s.skin(), pw.kn);
  return 0;
}

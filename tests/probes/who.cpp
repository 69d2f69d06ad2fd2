// who CHECKPOINT ID T: body ID's speed and spin over T s from a checkpoint, then its contacts.
#include <cstdio>
#include <cstdlib>
#include <omp.h>
#include "io/checkpoint.hpp"
#include "solver/dam_break.hpp"
#include "solver/system.hpp"
#include "probe_util.hpp"
#include "contacts/narrow_phase.hpp"
using namespace tangle;
int main(int argc, char** argv) {
  if (argc < 4) return std::fprintf(stderr, "usage: who CHECKPOINT ID T [EVERY]\n"), 2;
  System sys = probe::load(argv[1]);
  const std::uint32_t id = atoi(argv[2]);
  const double T = atof(argv[3]);
  const double t0 = sys.time;
  int k = 0;
  while (sys.time < t0 + T) {
    sys.step();
    if (++k % (argc > 4 ? atoi(argv[4]) : 100) == 0) {
      const std::size_t i = sys.store.index_of_id[id];
      const Vec3 v = sys.store.v[i], w = sys.store.w[i], x = sys.store.x[i];
      std::printf("t %.5f x %.9f %.9f %.9f v %+.3e %+.3e %+.3e w %+.3e %+.3e %+.3e\n", sys.time, x.x(), x.y(),
                  x.z(), v.x(), v.y(), v.z(), w.x(), w.y(), w.z());
    }
  }
  const std::size_t i = sys.store.index_of_id[id];
  const ContactSet& cs = sys.contacts;
  for (std::size_t r = 0; r < cs.pairs.size(); ++r) {
    const PairContact& pc = cs.pairs[r];
    if (pc.a != i && pc.b != i) continue;
    if (!cs.pair_active[r]) continue;
    const Piece& pa = sys.types[sys.store.type[pc.a]].pieces[pc.pa];
    const Piece& pb = sys.types[sys.store.type[pc.b]].pieces[pc.pb];
    const Pose xa = piece_pose(sys.store.x[pc.a], sys.store.q[pc.a].toRotationMatrix(), pa);
    const Pose xb = piece_pose(sys.store.x[pc.b], sys.store.q[pc.b].toRotationMatrix(), pb);
    std::int8_t axis = cs.pair_axis[r];
    std::uint32_t simplex = cs.pair_simplex[r];
    NarrowStats st;
    const CrustContact c = piece_contact(pa, xa, pb, xb, axis, simplex, st, true);
    // How deep the point lies in each other piece of either body (1 inside, 0 one crust out:
    // the weights of system.cpp's buried_in_other_piece and covered).
    for (int side = 0; side < 2; ++side) {
      const std::uint32_t body = side ? pc.b : pc.a;
      const ParticleType& t = sys.types[sys.store.type[body]];
      const Vec3 l = sys.store.q[body].conjugate() * (c.point - sys.store.x[body]);
      for (std::size_t j = 0; j < t.pieces.size(); ++j) {
        if (j == (side ? pc.pb : pc.pa)) continue;
        const double tol = t.pieces[j].shape.crust;
        std::printf("    point in id %u piece %zu: depth %.3e (crust %.3e)\n", sys.store.id[body], j,
                    piece_inside_depth(t.pieces[j], l, tol), tol);
      }
    }
    std::printf("pair ids %u-%u pieces %u-%u simplex %08x bed %d: delta %.3e w_bed %.3f area %.3e face %d %d ref_b %d n %+.4f %+.4f %+.4f st bed %llu face %llu gjk %llu\n",
                sys.store.id[pc.a], sys.store.id[pc.b], pc.pa, pc.pb, cs.pair_simplex[r], (int)is_bed_code(cs.pair_simplex[r]), c.delta, c.w_bed, c.bed_area,
                c.face_a, c.face_b, c.ref_b, c.normal.x(), c.normal.y(), c.normal.z(), (unsigned long long)st.bed, (unsigned long long)st.face, (unsigned long long)st.gjk);
  }
  for (std::uint32_t r = cs.wall_start[i]; r < cs.wall_start[i + 1]; ++r)
    if (cs.wall_active[r]) std::printf("wall %s piece %u\n", sys.walls[cs.walls[r].wall].name.c_str(), cs.walls[r].piece);
}

// pairrows CHECKPOINT IDA IDB STEPS EVERY: stepped on from a checkpoint (1 thread), every
// EVERY steps, the raw narrow-phase rows of the particle pair (IDA, IDB), each piece pair from
// scratch (no cached axis or word): overlap, normal and point in A's frame, the point in B's,
// faces, reference, bed area, bed weight, the blends' sizes, and how deep the point lies in
// each piece of A and of B (tolerance 1e-4 m).
#include <cstdio>
#include <cstdlib>
#include "probe_util.hpp"
#include "contacts/narrow_phase.hpp"
using namespace tangle;
int main(int argc, char** argv) {
  if (argc < 6) return std::fprintf(stderr, "usage: pairrows CHECKPOINT IDA IDB STEPS EVERY\n"), 2;
  System sys = probe::load(argv[1]);
  const unsigned ida = atoi(argv[2]), idb = atoi(argv[3]);
  const int steps = atoi(argv[4]), every = atoi(argv[5]);
  for (int s = 0; s <= steps; ++s) {
    if (s) sys.step();
    if (s % every) continue;
    const std::size_t a = sys.store.index_of_id[ida], b = sys.store.index_of_id[idb];
    const ParticleType& ta = sys.types[sys.store.type[a]];
    const ParticleType& tb = sys.types[sys.store.type[b]];
    const Mat3 ra = sys.store.q[a].toRotationMatrix(), rb = sys.store.q[b].toRotationMatrix();
    std::printf("t %.6f\n", sys.time);
    for (std::size_t pa = 0; pa < ta.pieces.size(); ++pa)
      for (std::size_t pb = 0; pb < tb.pieces.size(); ++pb) {
        std::int8_t ax = -1; std::uint32_t sx = 0; NarrowStats st;
        const Pose xa = piece_pose(sys.store.x[a], ra, ta.pieces[pa]);
        const Pose xb = piece_pose(sys.store.x[b], rb, tb.pieces[pb]);
        CrustContact c = piece_contact(ta.pieces[pa], xa, tb.pieces[pb], xb, ax, sx, st, true);
        if (c.status != ContactStatus::Contact) { std::printf("  %zu-%zu status %d\n", pa, pb, int(c.status)); continue; }
        const Vec3 nl = ra.transpose() * c.normal, pl = ra.transpose() * (c.point - sys.store.x[a]);
        const Vec3 plb = rb.transpose() * (c.point - sys.store.x[b]);
        double din[2][2];
        for (int k = 0; k < 2; ++k) { din[0][k] = piece_inside_depth(ta.pieces[k], pl, 1e-4); din[1][k] = piece_inside_depth(tb.pieces[k], plb, 1e-4); }
        std::printf("  %zu-%zu d %.4e nA %+.5f %+.5f %+.5f pA %+.7e %+.7e %+.7e pB %+.7e %+.7e %+.7e f %d %d ref_b %d area %.3e w_bed %.3f blend %.2e %.2e inA %.2e %.2e inB %.2e %.2e\n", pa, pb, c.delta, nl.x(), nl.y(), nl.z(), pl.x(), pl.y(), pl.z(), plb.x(), plb.y(), plb.z(), c.face_a, c.face_b, c.ref_b, c.bed_area, c.w_bed, c.blend_force.norm(), c.blend_torque.norm(), din[0][0], din[0][1], din[1][0], din[1][1]);
      }
  }
}

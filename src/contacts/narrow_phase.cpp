// The narrow phase past the cheap rejects (narrow_phase.hpp), compiled once: inline,
// it made the force loop's piece_contact too large to inline, and every reject paid a
// call.
#include "contacts/narrow_phase.hpp"

namespace tangle {

CrustContact piece_contact_rest(const Piece& pa, const Pose& xa, const Piece& pb, const Pose& xb,
                                std::int8_t& axis, std::uint32_t& simplex, NarrowStats& st,
                                bool patch) {
  // One named result on every path, so that it is built in the caller's slot.
  CrustContact c;
  if (pa.kind == PieceKind::Box && pb.kind == PieceKind::Box) {
    // Last step's bed that took all: taken up straight from the poses, no distance
    // (box_bed_patch); where it no longer holds, the pair starts afresh.
    if (is_bed_code(simplex)) {
      axis = -1;
      const int ref = static_cast<int>((simplex >> 3) & 15u);
      if (patch && box_bed_patch(pa.shape.core_half_extents, xa, pa.shape.crust, pb.shape.core_half_extents,
                                 xb, pb.shape.crust, c, pa.has_face_split ? pa.face_split.data() : nullptr,
                                 pb.has_face_split ? pb.face_split.data() : nullptr, ref >= 6,
                                 ref >= 6 ? ref - 6 : ref)) {
        ++st.bed;
        return c;
      }
      simplex = 0;
      c = CrustContact{};
    }
    // A pair GJK resolved last step (it holds a simplex) is touching or nearly so: the
    // 15-axis test would not reject it, so go straight to the warm GJK (the decision
    // hangs on the cached state alone, which the checkpoint carries).
    if (simplex == 0) {
      const BoxSatResult s = box_sat(pa.half_extents, xa, pb.half_extents, xb, 0.0);
      if (s.separated) {
        axis = static_cast<std::int8_t>(s.axis);
        ++st.sat_full;
        return c;
      }
    }
    axis = -1;
  }
  if ((pa.kind == PieceKind::Cylinder || pb.kind == PieceKind::Cylinder) &&
      cylinder_axis_separates(pa, xa, pb, xb)) {
    ++st.sat_full;
    return c;
  }
  GjkResult g;
  const bool box_pair = pa.kind == PieceKind::Box && pb.kind == PieceKind::Box;
  int face_axis = simplex & kSimplexFaceFlag ? static_cast<int>((simplex >> 27) & 15u) : -1;
  if (box_pair && box_face_distance(pa.shape.core_half_extents, xa, pb.shape.core_half_extents, xb,
                                    g, face_axis)) {
    // Exact (box_distance.hpp); last step's simplex stays for when GJK is needed again.
    ++st.face;
    simplex = (simplex & kSimplexBits) | kSimplexFaceFlag | static_cast<std::uint32_t>(face_axis) << 27;
  } else {
    ++st.gjk;
    // Warm start from last step's simplex (84 ns against 345 cold, measured); a
    // normal-only warm start measured slower than cold (6.1 against 5.1 iterations).
    const bool cacheable = simplex_encodable(pa) && simplex_encodable(pb);
    const bool warm = cacheable && (simplex & 7u) != 0;
    g = warm ? gjk_distance(pa.shape, xa, pb.shape, xb, decode_simplex(simplex, pa, pb))
             : gjk_distance(pa.shape, xa, pb.shape, xb);
    if (cacheable) {
      ++(warm ? st.gjk_warm : st.gjk_cold);
      simplex = g.intersecting ? 0u : encode_simplex(g.simplex);
    } else {
      ++st.gjk_cold;
    }
  }
  crust_contact(g, pa.shape.crust, pb.shape.crust, c);
  if (c.status == ContactStatus::CoresIntersect) {
    ++st.fallback;
    c = ccd_crust_contact(pa.shape, xa, pb.shape, xb);
  }
  // Two boxes that came apart go back to the separating-axis tests next step (a warm
  // simplex would keep them on GJK for as long as their bounding spheres overlap), once
  // their sharp boxes are certain to be apart: those lie within sqrt(3) crusts of the
  // cores, so a core distance beyond sqrt(3) (r_a + r_b) guarantees a separating axis
  // (nearer, the 15-axis test would fail and a cold GJK follow).
  if (box_pair && !g.intersecting && g.distance > 1.7320508075688772 * (pa.shape.crust + pb.shape.crust))
    simplex = 0;
  // Flat contacts of two boxes: the overlap patch, not GJK's witness (contact_patch.hpp).
  if (patch && c.status == ContactStatus::Contact && box_pair) {
    if (box_box_patch(pa.shape.core_half_extents, xa, pa.shape.crust, pb.shape.core_half_extents, xb,
                      pb.shape.crust, c, pa.has_face_split ? pa.face_split.data() : nullptr,
                      pb.has_face_split ? pb.face_split.data() : nullptr))
      simplex = bed_code(c.ref_b != 0, c.ref_b ? c.face_b : c.face_a);  // a bed next step
  } else if (patch && c.status == ContactStatus::Contact && round_patch_pair(pa, pb))
    round_pair_patch(pa.shape, xa, pb.shape, xb, c);
  return c;
}

}  // namespace tangle

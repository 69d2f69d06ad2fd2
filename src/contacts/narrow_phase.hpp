// Narrow phase for one piece pair or one piece-wall pair (DESIGN.md decision 4):
// the contact geometry (overlap, normal from b to a, contact point) by the cheapest
// exact path:
//   sphere-sphere, sphere-plane  closed forms;
//   box-box                      cached separating axis (one axis, ~5-9 ns), then the
//                                15-axis test on the sharp boxes (an exact reject:
//                                the rounded box lies inside the sharp one), then
//                                the closed-form face test on the cores
//                                (kernels/box_distance.hpp: exact when it answers);
//   any pair                     GJK distance between the cores; intersecting cores
//                                fall back to libccd's EPA (counted).
// Reads poses and pieces; writes the per-contact axis cache and the fallback count.
#pragma once
#include <cstdint>
#include <limits>

#include "contacts/contact_patch.hpp"
#include "kernels/box_distance.hpp"
#include "kernels/box_sat.hpp"
#include "kernels/ccd_fallback.hpp"
#include "kernels/gjk.hpp"
#include "model/particle_type.hpp"
#include "model/wall.hpp"

namespace tangle {

struct NarrowStats {
  std::uint64_t sat_cached = 0;  // rejected by the cached axis
  std::uint64_t sat_full = 0;    // rejected by the full separating-axis test
  std::uint64_t face = 0;        // box pairs resolved by the closed-form face test
  std::uint64_t gjk = 0;         // resolved by GJK (contact or not)
  std::uint64_t gjk_warm = 0;    // of which warm-started from last step's simplex
  std::uint64_t gjk_cold = 0;
  std::uint64_t fallback = 0;    // cores intersected: libccd EPA
  std::uint64_t bed = 0;         // persistent beds, no distance (box_bed_patch)
  NarrowStats& operator+=(const NarrowStats& o) {
    sat_cached += o.sat_cached;
    sat_full += o.sat_full;
    face += o.face;
    gjk += o.gjk;
    gjk_warm += o.gjk_warm;
    gjk_cold += o.gjk_cold;
    fallback += o.fallback;
    bed += o.bed;
    return *this;
  }
};

// Last step's GJK simplex of a pair of box (or sphere) cores, in 4 bytes instead of
// GjkSimplex's 200: every support point of a box core is one of its corners, so a
// point is the 3 sign bits of a corner (a sphere core is its centre). Bits 0-2 hold
// the count, then 6 bits per point (A's corner, B's corner); count 0 = cold start. Bit
// 31 (kSimplexFaceFlag) says the closed-form face test resolved the pair last step,
// with the axis that answered in bits 27-30 (tried first next step), and keeps the
// pair off the 15-axis test as a GJK simplex does. 0 = nothing cached. The word is
// carried through rebuilds and checkpoints, so the bits never depend on when the
// lists were rebuilt.
inline bool simplex_encodable(const Piece& p) {
  return p.kind == PieceKind::Box || p.kind == PieceKind::Sphere;
}
inline constexpr std::uint32_t kSimplexFaceFlag = 1u << 31;
inline constexpr std::uint32_t kSimplexBits = (1u << 27) - 1;  // count and 4 points
// A persistent bed (box_bed_patch): bit 30 alone of the high bits, the reference (B's
// face: 6 + its index; A's: its index) in bits 3-6, count 0 (a GJK after the bed starts
// cold), the face flag clear.
inline constexpr std::uint32_t kSimplexBedFlag = 1u << 30;
inline constexpr std::uint32_t bed_code(bool ref_b, int ref_face) {
  return kSimplexBedFlag | static_cast<std::uint32_t>((ref_b ? 6 : 0) + ref_face) << 3;
}
inline constexpr bool is_bed_code(std::uint32_t code) {
  return (code & (kSimplexBedFlag | kSimplexFaceFlag)) == kSimplexBedFlag;
}
inline std::uint32_t corner_bits(const Vec3& local) {
  return (local.x() > 0.0 ? 1u : 0u) | (local.y() > 0.0 ? 2u : 0u) | (local.z() > 0.0 ? 4u : 0u);
}
inline Vec3 corner_of(const Piece& p, std::uint32_t bits) {
  if (p.kind != PieceKind::Box) return Vec3::Zero();
  const Vec3& h = p.shape.core_half_extents;
  return Vec3(bits & 1u ? h.x() : -h.x(), bits & 2u ? h.y() : -h.y(), bits & 4u ? h.z() : -h.z());
}
inline std::uint32_t encode_simplex(const GjkSimplex& s) {
  std::uint32_t code = static_cast<std::uint32_t>(s.count);
  for (int i = 0; i < s.count; ++i)
    code |= (corner_bits(s.a_local[i]) | corner_bits(s.b_local[i]) << 3) << (3 + 6 * i);
  return code;
}
inline GjkSimplex decode_simplex(std::uint32_t code, const Piece& pa, const Piece& pb) {
  GjkSimplex s;
  s.count = static_cast<int>(code & 7u);
  for (int i = 0; i < s.count; ++i) {
    const std::uint32_t bits = code >> (3 + 6 * i);
    s.a_local[i] = corner_of(pa, bits & 7u);
    s.b_local[i] = corner_of(pb, (bits >> 3) & 7u);
  }
  return s;
}

inline Pose piece_pose(const Vec3& x, const Mat3& r, const Piece& p) {
  return Pose{x + r * p.position, r * p.rotation};
}

// The cheap rejects of a piece pair that is not a sphere pair: true when the bounding
// spheres are apart or the cached axis still separates a box pair, with the cache
// updates. piece_contact takes them inline and calls the rest of the narrow phase out
// of line (piece_contact_rest): 57 % of the dense packing's piece pairs are such
// rejects, and through one out-of-line call each cost a call, a GjkResult and a
// CrustContact built (callgrind: 295 instructions a reject, with the rare GJK ones).
inline bool piece_pair_culled(const Piece& pa, const Pose& xa, const Piece& pb, const Pose& xb,
                              std::int8_t& axis, std::uint32_t& simplex, NarrowStats& st) {
  if ((xa.position - xb.position).squaredNorm() >= (pa.radius + pb.radius) * (pa.radius + pb.radius)) {
    // Forget the caches here, at a moment fixed by the motion alone: a pair this far
    // apart may leave the neighbour list, and when it comes back it must start cold
    // whatever the rebuild schedule was (bitwise restart determinism).
    simplex = 0;
    axis = -1;
    return true;
  }
  // A separating axis is a fact of the geometry, so forgetting the simplex here (as
  // when the bounding spheres part) keeps the bits independent of the list, which may
  // drop a pair separated by more than the skin.
  if (pa.kind == PieceKind::Box && pb.kind == PieceKind::Box && axis >= 0 &&
      box_separated_on_axis(pa.half_extents, xa, pb.half_extents, xb, axis, 0.0)) {
    ++st.sat_cached;
    simplex = 0;
    return true;
  }
  return false;
}

// Half the extent of piece p's sharp shape (core plus crust) along the unit direction u.
inline double sharp_half_extent(const Piece& p, const Pose& x, const Vec3& u) {
  switch (p.kind) {
    case PieceKind::Sphere: return p.radius;
    case PieceKind::Box: return (x.rotation.transpose() * u).cwiseAbs().dot(p.half_extents);
    case PieceKind::Cylinder: {
      const double c = std::min(1.0, std::abs(x.rotation.col(2).dot(u)));
      return p.half_height * c + (p.shape.core_radius + p.shape.crust) * std::sqrt(1.0 - c * c);
    }
    case PieceKind::Polyhedron: return p.radius;  // its bounding sphere: no tighter bound kept
  }
  return p.radius;
}

// An exact reject for a pair with a cylinder: the cylinder's axis separates the sharp
// shapes (which hold the rounded ones). Coins (27 mm across, 3 mm thick) have bounding
// spheres that overlap for every neighbour in a stack, and each such pair was a cold GJK
// (about 345 ns); most of them are apart along an axis.
inline bool cylinder_axis_separates(const Piece& pa, const Pose& xa, const Piece& pb, const Pose& xb) {
  const Vec3 d = xb.position - xa.position;
  for (int k = 0; k < 2; ++k) {
    const Piece& p = k ? pb : pa;
    if (p.kind != PieceKind::Cylinder) continue;
    const Vec3 u = (k ? xb : xa).rotation.col(2);
    if (std::abs(d.dot(u)) > sharp_half_extent(pa, xa, u) + sharp_half_extent(pb, xb, u)) return true;
  }
  return false;
}

// A cylinder and a cylinder or a box: their flat faces get a patch (round_pair_patch).
inline bool round_patch_pair(const Piece& pa, const Piece& pb) {
  auto flat = [](const Piece& p) { return p.kind == PieceKind::Box || p.kind == PieceKind::Cylinder; };
  return (pa.kind == PieceKind::Cylinder || pb.kind == PieceKind::Cylinder) && flat(pa) && flat(pb);
}

// Piece pair, past piece_pair_culled (not a sphere pair); in narrow_phase.cpp, out of
// line by construction.
CrustContact piece_contact_rest(const Piece& pa, const Pose& xa, const Piece& pb, const Pose& xb,
                                std::int8_t& axis, std::uint32_t& simplex, NarrowStats& st,
                                bool patch);

// Piece pair. `axis` is the cached separating axis of a box pair (-1: none);
// `simplex` last step's GJK simplex (encode_simplex; 0: cold start). `patch`: two boxes
// in contact get the overlap patch of their faces (contact_patch.hpp; ContactModel::Patch),
// or keep GJK's point contact (ContactModel::Point).
inline CrustContact piece_contact(const Piece& pa, const Pose& xa, const Piece& pb, const Pose& xb,
                                  std::int8_t& axis, std::uint32_t& simplex, NarrowStats& st,
                                  bool patch = true) {
  if (pa.kind == PieceKind::Sphere && pb.kind == PieceKind::Sphere) {
    CrustContact c;
    const Vec3 d = xa.position - xb.position;
    const double rs = pa.radius + pb.radius, d2 = d.squaredNorm();
    if (d2 >= rs * rs || d2 == 0.0) return c;
    const double dist = std::sqrt(d2);
    c.status = ContactStatus::Contact;
    c.normal = d / dist;
    c.delta = rs - dist;
    c.point = xa.position - (pa.radius - 0.5 * c.delta) * c.normal;
    return c;
  }
  if (piece_pair_culled(pa, xa, pb, xb, axis, simplex, st)) return CrustContact{};
  return piece_contact_rest(pa, xa, pb, xb, axis, simplex, st, patch);
}

// Calls f(world point) for each vertex of a polytope core within a hair (1e-9 of the
// piece size) of the deepest along -n: the touching feature (a face, an edge or a
// vertex). Returns false (and calls nothing) for a curved core.
template <class F>
inline bool for_each_deepest_vertex(const Piece& p, const Pose& x, const Vec3& n, F&& f) {
  if (p.kind != PieceKind::Box && p.kind != PieceKind::Polyhedron) return false;
  Vec3 v[kMaxPolyhedronVertices];
  int count = 0;
  if (p.kind == PieceKind::Box) {
    const Vec3 h = p.shape.core_half_extents;
    for (int i = 0; i < 8; ++i)
      v[count++] = Vec3(i & 1 ? h.x() : -h.x(), i & 2 ? h.y() : -h.y(), i & 4 ? h.z() : -h.z());
  } else {
    for (int i = 0; i < p.shape.polyhedron.count; ++i) v[count++] = p.shape.polyhedron.vertices[i];
  }
  const Vec3 nl = x.rotation.transpose() * n;
  double lo = 1e300;
  for (int i = 0; i < count; ++i) lo = std::min(lo, v[i].dot(nl));
  const double tol = 1e-9 * p.radius;
  for (int i = 0; i < count; ++i)
    if (v[i].dot(nl) <= lo + tol) f(Vec3(x.position + x.rotation * v[i]));
  return true;
}

// Deepest point of a core below a plane: for a polytope the centroid of the touching
// feature, so that a face resting on the plane is pushed at its centre and an edge at
// its midpoint, not at a tie-broken corner.
inline Vec3 deepest_core_point(const Piece& p, const Pose& x, const Vec3& n) {
  Vec3 sum = Vec3::Zero();
  int k = 0;
  if (for_each_deepest_vertex(p, x, n, [&](const Vec3& y) {
        sum += y;
        ++k;
      }))
    return sum / k;
  return support_core(p.shape, x, -n);
}

// Piece against a wall. A plane is a half-space: the deepest core point gives the
// overlap exactly. A rectangle (the gate) is a box core of zero thickness, for GJK.
// `patch`: a box's face on the wall gets the overlap patch (ContactModel::Patch), or keeps
// the point contact (ContactModel::Point: on a plane, the touching feature's centroid).
inline CrustContact wall_contact(const Piece& p, const Pose& x, const Wall& w, const ConvexPiece& plate,
                                 const Pose& plate_pose, NarrowStats& st, bool patch = true) {
  CrustContact c;
  if (p.kind == PieceKind::Sphere) {
    const WallProximity pr = wall_proximity(w, x.position);
    const double delta = p.radius - pr.distance;
    if (delta <= 0.0) return c;
    c.status = ContactStatus::Contact;
    c.normal = pr.normal;
    c.delta = delta;
    c.point = x.position - (p.radius - 0.5 * delta) * pr.normal;
    return c;
  }
  if (w.kind == WallKind::Plane) {
    const Vec3 s = deepest_core_point(p, x, w.normal);
    const double d = (s - w.point).dot(w.normal);  // signed distance of the core to the plane
    const double delta = p.shape.crust - d;
    if (delta <= 0.0) return c;
    c.status = ContactStatus::Contact;
    c.normal = w.normal;
    c.delta = delta;
    c.point = s - 0.5 * (p.shape.crust + d) * w.normal;
    if (patch && p.kind == PieceKind::Box)
      box_plane_patch(p.shape.core_half_extents, x, p.shape.crust, w.point, w.normal, c,
                      p.has_face_split ? p.face_split.data() : nullptr);
    else if (patch && p.kind == PieceKind::Cylinder)
      cylinder_plane_patch(p.shape, x, w.point, w.normal, c);
    return c;
  }
  if (wall_proximity(w, x.position).distance >= p.radius) return c;
  // A box against the rectangle (a box core of zero thickness): the closed-form test
  // first (box_distance.hpp; exact where it answers, tested against the oracle on
  // plates). Measured in the demo's pile, the cold GJK of every floor and side contact
  // was a fifth of the step.
  GjkResult g;
  int axis = -1;
  if (p.kind == PieceKind::Box &&
      box_face_distance(p.shape.core_half_extents, x, plate.core_half_extents, plate_pose, g, axis)) {
    ++st.face;
  } else {
    ++st.gjk;
    g = gjk_distance(p.shape, x, plate, plate_pose);
  }
  crust_contact(g, p.shape.crust, 0.0, c);
  if (c.status == ContactStatus::CoresIntersect) {
    ++st.fallback;
    c = ccd_crust_contact(p.shape, x, plate, plate_pose);
  }
  if (patch && c.status == ContactStatus::Contact && p.kind == PieceKind::Box)
    box_box_patch(p.shape.core_half_extents, x, p.shape.crust, plate.core_half_extents, plate_pose,
                  0.0, c, p.has_face_split ? p.face_split.data() : nullptr);
  return c;
}

// Depth of the body-frame point inside piece p's sharp shape [m]: > 0 inside, < 0
// outside (the distance to the surface for a sphere; for a box or a cylinder the
// smallest face distance, a lower bound of the distance outside). A polyhedron gives
// +-inf (in or out within `tol`, from piece_contains).
inline double piece_inside_depth(const Piece& p, const Vec3& x_body, double tol);

// True when the body-frame point lies inside piece p (sharp shape, grown by tol).
inline bool piece_contains(const Piece& p, const Vec3& x_body, double tol) {
  const Vec3 l = p.rotation.transpose() * (x_body - p.position);
  switch (p.kind) {
    case PieceKind::Sphere: return l.norm() <= p.radius + tol;
    case PieceKind::Box: return (l.cwiseAbs() - p.half_extents).maxCoeff() <= tol;
    case PieceKind::Cylinder: {
      const double r = p.shape.core_radius + p.shape.crust;
      return std::abs(l.z()) <= p.half_height + tol && std::hypot(l.x(), l.y()) <= r + tol;
    }
    case PieceKind::Polyhedron: {
      Pose pt;
      pt.position = l;
      return gjk_distance(p.shape, Pose{}, make_sphere(1e-300), pt).distance <= p.shape.crust + tol;
    }
  }
  return false;
}

inline double piece_inside_depth(const Piece& p, const Vec3& x_body, double tol) {
  const Vec3 l = p.rotation.transpose() * (x_body - p.position);
  switch (p.kind) {
    case PieceKind::Sphere: return p.radius - l.norm();
    case PieceKind::Box: return (p.half_extents - l.cwiseAbs()).minCoeff();
    case PieceKind::Cylinder:
      return std::min(p.half_height - std::abs(l.z()),
                      p.shape.core_radius + p.shape.crust - std::hypot(l.x(), l.y()));
    case PieceKind::Polyhedron:
      return piece_contains(p, x_body, tol) ? std::numeric_limits<double>::infinity()
                                            : -std::numeric_limits<double>::infinity();
  }
  return -std::numeric_limits<double>::infinity();
}

}  // namespace tangle

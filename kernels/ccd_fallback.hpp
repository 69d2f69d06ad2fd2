// Deep-overlap fallback: penetration of intersecting cores with libccd's GJK + EPA
// (DESIGN.md decision 4), and the libccd support adapter also used by the tests and
// benchmarks as an oracle.
//
// libccd numeric traps, both handled here:
// - it compares squared lengths with an absolute DBL_EPSILON (ccdIsZero), so in SI a
//   CSO point within 1.5e-8 m of the origin counts as "touching"; the adapter
//   therefore hands libccd coordinates divided by a length scale L (about the size of
//   the pair) and centred between the pieces, which makes every internal test
//   relative;
// - its tolerances are absolute (defaults 1e-4, larger than every SI overlap here)
//   and EPA compares epa_tolerance against squared lengths (support . witness -
//   |witness|^2 and a squared point-triangle distance), so it is given as the square
//   of kCcdTolerance / L; mpr_tolerance and dist_tolerance are lengths.
// Units: SI (m) at the interface. Reads: pieces and poses. Writes: returned values.
// libccd's EPA allocates its polytope on the heap: this path is for the rare pairs
// whose cores intersect (they are counted and reported by the caller), never the hot
// path.
#pragma once

#include <ccd/ccd.h>

#include <algorithm>

#include "kernels/convex_shapes.hpp"
#include "kernels/gjk.hpp"

namespace tangle {

// Absolute accuracy asked of libccd [m].
inline constexpr double kCcdTolerance = 1e-12;

// One piece as libccd sees it: support points (x - origin) / scale of the core
// (crust = false) or of the rounded shape core + ball(r) (crust = true).
struct CcdObject {
  const ConvexPiece* piece = nullptr;
  Pose pose;
  Vec3 origin = Vec3::Zero();  // [m] world point mapped to libccd's origin
  double scale = 1.0;          // L [m]
  bool crust = false;
};

inline void ccd_support_adapter(const void* obj, const ccd_vec3_t* dir, ccd_vec3_t* out) {
  const auto& o = *static_cast<const CcdObject*>(obj);
  const Vec3 d(dir->v[0], dir->v[1], dir->v[2]);
  const Vec3 x = o.crust ? support_shape(*o.piece, o.pose, d) : support_core(*o.piece, o.pose, d);
  const Vec3 s = (x - o.origin) / o.scale;
  out->v[0] = s.x();
  out->v[1] = s.y();
  out->v[2] = s.z();
}

inline void ccd_center_adapter(const void* obj, ccd_vec3_t* center) {
  const auto& o = *static_cast<const CcdObject*>(obj);
  const Vec3 s = (o.pose.position - o.origin) / o.scale;
  center->v[0] = s.x();
  center->v[1] = s.y();
  center->v[2] = s.z();
}

// First GJK direction: between the centres, as our own GJK does (libccd's default is
// the x axis).
inline void ccd_first_dir_adapter(const void* obj1, const void* obj2, ccd_vec3_t* dir) {
  const auto& a = *static_cast<const CcdObject*>(obj1);
  const auto& b = *static_cast<const CcdObject*>(obj2);
  Vec3 d = b.pose.position - a.pose.position;
  if (!(d.squaredNorm() > 0.0)) d = Vec3::UnitX();
  dir->v[0] = d.x();
  dir->v[1] = d.y();
  dir->v[2] = d.z();
}

// A pair prepared for libccd: common origin midway between the pieces, L = sum of the
// bounding radii.
struct CcdPair {
  CcdObject a;
  CcdObject b;
  ccd_t ccd;
};

inline CcdPair make_ccd_pair(const ConvexPiece& a, const Pose& pa, const ConvexPiece& b,
                             const Pose& pb, bool crust) {
  CcdPair p;
  const Vec3 origin = 0.5 * (pa.position + pb.position);
  const double scale = std::max(bounding_radius(a) + bounding_radius(b), 1e-300);
  p.a = CcdObject{&a, pa, origin, scale, crust};
  p.b = CcdObject{&b, pb, origin, scale, crust};
  CCD_INIT(&p.ccd);
  p.ccd.first_dir = ccd_first_dir_adapter;
  p.ccd.support1 = ccd_support_adapter;
  p.ccd.support2 = ccd_support_adapter;
  p.ccd.center1 = ccd_center_adapter;
  p.ccd.center2 = ccd_center_adapter;
  p.ccd.max_iterations = 1000;
  const double tol = kCcdTolerance / scale;
  p.ccd.epa_tolerance = tol * tol;
  p.ccd.mpr_tolerance = tol;
  p.ccd.dist_tolerance = tol;
  return p;
}

// libccd penetration result in SI.
struct CcdPenetration {
  bool intersect = false;
  double depth = 0.0;          // [m]
  Vec3 normal = Vec3::Zero();  // unit, from B to A: translating B by -depth * normal separates
  Vec3 point = Vec3::Zero();   // libccd's contact position, world [m]
};

inline CcdPenetration ccd_result(const CcdPair& p, int rc, double depth, const ccd_vec3_t& dir,
                                 const ccd_vec3_t& pos) {
  CcdPenetration r;
  if (rc != 0) return r;
  r.intersect = true;
  r.depth = depth * p.a.scale;
  // libccd's dir moves obj2 (B) out of obj1 (A), i.e. points from A to B.
  r.normal = -Vec3(dir.v[0], dir.v[1], dir.v[2]);
  r.point = p.a.origin + p.a.scale * Vec3(pos.v[0], pos.v[1], pos.v[2]);
  return r;
}

// GJK + EPA penetration of the cores (crust = false) or of the rounded shapes.
inline CcdPenetration ccd_gjk_penetration(const ConvexPiece& a, const Pose& pa,
                                          const ConvexPiece& b, const Pose& pb, bool crust) {
  const CcdPair p = make_ccd_pair(a, pa, b, pb, crust);
  ccd_real_t depth = 0.0;
  ccd_vec3_t dir{{0.0, 0.0, 0.0}};
  ccd_vec3_t pos{{0.0, 0.0, 0.0}};
  const int rc = ccdGJKPenetration(&p.a, &p.b, &p.ccd, &depth, &dir, &pos);
  return ccd_result(p, rc, depth, dir, pos);
}

// MPR penetration (Minkowski portal refinement) of the cores or the rounded shapes.
inline CcdPenetration ccd_mpr_penetration(const ConvexPiece& a, const Pose& pa,
                                          const ConvexPiece& b, const Pose& pb, bool crust) {
  const CcdPair p = make_ccd_pair(a, pa, b, pb, crust);
  ccd_real_t depth = 0.0;
  ccd_vec3_t dir{{0.0, 0.0, 0.0}};
  ccd_vec3_t pos{{0.0, 0.0, 0.0}};
  const int rc = ccdMPRPenetration(&p.a, &p.b, &p.ccd, &depth, &dir, &pos);
  return ccd_result(p, rc, depth, dir, pos);
}

// Crust contact for intersecting cores. With core penetration depth p and direction n
// from EPA, the rounded shapes overlap by delta = r_a + r_b + p (the penetration depth
// of K + ball(r) is that of K plus r for a convex CSO K). libccd's contact position is
// a vertex average of the final polytope, not a witness point, so the witness points
// come from our GJK after translating B out along n by p + s: the cores then lie a
// distance ~s apart, their closest points are the deepest points of the overlap, and
// C is built from them exactly as for separated cores.
inline CrustContact ccd_crust_contact(const ConvexPiece& a, const Pose& pa, const ConvexPiece& b,
                                      const Pose& pb) {
  CrustContact c;
  const CcdPenetration pen = ccd_gjk_penetration(a, pa, b, pb, false);
  const double reach = a.crust + b.crust;
  if (!pen.intersect) {
    // libccd found the cores apart after all (they touch within its tolerance):
    // the GJK answer stands.
    return crust_contact(gjk_distance(a, pa, b, pb), a.crust, b.crust);
  }
  c.status = ContactStatus::Contact;
  c.delta = reach + pen.depth;
  c.normal = pen.normal;
  const double shift = pen.depth + std::max(reach, 1e-6 * (bounding_radius(a) + bounding_radius(b)));
  Pose pb_out = pb;
  pb_out.position -= shift * pen.normal;
  const GjkResult g = gjk_distance(a, pa, b, pb_out);
  if (g.intersecting) {
    c.point = pen.point;
    return c;
  }
  const Vec3 point_b = g.point_b + shift * pen.normal;
  c.point = 0.5 * ((g.point_a - a.crust * c.normal) + (point_b + b.crust * c.normal));
  return c;
}

}  // namespace tangle

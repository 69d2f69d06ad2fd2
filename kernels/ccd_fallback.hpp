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
//   of kCcdEpaTolerance / L; mpr_tolerance and dist_tolerance are lengths.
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

// Accuracies asked of libccd [m]. MPR and the GJK phase take kCcdTolerance. EPA takes
// a looser one: libccd 2.1's EPA has no iteration cap and expands its polytope one
// face at a time without removing the other faces the new point sees, so once the
// tolerance sits near rounding noise it can add the same support point again and
// again; measured on the spacer boxes, an EPA tolerance of 1e-10 m or 1e-12 m never
// returned for box cores, 1e-9 m returned in < 0.1 ms. 1e-9 m is still 1e-5 of a
// typical overlap, and ccd_crust_contact polishes EPA's answer with our GJK anyway.
inline constexpr double kCcdTolerance = 1e-12;
inline constexpr double kCcdEpaTolerance = 1e-9;
// Safety net against a non-terminating libccd loop (seen once in 3000 EPA runs on
// rounded cylinder-box pairs at 1e-9 m: 0.16 s before it was stopped): after this
// many CSO support points (two adapter calls each) the adapters answer the zero
// vector, which ends EPA at once (its next point then fails the "expands by more
// than epa_tolerance" test) and stops MPR and GJK at their next test.
// CcdPair::capped() reports it.
inline constexpr int kCcdMaxSupportCalls = 1024;

class CcdPair;

// One piece as libccd sees it: support points (x - origin) / scale of the core
// (crust = false) or of the rounded shape core + ball(r) (crust = true).
struct CcdObject {
  const ConvexPiece* piece = nullptr;
  Pose pose;
  Vec3 origin = Vec3::Zero();  // [m] world point mapped to libccd's origin
  double scale = 1.0;          // L [m]
  bool crust = false;
  CcdPair* owner = nullptr;  // shared support-call counter
};

// A pair prepared for libccd: common origin midway between the pieces, L = sum of the
// bounding radii, tolerances as above. Holds pointers to itself, so it is neither
// copied nor moved; build it where it is used.
class CcdPair {
 public:
  CcdPair(const ConvexPiece& a, const Pose& pa, const ConvexPiece& b, const Pose& pb, bool crust) {
    const Vec3 origin = 0.5 * (pa.position + pb.position);
    const double scale = std::max(bounding_radius(a) + bounding_radius(b), 1e-300);
    a_ = CcdObject{&a, pa, origin, scale, crust, this};
    b_ = CcdObject{&b, pb, origin, scale, crust, this};
    CCD_INIT(&ccd_);
    ccd_.first_dir = first_dir;
    ccd_.support1 = support;
    ccd_.support2 = support;
    ccd_.center1 = center;
    ccd_.center2 = center;
    ccd_.max_iterations = 1000;
    const double tol = kCcdTolerance / scale;
    const double epa_tol = kCcdEpaTolerance / scale;
    // libccd compares epa_tolerance with squared lengths: support . witness -
    // |witness|^2 and a squared point-triangle distance.
    ccd_.epa_tolerance = epa_tol * epa_tol;
    ccd_.mpr_tolerance = tol;
    ccd_.dist_tolerance = tol;
  }
  CcdPair(const CcdPair&) = delete;
  CcdPair& operator=(const CcdPair&) = delete;

  const void* obj1() const { return &a_; }
  const void* obj2() const { return &b_; }
  const ccd_t* ccd() const { return &ccd_; }
  double scale() const { return a_.scale; }
  const Vec3& origin() const { return a_.origin; }
  int support_calls() const { return calls_; }
  bool capped() const { return calls_ > 2 * kCcdMaxSupportCalls; }

 private:
  static void support(const void* obj, const ccd_vec3_t* dir, ccd_vec3_t* out) {
    const auto& o = *static_cast<const CcdObject*>(obj);
    if (++o.owner->calls_ > 2 * kCcdMaxSupportCalls) {
      out->v[0] = out->v[1] = out->v[2] = 0.0;
      return;
    }
    const Vec3 d(dir->v[0], dir->v[1], dir->v[2]);
    const Vec3 x = o.crust ? support_shape(*o.piece, o.pose, d) : support_core(*o.piece, o.pose, d);
    const Vec3 s = (x - o.origin) / o.scale;
    out->v[0] = s.x();
    out->v[1] = s.y();
    out->v[2] = s.z();
  }

  static void center(const void* obj, ccd_vec3_t* c) {
    const auto& o = *static_cast<const CcdObject*>(obj);
    const Vec3 s = (o.pose.position - o.origin) / o.scale;
    c->v[0] = s.x();
    c->v[1] = s.y();
    c->v[2] = s.z();
  }

  // First GJK direction: between the centres, as our GJK does (libccd's default is x).
  static void first_dir(const void* obj1, const void* obj2, ccd_vec3_t* dir) {
    const auto& a = *static_cast<const CcdObject*>(obj1);
    const auto& b = *static_cast<const CcdObject*>(obj2);
    Vec3 d = b.pose.position - a.pose.position;
    if (!(d.squaredNorm() > 0.0)) d = Vec3::UnitX();
    dir->v[0] = d.x();
    dir->v[1] = d.y();
    dir->v[2] = d.z();
  }

  CcdObject a_;
  CcdObject b_;
  ccd_t ccd_;
  mutable int calls_ = 0;  // adapter calls of both objects together
};

// libccd penetration result in SI.
struct CcdPenetration {
  bool intersect = false;
  bool capped = false;         // libccd hit kCcdMaxSupportCalls: the result is not converged
  double depth = 0.0;          // [m]
  Vec3 normal = Vec3::Zero();  // unit, from B to A: translating B by -depth * normal separates
  Vec3 point = Vec3::Zero();   // libccd's contact position, world [m]
  int support_calls = 0;
};

inline CcdPenetration ccd_result(const CcdPair& p, int rc, double depth, const ccd_vec3_t& dir,
                                 const ccd_vec3_t& pos) {
  CcdPenetration r;
  r.capped = p.capped();
  r.support_calls = p.support_calls();
  if (rc != 0) return r;
  r.intersect = true;
  r.depth = depth * p.scale();
  // libccd's dir moves obj2 (B) out of obj1 (A), i.e. points from A to B.
  r.normal = -Vec3(dir.v[0], dir.v[1], dir.v[2]);
  r.point = p.origin() + p.scale() * Vec3(pos.v[0], pos.v[1], pos.v[2]);
  return r;
}

// GJK + EPA penetration of the cores (crust = false) or of the rounded shapes.
inline CcdPenetration ccd_gjk_penetration(const ConvexPiece& a, const Pose& pa,
                                          const ConvexPiece& b, const Pose& pb, bool crust) {
  const CcdPair p(a, pa, b, pb, crust);
  ccd_real_t depth = 0.0;
  ccd_vec3_t dir{{0.0, 0.0, 0.0}};
  ccd_vec3_t pos{{0.0, 0.0, 0.0}};
  const int rc = ccdGJKPenetration(p.obj1(), p.obj2(), p.ccd(), &depth, &dir, &pos);
  return ccd_result(p, rc, depth, dir, pos);
}

// MPR penetration (Minkowski portal refinement) of the cores or the rounded shapes.
inline CcdPenetration ccd_mpr_penetration(const ConvexPiece& a, const Pose& pa,
                                          const ConvexPiece& b, const Pose& pb, bool crust) {
  const CcdPair p(a, pa, b, pb, crust);
  ccd_real_t depth = 0.0;
  ccd_vec3_t dir{{0.0, 0.0, 0.0}};
  ccd_vec3_t pos{{0.0, 0.0, 0.0}};
  const int rc = ccdMPRPenetration(p.obj1(), p.obj2(), p.ccd(), &depth, &dir, &pos);
  return ccd_result(p, rc, depth, dir, pos);
}

// Intersection tests only (no depth): libccd's GJK and MPR.
inline bool ccd_gjk_intersect(const ConvexPiece& a, const Pose& pa, const ConvexPiece& b,
                              const Pose& pb, bool crust) {
  const CcdPair p(a, pa, b, pb, crust);
  return ccdGJKIntersect(p.obj1(), p.obj2(), p.ccd()) != 0;
}

inline bool ccd_mpr_intersect(const ConvexPiece& a, const Pose& pa, const ConvexPiece& b,
                              const Pose& pb, bool crust) {
  const CcdPair p(a, pa, b, pb, crust);
  return ccdMPRIntersect(p.obj1(), p.obj2(), p.ccd()) != 0;
}

// Overlap of the projections of the cores on the line n (world, unit):
// max over B of x.n - min over A of x.n [m]. Translating B by -p n separates the
// cores, so this is an upper bound on their penetration depth for every n.
inline double core_overlap_along(const ConvexPiece& a, const Pose& pa, const ConvexPiece& b,
                                 const Pose& pb, const Vec3& n) {
  return support_core(b, pb, n).dot(n) - support_core(a, pa, -n).dot(n);
}

// Crust contact for intersecting cores (GJK's ContactStatus::CoresIntersect).
// The rounded shapes overlap by delta = r_a + r_b + p, where p is the penetration depth
// of the cores (for a convex CSO K, K + ball(r) is penetrated by the depth in K plus r).
// EPA gives the direction n; the depth and witness points are then polished by our
// GJK: B is translated out along n by core_overlap_along(n) + s, which leaves the cores
// a distance s apart with the origin in the Voronoi region of the penetrated face of
// the CSO, so the new GJK normal n' is that face's normal (exact for polytopes) and
// p = core_overlap_along(n') is evaluated from two support points. The smaller of the
// two bounds wins. libccd's own contact position is a vertex average of its polytope,
// not a witness point, so C is built from the GJK closest points (translated back),
// exactly as for separated cores. When libccd sees no overlap (cores touching within
// its tolerance, where its direction is a normalised near-zero vector), the
// centre-to-centre direction seeds the same polishing.
inline CrustContact ccd_crust_contact(const ConvexPiece& a, const Pose& pa, const ConvexPiece& b,
                                      const Pose& pb) {
  const CcdPenetration pen = ccd_gjk_penetration(a, pa, b, pb, false);
  Vec3 n = pen.normal;
  if (!pen.intersect || !(std::abs(n.squaredNorm() - 1.0) < 1e-6)) {
    n = pa.position - pb.position;
    n = n.squaredNorm() > 0.0 ? Vec3(n.normalized()) : Vec3(Vec3::UnitX());
  }
  double depth = core_overlap_along(a, pa, b, pb, n);

  const double reach = a.crust + b.crust;
  const double gap = reach > 0.0 ? reach : 1e-3 * (bounding_radius(a) + bounding_radius(b));
  const double shift = depth + gap;
  Pose pb_out = pb;
  pb_out.position -= shift * n;
  const GjkResult g = gjk_distance(a, pa, b, pb_out);

  CrustContact c;
  c.status = ContactStatus::Contact;
  if (g.intersecting) {
    c.delta = reach + depth;
    c.normal = n;
    c.point = pen.intersect ? pen.point : Vec3(0.5 * (pa.position + pb.position));
    return c;
  }
  if (const double d = core_overlap_along(a, pa, b, pb, g.normal); d <= depth) {
    depth = d;
    n = g.normal;
  }
  c.delta = reach + depth;
  c.normal = n;
  const Vec3 point_b = g.point_b + (pb.position - pb_out.position);
  c.point = 0.5 * ((g.point_a - a.crust * n) + (point_b + b.crust * n));
  return c;
}

}  // namespace tangle

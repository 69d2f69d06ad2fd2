// GJK distance between two convex cores and the crust contact rule (DESIGN.md
// decision 4).
//
// Algorithm: Gilbert-Johnson-Keerthi on the configuration space obstacle
// CSO = A - B, with the termination tests of G. van den Bergen, "A fast and robust
// GJK implementation for collision detection of convex objects", J. Graphics Tools
// 4(2), 1999: stop when the lower bound v.w/|v| is within a relative tolerance of the
// upper bound |v|, when a support point repeats, or when |v| stops decreasing. The
// sub-simplex solver is the Voronoi-region search of C. Ericson, "Real-Time Collision
// Detection" (2005) sec. 5.1.5 (triangle) and 5.1.6 (tetrahedron), with the face case
// computed as the projection of the origin onto the plane, which keeps the direction
// of v accurate when |v| is much smaller than the shapes.
//
// Units: SI (m). Frames: poses map local to world; the query runs in A's local frame
// (one transform fewer per iteration, coordinates of the size of the pair); the
// results are in world, the warm-start simplex in the pieces' local frames.
// Reads: two shapes (any type with support_core_local(shape, d)) and their poses.
// Writes: only the returned values. No heap, no exceptions.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <limits>

#include "kernels/convex_shapes.hpp"

namespace tangle {

// Tolerances, all relative to the size of the pair so they hold in SI for 1 mm grains
// as for 1 m boulders:
// - converged when |v|^2 - v.w <= kGjkRelTol2 |v|^2, i.e. the distance is known to a
//   relative 1e-14 and the direction of v to sqrt(2e-14) ~ 1.4e-7 rad (van den Bergen
//   eq. for the gap between the bounds; |v - v*|^2 <= |v|^2 - d^2);
// - cores intersect when |v| <= kGjkIntersectTol * max_i |y_i| over the simplex points
//   y_i, i.e. 1e-10 of the pair's size (3e-12 m for the 27 mm spacer boxes): below
//   that the direction of v is noise and the caller falls back to penetration depth;
// - kGjkMaxIterations bounds the loop; polytope pairs converge in well under 20
//   iterations, curved cores (cylinders) approach the tolerance linearly.
inline constexpr double kGjkRelTol2 = 1e-14;
inline constexpr double kGjkIntersectTol = 1e-10;
inline constexpr int kGjkMaxIterations = 64;

// Support point pairs of the final simplex, in the pieces' local frames: rigid motion
// keeps them points of the cores, so next step they are a valid warm start.
// 196 bytes; a contact cache that cannot afford it can keep the normal instead.
struct GjkSimplex {
  std::array<Vec3, 4> a_local;  // support points of core A, A's local frame [m]
  std::array<Vec3, 4> b_local;  // support points of core B, B's local frame [m]
  int count = 0;                // 0: empty (cold start)
};

struct GjkResult {
  double distance = 0.0;          // d between the cores [m]; 0 when intersecting
  Vec3 point_a = Vec3::Zero();    // closest point on core A, world [m]
  Vec3 point_b = Vec3::Zero();    // closest point on core B, world [m]
  Vec3 normal = Vec3::Zero();     // unit (point_a - point_b) / d, from B to A; 0 when intersecting
  bool intersecting = false;      // cores overlap (d == 0 up to kGjkIntersectTol)
  int iterations = 0;             // support point evaluations
  GjkSimplex simplex;             // final simplex, for warm-starting the next query
};

namespace gjk_detail {

// A simplex vertex: y = a - b in A's frame, with a (A local) and b (B local).
struct Vertex {
  Vec3 y;
  Vec3 a;
  Vec3 b;
};

struct Simplex {
  std::array<Vertex, 4> v;
  int count = 0;
};

// Closest point of a simplex to the origin: the point, the supporting sub-simplex
// (indices into the input) and its barycentric weights.
struct Closest {
  Vec3 v;
  std::array<double, 4> lambda;
  std::array<std::uint8_t, 4> index;
  int count;
  bool inside;  // origin inside the tetrahedron
};

inline void set_vertex(const Simplex& s, int i, Closest& c) {
  c.v = s.v[i].y;
  c.lambda[0] = 1.0;
  c.index[0] = std::uint8_t(i);
  c.count = 1;
}

// Segment y_i y_j: clamp the projection parameter of the origin (Ericson 5.1.2).
inline void solve_segment(const Simplex& s, int i, int j, Closest& c) {
  const Vec3& p = s.v[i].y;
  const Vec3 e = s.v[j].y - p;
  const double ee = e.squaredNorm();
  const double t = ee > 0.0 ? -p.dot(e) / ee : 0.0;
  if (t <= 0.0) return set_vertex(s, i, c);
  if (t >= 1.0) return set_vertex(s, j, c);
  c.v = p + t * e;
  c.lambda[0] = 1.0 - t;
  c.lambda[1] = t;
  c.index[0] = std::uint8_t(i);
  c.index[1] = std::uint8_t(j);
  c.count = 2;
}

// Triangle y_i y_j y_k: Voronoi regions of Ericson 5.1.5 (ClosestPtPointTriangle with
// p = origin). Returns the squared distance.
inline double solve_triangle(const Simplex& s, int i, int j, int k, Closest& c) {
  const Vec3& a = s.v[i].y;
  const Vec3& b = s.v[j].y;
  const Vec3& cc = s.v[k].y;
  const Vec3 ab = b - a;
  const Vec3 ac = cc - a;
  const double d1 = -ab.dot(a);
  const double d2 = -ac.dot(a);
  if (d1 <= 0.0 && d2 <= 0.0) {
    set_vertex(s, i, c);
    return c.v.squaredNorm();
  }
  const double d3 = -ab.dot(b);
  const double d4 = -ac.dot(b);
  if (d3 >= 0.0 && d4 <= d3) {
    set_vertex(s, j, c);
    return c.v.squaredNorm();
  }
  const double d5 = -ab.dot(cc);
  const double d6 = -ac.dot(cc);
  if (d6 >= 0.0 && d5 <= d6) {
    set_vertex(s, k, c);
    return c.v.squaredNorm();
  }
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0) {
    solve_segment(s, i, j, c);
    return c.v.squaredNorm();
  }
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0) {
    solve_segment(s, i, k, c);
    return c.v.squaredNorm();
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0.0 && d4 - d3 >= 0.0 && d5 - d6 >= 0.0) {
    solve_segment(s, j, k, c);
    return c.v.squaredNorm();
  }
  // Face region. va + vb + vc = |ab x ac|^2 (Lagrange identity); a sliver whose
  // normal is lost in rounding has no trustworthy face region, so take its best edge.
  const Vec3 n = ab.cross(ac);
  const double nn = n.squaredNorm();
  const double sum = va + vb + vc;
  if (!(nn > 1e-24 * ab.squaredNorm() * ac.squaredNorm()) || !(sum > 0.0)) {
    Closest e;
    solve_segment(s, i, j, c);
    double best = c.v.squaredNorm();
    solve_segment(s, i, k, e);
    if (double d = e.v.squaredNorm(); d < best) {
      best = d;
      c = e;
    }
    solve_segment(s, j, k, e);
    if (double d = e.v.squaredNorm(); d < best) {
      best = d;
      c = e;
    }
    return best;
  }
  // Projection of the origin onto the plane: its direction is n itself, exact to
  // rounding, whereas a + v ab + w ac loses digits when |v| << |a|.
  c.v = (n.dot(a) / nn) * n;
  c.lambda[0] = va / sum;
  c.lambda[1] = vb / sum;
  c.lambda[2] = vc / sum;
  c.index[0] = std::uint8_t(i);
  c.index[1] = std::uint8_t(j);
  c.index[2] = std::uint8_t(k);
  c.count = 3;
  return c.v.squaredNorm();
}

// Tetrahedron: test every face whose plane has the origin on the far side from the
// fourth vertex (Ericson 5.1.6); none such means the origin is inside. A face of a
// flat tetrahedron cannot decide sides, so it is tested too.
inline void solve_tetrahedron(const Simplex& s, Closest& c) {
  static constexpr int kFaces[4][4] = {{0, 1, 2, 3}, {0, 1, 3, 2}, {0, 2, 3, 1}, {1, 2, 3, 0}};
  double best = std::numeric_limits<double>::infinity();
  bool inside = true;
  for (const auto& f : kFaces) {
    const Vec3& a = s.v[f[0]].y;
    const Vec3 n = (s.v[f[1]].y - a).cross(s.v[f[2]].y - a);
    const double side_origin = -n.dot(a);
    const Vec3 ad = s.v[f[3]].y - a;
    const double side_opposite = n.dot(ad);
    const bool flat = std::abs(side_opposite) <= 1e-12 * n.norm() * ad.norm();
    if (!flat && side_origin * side_opposite > 0.0) continue;
    inside = false;
    Closest t;
    const double d = solve_triangle(s, f[0], f[1], f[2], t);
    if (d < best) {
      best = d;
      c = t;
    }
  }
  c.inside = inside;
  if (inside) {
    c.v = Vec3::Zero();
    c.count = 4;
    for (int i = 0; i < 4; ++i) {
      c.index[i] = std::uint8_t(i);
      c.lambda[i] = 0.25;
    }
  }
}

inline Closest solve(const Simplex& s) {
  Closest c;
  c.inside = false;
  switch (s.count) {
    case 1:
      set_vertex(s, 0, c);
      break;
    case 2:
      solve_segment(s, 0, 1, c);
      break;
    case 3:
      solve_triangle(s, 0, 1, 2, c);
      break;
    default:
      solve_tetrahedron(s, c);
      break;
  }
  return c;
}

// Keeps the supporting vertices in place; the solvers list indices in increasing
// order, so the compaction never overwrites a vertex it still needs.
inline void reduce(Simplex& s, const Closest& c) {
  for (int i = 0; i < c.count; ++i)
    if (c.index[i] != i) s.v[i] = s.v[c.index[i]];
  s.count = c.count;
}

inline double max_norm2(const Simplex& s) {
  double m = 0.0;
  for (int i = 0; i < s.count; ++i) m = std::max(m, s.v[i].y.squaredNorm());
  return m;
}

template <class ShapeA, class ShapeB>
GjkResult gjk_run(const ShapeA& shape_a, const Pose& pa, const ShapeB& shape_b, const Pose& pb,
                  const GjkSimplex* warm, const Vec3* normal_hint) {
  // B relative to A: x_A = R x_B + t.
  const Mat3 ra_t = pa.rotation.transpose();
  const Mat3 r = ra_t * pb.rotation;
  const Vec3 t = ra_t * (pb.position - pa.position);

  // Support point of the CSO A - B in direction d (A frame).
  auto support = [&](const Vec3& d) {
    Vertex w;
    w.a = support_core_local(shape_a, d);
    w.b = support_core_local(shape_b, -(r.transpose() * d));
    w.y = w.a - (r * w.b + t);
    return w;
  };

  GjkResult out;
  Simplex cur;
  Closest sol;
  bool intersecting = false;
  int iterations = 0;

  if (warm != nullptr && warm->count > 0) {
    cur.count = warm->count;
    for (int i = 0; i < cur.count; ++i) {
      cur.v[i].a = warm->a_local[i];
      cur.v[i].b = warm->b_local[i];
      cur.v[i].y = cur.v[i].a - (r * cur.v[i].b + t);
    }
  } else {
    // First direction: from A's centre towards B's (A - B points the other way), or
    // the previous normal; -v is the search direction.
    Vec3 d = t;
    if (normal_hint != nullptr) d = -(ra_t * *normal_hint);
    if (!(d.squaredNorm() > 0.0)) d = Vec3::UnitX();
    cur.v[0] = support(d);
    cur.count = 1;
    iterations = 1;
  }
  sol = solve(cur);
  if (sol.inside)
    intersecting = true;
  else
    reduce(cur, sol);
  Vec3 v = sol.v;
  double vv = v.squaredNorm();
  if (!intersecting && vv <= kGjkIntersectTol * kGjkIntersectTol * max_norm2(cur)) intersecting = true;

  while (!intersecting && iterations < kGjkMaxIterations) {
    const Vertex w = support(-v);
    ++iterations;
    // Van den Bergen's test: |v| - v.w/|v| bounds |v| - d from above.
    if (vv - v.dot(w.y) <= kGjkRelTol2 * vv) break;
    // A repeated support point means the simplex already spans the closest feature;
    // comparing the local points is exact because they are recomputed bit for bit.
    bool repeated = false;
    for (int i = 0; i < cur.count; ++i)
      repeated = repeated || (cur.v[i].a == w.a && cur.v[i].b == w.b);
    if (repeated) break;

    cur.v[cur.count++] = w;
    const Closest c = solve(cur);
    if (c.inside) {
      sol = c;
      intersecting = true;
      break;
    }
    const double vv_new = c.v.squaredNorm();
    // |v| must strictly decrease; when rounding stalls it, the previous simplex is the
    // answer (van den Bergen sec. 4.1).
    if (!(vv_new < vv)) {
      --cur.count;
      break;
    }
    reduce(cur, c);
    sol = c;
    v = c.v;
    vv = vv_new;
    if (vv <= kGjkIntersectTol * kGjkIntersectTol * max_norm2(cur)) {
      intersecting = true;
      break;
    }
  }

  out.iterations = iterations;
  out.intersecting = intersecting;
  out.simplex.count = cur.count;
  for (int i = 0; i < cur.count; ++i) {
    out.simplex.a_local[i] = cur.v[i].a;
    out.simplex.b_local[i] = cur.v[i].b;
  }
  if (intersecting) {
    out.distance = 0.0;
    const Vec3 c = pa.position + pa.rotation * (0.5 * (cur.v[0].a + r * cur.v[0].b + t));
    out.point_a = c;
    out.point_b = c;
    return out;
  }
  // After reduce() the simplex holds exactly the supporting vertices, in sol's order.
  Vec3 a_pt = Vec3::Zero();
  Vec3 b_pt = Vec3::Zero();
  for (int i = 0; i < cur.count; ++i) {
    a_pt += sol.lambda[i] * cur.v[i].a;
    b_pt += sol.lambda[i] * cur.v[i].b;
  }
  const double dist = std::sqrt(vv);
  out.distance = dist;
  out.point_a = pa.position + pa.rotation * a_pt;
  out.point_b = pa.position + pa.rotation * (r * b_pt + t);
  out.normal = pa.rotation * (v / dist);
  return out;
}

}  // namespace gjk_detail

// Cold query: the first search direction joins the two local origins.
template <class ShapeA, class ShapeB>
GjkResult gjk_distance(const ShapeA& a, const Pose& pa, const ShapeB& b, const Pose& pb) {
  return gjk_detail::gjk_run(a, pa, b, pb, nullptr, nullptr);
}

// Warm query from last step's simplex (GjkResult::simplex); an empty one is a cold start.
template <class ShapeA, class ShapeB>
GjkResult gjk_distance(const ShapeA& a, const Pose& pa, const ShapeB& b, const Pose& pb,
                       const GjkSimplex& warm) {
  return gjk_detail::gjk_run(a, pa, b, pb, &warm, nullptr);
}

// Warm query from a direction only: `normal_hint` is last step's unit normal from B to
// A (world), the cheap cache when the simplex is not kept.
template <class ShapeA, class ShapeB>
GjkResult gjk_distance_from_normal(const ShapeA& a, const Pose& pa, const ShapeB& b,
                                   const Pose& pb, const Vec3& normal_hint) {
  return gjk_detail::gjk_run(a, pa, b, pb, nullptr, &normal_hint);
}

// ---- Contact rule of DESIGN.md decision 4 ----

enum class ContactStatus : std::uint8_t {
  Separated,       // d >= r_a + r_b: no contact
  Contact,         // d < r_a + r_b: delta, normal and point are set
  CoresIntersect,  // cores overlap: GJK has no normal; use ccd_crust_contact (ccd_fallback.hpp)
};

struct CrustContact {
  ContactStatus status = ContactStatus::Separated;
  double delta = 0.0;            // normal overlap delta_n = r_a + r_b - d [m]
  Vec3 normal = Vec3::Zero();    // unit, from B to A (world)
  Vec3 point = Vec3::Zero();     // contact point C, world [m]
};

// Crust contact from the core distance: contact when d < r_a + r_b, overlap
// delta = r_a + r_b - d, normal along the closest-point direction, and C the midpoint
// of the surface points s_a = p_a - r_a n and s_b = p_b + r_b n.
inline CrustContact crust_contact(const GjkResult& g, double crust_a, double crust_b) {
  CrustContact c;
  if (g.intersecting) {
    c.status = ContactStatus::CoresIntersect;
    return c;
  }
  const double reach = crust_a + crust_b;
  if (!(g.distance < reach)) return c;
  c.status = ContactStatus::Contact;
  c.delta = reach - g.distance;
  c.normal = g.normal;
  c.point = 0.5 * ((g.point_a - crust_a * g.normal) + (g.point_b + crust_b * g.normal));
  return c;
}

}  // namespace tangle

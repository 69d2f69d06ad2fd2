// GJK distance between two convex cores and the crust contact rule (DESIGN.md
// decision 4).
//
// Algorithm: Gilbert-Johnson-Keerthi on the configuration space obstacle
// CSO = A - B, with the termination tests of G. van den Bergen, "A fast and robust
// GJK implementation for collision detection of convex objects", J. Graphics Tools
// 4(2), 1999: stop when the lower bound v.w/|v| is within a relative tolerance of the
// upper bound |v|, when a support point repeats, or when |v| stops decreasing. The
// sub-simplex solver is the signed-volumes method of M. Montanari, N. Petrinic,
// E. Barbieri, "Improving the GJK algorithm for faster and more reliable distance
// queries between convex objects", ACM Trans. Graph. 36(3), 2017: barycentric weights
// as signed lengths, areas and volumes in the best-conditioned projection. The
// rejected alternative, Johnson's / Ericson's weights from products of dot products,
// squares the condition number: on the slim triangles GJK builds against curved
// cores (cylinders) it put the closest points millimetres off in our tests. v is a
// convex combination of CSO points, so |v| never undershoots the distance by more
// than rounding (eps times the pair's size, which also bounds its direction error).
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
#include <cstring>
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
// - a stalled search restarts (see gjk_run) at most kGjkMaxRestarts times and only
//   while |v|^2 - v.w exceeds its rounding noise 32 eps |v| |w| (kGjkNoise2 is the
//   square of the factor);
// - kGjkMaxIterations bounds the loop, restarts included; polytope pairs converge in
//   well under 20 iterations, curved cores (cylinders) approach the tolerance
//   linearly, about a factor 4 in the gap per iteration.
inline constexpr double kGjkRelTol2 = 1e-14;
inline constexpr double kGjkIntersectTol = 1e-10;
inline constexpr int kGjkMaxIterations = 128;
inline constexpr int kGjkMaxRestarts = 3;
inline constexpr double kGjkNoise2 =
    1024.0 * std::numeric_limits<double>::epsilon() * std::numeric_limits<double>::epsilon();

// Support point pairs of the final simplex, in the pieces' local frames: rigid motion
// keeps them points of the cores, so next step they are a valid warm start (200
// bytes). A warm start from last step's normal alone was measured and dropped: it
// took more iterations than a cold start (6.1 against 5.1 for the spacer boxes),
// because a face's vertices tie along its own normal and the simplex that spans the
// closest feature, the actual work of GJK, must be rebuilt anyway.
struct GjkSimplex {
  std::array<Vec3, 4> a_local;  // support points of core A, A's local frame [m]
  std::array<Vec3, 4> b_local;  // support points of core B, B's local frame [m]
  int count = 0;                // 0: empty (cold start)
};
static_assert(sizeof(GjkSimplex) <= 200, "GjkSimplex is kept per contact: keep it small");

struct GjkResult {
  double distance = 0.0;        // d between the cores [m]; 0 when intersecting
  Vec3 point_a = Vec3::Zero();  // closest point on core A, world [m]
  Vec3 point_b = Vec3::Zero();  // closest point on core B, world [m]
  Vec3 normal = Vec3::Zero();   // unit (point_a - point_b) / d, from B to A; 0 when intersecting
  bool intersecting = false;    // cores overlap (d == 0 up to kGjkIntersectTol)
  int iterations = 0;           // support point evaluations
  GjkSimplex simplex;           // final simplex, for warm-starting the next query
};

// The index of the largest |x_i| (the first of equals); also the patch code's.
inline int largest_abs(const Vec3& x) {
  const Vec3 a = x.cwiseAbs();
  return a.x() >= a.y() ? (a.x() >= a.z() ? 0 : 2) : (a.y() >= a.z() ? 1 : 2);
}

namespace gjk_detail {

// A simplex vertex: the CSO point y = a - (R b + t) in A's frame, with a (A local),
// b (B local) and bw = R b. Edges between vertices are formed as
// (a_j - a_i) - (bw_j - bw_i): the translation t cancels exactly and so does bw when
// both points come from the same vertex of B, so an edge between two nearby support
// points (the slivers GJK builds against curved cores) keeps its digits, whereas
// y_j - y_i would inherit the rounding of |y|, the size of the whole pair.
struct Vertex {
  Vec3 y;
  Vec3 a;
  Vec3 b;
  Vec3 bw;
};

struct Simplex {
  std::array<Vertex, 4> v;
  int count = 0;
};

inline Vec3 edge(const Simplex& s, int i, int j) {
  return (s.v[j].a - s.v[i].a) - (s.v[j].bw - s.v[i].bw);
}

// Closest point of a simplex to the origin: the point, the supporting sub-simplex
// (indices into the input) and its barycentric weights.
struct Closest {
  // Initialised, though every solver sets what it uses: a copy (keep_closer) reads the
  // unused weights too, which GCC flags once the solvers are inlined into the step.
  Vec3 v = Vec3::Zero();
  std::array<double, 4> lambda{};
  std::array<std::uint8_t, 4> index{};
  int count = 0;
  bool inside = false;  // origin inside the tetrahedron
};

inline void set_vertex(const Simplex& s, int i, Closest& c) {
  c.v = s.v[i].y;
  c.lambda[0] = 1.0;
  c.index[0] = std::uint8_t(i);
  c.count = 1;
}

inline bool same_sign(double a, double b) { return (a > 0.0 && b > 0.0) || (a < 0.0 && b < 0.0); }

// Keeps in c the closer of c and a candidate solution e.
inline void keep_closer(Closest& c, double& best, const Closest& e) {
  const double d = e.v.squaredNorm();
  if (d < best) {
    best = d;
    c = e;
  }
}

// S1D: segment y_i y_j (i < j): the origin's projection parameter on the line, which
// is also the barycentric weight of y_j.
inline void solve_segment(const Simplex& s, int i, int j, Closest& c) {
  const Vec3& a = s.v[i].y;
  const Vec3 t = edge(s, i, j);
  const double tt = t.squaredNorm();
  const double u = tt > 0.0 ? -a.dot(t) / tt : 0.0;
  if (!(u > 0.0)) return set_vertex(s, i, c);
  if (!(u < 1.0)) return set_vertex(s, j, c);
  c.v = a + u * t;
  c.lambda[0] = 1.0 - u;
  c.lambda[1] = u;
  c.index[0] = std::uint8_t(i);
  c.index[1] = std::uint8_t(j);
  c.count = 2;
}

// S2D: triangle y_i y_j y_k (i < j < k), in coordinates relative to y_i. The origin
// is projected on the plane and its barycentric weights are signed areas in the
// coordinate plane where the triangle's projection is largest. skip_ij: the caller
// already holds the closest point of edge y_i y_j. Returns |v|^2.
inline double solve_triangle(const Simplex& s, int i, int j, int k, Closest& c, bool skip_ij) {
  const Vec3& a = s.v[i].y;
  const Vec3 ab = edge(s, i, j);
  const Vec3 ac = edge(s, i, k);
  const Vec3 n = ab.cross(ac);
  const double nn = n.squaredNorm();
  double best = std::numeric_limits<double>::infinity();
  Closest e;
  if (nn > 1e-24 * ab.squaredNorm() * ac.squaredNorm()) {
    // q: the origin's projection on the plane, relative to y_i.
    const Vec3 q = (n.dot(a) / nn) * n - a;
    const int drop = largest_abs(n);
    const int x = (drop + 1) % 3;
    const int y = (drop + 2) % 3;
    auto cross2 = [x, y](const Vec3& p, const Vec3& r) { return p[x] * r[y] - p[y] * r[x]; };
    const double mu = cross2(ab, ac);
    const double wa = cross2(ab - q, ac - q);
    const double wb = cross2(q, ac);
    const double wc = cross2(ab, q);
    if (same_sign(mu, wa) && same_sign(mu, wb) && same_sign(mu, wc)) {
      // v as a convex combination: it stays a CSO point to rounding, so |v| never
      // undershoots the distance and stalls GJK early.
      const double sum = wa + wb + wc;
      c.lambda[0] = wa / sum;
      c.lambda[1] = wb / sum;
      c.lambda[2] = wc / sum;
      c.v = a + c.lambda[1] * ab + c.lambda[2] * ac;
      c.index[0] = std::uint8_t(i);
      c.index[1] = std::uint8_t(j);
      c.index[2] = std::uint8_t(k);
      c.count = 3;
      return c.v.squaredNorm();
    }
  }
  // Outside, or a sliver whose normal is lost in rounding: the best edge. Montanari et
  // al. test only the edges opposite the wrong-sign weights, but on the slim
  // triangles built against curved cores those signs are noise and the chosen edge
  // can miss the previous closest point, which stalls GJK before it converges (seen:
  // 1e-5 rad normals). All three edges cost little more.
  if (!skip_ij) {
    solve_segment(s, i, j, e);
    keep_closer(c, best, e);
  }
  solve_segment(s, i, k, e);
  keep_closer(c, best, e);
  solve_segment(s, j, k, e);
  keep_closer(c, best, e);
  return best;
}

// S3D: tetrahedron, in coordinates relative to y_0. The origin's barycentric weights
// are the signed volumes of the tetrahedra with the origin in place of each vertex;
// all of the sign of the whole volume means inside. Otherwise all faces are tested
// (for the reason given in S2D: against curved cores the new support point lies
// almost in the plane of the old triangle and the volume signs are noise); with
// `prev`, the closest point of face y0 y1 y2 (GJK's previous answer), only the three
// faces through y3 are.
inline void solve_tetrahedron(const Simplex& s, const Closest* prev, Closest& c) {
  static constexpr int kFaces[4][3] = {{0, 1, 3}, {0, 2, 3}, {1, 2, 3}, {0, 1, 2}};
  const Vec3 e1 = edge(s, 0, 1), e2 = edge(s, 0, 2), e3 = edge(s, 0, 3);
  const Vec3 o = -s.v[0].y;
  auto volume = [](const Vec3& p, const Vec3& q, const Vec3& r, const Vec3& t) {
    return (q - p).dot((r - p).cross(t - p));
  };
  const Vec3 zero = Vec3::Zero();
  const double vol = e1.dot(e2.cross(e3));
  const std::array<double, 4> w = {volume(o, e1, e2, e3), volume(zero, o, e2, e3),
                                   volume(zero, e1, o, e3), volume(zero, e1, e2, o)};
  const bool flat = !(std::abs(vol) > 1e-12 * e1.norm() * e2.norm() * e3.norm());
  if (!flat && same_sign(vol, w[0]) && same_sign(vol, w[1]) && same_sign(vol, w[2]) &&
      same_sign(vol, w[3])) {
    c.inside = true;
    c.v = Vec3::Zero();
    c.count = 4;
    for (int m = 0; m < 4; ++m) {
      c.index[m] = std::uint8_t(m);
      c.lambda[m] = w[m] / vol;
    }
    return;
  }
  double best = std::numeric_limits<double>::infinity();
  Closest e;
  if (prev != nullptr) keep_closer(c, best, *prev);
  for (int f = 0; f < (prev != nullptr ? 3 : 4); ++f) {
    // Through y3 the edge of the old face is covered by prev.
    solve_triangle(s, kFaces[f][0], kFaces[f][1], kFaces[f][2], e, prev != nullptr && f < 3);
    keep_closer(c, best, e);
  }
}

// Closest point of the simplex. prev: the closest point of the simplex without its
// last vertex (the previous GJK answer, indices 0..count-2), which spares the
// sub-simplices that do not contain the new vertex; null for a full solve.
inline Closest solve(const Simplex& s, const Closest* prev) {
  Closest c;
  switch (s.count) {
    case 1:
      set_vertex(s, 0, c);
      break;
    case 2:
      solve_segment(s, 0, 1, c);
      break;
    case 3: {
      const double d = solve_triangle(s, 0, 1, 2, c, prev != nullptr);
      if (prev != nullptr && c.count < 3 && prev->v.squaredNorm() < d) c = *prev;
      break;
    }
    default:
      solve_tetrahedron(s, prev, c);
      break;
  }
  return c;
}

// Keeps the supporting vertices in place and renumbers c to match; the solvers list
// indices in increasing order, so the compaction never overwrites a vertex it still
// needs.
inline void reduce(Simplex& s, Closest& c) {
  for (int i = 0; i < c.count; ++i) {
    if (c.index[i] != i) s.v[i] = s.v[c.index[i]];
    c.index[i] = std::uint8_t(i);
  }
  s.count = c.count;
}

inline double max_norm2(const Simplex& s) {
  double m = 0.0;
  for (int i = 0; i < s.count; ++i) m = std::max(m, s.v[i].y.squaredNorm());
  return m;
}

template <class ShapeA, class ShapeB>
GjkResult gjk_run(const ShapeA& shape_a, const Pose& pa, const ShapeB& shape_b, const Pose& pb,
                  const GjkSimplex* warm) {
  // B relative to A: x_A = R x_B + t.
  const Mat3 ra_t = pa.rotation.transpose();
  const Mat3 r = ra_t * pb.rotation;
  const Vec3 t = ra_t * (pb.position - pa.position);

  // Support point of the CSO A - B in direction d (A frame).
  auto support = [&](const Vec3& d) {
    Vertex w;
    w.a = support_core_local(shape_a, d);
    w.b = support_core_local(shape_b, -(r.transpose() * d));
    w.bw = r * w.b;
    w.y = w.a - (w.bw + t);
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
      cur.v[i].bw = r * cur.v[i].b;
      cur.v[i].y = cur.v[i].a - (cur.v[i].bw + t);
    }
  } else {
    // First search direction: from A's centre towards B's.
    Vec3 d = t;
    if (!(d.squaredNorm() > 0.0)) d = Vec3::UnitX();
    cur.v[0] = support(d);
    cur.count = 1;
    iterations = 1;
  }
  sol = solve(cur, nullptr);
  if (sol.inside)
    intersecting = true;
  else
    reduce(cur, sol);
  Vec3 v = sol.v;
  double vv = v.squaredNorm();
  if (!intersecting && vv <= kGjkIntersectTol * kGjkIntersectTol * max_norm2(cur))
    intersecting = true;

  // Best stalled answer, kept across restarts (see below).
  Simplex best_cur;
  Closest best_sol = sol;
  double best_vv = std::numeric_limits<double>::infinity();
  int restarts = 0;

  while (!intersecting && iterations < kGjkMaxIterations) {
    const Vertex w = support(-v);
    ++iterations;
    // Van den Bergen's test: |v| - v.w/|v| bounds |v| - d from above.
    const double gap = vv - v.dot(w.y);
    if (gap <= kGjkRelTol2 * vv) break;
    // A repeated support point means the simplex already spans the closest feature;
    // comparing the local points is exact because they are recomputed bit for bit.
    bool repeated = false;
    for (int i = 0; i < cur.count; ++i)
      repeated = repeated || (cur.v[i].a == w.a && cur.v[i].b == w.b);
    if (repeated) break;

    cur.v[cur.count++] = w;
    Closest c = solve(cur, &sol);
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
      // Against a curved core GJK crawls along the surface and can stall on a sliver
      // simplex (two support points 1e-13 m apart) with the bounds still 1e-10 apart,
      // i.e. a normal only good to ~1e-5 rad. A fresh simplex from the latest support
      // point converges past that. A gap within the rounding noise of v.w (the new
      // point's own rounding, ~eps |v| |w|) is a polytope face seen from another of
      // its vertices: nothing to gain there.
      if (restarts < kGjkMaxRestarts && gap * gap > kGjkNoise2 * vv * w.y.squaredNorm()) {
        ++restarts;
        if (vv < best_vv) {
          best_cur = cur;
          best_sol = sol;
          best_vv = vv;
        }
        cur.v[0] = w;
        cur.count = 1;
        sol = solve(cur, nullptr);
        v = sol.v;
        vv = v.squaredNorm();
        continue;
      }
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

  if (!intersecting && best_vv < vv) {
    cur = best_cur;
    sol = best_sol;
    vv = best_vv;
    v = sol.v;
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
  return gjk_detail::gjk_run(a, pa, b, pb, nullptr);
}

// Warm query from last step's simplex (GjkResult::simplex); an empty one is a cold start.
template <class ShapeA, class ShapeB>
GjkResult gjk_distance(const ShapeA& a, const Pose& pa, const ShapeB& b, const Pose& pb,
                       const GjkSimplex& warm) {
  return gjk_detail::gjk_run(a, pa, b, pb, &warm);
}

// ---- Contact rule of DESIGN.md decision 4 ----

enum class ContactStatus : std::uint8_t {
  Separated,       // d >= r_a + r_b: no contact
  Contact,         // d < r_a + r_b: delta, normal and point are set
  CoresIntersect,  // cores overlap: GJK has no normal; use ccd_crust_contact (ccd_fallback.hpp)
};

// What a flat contact's patch (src/contacts/contact_patch.hpp) gives besides its
// point: a second moment about the point, T = int w (y - C)(y - C)^T dA with
// int w dA = 1 (w: the overlap polygon's area, or the penetration weights), in world:
// a symmetric tensor in the contact plane [m^2]. T = 0 for a point contact.
struct PatchMoments {
  double xx = 0, xy = 0, xz = 0, yy = 0, yz = 0, zz = 0;
  Mat3 matrix() const { return (Mat3() << xx, xy, xz, xy, yy, yz, xz, yz, zz).finished(); }
  double trace() const { return xx + yy + zz; }
  void scale(double w) { xx *= w; xy *= w; xz *= w; yy *= w; yz *= w; zz *= w; }
};

// (Its implicit copy copies edge_bytes whether set or not, which unsigned char may do; GCC's
// -Wmaybe-uninitialized flags each such copy, so it is off for this struct.)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
struct CrustContact {
  ContactStatus status = ContactStatus::Separated;
  bool patch = false;          // a polytope contact whose patch torques apply (moments may be 0)
  // A face-to-face contact of box cores (contact_patch.hpp), for the one bed of a plane
  // (system.cpp): the faces of A's and B's cores (index 2 axis + (outward sign > 0);
  // -1: none); bed_ip, bed_area, bed_moments below.
  std::int8_t face_a = -1, face_b = -1;
  std::int8_t ref_b = 0;  // the reference face is B's (1) or A's (0)
  double delta = 0.0;          // normal overlap delta_n = r_a + r_b - d [m]
  Vec3 normal = Vec3::Zero();  // unit, from B to A (world)
  Vec3 point = Vec3::Zero();   // contact point C, world [m]
  PatchMoments moments;        // patch second moment about C [m^2]; 0 for a point contact
  double w_bed = 0.0;          // weight of the patch's bed overlap in delta (contact_patch.hpp)
  // The part of delta that the patch's bed and line bed carry (apply_patch); the rest,
  // delta - patch_part, is the point rule's (the closest points'). 0 for a point contact.
  double patch_part = 0.0;
  // The bed of a face-to-face contact (delta's bed part is w_bed bed_ip / bed_area): its
  // integral of p+ [m^3] and overlap area [m^2] (0: the faces face each other but their
  // patch is empty), and its part of `moments` (weighted by w_bed).
  double bed_ip = 0.0, bed_area = 0.0;
  PatchMoments bed_moments;
  // delta's bed part, w_bed bed_ip / bed_area (where bed_area > 0).
  double bed_part() const { return w_bed * bed_ip / bed_area; }
  // The torque on the incident core of a patch blending its bed, line bed and point rule,
  // per unit k_n [m^2] (contact_patch.hpp, apply_patch): the weights' gradients times the
  // parts' energies' differences; 0 elsewhere (its opposite acts on the reference core).
  Vec3 blend_torque = Vec3::Zero();
  // The force on A of a box-box patch blending its two views (contact_patch.hpp,
  // box_box_patch), per unit k_n [m^2], applied at the point; 0 elsewhere.
  Vec3 blend_force = Vec3::Zero();
  // The bed's tangential elastic force on A and its moment about the point, per unit k_n
  // (contact_patch.hpp, ref_edges_add): edge_k2 edge_n2 - edge_k0 edge_n0 [m^2], and
  // edge_k2 edge_m2 - edge_k0 edge_m0 [m^3] (edge_force, edge_torque). The reference edges'
  // sums edge_n2, edge_m2
  // carry the bed's weight; edge_k2 = 1 / (2 A), edge_k0 = <p+^2> / (2 A) with A and
  // <p+^2> the bed's (the plane's one bed, system.cpp, sets them for the union); bed_ipp
  // is the bed's w_bed int p+^2 dA [m^4]. All 0 where there is no bounded bed.
  // The bed pushes along the reference face's normal, not along `normal` (GJK's, which may
  // lie off it by up to the faces' tilt): edge_n2 also takes back the bed's force's part
  // across the reference normal (set_bed_edges).
  // The four sums (edge(kEdgeN0) ...) are set where edge_k2 is (set_bed_edges) and read
  // only there: elsewhere their bytes are left unset (zeroing them for every piece pair,
  // most of which never touch, cost about 4 % of the dense cross step), so they are kept as
  // bytes, which may be copied unset.
  double bed_ipp = 0.0, edge_k0 = 0.0, edge_k2 = 0.0;
  enum EdgeSum : int { kEdgeN0 = 0, kEdgeM0 = 1, kEdgeN2 = 2, kEdgeM2 = 3 };
  Vec3 edge(int k) const {
    Vec3 v;
    std::memcpy(v.data(), edge_bytes + k * sizeof(double[3]), sizeof(double[3]));
    return v;
  }
  void set_edge(int k, const Vec3& v) {
    std::memcpy(edge_bytes + k * sizeof(double[3]), v.data(), sizeof(double[3]));
  }
  // The bed's tangential force on A and its moment about the point, per unit k_n (0 where
  // edge_k2 is).
  Vec3 edge_force() const {
    return edge_k2 > 0.0 ? Vec3(edge_k2 * edge(kEdgeN2) - edge_k0 * edge(kEdgeN0)) : Vec3::Zero();
  }
  Vec3 edge_torque() const {
    return edge_k2 > 0.0 ? Vec3(edge_k2 * edge(kEdgeM2) - edge_k0 * edge(kEdgeM0)) : Vec3::Zero();
  }
  unsigned char edge_bytes[4 * sizeof(double[3])];
};
#pragma GCC diagnostic pop

// Crust contact from the core distance: contact when d < r_a + r_b, overlap
// delta = r_a + r_b - d, normal along the closest-point direction, and C the midpoint
// of the surface points s_a = p_a - r_a n and s_b = p_b + r_b n.
// Into c, a default (Separated) CrustContact: the narrow phase builds its contact in
// the caller's slot this way (through a returned value it was one more copy of the
// whole contact per piece pair, measured at 1.3 % of the dense packing's cross step).
inline void crust_contact(const GjkResult& g, double crust_a, double crust_b, CrustContact& c) {
  if (g.intersecting) {
    c.status = ContactStatus::CoresIntersect;
    return;
  }
  const double reach = crust_a + crust_b;
  if (!(g.distance < reach)) return;
  c.status = ContactStatus::Contact;
  c.delta = reach - g.distance;
  c.normal = g.normal;
  c.point = 0.5 * ((g.point_a - crust_a * g.normal) + (g.point_b + crust_b * g.normal));
}

inline CrustContact crust_contact(const GjkResult& g, double crust_a, double crust_b) {
  CrustContact c;
  crust_contact(g, crust_a, crust_b, c);
  return c;
}

}  // namespace tangle

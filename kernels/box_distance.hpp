// Exact distance of two separated box cores whose closest features are a face of one
// and a vertex (or an edge, or a face) of the other, or an edge of each, in closed
// form: the fast path of the narrow phase for the persistent contacts of glued boxes
// (DESIGN.md decision 4), ahead of GJK.
//
// Why it is exact. For convex A and B and any unit axis u, the distance d(A, B) is at
// least the gap between their projections on u: |p - q| >= (p - q).u for all p in A,
// q in B. So a pair of points p in A, q in B with p - q along u and |p - q| equal to
// that gap are closest points, and the gap is d. Two such witnesses:
//  - u the outward normal of a face F of B, p* A's deepest vertex along -u: if its foot
//    q* on F's plane lies inside F, then q* is in B and |p* - q*| is the gap on u;
//  - u the cross product of an edge direction of each box, the two edges extreme along
//    u: if the closest points of their lines lie inside both edges, they differ along
//    u by the gap on u.
// Only the axis of largest gap can pass (every other gap is smaller than d), so the
// test evaluates the 15 axes of the separating-axis test on the cores (in A's frame,
// R = R_a^T R_b), takes the largest gap, and checks its witness: no iteration, about a
// third of a warm GJK.
//
// When it answers nothing (returns false): the cores intersect or touch (gap <= 0), the
// closest features are a vertex and an edge, or the witness falls outside its face or
// edges; the caller runs GJK. Where the closest points are not unique (parallel faces
// or edges) any pair of them is exact; the patch (contact_patch.hpp) replaces the
// point there.
//
// Units: SI (m). Frames: poses map local to world; results in world.
// Reads: core half extents and poses. Writes: the returned GjkResult (its simplex is
// left empty: the caller keeps last step's).
#pragma once

#include <algorithm>
#include <cmath>

#include "kernels/box_sat.hpp"
#include "kernels/gjk.hpp"

namespace tangle {

inline bool box_face_distance(const Vec3& ha, const Pose& xa, const Vec3& hb, const Pose& xb,
                              GjkResult& out) {
  const Mat3 r = xa.rotation.transpose() * xb.rotation;  // B's axes in A's frame (columns)
  const Mat3 ar = r.cwiseAbs();
  const Vec3 t = xa.rotation.transpose() * (xb.position - xa.position);  // B's centre, A frame
  // Gaps on A's face axes (rows of |R| against hb) and on B's (columns against ha).
  const Vec3 tb = r.transpose() * t;  // B's centre along B's axes, from A's centre
  const Vec3 gap_a = t.cwiseAbs() - ha - ar * hb;
  const Vec3 gap_b = tb.cwiseAbs() - ar.transpose() * ha - hb;
  int ka, kb;
  const double ga = gap_a.maxCoeff(&ka), gb = gap_b.maxCoeff(&kb);
  double best = std::max(ga, gb);
  // Edge axes e_i x R_j (A's frame): gap = (|t . L| - ra - rb) / |L|, as in box_sat.hpp,
  // skipped for (nearly) parallel edges.
  int ke = -1;
  for (int i = 0; i < 3; ++i) {
    const int i1 = (i + 1) % 3, i2 = (i + 2) % 3;
    for (int j = 0; j < 3; ++j) {
      const int j1 = (j + 1) % 3, j2 = (j + 2) % 3;
      const double len2 = r(i1, j) * r(i1, j) + r(i2, j) * r(i2, j);
      if (len2 < kBoxSatParallelSin * kBoxSatParallelSin) continue;
      const double ra = ha[i1] * ar(i2, j) + ha[i2] * ar(i1, j);
      const double rb = hb[j1] * ar(i, j2) + hb[j2] * ar(i, j1);
      const double num = std::abs(t[i2] * r(i1, j) - t[i1] * r(i2, j)) - ra - rb;
      if (num > best * std::sqrt(len2)) {
        best = num / std::sqrt(len2);
        ke = 3 * i + j;
      }
    }
  }
  if (!(best > 0.0)) return false;
  if (ke >= 0) {
    // A's edge along e_i and B's along R_j, the extreme ones along L (from A to B): the
    // closest points of their lines, if inside both edges, are the closest points.
    const int i = ke / 3, j = ke % 3;
    Vec3 l = Vec3::Unit(i).cross(r.col(j)).normalized();
    if (t.dot(l) < 0.0) l = -l;
    const Vec3 lb = r.transpose() * l;
    Vec3 a0, b0;
    for (int m = 0; m < 3; ++m) {
      a0[m] = m == i ? 0.0 : (l[m] > 0.0 ? ha[m] : -ha[m]);
      b0[m] = m == j ? 0.0 : (lb[m] > 0.0 ? -hb[m] : hb[m]);
    }
    const Vec3 q0 = t + r * b0;
    const Vec3 dir = r.col(j);
    const Vec3 w0 = a0 - q0;
    const double bdot = dir[i], den = 1.0 - bdot * bdot;
    if (!(den > 0.0)) return false;
    const double dw = w0[i], ew = dir.dot(w0);
    const double s = (bdot * ew - dw) / den, u = (ew - bdot * dw) / den;
    if (!(std::abs(s) <= ha[i] && std::abs(u) <= hb[j])) return false;
    Vec3 p = a0;
    p[i] = s;
    const Vec3 q = q0 + u * dir;
    const double d = (q - p).dot(l);
    if (!(d > 0.0)) return false;
    out.distance = d;
    out.normal = -(xa.rotation * l);
    out.point_a = xa.position + xa.rotation * p;
    out.point_b = xa.position + xa.rotation * q;
  } else if (ga >= gb) {
    // A's face k towards B (outward s e_k); B's deepest vertex along -s e_k.
    const int k = ka;
    const double s = t[k] > 0.0 ? 1.0 : -1.0;
    Vec3 v;
    for (int j = 0; j < 3; ++j) v[j] = s * r(k, j) > 0.0 ? -hb[j] : hb[j];
    const Vec3 q = t + r * v;  // the vertex, A's frame
    const int u = (k + 1) % 3, w = (k + 2) % 3;
    if (!(std::abs(q[u]) <= ha[u] && std::abs(q[w]) <= ha[w])) return false;
    const double d = s * q[k] - ha[k];
    if (!(d > 0.0)) return false;
    Vec3 p = q;
    p[k] = s * ha[k];
    out.distance = d;
    out.normal = -s * xa.rotation.col(k);
    out.point_a = xa.position + xa.rotation * p;
    out.point_b = xa.position + xa.rotation * q;
  } else {
    // B's face j towards A (outward sigma e_j in B's frame, A lies at -tb); A's deepest
    // vertex along -sigma e_j.
    const int j = kb;
    const double sigma = tb[j] > 0.0 ? -1.0 : 1.0;
    Vec3 a;
    for (int i = 0; i < 3; ++i) a[i] = sigma * r(i, j) > 0.0 ? -ha[i] : ha[i];
    const Vec3 l = r.transpose() * a - tb;  // the vertex, B's frame
    const int u = (j + 1) % 3, w = (j + 2) % 3;
    if (!(std::abs(l[u]) <= hb[u] && std::abs(l[w]) <= hb[w])) return false;
    const double d = sigma * l[j] - hb[j];
    if (!(d > 0.0)) return false;
    Vec3 m = l;
    m[j] = sigma * hb[j];
    out.distance = d;
    out.normal = sigma * xb.rotation.col(j);
    out.point_a = xa.position + xa.rotation * a;
    out.point_b = xb.position + xb.rotation * m;
  }
  out.intersecting = false;
  out.iterations = 0;
  out.simplex.count = 0;
  return true;
}

}  // namespace tangle

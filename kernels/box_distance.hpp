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

namespace box_distance_detail {

// The pair in A's frame: B's axes (columns of r) and B's centre t.
struct Frame {
  Mat3 r;
  Vec3 t;
};

inline Frame make_frame(const Pose& xa, const Pose& xb) {
  return Frame{xa.rotation.transpose() * xb.rotation,
               xa.rotation.transpose() * (xb.position - xa.position)};
}

// The witness of axis k (box_sat.hpp's numbering: 0-2 A's faces, 3-5 B's, 6 + 3 i + j
// the edge pair A_i x B_j): true, with the exact distance, normal and closest points,
// when the witness points lie in their face or edges and the gap is positive.
inline bool witness(const Vec3& ha, const Pose& xa, const Vec3& hb, const Pose& xb,
                    const Frame& f, int k, GjkResult& out) {
  const Mat3& r = f.r;
  const Vec3& t = f.t;
  if (k < 3) {
    // A's face k towards B (outward s e_k); B's deepest vertex along -s e_k.
    const double s = t[k] > 0.0 ? 1.0 : -1.0;
    Vec3 v;
    for (int j = 0; j < 3; ++j) v[j] = s * r(k, j) > 0.0 ? -hb[j] : hb[j];
    const Vec3 q = t + r * v;  // the vertex, A's frame
    const int u = k == 2 ? 0 : k + 1, w = k == 0 ? 2 : k - 1;
    if (!(std::abs(q[u]) <= ha[u] && std::abs(q[w]) <= ha[w])) return false;
    const double d = s * q[k] - ha[k];
    if (!(d > 0.0)) return false;
    Vec3 p = q;
    p[k] = s * ha[k];
    out.distance = d;
    out.normal = -s * xa.rotation.col(k);
    out.point_a = xa.position + xa.rotation * p;
    out.point_b = xa.position + xa.rotation * q;
  } else if (k < 6) {
    // B's face j towards A (outward sigma e_j in B's frame; A lies at -tb); A's deepest
    // vertex along -sigma e_j.
    const int j = k - 3;
    const double tbj = r.col(j).dot(t);  // B's centre along its axis j, from A's centre
    const double sigma = tbj > 0.0 ? -1.0 : 1.0;
    Vec3 a;
    for (int i = 0; i < 3; ++i) a[i] = sigma * r(i, j) > 0.0 ? -ha[i] : ha[i];
    const Vec3 l = r.transpose() * (a - t);  // the vertex, B's frame
    const int u = j == 2 ? 0 : j + 1, w = j == 0 ? 2 : j - 1;
    if (!(std::abs(l[u]) <= hb[u] && std::abs(l[w]) <= hb[w])) return false;
    const double d = sigma * l[j] - hb[j];
    if (!(d > 0.0)) return false;
    Vec3 m = l;
    m[j] = sigma * hb[j];
    out.distance = d;
    out.normal = sigma * xb.rotation.col(j);
    out.point_a = xa.position + xa.rotation * a;
    out.point_b = xb.position + xb.rotation * m;
  } else {
    // A's edge along e_i and B's along R_j, the extreme ones along L (from A to B): the
    // closest points of their lines, if inside both edges, are the closest points.
    const int i = (k - 6) / 3, j = (k - 6) % 3;
    const Vec3 dir = r.col(j);
    const double bdot = dir[i], den = 1.0 - bdot * bdot;
    if (!(den >= kBoxSatParallelSin * kBoxSatParallelSin)) return false;
    Vec3 l = Vec3::Unit(i).cross(dir) / std::sqrt(den);
    if (t.dot(l) < 0.0) l = -l;
    const Vec3 lb = r.transpose() * l;
    Vec3 a0, b0;
    for (int m = 0; m < 3; ++m) {
      a0[m] = m == i ? 0.0 : (l[m] > 0.0 ? ha[m] : -ha[m]);
      b0[m] = m == j ? 0.0 : (lb[m] > 0.0 ? -hb[m] : hb[m]);
    }
    const Vec3 q0 = t + r * b0;
    const Vec3 w0 = a0 - q0;
    const double dw = w0[i], ew = dir.dot(w0);
    const double sa = (bdot * ew - dw) / den, sb = (ew - bdot * dw) / den;
    if (!(std::abs(sa) <= ha[i] && std::abs(sb) <= hb[j])) return false;
    Vec3 p = a0;
    p[i] = sa;
    const Vec3 q = q0 + sb * dir;
    const double d = (q - p).dot(l);
    if (!(d > 0.0)) return false;
    out.distance = d;
    out.normal = -(xa.rotation * l);
    out.point_a = xa.position + xa.rotation * p;
    out.point_b = xa.position + xa.rotation * q;
  }
  out.intersecting = false;
  out.iterations = 0;
  out.simplex.count = 0;
  return true;
}

// The axis of largest positive gap among the 15 (numbering above), -1 if none.
inline int widest_axis(const Vec3& ha, const Vec3& hb, const Frame& f) {
  const Mat3& r = f.r;
  const Mat3 ar = r.cwiseAbs();
  const Vec3& t = f.t;
  // Gaps on A's face axes (rows of |R| against hb) and on B's (columns against ha).
  const Vec3 gap_a = t.cwiseAbs() - ha - ar * hb;
  const Vec3 gap_b = (r.transpose() * t).cwiseAbs() - ar.transpose() * ha - hb;
  int ka, kb;
  const double ga = gap_a.maxCoeff(&ka), gb = gap_b.maxCoeff(&kb);
  const double face_best = std::max(ga, gb);
  int best_axis = face_best > 0.0 ? (ga >= gb ? ka : 3 + kb) : -1;
  // Edge axes e_i x R_j: gap = (|t . L| - ra - rb) / |L|, as in box_sat.hpp, skipped
  // for (nearly) parallel edges. Only a positive gap can win, so gaps are compared
  // squared, without a root.
  const double fb = std::max(face_best, 0.0), fb2 = fb * fb;
  double best_num = 0.0, best_len2 = 1.0;  // the edge winner's gap = num / sqrt(len2)
  bool edge = false;
  for (int i = 0; i < 3; ++i) {
    const int i1 = i == 2 ? 0 : i + 1, i2 = i == 0 ? 2 : i - 1;
    for (int j = 0; j < 3; ++j) {
      const int j1 = j == 2 ? 0 : j + 1, j2 = j == 0 ? 2 : j - 1;
      const double len2 = r(i1, j) * r(i1, j) + r(i2, j) * r(i2, j);
      const double ra = ha[i1] * ar(i2, j) + ha[i2] * ar(i1, j);
      const double rb = hb[j1] * ar(i, j2) + hb[j2] * ar(i, j1);
      const double num = std::abs(t[i2] * r(i1, j) - t[i1] * r(i2, j)) - ra - rb;
      const bool beats = num > 0.0 && num * num > fb2 * len2 &&
                         (!edge || num * num * best_len2 > best_num * best_num * len2);
      if (beats && len2 >= kBoxSatParallelSin * kBoxSatParallelSin) {
        edge = true;
        best_axis = 6 + 3 * i + j;
        best_num = num;
        best_len2 = len2;
      }
    }
  }
  return best_axis;
}

}  // namespace box_distance_detail

// axis: in, an axis to try first (last step's answer; -1: none); out, the axis that
// answered (-1 when the test answers nothing). Any axis whose witness holds gives the
// exact answer, so the hint changes the cost, not the result beyond rounding.
inline bool box_face_distance(const Vec3& ha, const Pose& xa, const Vec3& hb, const Pose& xb,
                              GjkResult& out, int& axis) {
  using namespace box_distance_detail;
  const Frame f = make_frame(xa, xb);
  if (axis >= 0 && witness(ha, xa, hb, xb, f, axis, out)) return true;
  const int k = widest_axis(ha, hb, f);
  if (k >= 0 && k != axis && witness(ha, xa, hb, xb, f, k, out)) {
    axis = k;
    return true;
  }
  axis = -1;
  return false;
}

inline bool box_face_distance(const Vec3& ha, const Pose& xa, const Vec3& hb, const Pose& xb,
                              GjkResult& out) {
  int axis = -1;
  return box_face_distance(ha, xa, hb, xb, out, axis);
}

}  // namespace tangle

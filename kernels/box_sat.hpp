// Separating-axis test for two oriented boxes (15 axes: 3 + 3 face normals, 9 edge
// cross products), after S. Gottschalk, M. Lin, D. Manocha, "OBBTree", SIGGRAPH 1996,
// in the form of C. Ericson, "Real-Time Collision Detection" (2005) sec. 4.4.1.
//
// Used as an exact early reject in the narrow phase (DESIGN.md decision 4): pass the
// sharp boxes (full half extents, not the cores); the rounded box core + ball(r) lies
// inside its sharp box, so sharp boxes separated by a gap > 0 cannot be in crust
// contact. The axis found can be cached and re-tested alone next step
// (box_separated_on_axis), which still separates almost every pair.
//
// Units: SI (m). Frames: poses local -> world; the test runs in A's frame.
// Reads: half extents and poses. Writes: the returned values.
#pragma once

#include <cmath>

#include "kernels/convex_shapes.hpp"

namespace tangle {

// Axis numbering: 0..2 face normals of A (A's local x, y, z), 3..5 face normals of B,
// 6 + 3 i + j the edge axis A_i x B_j.
inline constexpr int kBoxSatAxisCount = 15;

// Edge axes with |A_i x B_j| = sin(angle) below this are skipped: for (near) parallel
// edges the cross product has no direction, and the face axes already decide those
// configurations (Ericson sec. 4.4.1). Skipping only ever makes the test report
// "not separated", the safe side for a reject.
inline constexpr double kBoxSatParallelSin = 1e-6;

struct BoxSatResult {
  bool separated = false;          // some axis shows a gap > margin
  int axis = -1;                   // first such axis (numbering above); -1 if none
  Vec3 axis_world = Vec3::Zero();  // unit separating axis, world
  double gap = 0.0;                // gap between the boxes' projections on it [m]
};

namespace box_sat_detail {

// The pair in A's frame: R(i, j) = A_i . B_j, t = B's centre, |R|.
struct Frame {
  Mat3 r;
  Mat3 abs_r;
  Vec3 t;
};

inline Frame make_frame(const Pose& pa, const Pose& pb) {
  Frame f;
  f.r = pa.rotation.transpose() * pb.rotation;
  f.abs_r = f.r.cwiseAbs();
  f.t = pa.rotation.transpose() * (pb.position - pa.position);
  return f;
}

// Gap between the projections on axis k [m] and the unit axis in A's frame. A skipped
// (parallel) edge axis returns the gap -1 m so that it never separates.
inline double axis_gap(const Vec3& ha, const Vec3& hb, const Frame& f, int k, Vec3& axis_a) {
  if (k < 3) {
    axis_a = Vec3::Unit(k);
    return std::abs(f.t[k]) - ha[k] - hb.dot(f.abs_r.row(k).transpose());
  }
  if (k < 6) {
    const int j = k - 3;
    axis_a = f.r.col(j);
    return std::abs(f.t.dot(f.r.col(j))) - ha.dot(f.abs_r.col(j)) - hb[j];
  }
  const int i = (k - 6) / 3;
  const int j = (k - 6) % 3;
  const int i1 = (i + 1) % 3, i2 = (i + 2) % 3;
  const int j1 = (j + 1) % 3, j2 = (j + 2) % 3;
  // L = e_i x R.col(j) in A's frame; |L|^2 from the two other components of column j
  // (not 1 - R_ij^2, which cancels when the edges are nearly parallel).
  const double len2 = f.r(i1, j) * f.r(i1, j) + f.r(i2, j) * f.r(i2, j);
  if (len2 < kBoxSatParallelSin * kBoxSatParallelSin) {
    axis_a = Vec3::Zero();
    return -1.0;
  }
  const double len = std::sqrt(len2);
  axis_a = Vec3::Unit(i).cross(f.r.col(j)) / len;
  const double ra = ha[i1] * f.abs_r(i2, j) + ha[i2] * f.abs_r(i1, j);
  const double rb = hb[j1] * f.abs_r(i, j2) + hb[j2] * f.abs_r(i, j1);
  const double proj = std::abs(f.t[i2] * f.r(i1, j) - f.t[i1] * f.r(i2, j));
  return (proj - ra - rb) / len;
}

}  // namespace box_sat_detail

// Full 15-axis test with early exit on the first axis whose gap exceeds `margin` [m].
// half_a, half_b: full (sharp) half extents [m].
inline BoxSatResult box_sat(const Vec3& half_a, const Pose& pa, const Vec3& half_b, const Pose& pb,
                            double margin) {
  const box_sat_detail::Frame f = box_sat_detail::make_frame(pa, pb);
  BoxSatResult res;
  Vec3 axis;
  for (int k = 0; k < kBoxSatAxisCount; ++k) {
    const double gap = box_sat_detail::axis_gap(half_a, half_b, f, k, axis);
    if (gap > margin) {
      res.separated = true;
      res.axis = k;
      res.axis_world = pa.rotation * axis;
      res.gap = gap;
      return res;
    }
  }
  return res;
}

// Re-test of one cached axis (numbering above) at the current poses: true when its gap
// exceeds `margin` [m]. The axis follows the boxes' rotation, which keeps it a good
// separator from step to step.
inline bool box_separated_on_axis(const Vec3& half_a, const Pose& pa, const Vec3& half_b,
                                  const Pose& pb, int axis, double margin) {
  const Mat3& ra = pa.rotation;
  const Mat3& rb = pb.rotation;
  const Vec3 d = pb.position - pa.position;
  auto reach = [](const Vec3& h, const Mat3& rot, const Vec3& l) {
    return h.x() * std::abs(rot.col(0).dot(l)) + h.y() * std::abs(rot.col(1).dot(l)) +
           h.z() * std::abs(rot.col(2).dot(l));
  };
  // World-frame evaluation of the single axis: a face axis needs 4 dot products, an
  // edge axis one cross product and 7 dot products.
  if (axis < 3) {
    const Vec3 l = ra.col(axis);
    return std::abs(d.dot(l)) - half_a[axis] - reach(half_b, rb, l) > margin;
  }
  if (axis < 6) {
    const Vec3 l = rb.col(axis - 3);
    return std::abs(d.dot(l)) - reach(half_a, ra, l) - half_b[axis - 3] > margin;
  }
  Vec3 l = ra.col((axis - 6) / 3).cross(rb.col((axis - 6) % 3));
  const double len2 = l.squaredNorm();
  if (len2 < kBoxSatParallelSin * kBoxSatParallelSin) return false;
  l /= std::sqrt(len2);
  return std::abs(d.dot(l)) - reach(half_a, ra, l) - reach(half_b, rb, l) > margin;
}

// Full (sharp) half extents of a box piece: core plus crust.
inline Vec3 sharp_half_extents(const ConvexPiece& box) {
  return box.core_half_extents + Vec3::Constant(box.crust);
}

}  // namespace tangle

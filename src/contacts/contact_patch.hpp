// Flat contacts of polytope cores (a face on a face, an edge on a face, a face on a
// wall): the contact as a patch instead of GJK's witness point.
//
// Why (measured on a column of 60 crosses settled for 3 s, mean speed ~4e-5 m/s):
// where two box cores touch face to face the closest points are not unique, and
// GJK's witness (or the deepest corner against a plane) is whichever corner the
// simplex or a tie-break picks. The contact points of the flat contacts jumped by
// the whole arm (27 mm) from one step to the next, nearly every step: each body was
// pushed alternately at either end of an arm, a bang-bang torque of m g L that no
// damping removes at dt = 2.5 us.
//
// What. On the reference face (the face of either core best aligned with the
// contact normal, or the wall's plane) and the facing "incident" face of the other
// core, the local penetration is p(y) = r_a + r_b - g(y), g the gap between the two
// face planes, over the part of the incident face that lies over the reference face
// (the overlap polygon). This is a Winkler bed of normal springs between the faces:
//  - point: the centroid of p+ (continuous with the poses: a corner leaves the patch
//    with zero weight); the centre of a face lying flat, the middle of an edge lying
//    on a face, within ~delta of a corner touching a face;
//  - overlap: for a patch in full contact (p > 0 over the whole overlap polygon) the
//    bed's mean penetration int p dA / A, so that the elastic force, its point and
//    its torque derive from one potential (k_n / 2A) int p^2 dA: the rest state of a
//    face lying on a face is then stable. Using the deepest penetration there
//    instead (the paper's rule for a point contact) makes the force field
//    non-conservative (curl ~ k_n |tilt| L): measured, stacks of crosses kept
//    rocking at 1e-4 m/s with their contacts opening and closing. As the patch
//    tilts out of full contact the overlap blends (smoothstep in
//    p_min / p_max over [-1, 0]) into GJK's deepest overlap, the paper's rule: a
//    corner or an edge on a face is a point contact as before;
//  - moments: the second moment T of the weights p+ about the point, for the patch
//    torques of the force loop (rocking damping, twisting spring; system.cpp): a
//    single point at a flat patch's centre offers no resistance to twisting about
//    the normal (measured: a lone cross on the floor kept spinning at 1.5e-3 rad/s).
// The normal is GJK's (DESIGN.md decision 4). Far from any face normal (beyond
// 0.2 rad) the closest features are edges or corners with unique closest points and
// GJK's point and overlap are kept; between 0.1 and 0.2 rad both are blended.
// Rejected: the deepest feature's centroid within a tolerance (jumps between a face
// centre, an edge middle and a corner at tilts of 1e-9 rad); the p-weighted point
// with the deepest overlap (non-conservative, above).
//
// Units: SI (m). Reads: poses and box cores. Writes: the contact in place.
#pragma once
#include <algorithm>
#include <array>
#include <cmath>

#include "kernels/gjk.hpp"

namespace tangle {

namespace patch_detail {

// A vertex of the clipped patch: in-plane coordinates (u, v) on the reference face
// and the gap g to the reference plane; all three are affine on the incident face.
struct PVert {
  double u, v, g;
};
inline constexpr int kMaxPatch = 12;  // a quad clipped by 5 half-planes has <= 9

// A convex polygon of up to Cap vertices (each clip by a half-plane adds at most one).
template <int Cap>
struct PolyN {
  std::array<PVert, Cap> p;
  int n = 0;
};
using Poly = PolyN<kMaxPatch>;

// Sutherland-Hodgman against f(vertex) <= 0, f affine.
template <class P, class F>
inline void clip(const P& in, P& out, F f) {
  out.n = 0;
  if (in.n == 0) return;
  PVert prev = in.p[in.n - 1];
  double fp = f(prev);
  for (int i = 0; i < in.n; ++i) {
    const PVert cur = in.p[i];
    const double fc = f(cur);
    if ((fc <= 0.0) != (fp <= 0.0)) {
      const double t = fp / (fp - fc);
      out.p[out.n++] = PVert{prev.u + t * (cur.u - prev.u), prev.v + t * (cur.v - prev.v),
                             prev.g + t * (cur.g - prev.g)};
    }
    if (fc <= 0.0) out.p[out.n++] = cur;
    prev = cur;
    fp = fc;
  }
}

// clip() against u <= b (Upper, on u: V false), u >= b, v <= b or v >= b: a crossing
// lies on the line, so its clipped coordinate is b itself and only the other and g are
// interpolated.
template <bool V, bool Upper, class P>
inline void clip_axis(const P& in, P& out, double b) {
  // The count in a local: through `out` it made a store-to-load chain of every vertex.
  const int m = in.n;
  int n = 0;
  if (m > 0) {
    auto f = [b](const PVert& q) { return Upper ? (V ? q.v : q.u) - b : b - (V ? q.v : q.u); };
    PVert prev = in.p[m - 1];
    double fp = f(prev);
    for (int i = 0; i < m; ++i) {
      const PVert cur = in.p[i];
      const double fc = f(cur);
      if ((fc <= 0.0) != (fp <= 0.0)) {
        const double t = fp / (fp - fc);
        const double g = prev.g + t * (cur.g - prev.g);
        out.p[n++] = V ? PVert{prev.u + t * (cur.u - prev.u), b, g}
                       : PVert{b, prev.v + t * (cur.v - prev.v), g};
      }
      if (fc <= 0.0) out.p[n++] = cur;
      prev = cur;
      fp = fc;
    }
  }
  out.n = n;
}

template <class P>
inline double polygon_area(const P& q) {
  // The same sum in the same order as over (i, (i + 1) mod n), without the division.
  double a = 0.0;
  for (int i = 0; i + 1 < q.n; ++i) a += q.p[i].u * q.p[i + 1].v - q.p[i + 1].u * q.p[i].v;
  if (q.n > 0) a += q.p[q.n - 1].u * q.p[0].v - q.p[0].u * q.p[q.n - 1].v;
  return 0.5 * std::abs(a);
}

using tangle::largest_abs;

}  // namespace patch_detail

// A patch between a reference face and an incident face.
struct PatchGeometry {
  Vec3 point = Vec3::Zero();  // centroid of p+, at mid-height between the rounded surfaces
  PatchMoments moments;       // second moment of the overlap polygon's area about point [m^2]
  PatchMoments moments_p;     // second moment of the weights p+ about point [m^2]
  double mean_p = 0.0;        // int p+ dA / area [m]
  // The bed's energy per unit k_n is ipp / (2 area) [m^2] (apply_patch takes it only where
  // the bed does not take all): int p+^2 dA [m^4] and the area its mean is taken over.
  double ipp = 0.0, area = 0.0;
  // The reference edges' sums (PatchSums::en0u ...) in world, as forces on the incident
  // core: int n ds [m] and int p+^2 n ds [m^3], and their moments about `point` (about the
  // plane's normal: applied at the point's height) [m^2], [m^4]. The bed's tangential
  // force is (k_n / 2A) (edge_n2 - <p+^2> edge_n0) (ref_edges_add).
  Vec3 edge_n0 = Vec3::Zero(), edge_m0 = Vec3::Zero(), edge_n2 = Vec3::Zero(),
       edge_m2 = Vec3::Zero();
};

// Integrals of a patch, summed over the pieces of a split face (FaceSplit): the area
// and its moments of the overlap polygons, and of the weights p+ (signed fan sums;
// every piece keeps the winding of the whole face, so the signs cancel as for one).
// The fans add each triangle's terms without their constant factors (1/2 of the
// triangle's area, the 1/3, 1/6, 1/12 of the closed forms); face_patch_finish applies
// them once, folded into its ratios: per triangle they were nine divisions, most of the
// fans' cost. The integrals in SI are area, int p+ dA = ip / 6, int p+ u dA = ipu / 24,
// int p+^2 dA = ipp / 12, int u dA = au / 6, int u^2 dA = auu / 12, int u v dA = auv / 24,
// twice the signed area asum, int p+ u^2 dA = iuu / 2 (v alike).
struct PatchSums {
  double area = 0, asum = 0, au = 0, av = 0, auu = 0, auv = 0, avv = 0;
  double ip = 0, ipu = 0, ipv = 0, ipp = 0, iuu = 0, iuv = 0, ivv = 0;
  // The reference face's edges that bound the overlap (ref_edges_add), in (u, v) about o,
  // n the overlap's outward normal: int n ds [m], int (y x n) ds [m^2], int p+^2 n ds [m^3],
  // int p+^2 (y x n) ds [m^4] (y x n = y_u n_v - y_v n_u). Final units (no fan factors).
  double en0u = 0, en0v = 0, em0 = 0, en2u = 0, en2v = 0, em2 = 0;
  bool reached = false;  // some part of some piece within reach
  double integral_p() const { return ip / 6.0; }  // int p+ dA [m^3]
};

// Reference face: origin o (a point of the reference core's face plane), unit in-plane
// axes eu, ev, unit outward normal e towards the incident core; the face (or one piece
// of it) is ulo <= u <= uhi, vlo <= v <= vhi (a plane: bounded = false). Incident face
// (or one piece of it): its four corners in order around it, world. reach = r_a + r_b.
// Adds this pair of pieces to the sums.
// need_area / need_p: whether the caller uses the area moments (and mean_p) and the
// weights' moments (apply_patch scales them by weights that are often exactly 0);
// moments not needed are left zero, which is what the zero weight would make of them.
// The incident quad given in reference coordinates (u, v, g), its corners in order.
using RefQuad = std::array<patch_detail::PVert, 4>;

// A world point y in reference coordinates (o; eu, ev, e).
inline patch_detail::PVert to_reference(const Vec3& o, const Vec3& eu, const Vec3& ev, const Vec3& e,
                                        const Vec3& y) {
  const Vec3 d = y - o;
  return patch_detail::PVert{d.dot(eu), d.dot(ev), d.dot(e)};
}

inline RefQuad to_reference(const Vec3& o, const Vec3& eu, const Vec3& ev, const Vec3& e,
                            const std::array<Vec3, 4>& corners) {
  RefQuad q;
  for (int i = 0; i < 4; ++i) q[i] = to_reference(o, eu, ev, e, corners[i]);
  return q;
}

// The bed's tangential elastic force. The bed's energy U = (k_n / 2A) int p+^2 dA depends
// on how the faces slide and turn in their plane, not only on how they press: the overlap
// (its area A, and where it lies on a tilted incident face) changes. For an in-plane motion
// of the incident core, velocity field V (rigid: V = tau + theta e x (y - c)), with the
// reference held, p changes by V . grad g inside and the incident face's edges sweep;
// by the divergence theorem the two add up to an integral over the edges of the overlap
// that the reference face bounds (where it is the incident face that bounds it, the sweep
// and the inside cancel):
//   dU = -(k_n / 2A) int_{reference edges} (p+^2 - <p+^2>) V . n ds,  <p+^2> = int p+^2 / A,
// n the overlap's outward normal in the plane. So the incident core feels in-plane
// forces dF = (k_n / 2A) (p+^2 - <p+^2>) n ds along those edges (the reference core their
// opposites at the same points): pulled outward where the bed is pressed more than on
// average, drawn in where less, and toward more overlap (the -<p+^2> term, the area's
// derivative). A face lying level within a reference face (p the same everywhere, no
// reference edge in the overlap) feels none; on a wall (a plane bounds nothing) none.
// Measured before (the normal force alone, a 27 x 2 x 3 mm bar over a bar, crossing at
// 30 degrees, tilted 2e-4 rad, its end slid 0.3 mm over the other against a change of
// height of 1 um around a loop): the elastic force did net work of 2.8 % of its gross
// work; two crosses face on face in a poured column (CrossSettling/PouredColumn, seed 1)
// kept a limit cycle for ever.
// Adds the polygon's reference edges to s: on_ref(a, b, nu, nv) tells whether edge a -> b
// lies on the reference face's outline and, if so, sets the outward normal (nu, nv).
template <class P, class OnRef>
inline void ref_edges_add(const P& poly, double reach, OnRef on_ref, PatchSums& s) {
  using patch_detail::PVert;
  for (int i = 0; i < poly.n; ++i) {
    const PVert& a = poly.p[i];
    const PVert& b = poly.p[i + 1 == poly.n ? 0 : i + 1];
    double nu, nv;
    if (!on_ref(a, b, nu, nv)) continue;
    // The edge runs across its normal: its length is the run's part across n (no root).
    const double du = b.u - a.u, dv = b.v - a.v;
    const double len = std::abs(nu * dv - nv * du);
    if (!(len > 0.0)) continue;
    s.en0u += len * nu;
    s.en0v += len * nv;
    s.em0 += len * (0.5 * (a.u + b.u) * nv - 0.5 * (a.v + b.v) * nu);
    // p+^2 along the edge (p affine): over the part where p > 0, in closed form,
    // int_0^1 (p0 + t dp)^2 (y0 + t dy) dt = y0 (p0^2 + p0 dp + dp^2 / 3)
    //                                      + dy (p0^2 / 2 + 2 p0 dp / 3 + dp^2 / 4).
    const double pa = reach - a.g, pb = reach - b.g;
    if (!(pa > 0.0) && !(pb > 0.0)) continue;
    double t0 = 0.0, t1 = 1.0;
    if (!(pa > 0.0)) t0 = pa / (pa - pb);
    else if (!(pb > 0.0)) t1 = pa / (pa - pb);
    const double p0 = pa + t0 * (pb - pa), dp = (t1 - t0) * (pb - pa), ls = (t1 - t0) * len;
    const double c0 = p0 * p0 + p0 * dp + dp * dp / 3.0;
    const double c1 = 0.5 * p0 * p0 + 2.0 * p0 * dp / 3.0 + 0.25 * dp * dp;
    const double u0 = a.u + t0 * du, v0 = a.v + t0 * dv, su = (t1 - t0) * du, sv = (t1 - t0) * dv;
    const double i2 = ls * c0;
    const double i2u = ls * (u0 * c0 + su * c1), i2v = ls * (v0 * c0 + sv * c1);
    s.en2u += i2 * nu;
    s.en2v += i2 * nv;
    s.em2 += i2u * nv - i2v * nu;
  }
}

// The edges of a polygon clipped to the rectangle [ulo, uhi] x [vlo, vhi] (clip_axis sets
// a crossing's clipped coordinate to the bound itself, so an edge on the rectangle's
// outline has both ends exactly on one bound).
// The rectangle's bounds u <= uhi, u >= ulo, v <= vhi, v >= vlo, in this order (rect_edges,
// line_add): their outward normals.
inline constexpr double kRectNu[4] = {1.0, -1.0, 0.0, 0.0}, kRectNv[4] = {0.0, 0.0, 1.0, -1.0};

inline auto rect_edges(double ulo, double uhi, double vlo, double vhi) {
  return [=](const patch_detail::PVert& a, const patch_detail::PVert& b, double& nu, double& nv) {
    int k;
    if (a.u == uhi && b.u == uhi) k = 0;
    else if (a.u == ulo && b.u == ulo) k = 1;
    else if (a.v == vhi && b.v == vhi) k = 2;
    else if (a.v == vlo && b.v == vlo) k = 3;
    else return false;
    nu = kRectNu[k];
    nv = kRectNv[k];
    return true;
  };
}

// The same for any convex incident polygon of n vertices in order (a box face's quad, a
// cylinder's cap as a regular polygon), its vertices `verts` in reference coordinates; Cap
// holds n plus one vertex per clip (bounded: four, and the reach).
// `affine`: three points of the incident face's plane (c0, c1, c3, not collinear) that g is
// solved from where the whole patch is within reach; nullptr: verts 0, 1 and n - 1 (a
// polygon clipped beforehand may have those nearly collinear: pass its outline's).
template <int Cap>
inline void polygon_patch_add(double ulo, double uhi, double vlo, double vhi, bool bounded,
                              const patch_detail::PVert* verts, int n_verts, double reach,
                              bool need_area, bool need_p, bool need_edges, PatchSums& s,
                              const patch_detail::PVert* affine = nullptr) {
  using namespace patch_detail;
  PolyN<Cap> pa, pb;
  pa.n = n_verts;
  double umin = 1e300, umax = -1e300, vmin = 1e300, vmax = -1e300;
  for (int i = 0; i < n_verts; ++i) {
    pa.p[i] = verts[i];
    umin = std::min(umin, pa.p[i].u);
    umax = std::max(umax, pa.p[i].u);
    vmin = std::min(vmin, pa.p[i].v);
    vmax = std::max(vmax, pa.p[i].v);
  }
  // Clipping by a half-plane no vertex crosses would return the same vertices in the same
  // order: those passes are skipped (the clipped polygon stays within the quad's box).
  PolyN<Cap>* cur = &pa;
  PolyN<Cap>* nxt = &pb;
  if (bounded) {
    if (umax > uhi) clip_axis<false, true>(*cur, *nxt, uhi), std::swap(cur, nxt);
    if (umin < ulo) clip_axis<false, false>(*cur, *nxt, ulo), std::swap(cur, nxt);
    if (vmax > vhi) clip_axis<true, true>(*cur, *nxt, vhi), std::swap(cur, nxt);
    if (vmin < vlo) clip_axis<true, false>(*cur, *nxt, vlo), std::swap(cur, nxt);
  }
  const PolyN<Cap>& a = *cur;
  if (a.n < 3) return;
  // The reference's outline bounds the overlap only where it clipped the polygon (or a
  // vertex lies on it: within the bounds, up to them).
  if (bounded && need_edges && (umax >= uhi || umin <= ulo || vmax >= vhi || vmin <= vlo))
    ref_edges_add(a, reach, rect_edges(ulo, uhi, vlo, vhi), s);
  double gmax = -1e300;
  for (int i = 0; i < a.n; ++i) gmax = std::max(gmax, a.p[i].g);
  if (need_area) {
    // Area, first and second moments of the overlap polygon (fan of signed triangles).
    // (tri2: twice the triangle's signed area; the factors: PatchSums.)
    double asum = 0, au = 0, av = 0, auu = 0, avv = 0, auv = 0;
    for (int i = 1; i + 1 < a.n; ++i) {
      const PVert& r0 = a.p[0]; const PVert& r1 = a.p[i]; const PVert& r2 = a.p[i + 1];
      const double tri2 = (r1.u - r0.u) * (r2.v - r0.v) - (r2.u - r0.u) * (r1.v - r0.v);
      asum += tri2;
      au += tri2 * (r0.u + r1.u + r2.u);
      av += tri2 * (r0.v + r1.v + r2.v);
      auu += tri2 * (r0.u * r0.u + r1.u * r1.u + r2.u * r2.u + r0.u * r1.u + r1.u * r2.u + r0.u * r2.u);
      avv += tri2 * (r0.v * r0.v + r1.v * r1.v + r2.v * r2.v + r0.v * r1.v + r1.v * r2.v + r0.v * r2.v);
      auv += tri2 * (2 * r0.u * r0.v + 2 * r1.u * r1.v + 2 * r2.u * r2.v + r0.u * r1.v + r1.u * r0.v + r1.u * r2.v + r2.u * r1.v + r0.u * r2.v + r2.u * r0.v);
    }
    s.area += 0.5 * std::abs(asum);
    s.asum += asum;
    s.au += au;
    s.av += av;
    s.auu += auu;
    s.avv += avv;
    s.auv += auv;
    if (gmax <= reach && !need_p) {
      // The whole polygon within reach: p = reach - g is affine over it, p0 + pu u + pv
      // v (g is affine on the incident face: solved from three of its corners), so its
      // integrals are the area moments' combinations, with no second fan (the same raw
      // units: int p = p0 A + pu A_u + pv A_v, ..., see PatchSums).
      const PVert &c0 = affine ? affine[0] : verts[0], &c1 = affine ? affine[1] : verts[1],
                  &c3 = affine ? affine[2] : verts[n_verts - 1];
      const double du1 = c1.u - c0.u, dv1 = c1.v - c0.v, dg1 = c1.g - c0.g;
      const double du3 = c3.u - c0.u, dv3 = c3.v - c0.v, dg3 = c3.g - c0.g;
      const double det = du1 * dv3 - du3 * dv1;
      if (det != 0.0) {
        // g = c0.g + alpha dg1 + beta dg3 with (alpha, beta) from (u - c0.u, v - c0.v).
        const double gu = (dg1 * dv3 - dg3 * dv1) / det, gv = (dg3 * du1 - dg1 * du3) / det;
        const double p0 = reach - (c0.g - gu * c0.u - gv * c0.v), pu = -gu, pv = -gv;
        s.reached = true;
        s.ip += 3.0 * p0 * asum + pu * au + pv * av;
        s.ipu += 4.0 * p0 * au + 2.0 * pu * auu + pv * auv;
        s.ipv += 4.0 * p0 * av + pu * auv + 2.0 * pv * avv;
        s.ipp += 6.0 * p0 * p0 * asum + 4.0 * p0 * (pu * au + pv * av) + pu * pu * auu +
                 pu * pv * auv + pv * pv * avv;
        return;
      }
    }
  } else {
    s.area += polygon_area(a);
  }
  if (gmax > reach) clip(a, *nxt, [reach](const PVert& q) { return q.g - reach; });  // keep p = reach - g >= 0
  const PolyN<Cap>& b = gmax > reach ? *nxt : a;
  if (b.n < 3) return;
  s.reached = true;
  // Integrals over the polygon by a fan of triangles (signed areas; the sign cancels):
  // int p, int y p, int p^2, p affine, in closed form.
  // int p y y^T by the degree-3 rule of Strang and Fix (exact for these cubics).
  const PVert& q0 = b.p[0];
  const double p0 = reach - q0.g;
  for (int i = 1; i + 1 < b.n; ++i) {
    const PVert& q1 = b.p[i];
    const PVert& q2 = b.p[i + 1];
    const double p1 = reach - q1.g, p2 = reach - q2.g;
    const double tri2 = (q1.u - q0.u) * (q2.v - q0.v) - (q2.u - q0.u) * (q1.v - q0.v);
    const double sp = p0 + p1 + p2;
    s.ip += tri2 * sp;
    s.ipu += tri2 * ((q0.u + q1.u + q2.u) * sp + q0.u * p0 + q1.u * p1 + q2.u * p2);
    s.ipv += tri2 * ((q0.v + q1.v + q2.v) * sp + q0.v * p0 + q1.v * p1 + q2.v * p2);
    s.ipp += tri2 * (p0 * p0 + p1 * p1 + p2 * p2 + p0 * p1 + p1 * p2 + p0 * p2);
    auto add = [&](double l0, double l1, double l2, double wq) {
      const double u = l0 * q0.u + l1 * q1.u + l2 * q2.u;
      const double v = l0 * q0.v + l1 * q1.v + l2 * q2.v;
      const double pw = wq * tri2 * (l0 * p0 + l1 * p1 + l2 * p2);
      s.iuu += pw * u * u;
      s.iuv += pw * u * v;
      s.ivv += pw * v * v;
    };
    if (!need_p) continue;
    add(1.0 / 3.0, 1.0 / 3.0, 1.0 / 3.0, -27.0 / 48.0);
    add(0.6, 0.2, 0.2, 25.0 / 48.0);
    add(0.2, 0.6, 0.2, 25.0 / 48.0);
    add(0.2, 0.2, 0.6, 25.0 / 48.0);
  }
}

inline void face_patch_add(double ulo, double uhi, double vlo, double vhi, bool bounded,
                           const RefQuad& quad, double reach, bool need_area, bool need_p,
                           bool need_edges, PatchSums& s) {
  polygon_patch_add<patch_detail::kMaxPatch>(ulo, uhi, vlo, vhi, bounded, quad.data(), 4, reach,
                                             need_area, need_p, need_edges, s);
}

inline void face_patch_add(const Vec3& o, const Vec3& eu, const Vec3& ev, const Vec3& e,
                           double ulo, double uhi, double vlo, double vhi, bool bounded,
                           const std::array<Vec3, 4>& corners, double reach, bool need_area,
                           bool need_p, PatchSums& s) {
  face_patch_add(ulo, uhi, vlo, vhi, bounded, to_reference(o, eu, ev, e, corners), reach,
                 need_area, need_p, false, s);
}

// A symmetric tensor of the reference plane, (juu, juv, jvv) on its axes eu, ev, in world
// components: T = J_uu eu eu^T + J_uv (eu ev^T + ev eu^T) + J_vv ev ev^T.
inline PatchMoments plane_moments_to_world(double juu, double juv, double jvv, const Vec3& eu,
                                           const Vec3& ev) {
  const Vec3 tu = juu * eu + juv * ev, tv = juv * eu + jvv * ev;  // T eu, T ev
  PatchMoments m;
  m.xx = tu.x() * eu.x() + tv.x() * ev.x();
  m.xy = tu.x() * eu.y() + tv.x() * ev.y();
  m.xz = tu.x() * eu.z() + tv.x() * ev.z();
  m.yy = tu.y() * eu.y() + tv.y() * ev.y();
  m.yz = tu.y() * eu.z() + tv.y() * ev.z();
  m.zz = tu.z() * eu.z() + tv.z() * ev.z();
  return m;
}

// The patch from its sums. The reference surface lies crust_ref above its core plane,
// the incident surface crust_inc below its core face. Returns false when the patch is
// empty (no part of the incident face over the reference face within reach).
// area_norm > 0: the area the bed's mean is taken over, instead of the pieces' own.
inline bool face_patch_finish(const PatchSums& raw, const Vec3& o, const Vec3& eu,
                              const Vec3& ev, const Vec3& e, double reach, double crust_ref,
                              double crust_inc, PatchGeometry& out, bool need_area, bool need_p,
                              double area_norm = 0.0) {
  if (!raw.reached || !(raw.area > 0.0)) return false;
  // From the raw fan sums (PatchSums: its factors folded into the ratios, one
  // division by int p and one by the area: the fields' 14 divisions and the ratios' 9
  // were about a quarter of a flat contact's patch, measured with BM_DenseFlatPatch).
  const double ip = raw.integral_p();
  if (!(std::abs(ip) > 0.0)) return false;
  const double inv_ip = 1.0 / raw.ip;  // 1 / (6 int p)
  const double cu = 0.25 * raw.ipu * inv_ip, cv = 0.25 * raw.ipv * inv_ip;
  // p is affine, so its value at the p-weighted centroid is int p^2 / int p.
  const double gc = reach - 0.5 * raw.ipp * inv_ip;
  out.point = o + cu * eu + cv * ev + (0.5 * (crust_ref + gc - crust_inc)) * e;
  // Second moments about the point: of the overlap polygon's area (the bed), and of
  // the weights p+ (a tilted patch: the strip along an edge); a tiny negative
  // variance is rounding.
  auto to_world = [&](double juu, double juv, double jvv, PatchMoments& m) {
    m = plane_moments_to_world(juu, juv, jvv, eu, ev);
  };
  double juu = 0.0, juv = 0.0, jvv = 0.0;
  if (need_area) {
    const double inv_a = 1.0 / raw.asum;  // 1 / (2 A), signed
    const double mu = raw.au * inv_a * (1.0 / 3.0), mv = raw.av * inv_a * (1.0 / 3.0);  // centroid
    juu = std::max(raw.auu * inv_a * (1.0 / 6.0) - 2.0 * cu * mu + cu * cu, 0.0);
    jvv = std::max(raw.avv * inv_a * (1.0 / 6.0) - 2.0 * cv * mv + cv * cv, 0.0);
    juv = raw.auv * inv_a * (1.0 / 12.0) - cu * mv - cv * mu + cu * cv;
    to_world(juu, juv, jvv, out.moments);
  }
  if (need_p)
    to_world(std::max(3.0 * raw.iuu * inv_ip - cu * cu, 0.0), 3.0 * raw.iuv * inv_ip - cu * cv,
             std::max(3.0 * raw.ivv * inv_ip - cv * cv, 0.0), out.moments_p);
  // (area and the edge sums are in final units)
  out.area = area_norm > 0.0 ? area_norm : raw.area;
  out.mean_p = std::abs(ip) / out.area;
  // int p+^2 dA carries the sign of the polygon's winding in (u, v), as every fan sum does;
  // the energy needs its size. Measured before: the bed's energy came out negative wherever
  // the incident face wound clockwise in the reference's axes (a box turned upside down
  // against the other, half of all poses), and with it the bed band's weight torque and the
  // two views' blend force pushed the wrong way (ContactPatch.BlendedBedsDoNoWorkAroundALoop,
  // its upside-down loops).
  out.ipp = std::abs(raw.ipp / 12.0);
  if (need_area) {
    const Vec3 z = eu.cross(ev);  // e or -e: (u, v) turn about it
    out.edge_n0 = raw.en0u * eu + raw.en0v * ev;
    out.edge_n2 = raw.en2u * eu + raw.en2v * ev;
    out.edge_m0 = (raw.em0 - (cu * raw.en0v - cv * raw.en0u)) * z;
    out.edge_m2 = (raw.em2 - (cu * raw.en2v - cv * raw.en2u)) * z;
  }
  return std::isfinite(out.point.x()) && std::isfinite(out.point.y()) &&
         std::isfinite(out.point.z()) && std::isfinite(juu + juv + jvv) &&
         std::isfinite(out.mean_p);
}

// Line contacts: an edge lying on a face (or on a wall), e.g. a bar leaning on the
// edge of another, or a bar balanced on its edge. Measured: a bar leaning on the top
// edge of a bar standing on its narrow face kept rocking at 1e-5 m/s, its contact
// point the centroid of the p+ sliver along the edge while its overlap was the deepest
// point's (a force with a curl along the edge). Taking the deepest point as well
// (the point rule, conservative) stopped it, but that point jumps from one end of the
// edge to the other as the edge's slope changes sign. So an edge within 1e-3 rad of
// the reference plane is a line bed of springs, U = (k_n / 2 l) int p+^2 ds over the
// incident face's deepest edge clipped to the reference face (length l): overlap
// int p+ ds / l, point the p-weighted centroid (at mid-height between the surfaces),
// continuous and conservative. Beyond 2e-3 rad the point rule; a smoothstep of the
// edge's slope (a slow variable, as the faces' tilt is) between.
struct LineSums {
  double len = 0, ip = 0, ipu = 0, ipv = 0, ipp = 0;
  double iuu = 0, iuv = 0, ivv = 0;  // int p+ u^2, p+ u v, p+ v^2 ds (the line's moments)
  // The ends where the reference face's outline cuts the line (line_end_add), in (u, v)
  // about o: sum of m / |m . t| [1], of (y x m) / |m . t| [m], and the same times p+^2
  // [m^2], [m^3]; m the outline's outward normal there, t the line's direction.
  double en0u = 0, en0v = 0, em0 = 0, en2u = 0, en2v = 0, em2 = 0;
};

// The line bed's tangential force. Its energy U = (k_n / 2l) int p+^2 ds over the part of
// the incident edge that lies over the reference face (length l) changes as the edge
// slides in the plane wherever the reference's outline cuts it: an in-plane motion leaves
// every point's height over the (flat) reference alone, but the cut moves along the edge,
// by -(V . m) / (m . t) for an outline of outward normal m. So
//   dU = -(k_n / 2l) sum_{cuts} (p+^2 - <p+^2>) V . m / |m . t|,  <p+^2> = int p+^2 / l,
// and the incident core feels (k_n / 2l) (p+^2 - <p+^2>) m / |m . t| at each cut (the
// reference its opposite), the line's form of the bed's (ref_edges_add).
// Adds the cut at (u, v) with penetration p, outward normal (nu, nv) and line direction
// (tu, tv) (units); `len_part` and `p_part`: whether it counts in the length's and in the
// p+^2 sums (a split face takes them from different clips, incident_line_bed).
inline void line_end_add(double u, double v, double p, double nu, double nv, double tu, double tv,
                         bool len_part, bool p_part, LineSums& s) {
  const double mt = std::abs(nu * tu + nv * tv);
  if (!(mt > 1e-6)) return;  // the line along the outline: no cut to move
  const double w = 1.0 / mt, cross = u * nv - v * nu;
  if (len_part) {
    s.en0u += w * nu;
    s.en0v += w * nv;
    s.em0 += w * cross;
  }
  if (p_part && p > 0.0) {
    const double w2 = w * p * p;
    s.en2u += w2 * nu;
    s.en2v += w2 * nv;
    s.em2 += w2 * cross;
  }
}

// Adds the segment a -> b (reference coordinates) clipped to the rectangle
// [ulo, uhi] x [vlo, vhi] (bounded) and to p = reach - g >= 0: its clipped length
// (before the p clip) to len, the integrals of p+, p+ u, p+ v and p+^2 along it.
// `ends`: add the cuts by the rectangle's outline (line_end_add) to the length's and to the
// p+^2 sums (len_part, p_part).
inline void line_add(const patch_detail::PVert& a, const patch_detail::PVert& b, double ulo,
                     double uhi, double vlo, double vhi, bool bounded, double reach, LineSums& s,
                     bool len_part = false, bool p_part = false) {
  double t0 = 0.0, t1 = 1.0;
  int c0 = -1, c1 = -1;  // the bound that cut at t0, t1 (kRectNu's order)
  const double du = b.u - a.u, dv = b.v - a.v, dg = b.g - a.g;
  auto keep = [&](double pt, double q, int which) {  // keep the t with pt t <= q
    if (pt == 0.0) return q >= 0.0;
    const double r = q / pt;
    if (pt > 0.0) {
      if (r < t1) t1 = r, c1 = which;
    } else if (r > t0) {
      t0 = r, c0 = which;
    }
    return t0 < t1;
  };
  if (bounded && !(keep(du, uhi - a.u, 0) && keep(-du, a.u - ulo, 1) && keep(dv, vhi - a.v, 2) &&
                   keep(-dv, a.v - vlo, 3)))
    return;
  const double full = std::hypot(du, dv);
  s.len += (t1 - t0) * full;
  if ((len_part || p_part) && full > 0.0) {
    for (int end = 0; end < 2; ++end) {
      const int which = end ? c1 : c0;
      if (which < 0) continue;
      const double t = end ? t1 : t0;
      line_end_add(a.u + t * du, a.v + t * dv, reach - (a.g + t * dg), kRectNu[which], kRectNv[which],
                   du / full, dv / full, len_part, p_part, s);
    }
  }
  if (!keep(dg, reach - a.g, -1)) return;
  const double l = (t1 - t0) * full;
  const double p0 = reach - (a.g + t0 * dg), p1 = reach - (a.g + t1 * dg);
  const double u0 = a.u + t0 * du, u1 = a.u + t1 * du, v0 = a.v + t0 * dv, v1 = a.v + t1 * dv;
  s.ip += l * (p0 + p1) / 2.0;
  s.ipu += l * (2.0 * p0 * u0 + p0 * u1 + p1 * u0 + 2.0 * p1 * u1) / 6.0;
  s.ipv += l * (2.0 * p0 * v0 + p0 * v1 + p1 * v0 + 2.0 * p1 * v1) / 6.0;
  s.ipp += l * (p0 * p0 + p0 * p1 + p1 * p1) / 3.0;
  // int p x y ds for x, y affine along the segment (x0 + tau dx, ...), tau in [0, 1]:
  // l (p0 x0 y0 + (dp x0 y0 + p0 (x0 dy + y0 dx)) / 2 + (dp (x0 dy + y0 dx) + p0 dx dy) / 3
  //    + dp dx dy / 4).
  const double dp = p1 - p0, su = u1 - u0, sv = v1 - v0;
  auto moment = [&](double x0, double dx, double y0, double dy) {
    const double c1 = x0 * dy + y0 * dx;
    return l * (p0 * x0 * y0 + (dp * x0 * y0 + p0 * c1) / 2.0 + (dp * c1 + p0 * dx * dy) / 3.0 +
                dp * dx * dy / 4.0);
  };
  s.iuu += moment(u0, su, u0, su);
  s.iuv += moment(u0, su, v0, sv);
  s.ivv += moment(v0, sv, v0, sv);
}

// The deepest edge of a quad (its two corners lowest, g smallest) in reference
// coordinates, and its slope |dg| / in-plane length.
// `other` (when given): the far corner of the quad's other edge at the edge's deeper end
// (a on a tie, as line_part takes it). Its rise above that corner is at least the edge's.
inline double deepest_edge(const RefQuad& v, patch_detail::PVert& a, patch_detail::PVert& b,
                           patch_detail::PVert* other = nullptr) {
  int k = 0;
  double best = v[0].g + v[1].g;
  for (int i = 1; i < 4; ++i)
    if (v[i].g + v[(i + 1) % 4].g < best) {
      best = v[i].g + v[(i + 1) % 4].g;
      k = i;
    }
  a = v[k];
  b = v[(k + 1) % 4];
  if (other) *other = a.g <= b.g ? v[(k + 3) % 4] : v[(k + 2) % 4];
  const double len = std::hypot(b.u - a.u, b.v - a.v);
  return len > 0.0 ? std::abs(b.g - a.g) / len : 1.0;
}

// The line bed's part of a contact: weight (0: the point rule alone), overlap, point.
struct LinePart {
  double w = 0.0;
  double delta = 0.0;
  Vec3 point = Vec3::Zero();
  double energy = 0.0;         // per unit k_n: int p+^2 ds / (2 l) [m^2]
  Vec3 grad_w = Vec3::Zero();  // d w / d (rotation of the incident core), world [1/rad]
  // The second moment of p+ along the edge about `point` [m^2] (world): its springs'
  // dashpots resist the edge's rocking about the in-plane axis across it.
  PatchMoments moments;
  // The line bed's tangential force on the incident core per unit k_n [m^2] and its moment
  // about `point` [m^3] (line_end_add), world; e the reference's normal toward the incident.
  Vec3 tan_force = Vec3::Zero(), tan_torque = Vec3::Zero(), e = Vec3::Zero();
};

// The face of box core `hi` (pose xi) whose outward normal is most opposed to e, as
// four world corners in order around the face; `outward` its outward unit normal.
inline std::array<Vec3, 4> incident_face(const Vec3& hi, const Pose& xi, const Vec3& e,
                                         Vec3& outward) {
  const Vec3 d = xi.rotation.transpose() * e;
  const int m = patch_detail::largest_abs(d);
  const int a = (m + 1) % 3, b = (m + 2) % 3;
  const double side = d[m] > 0.0 ? -hi[m] : hi[m];
  outward = (d[m] > 0.0 ? -1.0 : 1.0) * xi.rotation.col(m);
  static constexpr double kSu[4] = {1.0, -1.0, -1.0, 1.0};
  static constexpr double kSv[4] = {1.0, 1.0, -1.0, -1.0};
  std::array<Vec3, 4> c;
  for (int k = 0; k < 4; ++k) {
    Vec3 l;
    l[m] = side;
    l[a] = kSu[k] * hi[a];
    l[b] = kSv[k] * hi[b];
    c[k] = xi.position + xi.rotation * l;
  }
  return c;
}

// The face of box core `hi` (pose xi) whose outward normal is most opposed to e, as up
// to two pieces (a split face, FaceSplit: the strips beside the band another piece
// covers), each four world corners in the order of incident_face. Returns the count;
// `split` tells whether the face was split.
inline int incident_face_pieces(const Vec3& hi, const Pose& xi, const Vec3& e,
                                const FaceSplit* splits, Vec3& outward,
                                std::array<std::array<Vec3, 4>, 3>& out, bool& split,
                                int& face) {
  const Vec3 d = xi.rotation.transpose() * e;
  const int m = patch_detail::largest_abs(d);
  face = 2 * m + (d[m] > 0.0 ? 0 : 1);
  const int a = (m + 1) % 3, b = (m + 2) % 3;
  const double side = d[m] > 0.0 ? -hi[m] : hi[m];
  outward = (d[m] > 0.0 ? -1.0 : 1.0) * xi.rotation.col(m);
  const FaceSplit* f = splits ? &splits[2 * m + (d[m] > 0.0 ? 0 : 1)] : nullptr;
  split = f && f->along >= 0;
  double lo[3][2] = {{-hi[a], -hi[b]}, {-hi[a], -hi[b]}, {-hi[a], -hi[b]}};
  double up[3][2] = {{hi[a], hi[b]}, {hi[a], hi[b]}, {hi[a], hi[b]}};
  int count = 1;
  if (split) {
    const int j = f->along == a ? 0 : 1;
    up[0][j] = f->lo;
    lo[1][j] = f->hi;
    lo[2][j] = f->lo;  // out[2]: the band itself
    up[2][j] = f->hi;
    count = 2;
  }
  // Corners as the face centre plus multiples of the two in-plane axes (the same points
  // as the rotated local corners, to rounding; 4 multiply-adds a corner, not a matrix).
  const Vec3 centre = xi.position + side * xi.rotation.col(m);
  const Vec3 ca = xi.rotation.col(a), cb = xi.rotation.col(b);
  for (int s = 0; s < (split ? 3 : 1); ++s) {
    const Vec3 ua = up[s][0] * ca, la = lo[s][0] * ca, ub = up[s][1] * cb, lb = lo[s][1] * cb;
    out[s][0] = centre + ua + ub;
    out[s][1] = centre + la + ub;
    out[s][2] = centre + la + lb;
    out[s][3] = centre + ua + lb;
  }
  return count;
}

// Face alignment beyond which the patch is used alone (cos 0.1 rad) and below which
// GJK's point contact is kept (cos 0.2 rad); in between the two are blended.
inline constexpr double kPatchCosFull = 0.99500416527802582;  // cos(0.1)
inline constexpr double kPatchCosNone = 0.98006657784124163;  // cos(0.2)

inline double smoothstep01(double t) {
  t = std::clamp(t, 0.0, 1.0);
  return t * t * (3.0 - 2.0 * t);
}

// Its derivative inside (0, 1) (the caller checks the range).
inline double smoothstep01_slope(double t) { return 6.0 * t * (1.0 - t); }

// Relative tilt of the two faces below which the overlap is the bed's mean alone and
// above which it is GJK's deepest overlap; smoothstep in between. The tilt of the
// faces is a slow variable (it changes with the bodies' orientations, not with the
// overlap), so the blend adds no fast non-conservative force: blending on how fully
// the patch is in contact (p_min / p_max, which changes over tilts of delta / L ~
// 1e-7 rad) was measured to pump energy into a bar rocking on the floor. 1e-3 rad:
// below it a corner or an edge is in the bed too; a corner of a 27 mm face at 1e-3
// rad holding a cross's weight sinks ~1 um (the point law: 5 nm), one landing at
// 1 m/s ~25 um, well within the 0.1 mm crust.
inline constexpr double kBedSinFull = 1e-3;
inline constexpr double kBedSinNone = 2e-3;

// Blends the patch into the point contact c (GJK's): the point with weight w_point,
// the torques with w_face (the alignment of the faces with the contact normal), the
// overlap with the faces' relative tilt (sine s_faces).
inline double bed_weight(double s_faces) {
  return smoothstep01((kBedSinNone - s_faces) / (kBedSinNone - kBedSinFull));
}

// Where the face's deepest corner points down (the far ends of its two edges about
// equally high) neither edge lies on the other face, and the deepest edge would switch
// between them there: the line bed fades out as the ratio of the rises, edge to other
// edge, goes from kLineRiseFull to 1, so its weight is continuous through the switch.
inline constexpr double kLineRiseFull = 0.5;

// `ea`, `eb`: the edge whose slope the weight takes (the whole face's deepest edge),
// `other` the far corner of the other edge at its deepest end (deepest_edge), reference
// coordinates. The weight: bed_weight(slope) times the fade of the rises' ratio.
inline LinePart line_part(const LineSums& s, double len_norm, double slope,
                          const patch_detail::PVert& ea, const patch_detail::PVert& eb,
                          const patch_detail::PVert& other, const Vec3& o, const Vec3& eu,
                          const Vec3& ev, const Vec3& e, double reach, double crust_ref,
                          double crust_inc) {
  LinePart l;
  l.e = e;
  const double ws = bed_weight(slope);
  if (!(ws > 0.0) || !(len_norm > 0.0)) return l;
  const patch_detail::PVert& c = ea.g <= eb.g ? ea : eb;  // the deepest corner
  const patch_detail::PVert& far = ea.g <= eb.g ? eb : ea;
  const double rise = far.g - c.g, rise_other = other.g - c.g;
  const double ratio = rise_other > 0.0 ? rise / rise_other : 0.0;
  const double xr = (1.0 - ratio) / (1.0 - kLineRiseFull);
  const double fade = smoothstep01(xr);
  if (!(fade > 0.0)) return l;
  // An edge over the reference face but out of reach (lifted, p+ = 0 all along it) keeps
  // its weight with no overlap and no energy: its weight is a function of the tilts alone.
  // Measured before (its weight dropped to 0 there, and the point rule took it): a bar
  // rocking on a bar, undamped, gained 2.3e-9 J in one step as the edge lifted off while
  // the point rule's overlap (7e-7 m, a corner at the lower bar's end) was 100 times the
  // bed's.
  if (s.ip > 0.0) {
    const double cu = s.ipu / s.ip, cv = s.ipv / s.ip, gc = reach - s.ipp / s.ip;
    l.point = o + cu * eu + cv * ev + (0.5 * (crust_ref + gc - crust_inc)) * e;
    l.delta = s.ip / len_norm;
    if (!std::isfinite(l.point.x() + l.point.y() + l.point.z() + l.delta)) return LinePart{};
    l.energy = 0.5 * s.ipp / len_norm;
    l.moments = plane_moments_to_world(std::max(s.iuu / s.ip - cu * cu, 0.0), s.iuv / s.ip - cu * cv,
                                       std::max(s.ivv / s.ip - cv * cv, 0.0), eu, ev);
    // (1 / 2l) (sum p+^2 m / |m.t| - <p+^2> sum m / |m.t|), its moment about the point.
    const double k2 = 0.5 / len_norm, k0 = k2 * s.ipp / len_norm;
    const double fu = k2 * s.en2u - k0 * s.en0u, fv = k2 * s.en2v - k0 * s.en0v;
    l.tan_force = fu * eu + fv * ev;
    l.tan_torque = ((k2 * s.em2 - k0 * s.em0) - (cu * fv - cv * fu)) * eu.cross(ev);
  } else {
    l.point = o + c.u * eu + c.v * ev;  // carries nothing (delta 0)
  }
  l.w = ws * fade;
  // The weight's gradient. A vector E of the incident face turns by phi x E, so its
  // rise E . e by phi . (E x e) and its run L by phi . (E x E_in) / L. The slope's
  // weight (smoothstep: 6 x (1 - x) dx/ds inside the band), slope = rise / L; the fade's
  // (the same inside its band), ratio = rise / rise_other.
  auto world = [&](const patch_detail::PVert& a, const patch_detail::PVert& b) {
    return Vec3((b.u - a.u) * eu + (b.v - a.v) * ev + (b.g - a.g) * e);
  };
  const Vec3 edge = world(c, far);
  const double x = (kBedSinNone - slope) / (kBedSinNone - kBedSinFull);
  if (x > 0.0 && x < 1.0) {
    const Vec3 run = edge - rise * e;
    const double len = run.norm();
    if (len > 0.0) {
      const double dw = -smoothstep01_slope(x) / (kBedSinNone - kBedSinFull);
      l.grad_w += (fade * dw / len) * (edge.cross(e) - (rise / (len * len)) * edge.cross(run));
    }
  }
  if (xr > 0.0 && xr < 1.0 && rise_other > 0.0) {
    const double df = -smoothstep01_slope(xr) / (1.0 - kLineRiseFull);
    l.grad_w += (ws * df / rise_other) * (edge.cross(e) - ratio * world(c, other).cross(e));
  }
  return l;
}

// The line bed of an incident face given as pieces inc[0, n_pieces) (a split face's
// strips, or the whole face) over the reference rectangles r < n_ref (lo, up: (u, v)
// corners; a plane: bounded = false). Its length is taken over `whole`, the whole
// incident face, on the whole reference rectangle `wlo`-`wup`, as the bed's area is
// (the same as the pieces' unless a face is split).
inline LinePart incident_line_bed(const Vec3& o, const Vec3& eu, const Vec3& ev, const Vec3& e,
                                  const std::array<RefQuad, 3>& inc, int n_pieces,
                                  const double (*lo)[2], const double (*up)[2], int n_ref,
                                  bool bounded, const RefQuad& whole, const double wlo[2],
                                  const double wup[2], bool split, double reach,
                                  double crust_ref, double crust_inc) {
  LineSums ls, lw;
  patch_detail::PVert ea, eb;
  for (int i = 0; i < n_pieces; ++i) {
    deepest_edge(inc[i], ea, eb);
    for (int r = 0; r < n_ref; ++r)
      line_add(ea, eb, lo[r][0], up[r][0], lo[r][1], up[r][1], bounded, reach, ls, !split, true);
  }
  patch_detail::PVert other;
  const double slope = deepest_edge(whole, ea, eb, &other);
  if (split) {
    // The length (and its cuts) over the whole edge and face, p+^2 over the pieces.
    line_add(ea, eb, wlo[0], wup[0], wlo[1], wup[1], bounded, reach, lw, true, false);
    ls.en0u = lw.en0u;
    ls.en0v = lw.en0v;
    ls.em0 = lw.em0;
  } else {
    lw = ls;
  }
  return line_part(ls, lw.len, slope, ea, eb, other, o, eu, ev, e, reach, crust_ref, crust_inc);
}

// The gradient of the bed's weight wd = w_face bed_weight(s_faces) with respect to a
// rotation of the incident core (world, [1/rad]; w_face held): the faces' tilt
// s = |e x n| (e the reference face's normal, n the incident face's outward one) turns
// by phi . (e . n) (e x n) / s, as n turns by phi x n. Zero outside the band.
inline Vec3 bed_weight_gradient(const Vec3& e, const Vec3& n_inc, double s_faces, double w_face) {
  const double x = (kBedSinNone - s_faces) / (kBedSinNone - kBedSinFull);
  if (!(x > 0.0 && x < 1.0) || !(s_faces > 0.0)) return Vec3::Zero();
  const double dw = -smoothstep01_slope(x) / (kBedSinNone - kBedSinFull);
  return (w_face * dw * e.dot(n_inc) / s_faces) * e.cross(n_inc);
}

// Blends the patch into the point contact c (GJK's, or the plane's deepest point), by
// weights of the tilts: the bed wd (the caller's w_face bed_weight(s_faces)), the line
// bed wl = (w_point - wd) line.w, the point rule (c's deepest overlap) the rest wc. The
// elastic part is the gradient of one energy, k_n (wd U_bed + wl U_line + wc dc^2 / 2):
// - the overlap is the weights' mean of the three parts' overlaps, and the point the
//   force-weighted mean of their own points (the bed's and the line's p-weighted
//   centroids, c's point: the deepest corner, which switches corners only where an edge
//   or the face is level, so where wc = 0);
// - the weights' gradients add the torque c.blend_torque (per unit k_n, on the incident
//   core) -dE/dphi = -(grad wd ((U_bed - U_c) - line.w (U_line - U_c)) +
//   (w_point - wd) grad line.w (U_line - U_c)), `dwd` = grad wd (bed_weight_gradient).
//   The face alignment's weight w_face (0.1 to 0.2 rad, 100 times wider than the beds'
//   bands) is held: its gradient is left out.
// Measured before (blending overlaps and points by the weights, the point rule at the
// centroid of p+): around loops of poses through the bands the elastic force did net
// work of 4 to 60 % of its gross work (ContactPatch.BlendedBedsDoNoWorkAroundALoop);
// seed 3 of CrossSettling/PouredColumn after a change of rounding had a cross on two
// corners, an arm end's edge on the floor sweeping the line band, rocking at 1.3e-4 m/s
// for ever. The torques take w_face.
inline double apply_patch(const PatchGeometry& g, const LinePart& line, double w_point,
                          double w_face, double wd, const Vec3& dwd, CrustContact& c) {
  c.patch = true;
  c.w_bed = wd;
  const double ub = 0.5 * g.ipp / g.area;
  if (wd == 1.0 && w_point == 1.0) {
    // The bed takes all (a face lying flat on a face: nearly every patch of a settled
    // packing): the weights below are exactly 1 and 0 (and wd's gradient 0).
    c.point = g.point;
    c.delta = g.mean_p;
    c.patch_part = c.delta;
    c.moments = g.moments;
    return ub;
  }
  const double wl = (w_point - wd) * line.w, wc = 1.0 - wd - wl;
  const double fb = wd * g.mean_p, fl = wl * line.delta, fc = wc * c.delta;
  const double delta = fb + fl + fc;
  const double uc = 0.5 * c.delta * c.delta;
  if (delta > 0.0) {
    c.blend_torque = -(((ub - uc) - line.w * (line.energy - uc)) * dwd +
                       ((w_point - wd) * (line.energy - uc)) * line.grad_w);
    c.point = (fb * g.point + fl * line.point + fc * c.point) / delta;
  } else {
    c.point = (wd * g.point + wl * line.point + wc * c.point);
  }
  if (wl > 0.0 && fl > 0.0) {
    // The line bed's tangential force (line_end_add), and its force's part across the
    // reference normal taken back (it pushes along e, GJK's normal may lie off it): on A,
    // at the point (c.blend_force), with the couple on the incident core (c.blend_torque).
    const double sg = c.ref_b ? 1.0 : -1.0;
    const Vec3 e_ba = sg * line.e;
    const Vec3 f_inc = wl * line.tan_force;
    c.blend_force += sg * f_inc - fl * (c.normal - c.normal.dot(e_ba) * e_ba);
    c.blend_torque += wl * line.tan_torque + (line.point - c.point).cross(f_inc);
  }
  c.delta = delta;
  c.patch_part = fb + fl;
  // The bed's torques spread over the whole overlap polygon; a tilted patch's over its
  // weights only (area moments there would damp a bar falling over about its edge).
  // The line bed's own moments (weight wl) on top: where the face is tilted beyond the
  // alignment band (w_face = 0, an edge on a wall) they are the contact's only ones.
  PatchMoments m = g.moments, mp = g.moments_p, ml = line.moments;
  m.scale(wd);
  mp.scale(w_face - wd);
  ml.scale(wl);
  c.moments = PatchMoments{m.xx + mp.xx + ml.xx, m.xy + mp.xy + ml.xy, m.xz + mp.xz + ml.xz,
                           m.yy + mp.yy + ml.yy, m.yz + mp.yz + ml.yz, m.zz + mp.zz + ml.zz};
  return wd * ub + wl * line.energy + wc * uc;
}

// The bed's reference-edge sums of patch g (bed weight wd, its own area) into contact c,
// as forces on A (`on_a`: A is the incident core) with moments about c's point (apply_patch
// may have moved it from the bed's).
// e: the reference face's unit normal toward the incident core. The bed's force, wd k_n
// int p+ dA / A, pushes along e; the contact's normal (GJK's) may lie off it by up to the
// faces' tilt (an edge of one face over an edge of the other), and its part across e is
// taken back here, at the point (as the force loop applies both).
inline void set_bed_edges(const PatchGeometry& g, double wd, bool on_a, const Vec3& e, CrustContact& c) {
  const double sg = on_a ? 1.0 : -1.0;
  const Vec3 e_ba = sg * e;  // from B to A, as the contact's normal
  const Vec3 across = c.normal - c.normal.dot(e_ba) * e_ba;
  const Vec3 arm = g.point - c.point;
  c.set_edge(CrustContact::kEdgeN0, sg * g.edge_n0);
  c.set_edge(CrustContact::kEdgeM0, sg * (g.edge_m0 + arm.cross(g.edge_n0)));
  // (1 / 2A) edge_n2 - ... is the force per unit k_n: the bed's part across e, wd int p+ / A, is
  // 2 wd int p+ across in edge_n2's units.
  c.set_edge(CrustContact::kEdgeN2, (sg * wd) * g.edge_n2 - (2.0 * wd * g.mean_p * g.area) * across);
  c.set_edge(CrustContact::kEdgeM2, (sg * wd) * (g.edge_m2 + arm.cross(g.edge_n2)));
  c.bed_ipp = wd * g.ipp;
  c.edge_k2 = 0.5 / g.area;
  c.edge_k0 = c.bed_ipp * c.edge_k2 / g.area;
}

// A split face whose strips hold no patch while the whole face would: the contact is
// in the band another piece of the particle covers, so that piece's contact carries
// it. The bed part of the overlap (weight wd) is then zero; what stays is GJK's part.
inline void apply_empty_patch(double wd, CrustContact& c) {
  c.delta *= 1.0 - wd;
  c.moments = PatchMoments{};
  c.patch = true;
  c.w_bed = wd;
  if (!(c.delta > 0.0)) c.status = ContactStatus::Separated;
}

// Bounding box (u_min, u_max, v_min, v_max) of a quad in reference coordinates.
inline void ref_box(const RefQuad& q, double box[4]) {
  box[0] = std::min(std::min(q[0].u, q[1].u), std::min(q[2].u, q[3].u));
  box[1] = std::max(std::max(q[0].u, q[1].u), std::max(q[2].u, q[3].u));
  box[2] = std::min(std::min(q[0].v, q[1].v), std::min(q[2].v, q[3].v));
  box[3] = std::max(std::max(q[0].v, q[1].v), std::max(q[2].v, q[3].v));
}

// The incident face of box core `hi` (pose xi) for the reference frame (o; eu, ev, e):
// the face whose outward normal is most opposed to e, as up to three quads in
// reference coordinates (as incident_face_pieces: a split face's two strips, then its
// band) and the whole face. A split face whose band lies off the reference rectangle
// [ulo, uhi] x [vlo, vhi] is the whole face (count 1, split false), and its strips are
// not built. Each corner is the face centre plus multiples of the face's two in-plane
// axes, so it is built from the projections of the centre and of the two axes (9 dot
// products), not projected corner by corner (the corners' construction and
// projections, and the boxes of the split tests, were about a fifth of the
// instructions of the dense packing's box_box_patch, counted with callgrind).
struct IncidentQuads {
  std::array<RefQuad, 3> piece;
  RefQuad whole;
  Vec3 outward;      // the face's outward unit normal, world
  int count = 1;     // pieces: 1 (the whole face) or 2 (the strips)
  bool split = false;
  int face = -1;     // 2 axis + (outward along +axis ? 1 : 0), as incident_face_pieces
};

inline void incident_quads(const Vec3& hi, const Pose& xi, const Vec3& e, const FaceSplit* splits,
                           const Vec3& o, const Vec3& eu, const Vec3& ev, double ulo, double uhi,
                           double vlo, double vhi, IncidentQuads& q) {
  using patch_detail::PVert;
  const Vec3 d = xi.rotation.transpose() * e;
  const int m = patch_detail::largest_abs(d);
  q.face = 2 * m + (d[m] > 0.0 ? 0 : 1);
  const int a = (m + 1) % 3, b = (m + 2) % 3;
  const double side = d[m] > 0.0 ? -hi[m] : hi[m];
  q.outward = (d[m] > 0.0 ? -1.0 : 1.0) * xi.rotation.col(m);
  const FaceSplit* f = splits ? &splits[q.face] : nullptr;
  q.split = f && f->along >= 0;
  const Vec3 centre = xi.position + side * xi.rotation.col(m) - o;
  const Vec3 ca = xi.rotation.col(a), cb = xi.rotation.col(b);
  const PVert c0{centre.dot(eu), centre.dot(ev), centre.dot(e)};
  const PVert pa{ca.dot(eu), ca.dot(ev), ca.dot(e)}, pb{cb.dot(eu), cb.dot(ev), cb.dot(e)};
  // The corners in incident_face's order: (+a, +b), (-a, +b), (-a, -b), (+a, -b).
  auto quad = [&](double alo, double aup, double blo, double bup, RefQuad& out) {
    auto at = [&](double x, double y) {
      return PVert{c0.u + x * pa.u + y * pb.u, c0.v + x * pa.v + y * pb.v,
                   c0.g + x * pa.g + y * pb.g};
    };
    out[0] = at(aup, bup);
    out[1] = at(alo, bup);
    out[2] = at(alo, blo);
    out[3] = at(aup, blo);
  };
  quad(-hi[a], hi[a], -hi[b], hi[b], q.whole);
  if (!q.split) {
    q.count = 1;
    q.piece[0] = q.whole;
    return;
  }
  q.count = 2;
  if (f->along == a) quad(f->lo, f->hi, -hi[b], hi[b], q.piece[2]);
  else quad(-hi[a], hi[a], f->lo, f->hi, q.piece[2]);
  // A band that lies off the reference face (ulo, uhi, vlo, vhi) changes nothing: the
  // whole face then (the usual case: the strips are not built).
  double bb[4];
  ref_box(q.piece[2], bb);
  if (bb[1] < ulo || bb[0] > uhi || bb[3] < vlo || bb[2] > vhi) {
    q.piece[0] = q.whole;
    q.count = 1;
    q.split = false;
    return;
  }
  if (f->along == a) {
    quad(-hi[a], f->lo, -hi[b], hi[b], q.piece[0]);
    quad(f->hi, hi[a], -hi[b], hi[b], q.piece[1]);
  } else {
    quad(-hi[a], hi[a], -hi[b], f->lo, q.piece[0]);
    quad(-hi[a], hi[a], f->hi, hi[b], q.piece[1]);
  }
}

// The reference face (half extents h, in-plane axes u, v) as rectangles lo-up in (u, v):
// the whole face, or the two strips of a split one (FaceSplit fs) when the incident face
// comes over its band. Returns their count.
inline int reference_rects(const Vec3& h, int u, int v, const FaceSplit* fs, const IncidentQuads& inc,
                           double (&rlo)[2][2], double (&rup)[2][2]) {
  for (int r = 0; r < 2; ++r) {
    rlo[r][0] = -h[u];
    rlo[r][1] = -h[v];
    rup[r][0] = h[u];
    rup[r][1] = h[v];
  }
  if (!(fs && fs->along >= 0)) return 1;
  const int j = fs->along == u ? 0 : 1;
  // The incident pieces' extent along the split's axis is the whole face's, but for
  // the band they leave out, which lies inside it.
  double bb[4];
  ref_box(inc.count == 1 ? inc.piece[0] : inc.whole, bb);
  if (bb[2 * j + 1] < fs->lo || bb[2 * j] > fs->hi) return 1;
  rup[0][j] = fs->lo;
  rlo[1][j] = fs->hi;
  return 2;
}

// One view of the box-box patch of cores in contact c (GJK's: normal from B to A,
// overlap, point): the reference face is B's face facing +n (ref_b) or A's facing -n, on
// axis k of that box's frame, d = R^T n in that frame. Writes the patch into c and returns
// its elastic energy per unit k_n (apply_patch; the point rule's where the faces are not
// aligned or the patch is empty).
inline double box_box_patch_view(const Vec3& ha, const Pose& xa, double ra, const Vec3& hb,
                                 const Pose& xb, double rb, CrustContact& c, const FaceSplit* split_a,
                                 const FaceSplit* split_b, bool ref_b, const Vec3& d, int k) {
  c.patch = true;
  const double point_energy = 0.5 * c.delta * c.delta;
  const double align = std::abs(d[k]);
  if (!(align > kPatchCosNone)) return point_energy;
  // Reference face: B's face facing +n, or A's face facing -n; e points to the other core.
  const Vec3& h = ref_b ? hb : ha;
  const Pose& x = ref_b ? xb : xa;
  const double s = (ref_b ? d[k] : -d[k]) >= 0.0 ? 1.0 : -1.0;
  const Vec3 e = s * x.rotation.col(k);
  const int u = (k + 1) % 3, v = (k + 2) % 3;
  const Vec3 o = x.position + (s * h[k]) * x.rotation.col(k);
  const Vec3 eu = x.rotation.col(u), ev = x.rotation.col(v);
  IncidentQuads inc;
  incident_quads(ref_b ? ha : hb, ref_b ? xa : xb, e, ref_b ? split_a : split_b, o, eu, ev, -h[u],
                 h[u], -h[v], h[v], inc);
  const int ref_face = 2 * k + (s > 0.0 ? 1 : 0);
  c.face_a = static_cast<std::int8_t>(ref_b ? inc.face : ref_face);
  c.face_b = static_cast<std::int8_t>(ref_b ? ref_face : inc.face);
  c.ref_b = ref_b ? 1 : 0;
  const FaceSplit* ref_splits = ref_b ? split_b : split_a;
  double rlo[2][2], rup[2][2];
  const int n_ref = reference_rects(h, u, v, ref_splits ? &ref_splits[ref_face] : nullptr, inc,
                                    rlo, rup);
  const bool ref_split = n_ref == 2;
  const double w_face = smoothstep01((align - kPatchCosNone) / (kPatchCosFull - kPatchCosNone));
  const double s_faces = e.cross(inc.outward).norm();
  const double wd = w_face * bed_weight(s_faces);
  const bool need_area = wd > 0.0, need_p = w_face - wd > 0.0;
  const double reach = ra + rb;
  PatchSums sums;
  for (int r = 0; r < n_ref; ++r)
    for (int i = 0; i < inc.count; ++i)
      face_patch_add(rlo[r][0], rup[r][0], rlo[r][1], rup[r][1], true, inc.piece[i], reach,
                     need_area, need_p, need_area, sums);
  // The bed's mean is taken over this pair of pieces' own overlap (a split face's strips
  // only); the force loop (system.cpp) makes the beds of one plane of each particle one
  // bed, with the mean over their union's overlap: a face over both pieces of a
  // particle feels the union's bed, the shared band once, and a strip's force grows
  // from zero as it comes under the other face.
  const bool split = ref_split || inc.split;
  PatchGeometry g;
  // Empty (the incident face lies off this reference face, or over its band only): the
  // point contact stays, unless the plane's bed covers it (system.cpp).
  if (!face_patch_finish(sums, o, eu, ev, e, reach, ref_b ? rb : ra, ref_b ? ra : rb, g, need_area,
                         need_p))
    return point_energy;
  // The line bed of the incident face's deepest edge, where the bed does not take all.
  LinePart line;
  if (w_face - wd > 0.0) {
    const double wlo[2] = {-h[u], -h[v]}, wup[2] = {h[u], h[v]};
    line = incident_line_bed(o, eu, ev, e, inc.piece, inc.count, rlo, rup, n_ref, true,
                             inc.whole, wlo, wup, split, reach, ref_b ? rb : ra, ref_b ? ra : rb);
  }
  const Vec3 dwd = wd == 1.0 ? Vec3::Zero() : bed_weight_gradient(e, inc.outward, s_faces, w_face);
  const double energy = apply_patch(g, line, w_face, w_face, wd, dwd, c);
  set_bed_edges(g, wd, ref_b, e, c);  // (with wd = 0 a zero force: the plane's bed may take it)
  c.bed_ip = std::abs(sums.integral_p());
  c.bed_area = sums.area;
  c.bed_moments = g.moments;
  c.bed_moments.scale(wd);
  return energy;
}

// Where the two views' gaps tie within this fraction of the reach r_a + r_b, the patch
// blends both views (box_box_patch).
inline constexpr double kRefTieBand = 0.01;

// The blend of box_box_patch's two views (the gaps' difference xg in (-1, 1), in units of
// `band`); out of line: rare, and it holds two more copies of the view.
[[gnu::noinline]] inline void box_box_patch_blend(
    const Vec3& ha, const Pose& xa, double ra, const Vec3& hb, const Pose& xb, double rb,
    CrustContact& c, const FaceSplit* split_a, const FaceSplit* split_b, const Vec3& da, int ka,
    const Vec3& db, int kb, double xg, double band, const Vec3& sna, const Vec3& snb,
    const Vec3& va, const Vec3& vb) {
  CrustContact pa = c, pb = c;
  const double ea = box_box_patch_view(ha, xa, ra, hb, xb, rb, pa, split_a, split_b, false, da, ka);
  const double eb = box_box_patch_view(ha, xa, ra, hb, xb, rb, pb, split_a, split_b, true, db, kb);
  const double sig = smoothstep01(0.5 + 0.5 * xg);  // A's view's weight
  const double dsig = 0.5 * smoothstep01_slope(0.5 + 0.5 * xg) / band;  // per m of gap_a - gap_b
  const double fa = sig * pa.delta, fb = (1.0 - sig) * pb.delta;
  c.patch = true;
  c.delta = fa + fb;
  c.patch_part = sig * pa.patch_part + (1.0 - sig) * pb.patch_part;
  c.point = c.delta > 0.0 ? Vec3((fa * pa.point + fb * pb.point) / c.delta)
                          : Vec3(sig * pa.point + (1.0 - sig) * pb.point);
  auto mix = [sig](const PatchMoments& a, const PatchMoments& b) {
    const double r = 1.0 - sig;
    return PatchMoments{sig * a.xx + r * b.xx, sig * a.xy + r * b.xy, sig * a.xz + r * b.xz,
                        sig * a.yy + r * b.yy, sig * a.yz + r * b.yz, sig * a.zz + r * b.zz};
  };
  c.moments = mix(pa.moments, pb.moments);
  c.bed_moments = mix(pa.bed_moments, pb.bed_moments);
  c.w_bed = sig * pa.w_bed + (1.0 - sig) * pb.w_bed;
  // The bed's part of delta (w_bed bed_ip / bed_area, for the plane's one bed) blended.
  const double bed_part = (pa.bed_area > 0.0 ? sig * pa.w_bed * pa.bed_ip / pa.bed_area : 0.0) +
                          (pb.bed_area > 0.0 ? (1.0 - sig) * pb.w_bed * pb.bed_ip / pb.bed_area : 0.0);
  c.bed_area = sig * pa.bed_area + (1.0 - sig) * pb.bed_area;
  c.bed_ip = c.w_bed > 0.0 ? bed_part * c.bed_area / c.w_bed : 0.0;
  // The reference edges' sums, their moments taken about the blended point (a view without
  // a bed has none: its sums are not set).
  const double sa = pa.edge_k2 > 0.0 ? sig : 0.0, sb = pb.edge_k2 > 0.0 ? 1.0 - sig : 0.0;
  auto mix_edge = [&](const Vec3& na, const Vec3& ma, const Vec3& nb, const Vec3& mb, Vec3& n_out,
                      Vec3& m_out) {
    n_out = m_out = Vec3::Zero();
    if (sa > 0.0) {
      n_out += sa * na;
      m_out += sa * (ma + (pa.point - c.point).cross(na));
    }
    if (sb > 0.0) {
      n_out += sb * nb;
      m_out += sb * (mb + (pb.point - c.point).cross(nb));
    }
  };
  using CC = CrustContact;
  for (int k : {CC::kEdgeN0, CC::kEdgeN2}) {
    Vec3 n, m;
    mix_edge(sa > 0.0 ? pa.edge(k) : Vec3::Zero(), sa > 0.0 ? pa.edge(k + 1) : Vec3::Zero(),
             sb > 0.0 ? pb.edge(k) : Vec3::Zero(), sb > 0.0 ? pb.edge(k + 1) : Vec3::Zero(), n, m);
    c.set_edge(k, n);
    c.set_edge(k + 1, m);
  }
  c.bed_ipp = sig * pa.bed_ipp + (1.0 - sig) * pb.bed_ipp;
  c.edge_k2 = c.bed_area > 0.0 ? 0.5 / c.bed_area : 0.0;
  c.edge_k0 = c.bed_area > 0.0 ? c.bed_ipp * c.edge_k2 / c.bed_area : 0.0;
  const CrustContact& major = sig >= 0.5 ? pa : pb;
  c.face_a = major.face_a;
  c.face_b = major.face_b;
  c.ref_b = major.ref_b;
  // Couples on A per unit k_n: each view's blend torque acts on its incident core (B for
  // A's view), and the weight's gradient. With xg = (gap_a - gap_b) / band:
  // d gap_a / d x_A = -N'_a, d gap_b / d x_A = N'_b; about A's centre,
  // d gap_a / d phi_A = N'_a x (v_B - x_A), d gap_b / d phi_A = (v_A - x_A) x N'_b; B's
  // follow (the gaps do not change under a motion of both).
  const double coef = -(ea - eb) * dsig;  // -dE / d (gap_a - gap_b)
  const Vec3 force = coef * (-sna - snb);
  const Vec3 torque = coef * (sna.cross(vb - xa.position) - (va - xa.position).cross(snb));
  // The views' own forces on A (their line beds' tangential forces) at their points.
  const Vec3 fa_view = sig * pa.blend_force, fb_view = (1.0 - sig) * pb.blend_force;
  c.blend_force = force + fa_view + fb_view;
  // apply() adds the force at the contact point; the rest of A's torque as a couple.
  const Vec3 tau = sig * (pa.ref_b ? pa.blend_torque : Vec3(-pa.blend_torque)) +
                   (1.0 - sig) * (pb.ref_b ? pb.blend_torque : Vec3(-pb.blend_torque)) + torque -
                   (c.point - xa.position).cross(force) + (pa.point - c.point).cross(fa_view) +
                   (pb.point - c.point).cross(fb_view);
  c.blend_torque = c.ref_b ? tau : Vec3(-tau);
}

// The faces within kBedSinFull of each other: |cos| >= sqrt(1 - kBedSinFull^2).
inline constexpr double kBedCosFull = 0.99999949999987500;

// Two box cores in contact c (GJK's: normal from B to A, overlap, point): the patch of
// the face best aligned with the normal, of A (facing -n) or of B (facing +n), the
// reference.
// Which of the two: where both views' beds take all (faces within 1e-3 rad, the views
// the same to that tilt), the face better aligned with the normal. Elsewhere the one whose
// axis separates the boxes' projections more (the separating-axis gap; where GJK's
// closest features are a corner over a face, that face, as by the alignment).
// Where the bed does not take all, the two views differ (the line bed and the point rule
// of one box's edges and corners, or of the other's), and a reference switching sides
// made the elastic energy jump (measured: around loops of a bar's tilt over a bar,
// nearly parallel, the elastic force did net work of 0.3 to 5 % of its gross work;
// ContactPatch.ReferenceSwitchDoesNoWorkAroundALoop). So there,
// where the gaps tie within kRefTieBand of the reach, the contact is both views blended
// by energies, E = sigma E_A + (1 - sigma) E_B, sigma a smoothstep of the gaps'
// difference: overlap, point and moments blended (both views push along GJK's normal),
// and the weight's gradient, -(E_A - E_B) grad sigma, a force and a torque
// (c.blend_force, c.blend_torque).
// Returns true where the contact is a bed that takes all (both faces within 0.1 rad of the
// normal, within 1e-3 rad of each other, the bed's weight 1 and its patch not empty): the
// case box_bed_patch can take up next step without the distance.
inline bool box_box_patch(const Vec3& ha, const Pose& xa, double ra, const Vec3& hb, const Pose& xb,
                          double rb, CrustContact& c, const FaceSplit* split_a = nullptr,
                          const FaceSplit* split_b = nullptr) {
  c.patch = true;
  const Vec3& n = c.normal;
  const Vec3 da = xa.rotation.transpose() * n, db = xb.rotation.transpose() * n;
  const int ka = patch_detail::largest_abs(da), kb = patch_detail::largest_abs(db);
  const double align_a = std::abs(da[ka]), align_b = std::abs(db[kb]);
  if (!(std::max(align_a, align_b) > kPatchCosNone)) return false;
  const Vec3 na = xa.rotation.col(ka), nb = xb.rotation.col(kb);
  bool ref_b;
  if (align_a >= kPatchCosFull && align_b >= kPatchCosFull && std::abs(na.dot(nb)) >= kBedCosFull) {
    // Both views' beds take all (nearly every patch of a packing): the views agree to the
    // faces' tilt (below 1e-3 rad), and the face better aligned with the normal is taken.
    ref_b = align_b >= align_a;
    box_box_patch_view(ha, xa, ra, hb, xb, rb, c, split_a, split_b, ref_b, ref_b ? db : da,
                       ref_b ? kb : ka);
    return c.w_bed == 1.0 && c.bed_area > 0.0;
  } else {
    // The separating-axis gaps on the two faces' axes: |t . N| - h_N - sum_j |N . E_j| h_j
    // (E_j the other box's axes), that is the other box's deepest corner's height above
    // the face's plane, N' . (v - x) - h_N with N' = sign(t . N) N.
    const Vec3 t = xb.position - xa.position;
    const double ta = na.dot(t), tb = -nb.dot(t);
    const Vec3 sna = (ta >= 0.0 ? 1.0 : -1.0) * na, snb = (tb >= 0.0 ? 1.0 : -1.0) * nb;
    Vec3 vb = xb.position, va = xa.position;  // the deepest corners
    for (int j = 0; j < 3; ++j) {
      const Vec3 bj = xb.rotation.col(j), aj = xa.rotation.col(j);
      vb -= (sna.dot(bj) > 0.0 ? hb[j] : -hb[j]) * bj;
      va -= (snb.dot(aj) > 0.0 ? ha[j] : -ha[j]) * aj;
    }
    const double gap_a = sna.dot(vb - xa.position) - ha[ka];
    const double gap_b = snb.dot(va - xb.position) - hb[kb];
    const double band = kRefTieBand * (ra + rb);
    const double xg = (gap_a - gap_b) / band;
    if (std::abs(xg) < 1.0) {
      box_box_patch_blend(ha, xa, ra, hb, xb, rb, c, split_a, split_b, da, ka, db, kb, xg, band, sna,
                          snb, va, vb);
      return false;
    }
    ref_b = !(xg > 0.0);
  }
  box_box_patch_view(ha, xa, ra, hb, xb, rb, c, split_a, split_b, ref_b, ref_b ? db : da,
                     ref_b ? kb : ka);
  return false;
}

// A persistent bed, without the distance. Last step's contact of these two box cores was a
// bed that took all (box_box_patch returned true), its reference face `ref_face` (2 axis +
// (outward along +axis)) of B (ref_b) or of A. While the faces stay within 1e-3 rad of each
// other, that face's normal is a direction of closest points of the two cores to the
// faces' tilt, and the bed is the contact: its patch is computed straight from the poses,
// with that normal, and the distance (the face test or GJK, which for a bed returns some
// pair of its equally close points) is skipped. The issue's "keeping the closest features
// from step to step": in the dense packing 98.7 % of the touching piece pairs are such beds
// (BM_DenseFlatPatch's bed_fraction).
// c: a fresh contact (default-constructed), written in place. Returns false, and leaves c
// to the narrow phase (to be built afresh), where the faces have tilted apart beyond
// 1e-3 rad, the incident box no longer faces the reference face, the patch is empty or
// no longer all bed, or the incident core comes within half the reach of the reference
// plane (the cores could come to intersect: the full narrow phase and its fallback take
// it).
// Differences from the full path: the normal is the reference face's, where the face
// test's edge-edge witness or GJK gives a direction between the two faces' normals (off by
// up to their tilt over the sine of the two edges' angle: 3.4e-3 rad measured at a tilt of
// 9e-4, PersistentBed tests; the bed's elastic force pushes along the reference normal
// either way, set_bed_edges, so only friction and damping see it), and the reference face
// stays while both views take all (the full path takes the face better aligned with the
// normal each step; the views agree to the tilt there).
inline bool box_bed_patch(const Vec3& ha, const Pose& xa, double ra, const Vec3& hb, const Pose& xb,
                          double rb, CrustContact& c, const FaceSplit* split_a, const FaceSplit* split_b,
                          bool ref_b, int ref_face) {
  const Vec3& h = ref_b ? hb : ha;
  const Pose& x = ref_b ? xb : xa;
  const Pose& xi = ref_b ? xa : xb;
  const Vec3& hi = ref_b ? ha : hb;
  const int k = ref_face >> 1;
  const Vec3 e = (ref_face & 1 ? 1.0 : -1.0) * x.rotation.col(k);  // toward the incident core
  // The incident core's face most opposed to e, within 1e-3 rad of it; its deepest corner's
  // height over the reference plane (the lowest point of the incident core).
  const Vec3 di = xi.rotation.transpose() * e;
  const int m = patch_detail::largest_abs(di);
  if (!(std::abs(di[m]) >= kBedCosFull)) return false;
  const double g_low = e.dot(xi.position - x.position) - h[k] -
                       (hi[0] * std::abs(di[0]) + hi[1] * std::abs(di[1]) + hi[2] * std::abs(di[2]));
  const double reach = ra + rb;
  if (!(g_low > 0.5 * reach) || !(g_low < reach)) return false;
  c.status = ContactStatus::Contact;
  c.normal = ref_b ? e : Vec3(-e);  // from B to A
  c.delta = reach - g_low;          // (the view's point rule's, unused by a bed that takes all)
  c.point = xi.position;            // (likewise)
  Vec3 d = Vec3::Zero();
  d[k] = ref_b ? e.dot(x.rotation.col(k)) : -e.dot(x.rotation.col(k));  // R^T n on axis k
  box_box_patch_view(ha, xa, ra, hb, xb, rb, c, split_a, split_b, ref_b, d, k);
  return c.w_bed == 1.0 && c.bed_area > 0.0 && c.delta > 0.0;
}

// The overlap area of face `fb` of box core B (the reference, its plane) and face `fa` of
// box core A (the incident face), face indices 2 axis + (outward along +axis), each without
// the band its FaceSplit leaves to another piece: the area a box-box patch between these
// faces takes its bed's mean over, whatever their gap (box_box_patch with B's face the
// reference). 0 when A's face is not the one facing B's. The force loop's one bed per
// plane (system.cpp) counts it for the piece pairs of a plane pair that do not touch.
// edge_n0, edge_m0 (when given): B's edges' int n ds on A and its moment about `about`
// (PatchGeometry::edge_n0, edge_m0), added to.
inline double box_faces_overlap_area(const Vec3& ha, const Pose& xa, const FaceSplit* split_a,
                                     int fa, const Vec3& hb, const Pose& xb,
                                     const FaceSplit* split_b, int fb, Vec3* edge_n0 = nullptr,
                                     Vec3* edge_m0 = nullptr, const Vec3& about = Vec3::Zero()) {
  static constexpr int kNext[3] = {1, 2, 0}, kPrev[3] = {2, 0, 1};
  const int k = fb >> 1;
  const double s = fb & 1 ? 1.0 : -1.0;
  const Vec3 e = s * xb.rotation.col(k);
  const int u = kNext[k], v = kPrev[k];
  const Vec3 o = xb.position + (s * hb[k]) * xb.rotation.col(k);
  const Vec3 eu = xb.rotation.col(u), ev = xb.rotation.col(v);
  // Most such faces lie apart (arms that do not cross): seen along e, in B's plane, B's
  // face is the rectangle |u| <= hb_u, |v| <= hb_v and A's the parallelogram of centre
  // (du, dv) and half edges ha_1 p1, ha_2 p2; apart on one of their four edge normals
  // (a separating-axis test in the plane) before any clipping.
  const int ma = fa >> 1, a1 = kNext[ma], a2 = kPrev[ma];
  const Vec3 ea1 = xa.rotation.col(a1), ea2 = xa.rotation.col(a2);
  const Vec3 d = xa.position + (fa & 1 ? ha[ma] : -ha[ma]) * xa.rotation.col(ma) - o;
  const double du = d.dot(eu), dv = d.dot(ev);
  const double p1u = ea1.dot(eu), p1v = ea1.dot(ev), p2u = ea2.dot(eu), p2v = ea2.dot(ev);
  if (std::abs(du) > hb[u] + std::abs(p1u) * ha[a1] + std::abs(p2u) * ha[a2] ||
      std::abs(dv) > hb[v] + std::abs(p1v) * ha[a1] + std::abs(p2v) * ha[a2] ||
      // the normal of p1, (-p1v, p1u), and of p2
      std::abs(p1u * dv - p1v * du) >
          std::abs(p1u * p2v - p1v * p2u) * ha[a2] + std::abs(p1v) * hb[u] + std::abs(p1u) * hb[v] ||
      std::abs(p2u * dv - p2v * du) >
          std::abs(p2u * p1v - p2v * p1u) * ha[a1] + std::abs(p2v) * hb[u] + std::abs(p2u) * hb[v])
    return 0.0;
  IncidentQuads inc;
  incident_quads(ha, xa, e, split_a, o, eu, ev, -hb[u], hb[u], -hb[v], hb[v], inc);
  if (inc.face != fa) return 0.0;
  const FaceSplit* fs = split_b ? &split_b[fb] : nullptr;
  double rlo[2][2], rup[2][2];
  const int n_ref = reference_rects(hb, u, v, fs, inc, rlo, rup);
  PatchSums sums;
  for (int r = 0; r < n_ref; ++r)
    for (int i = 0; i < inc.count; ++i)
      face_patch_add(rlo[r][0], rup[r][0], rlo[r][1], rup[r][1], true, inc.piece[i], -1e300,
                     false, false, edge_n0 != nullptr, sums);
  if (edge_n0) {
    const Vec3 d_about = about - o;
    const double au = d_about.dot(eu), av = d_about.dot(ev);
    *edge_n0 += sums.en0u * eu + sums.en0v * ev;
    *edge_m0 += (sums.em0 - (au * sums.en0v - av * sums.en0u)) * eu.cross(ev);
  }
  return sums.area;
}

// A box core (half extents h, pose x, crust r) in contact c with a plane (point q, unit
// normal nrm out of the wall): the patch of the box's face facing the plane.
// The reference frame of a plane (point q, unit normal nrm) for a piece centred at x: any
// in-plane orthonormal pair eu, ev (the result does not depend on it), and the origin o at
// the centre's foot on the plane, so that the moments are taken near the patch.
inline void plane_reference(const Vec3& q, const Vec3& nrm, const Vec3& x, Vec3& o, Vec3& eu, Vec3& ev) {
  const Vec3 t = std::abs(nrm.x()) < 0.9 ? Vec3::UnitX() : Vec3::UnitY();
  eu = nrm.cross(t).normalized();
  ev = nrm.cross(eu);
  o = x - (x - q).dot(nrm) * nrm;
}

inline void box_plane_patch(const Vec3& h, const Pose& x, double r, const Vec3& q, const Vec3& nrm,
                            CrustContact& c, const FaceSplit* split = nullptr) {
  c.patch = true;
  c.ref_b = 1;  // the plane is the reference: the blend torque acts on the box
  Vec3 o, eu, ev;
  plane_reference(q, nrm, x.position, o, eu, ev);
  Vec3 n_inc;
  std::array<std::array<Vec3, 4>, 3> inc;
  bool inc_split = false;
  int inc_face = -1;
  const int n_pieces = incident_face_pieces(h, x, nrm, split, n_inc, inc, inc_split, inc_face);
  const double w_face =
      smoothstep01((-nrm.dot(n_inc) - kPatchCosNone) / (kPatchCosFull - kPatchCosNone));
  const double s_faces = nrm.cross(n_inc).norm();
  const double wd = w_face * bed_weight(s_faces);
  const bool need_area = wd > 0.0, need_p = w_face - wd > 0.0;
  PatchSums sums;
  for (int i = 0; i < n_pieces; ++i)
    face_patch_add(o, eu, ev, nrm, 0.0, 0.0, 0.0, 0.0, false, inc[i], r, need_area, need_p, sums);
  // A split face's strips are beds with the whole face's stiffness per area: against a
  // plane the overlap does not change as the face slides, so the beds stay conservative
  // (between two particles they do not: the force loop's one bed per plane, system.cpp).
  double area_norm = 0.0;
  bool whole_touches = false;
  std::array<Vec3, 4> whole = inc[0];  // the whole incident face
  if (inc_split) {
    Vec3 n_whole;
    whole = incident_face(h, x, nrm, n_whole);
    PatchSums ws;
    face_patch_add(o, eu, ev, nrm, 0.0, 0.0, 0.0, 0.0, false, whole, r, false, false, ws);
    area_norm = ws.area;
    whole_touches = ws.reached && ws.area > 0.0;
  }
  PatchGeometry g;
  if (!face_patch_finish(sums, o, eu, ev, nrm, r, 0.0, r, g, need_area, need_p, area_norm)) {
    if (whole_touches) apply_empty_patch(wd, c);
    return;
  }
  // Against a plane the patch holds at any tilt (the plane bounds nothing): what the
  // bed does not take goes to the line bed or the deepest point.
  LinePart line;
  if (wd < 1.0) {
    const double none[1][2] = {{0.0, 0.0}};
    std::array<RefQuad, 3> q;
    for (int i = 0; i < n_pieces; ++i) q[i] = to_reference(o, eu, ev, nrm, inc[i]);
    line = incident_line_bed(o, eu, ev, nrm, q, n_pieces, none, none, 1, false,
                             to_reference(o, eu, ev, nrm, whole), none[0], none[0], inc_split,
                             r, 0.0, r);
  }
  const Vec3 dwd = wd == 1.0 ? Vec3::Zero() : bed_weight_gradient(nrm, n_inc, s_faces, w_face);
  apply_patch(g, line, 1.0, w_face, wd, dwd, c);
}

// Sides of the regular polygon a cylinder's cap is taken as for its bed: inscribed in the
// core's circle, its area 97.4 % of the disc's (the bed's stiffness per area is k_n over
// the overlap area, so a cap lying flat feels k_n delta whatever the polygon). A regular
// polygon of three or more sides has an isotropic second moment, so a flat cap's patch
// torques do not depend on how it is turned about its axis.
inline constexpr int kCapSides = 16;

namespace patch_detail {

// A flat face a piece offers a patch: a box core's face (a rectangle) or a cylinder core's
// cap (the regular polygon of kCapSides sides inscribed in its circle).
struct FlatFace {
  Vec3 centre, normal, b1, b2;  // centre; outward unit normal; in-plane unit axes
  double h1 = 0.0, h2 = 0.0;    // a rectangle's half extents along b1, b2
  double radius = 0.0;          // a cap's radius (0: a rectangle)
  double align = 0.0;           // |normal . dir| for the direction it was chosen for
};

// The face of a box or cylinder core whose outward normal is most aligned with dir (unit).
inline FlatFace flat_face(const ConvexPiece& p, const Pose& x, const Vec3& dir) {
  FlatFace f;
  if (p.kind == ConvexPiece::Box) {
    const Vec3 d = x.rotation.transpose() * dir;
    const int m = largest_abs(d);
    const double s = d[m] >= 0.0 ? 1.0 : -1.0;
    const int a = (m + 1) % 3, b = (m + 2) % 3;
    f.normal = s * x.rotation.col(m);
    f.centre = x.position + (s * p.core_half_extents[m]) * x.rotation.col(m);
    f.b1 = x.rotation.col(a);
    f.b2 = x.rotation.col(b);
    f.h1 = p.core_half_extents[a];
    f.h2 = p.core_half_extents[b];
    f.align = std::abs(d[m]);
  } else {
    const Vec3 axis = x.rotation.col(2);
    const double ca = axis.dot(dir);
    f.normal = (ca >= 0.0 ? 1.0 : -1.0) * axis;
    f.centre = x.position + p.core_half_height * f.normal;
    f.b1 = x.rotation.col(0);
    f.b2 = x.rotation.col(1);
    f.radius = p.core_radius;
    f.align = std::abs(ca);
  }
  return f;
}

// Turns a cap's polygon so that its first vertex points along `toward` (its part in the
// cap's plane; unchanged where that is zero). A cap's polygon turned with the contact's
// geometry (the deepest direction, the other face's side) makes the patch as independent of
// the cylinder's spin about its axis as a disc's is. Measured with the polygon fixed in the
// cylinder: an undamped coin rocking on the floor through the bed's band took up spin from
// the polygon's lopsided sliver of overlap and moved energy in and out of it, its total energy
// (with the contact's elastic energy) wandering by 1e-9 J whatever the time step (16 sides;
// 1e-11 J and falling with the step for 64 sides or for the turned 16).
inline void orient_cap(FlatFace& f, const Vec3& toward) {
  if (!(f.radius > 0.0)) return;
  const Vec3 t = toward - toward.dot(f.normal) * f.normal;
  const double len = t.norm();
  if (!(len > 1e-12 * toward.norm())) return;
  f.b1 = t / len;
  f.b2 = f.normal.cross(f.b1);
}

// The face's outline in reference coordinates (o; eu, ev, e), in order: 4 corners or
// kCapSides vertices. Returns their count.
// The cap polygon's angles, computed once: vertex k at 2 pi k / kCapSides, the outward normal
// of edge k (vertices k, k + 1) at 2 pi (k + 1/2) / kCapSides, and the edges' distance from
// the centre over the radius, cos(pi / kCapSides).
struct CapAngles {
  double vc[kCapSides], vs[kCapSides], ec[kCapSides], es[kCapSides], inradius;
};
inline const CapAngles& cap_angles() {
  static const CapAngles a = [] {
    CapAngles t;
    for (int k = 0; k < kCapSides; ++k) {
      const double phi = 2.0 * M_PI * k / kCapSides, psi = 2.0 * M_PI * (k + 0.5) / kCapSides;
      t.vc[k] = std::cos(phi);
      t.vs[k] = std::sin(phi);
      t.ec[k] = std::cos(psi);
      t.es[k] = std::sin(psi);
    }
    t.inradius = std::cos(M_PI / kCapSides);
    return t;
  }();
  return a;
}

inline int face_outline(const FlatFace& f, const Vec3& o, const Vec3& eu, const Vec3& ev,
                        const Vec3& e, PVert* out) {
  auto ref = [&](const Vec3& y) { return to_reference(o, eu, ev, e, y); };
  if (f.radius > 0.0) {
    const CapAngles& a = cap_angles();
    for (int k = 0; k < kCapSides; ++k) out[k] = ref(f.centre + f.radius * (a.vc[k] * f.b1 + a.vs[k] * f.b2));
    return kCapSides;
  }
  out[0] = ref(f.centre + f.h1 * f.b1 + f.h2 * f.b2);
  out[1] = ref(f.centre - f.h1 * f.b1 + f.h2 * f.b2);
  out[2] = ref(f.centre - f.h1 * f.b1 - f.h2 * f.b2);
  out[3] = ref(f.centre + f.h1 * f.b1 - f.h2 * f.b2);
  return 4;
}

// Edge k of a cap of radius rc centred at the origin of its own (u, v), as the half-plane
// cu u + cv v <= d.
inline void cap_edge(double rc, int k, double& cu, double& cv, double& d) {
  const CapAngles& a = cap_angles();
  cu = a.ec[k];
  cv = a.es[k];
  d = rc * a.inradius;
}

// The segment a -> b clipped to a cap's polygon (radius rc, in its own (u, v)); false if
// nothing is left.
// k0, k1 (when given): the edge that cut at a, at b (-1: none).
inline bool clip_segment_to_cap(double rc, PVert& a, PVert& b, int* k0 = nullptr, int* k1 = nullptr) {
  double t0 = 0.0, t1 = 1.0;
  int c0 = -1, c1 = -1;
  for (int k = 0; k < kCapSides; ++k) {
    double cu, cv, d;
    cap_edge(rc, k, cu, cv, d);
    const double fa = cu * a.u + cv * a.v - d, fb = cu * b.u + cv * b.v - d;
    if (fa > 0.0 && fb > 0.0) return false;
    if (fa > 0.0) {
      const double t = fa / (fa - fb);
      if (t > t0) t0 = t, c0 = k;
    } else if (fb > 0.0) {
      const double t = fa / (fa - fb);
      if (t < t1) t1 = t, c1 = k;
    }
  }
  if (k0) *k0 = c0;
  if (k1) *k1 = c1;
  if (!(t0 < t1)) return false;
  const PVert a0 = a;
  auto at = [&](double t) {
    return PVert{a0.u + t * (b.u - a0.u), a0.v + t * (b.v - a0.v), a0.g + t * (b.g - a0.g)};
  };
  const PVert b0 = at(t1);
  a = at(t0);
  b = b0;
  return true;
}

// The lowest generator of a cylinder core (pose x) seen from a reference face (o; eu, ev,
// e): the side's points deepest along -e, at the rim angle of -e in the cylinder's frame,
// in reference coordinates a -> b, and the far corner `other` that keeps line_part's fade
// at 1 (a side has no second edge to switch to). False where the axis lies along e.
inline bool lowest_generator(const ConvexPiece& p, const Pose& x, const Vec3& o, const Vec3& eu,
                             const Vec3& ev, const Vec3& e, PVert& a, PVert& b, PVert& other,
                             double& slope) {
  const Vec3 dl = x.rotation.transpose() * (-e);
  const double rho = std::hypot(dl.x(), dl.y());
  if (!(rho > 0.0)) return false;
  const Vec3 foot(p.core_radius * dl.x() / rho, p.core_radius * dl.y() / rho, 0.0);
  a = to_reference(o, eu, ev, e, x.position + x.rotation * (foot - p.core_half_height * Vec3::UnitZ()));
  b = to_reference(o, eu, ev, e, x.position + x.rotation * (foot + p.core_half_height * Vec3::UnitZ()));
  const double run = std::hypot(b.u - a.u, b.v - a.v);
  if (!(run > 0.0)) return false;
  slope = std::abs(b.g - a.g) / run;
  other = a.g <= b.g ? a : b;
  other.g += 1.0;  // 1 m up: the rises' ratio stays about 0
  return true;
}

}  // namespace patch_detail

// apply_patch for a contact with a line bed and no bed (a generator on a face, or a box's
// edge whose face's patch is empty): bed weight 0, so its energy term is 0 (a geometry of
// unit area stands in for the bed, not 0 / 0). Returns the energy per unit k_n.
inline double apply_line_patch(const LinePart& line, double w_point, double w_face, CrustContact& c) {
  PatchGeometry none;
  none.area = 1.0;
  return apply_patch(none, line, w_point, w_face, 0.0, Vec3::Zero(), c);
}

// A cylinder core (p: radius, half height along its local z, crust; pose x) in contact
// c with a plane (point q, unit normal nrm out of the wall): GJK's point contact there is the
// support point, a point of the rim, which for a cap or a side lying flat is any of a circle
// or a line of points. Measured before: a coin (27.07 x 3 mm) dropped 0.05 rad from flat
// spun for ever on its rim point at 2.3e-2 rad/s (a point has no twisting resistance), and
// a 6 x 20 mm cylinder dropped on its side rocked from one end's rim point to the other's,
// still at 1.5e-7 m/s after 3 s. So, as for a box's face (box_plane_patch):
//  - a cap within 0.2 rad of the plane is a bed over the cap (kCapSides sides), blended with
//    the point rule by the same weights of its alignment and tilt (bed_weight);
//  - a side whose axis lies within 2e-3 rad of the plane is a line bed along its lowest
//    generator (incident_line_bed's law: U = (k_n / 2 l) int p+^2 ds, l its length), blended
//    with the point rule by the generator's slope;
//  - otherwise (a coin standing or rolling on its rim) the point rule: the rim point moves
//    continuously with the pose there.
// Returns the elastic energy per unit k_n (apply_patch's; the point rule's delta^2 / 2).
inline double cylinder_plane_patch(const ConvexPiece& p, const Pose& x, const Vec3& q, const Vec3& nrm,
                                 CrustContact& c) {
  using namespace patch_detail;
  c.patch = true;
  c.ref_b = 1;  // the plane is the reference: the blend torque acts on the cylinder
  const double r = p.crust, point_energy = 0.5 * c.delta * c.delta;
  Vec3 o, eu, ev;
  plane_reference(q, nrm, x.position, o, eu, ev);
  FlatFace cap = flat_face(p, x, -nrm);  // the cap facing the plane
  orient_cap(cap, -nrm);
  if (cap.align > kPatchCosNone) {
    const double w_face = smoothstep01((cap.align - kPatchCosNone) / (kPatchCosFull - kPatchCosNone));
    const double s_faces = nrm.cross(cap.normal).norm();
    const double wd = w_face * bed_weight(s_faces);
    const bool need_area = wd > 0.0, need_p = w_face - wd > 0.0;
    PVert outline[kCapSides];
    face_outline(cap, o, eu, ev, nrm, outline);
    PatchSums sums;
    polygon_patch_add<kCapSides + 2>(0.0, 0.0, 0.0, 0.0, false, outline, kCapSides, r, need_area,
                                     need_p, false, sums);
    PatchGeometry g;
    if (!face_patch_finish(sums, o, eu, ev, nrm, r, 0.0, r, g, need_area, need_p)) return point_energy;
    const Vec3 dwd = wd == 1.0 ? Vec3::Zero() : bed_weight_gradient(nrm, cap.normal, s_faces, w_face);
    return apply_patch(g, LinePart{}, 1.0, w_face, wd, dwd, c);
  }
  if (!(cap.align < kBedSinNone)) return point_energy;
  PVert a, b, other;
  double slope;
  if (!lowest_generator(p, x, o, eu, ev, nrm, a, b, other, slope)) return point_energy;
  LineSums ls;
  line_add(a, b, 0.0, 0.0, 0.0, 0.0, false, r, ls);
  const LinePart line = line_part(ls, ls.len, slope, a, b, other, o, eu, ev, nrm, r, 0.0, r);
  if (!(line.w > 0.0)) return point_energy;
  return apply_line_patch(line, 1.0, 0.0, c);
}

// Two pieces in contact c (GJK's: normal from B to A, overlap, point), one a cylinder
// core and the other a cylinder or a box core: the patch of their flat faces, as
// box_box_patch gives two boxes. Measured before: a coin on a coin stayed on point
// contacts, and a 30-coin column still moved at 5e-5 m/s (0.05 rad/s) after 1 s.
// The reference face is the face of either core best aligned with the normal: a box's face
// (a rectangle) or a cylinder's cap (kCapSides sides). Beyond 0.2 rad of the normal
// neither is aligned and GJK's point contact stays (a coin on its rim: the rim point
// moves continuously with the pose). The incident piece, seen from the reference face:
//  - a box: its face most opposed to the reference normal, the bed of their overlap and
//    the line bed of its deepest edge, with box_box_patch's weights;
//  - a cylinder whose axis is nearer the reference normal than the plane: its cap, the
//    bed of the overlap (no line bed: its rim's deepest point is the point rule's, and it
//    moves continuously);
//  - a cylinder lying on the face (axis within 2e-3 rad of its plane): the line bed of its
//    lowest generator over the face.
// The two views are not blended where a box's face and a cap tie for the reference (as
// box_box_patch's are): the line bed belongs to the box's edge on a cap or to a generator,
// and the faces of a cap and a box tie only as both lie flat, where the beds agree.
inline void round_pair_patch(const ConvexPiece& pa, const Pose& xa, const ConvexPiece& pb,
                             const Pose& xb, CrustContact& c) {
  using namespace patch_detail;
  c.patch = true;
  const Vec3& n = c.normal;
  const FlatFace fa = flat_face(pa, xa, -n), fb = flat_face(pb, xb, n);
  const bool ref_b = fb.align >= fa.align;
  FlatFace rf = ref_b ? fb : fa;
  if (!(rf.align > kPatchCosNone)) return;
  orient_cap(rf, c.point - rf.centre);
  const ConvexPiece& pi = ref_b ? pa : pb;
  const Pose& xi = ref_b ? xa : xb;
  const double crust_ref = ref_b ? pb.crust : pa.crust, crust_inc = ref_b ? pa.crust : pb.crust;
  const double reach = pa.crust + pb.crust;
  const Vec3 e = rf.normal, o = rf.centre, eu = rf.b1, ev = rf.b2;
  c.ref_b = ref_b ? 1 : 0;
  const double w_face = smoothstep01((rf.align - kPatchCosNone) / (kPatchCosFull - kPatchCosNone));
  const bool ref_cap = rf.radius > 0.0;

  // The incident's deepest line (a box face's deepest edge, a cylinder's lowest
  // generator) over the reference face: its line bed.
  auto line_over_face = [&](PVert a, PVert b, const PVert& other, double slope) {
    LineSums ls;
    if (ref_cap) {
      int k0, k1;
      if (clip_segment_to_cap(rf.radius, a, b, &k0, &k1)) {
        line_add(a, b, 0.0, 0.0, 0.0, 0.0, false, reach, ls);
        const double run = std::hypot(b.u - a.u, b.v - a.v);
        for (int end = 0; end < 2 && run > 0.0; ++end) {
          const int k = end ? k1 : k0;
          if (k < 0) continue;
          const PVert& q = end ? b : a;
          double cu, cv, d;
          cap_edge(rf.radius, k, cu, cv, d);
          line_end_add(q.u, q.v, reach - q.g, cu, cv, (b.u - a.u) / run, (b.v - a.v) / run, true,
                       true, ls);
        }
      }
    } else {
      line_add(a, b, -rf.h1, rf.h1, -rf.h2, rf.h2, true, reach, ls, true, true);
    }
    return line_part(ls, ls.len, slope, a, b, other, o, eu, ev, e, reach, crust_ref, crust_inc);
  };

  FlatFace inc = flat_face(pi, xi, -e);
  orient_cap(inc, -e);
  if (pi.kind == ConvexPiece::Cylinder && inc.align < 0.5) {
    // A cylinder on its side: the line bed of its lowest generator where it lies level.
    if (!(inc.align < kBedSinNone)) return;
    PVert a, b, other;
    double slope;
    if (!lowest_generator(pi, xi, o, eu, ev, e, a, b, other, slope)) return;
    const LinePart line = line_over_face(a, b, other, slope);
    if (!(line.w > 0.0)) return;
    apply_line_patch(line, w_face, w_face, c);
    return;
  }
  // A face (a box's, or a cap) over the reference face: the bed of their overlap.
  const double s_faces = e.cross(inc.normal).norm();
  const double wd = w_face * bed_weight(s_faces);
  const bool need_area = wd > 0.0, need_p = w_face - wd > 0.0;
  PVert outline[kCapSides];
  const int nv = face_outline(inc, o, eu, ev, e, outline);
  // Three well-spread corners of the incident face for its plane (polygon_patch_add).
  const PVert plane3[3] = {outline[0], outline[nv / 4], outline[nv - nv / 4]};
  PatchSums sums;
  if (ref_cap) {
    PolyN<2 * kCapSides + 2> pa_, pb_;
    pa_.n = nv;
    for (int i = 0; i < nv; ++i) pa_.p[i] = outline[i];
    auto* cur = &pa_;
    auto* nxt = &pb_;
    for (int k = 0; k < kCapSides && cur->n > 0; ++k) {
      double cu, cv, d;
      cap_edge(rf.radius, k, cu, cv, d);
      clip(*cur, *nxt, [cu, cv, d](const PVert& q) { return cu * q.u + cv * q.v - d; });
      std::swap(cur, nxt);
    }
    if (need_area && cur->n >= 3) {
      // The cap's edges: a clipped vertex on edge k lies on its line to rounding.
      const double tol = 1e-10 * rf.radius;
      auto on_cap = [&](const PVert& a, const PVert& b, double& nu, double& nv) {
        for (int k = 0; k < kCapSides; ++k) {
          double cu, cv, d;
          cap_edge(rf.radius, k, cu, cv, d);
          if (std::abs(cu * a.u + cv * a.v - d) <= tol && std::abs(cu * b.u + cv * b.v - d) <= tol) {
            nu = cu;
            nv = cv;
            return true;
          }
        }
        return false;
      };
      ref_edges_add(*cur, reach, on_cap, sums);
    }
    polygon_patch_add<2 * kCapSides + 2>(0.0, 0.0, 0.0, 0.0, false, cur->p.data(), cur->n, reach,
                                         need_area, need_p, false, sums, plane3);
  } else {
    polygon_patch_add<kCapSides + 6>(-rf.h1, rf.h1, -rf.h2, rf.h2, true, outline, nv, reach,
                                     need_area, need_p, need_area, sums, plane3);
  }
  LinePart line;
  if (pi.kind == ConvexPiece::Box && w_face - wd > 0.0) {
    RefQuad q;
    for (int i = 0; i < 4; ++i) q[i] = outline[i];
    PVert ea, eb, other;
    const double slope = deepest_edge(q, ea, eb, &other);
    line = line_over_face(ea, eb, other, slope);
  }
  PatchGeometry g;
  if (!face_patch_finish(sums, o, eu, ev, e, reach, crust_ref, crust_inc, g, need_area, need_p)) {
    if (!(line.w > 0.0)) return;  // the point contact stays
    apply_line_patch(line, w_face, w_face, c);
    return;
  }
  const Vec3 dwd = wd == 1.0 ? Vec3::Zero() : bed_weight_gradient(e, inc.normal, s_faces, w_face);
  apply_patch(g, line, w_face, w_face, wd, dwd, c);
  if (wd > 0.0) set_bed_edges(g, wd, ref_b, e, c);
}

}  // namespace tangle

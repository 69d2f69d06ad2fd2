// Convex narrow phase (kernels/gjk.hpp, ccd_fallback.hpp, box_sat.hpp) against
// brute-force feature oracles and libccd, on more than 10^4 random pairs built around
// the paper's spacer arm (27 x 2 x 3 mm, crust 0.25 mm): separated, touching within
// 1e-7 m of the crust reach, overlapping inside the crust, and cores intersecting.
//
// Oracles, written independently of the kernels:
// - box-box: distance = min over vertex-box (covers vertex-face/edge/vertex) and
//   edge-edge segment pairs of the cores; overlap and penetration depth from a
//   15-axis SAT on vertex projections (exact for polytopes);
// - sphere-box: exact point-box distance and depth;
// - polyhedron-box: vertex-box, box vertex against every vertex triple of the
//   polyhedron (a superset of its faces), every vertex pair against the box edges;
//   overlap and depth from a SAT over a superset of the candidate axes;
// - cylinder-box: nested golden-section minimisation of the (convex) point-cylinder
//   distance over the six box faces.
// Tolerances: distance 1e-9 m, normal 1e-6 rad (kPositionTol / d for cores closer
// than 1e-5 m, counted), closest points 1e-9 m where they are unique (otherwise they
// are checked to lie on their cores and to differ by d n, and counted).
//
// libccd (GJK + EPA) on the rounded shapes and on the sharp boxes is the second
// oracle. Its EPA converges only to its 1e-9 m tolerance, and on the rounded (curved)
// parts its facets leave the normal ~sqrt(8 tol / r) ~ 1e-3 rad off, so its
// comparisons use 3e-8 m and 1e-2 rad; below 1e-7 m of overlap its own GJK misses
// rounded overlaps, and its rare wrong answers above are counted and bounded.
#include "kernels/gjk.hpp"

#include <fenv.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <random>
#include <vector>

#include "kernels/box_distance.hpp"
#include "kernels/box_sat.hpp"
#include "kernels/ccd_fallback.hpp"
#include "kernels/convex_shapes.hpp"

namespace tangle {
namespace {

constexpr double kDistTol = 1e-9;    // [m]
constexpr double kNormalTol = 1e-6;  // [rad]
// [m] absolute accuracy of GJK's closest points on curved cores (1e-9 of the pair's
// size). It bounds the normal error by kPositionTol / d, which exceeds kNormalTol
// only for cores closer than 1e-5 m, i.e. almost touching: there the normal is
// checked against kPositionTol / d and those checks are counted.
constexpr double kPositionTol = 1e-11;
constexpr double kPointTol = 1e-9;    // [m] closest points, where unique
constexpr double kOnCoreTol = 1e-10;  // [m] closest points lie on their cores
constexpr double kFeatureTol =
    1e-8;  // [m] vertices this near the support plane share the closest feature
constexpr double kMinNormalDist = 1e-8;  // [m] below this core distance the normal is not checked
constexpr double kCcdDepthTol = 3e-8;    // [m]
constexpr double kCcdMinDepth = 1e-7;    // [m] libccd's GJK misses shallower rounded overlaps
constexpr double kCcdNormalTol = 1e-2;   // [rad] rounded shapes
constexpr double kCcdSharpNormalTol = 1e-5;  // [rad] sharp boxes (polytopes)

// The paper's tile spacer arm: 27 x 2 x 3 mm, crust 0.25 mm.
const Vec3 kSpacerHalf(13.5e-3, 1.0e-3, 1.5e-3);
constexpr double kSpacerCrust = 0.25e-3;

constexpr int kBoxBoxPairs = 4000;
constexpr int kSphereBoxPairs = 2500;
constexpr int kCylinderBoxPairs = 1500;
constexpr int kPolyhedronBoxPairs = 2000;
static_assert(kBoxBoxPairs + kSphereBoxPairs + kCylinderBoxPairs + kPolyhedronBoxPairs >= 10000);

using Rng = std::mt19937_64;

double uniform(Rng& rng, double lo, double hi) {
  return std::uniform_real_distribution<double>(lo, hi)(rng);
}

Vec3 random_unit(Rng& rng) {
  std::normal_distribution<double> n;
  Vec3 v;
  do v = Vec3(n(rng), n(rng), n(rng));
  while (v.squaredNorm() < 1e-12);
  return v.normalized();
}

Mat3 random_rotation(Rng& rng) {
  std::normal_distribution<double> n;
  return Quat(n(rng), n(rng), n(rng), n(rng)).normalized().toRotationMatrix();
}

// A proper rotation that permutes and flips the axes: two boxes related by it have
// parallel faces and edges, the degenerate case of a settled packing.
Mat3 random_axis_permutation(Rng& rng) {
  static constexpr int kPerms[6][3] = {{0, 1, 2}, {1, 2, 0}, {2, 0, 1},
                                       {0, 2, 1}, {2, 1, 0}, {1, 0, 2}};
  Mat3 m;
  do {
    m.setZero();
    const int* p = kPerms[rng() % 6];
    for (int i = 0; i < 3; ++i) m(i, p[i]) = (rng() & 1) ? 1.0 : -1.0;
  } while (m.determinant() < 0.0);
  return m;
}

double angle_between(const Vec3& a, const Vec3& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

// ---------------------------------------------------------------------------------
// Oracle geometry (independent of the kernels)
// ---------------------------------------------------------------------------------

struct Box {
  Pose pose;
  Vec3 half;
};

struct Cyl {
  Pose pose;
  double radius;
  double half_height;
};

std::vector<Vec3> box_vertices(const Box& b) {
  std::vector<Vec3> v(8);
  for (int i = 0; i < 8; ++i) {
    const Vec3 l((i & 1) ? b.half.x() : -b.half.x(), (i & 2) ? b.half.y() : -b.half.y(),
                 (i & 4) ? b.half.z() : -b.half.z());
    v[i] = b.pose.position + b.pose.rotation * l;
  }
  return v;
}

// Vertex index pairs differing in one bit: the 12 edges.
constexpr int kBoxEdges[12][2] = {{0, 1}, {2, 3}, {4, 5}, {6, 7}, {0, 2}, {1, 3},
                                  {4, 6}, {5, 7}, {0, 4}, {1, 5}, {2, 6}, {3, 7}};

Vec3 closest_in_box(const Box& b, const Vec3& p) {
  const Vec3 l = b.pose.rotation.transpose() * (p - b.pose.position);
  const Vec3 c = l.cwiseMax(-b.half).cwiseMin(b.half);
  return b.pose.position + b.pose.rotation * c;
}

Vec3 closest_in_cylinder(const Cyl& c, const Vec3& p) {
  const Vec3 l = c.pose.rotation.transpose() * (p - c.pose.position);
  const double rho = std::hypot(l.x(), l.y());
  const double s = rho > c.radius ? c.radius / rho : 1.0;
  const Vec3 q(l.x() * s, l.y() * s, std::clamp(l.z(), -c.half_height, c.half_height));
  return c.pose.position + c.pose.rotation * q;
}

Vec3 closest_on_segment(const Vec3& p, const Vec3& a, const Vec3& b) {
  const Vec3 e = b - a;
  const double ee = e.squaredNorm();
  const double t = ee > 0.0 ? std::clamp((p - a).dot(e) / ee, 0.0, 1.0) : 0.0;
  return a + t * e;
}

// Closest points of segments p1q1 and p2q2 (Ericson, Real-Time Collision Detection,
// sec. 5.1.9). Near-parallel segments give a valid but possibly non-minimal pair,
// harmless here: the minimum is then also reached at an endpoint, a vertex candidate.
void closest_segments(const Vec3& p1, const Vec3& q1, const Vec3& p2, const Vec3& q2, Vec3& c1,
                      Vec3& c2) {
  const Vec3 d1 = q1 - p1, d2 = q2 - p2, r = p1 - p2;
  const double a = d1.squaredNorm(), e = d2.squaredNorm(), f = d2.dot(r);
  double s = 0.0, t = 0.0;
  if (a <= 0.0 && e <= 0.0) {
  } else if (a <= 0.0) {
    t = std::clamp(f / e, 0.0, 1.0);
  } else {
    const double c = d1.dot(r);
    if (e <= 0.0) {
      s = std::clamp(-c / a, 0.0, 1.0);
    } else {
      const double b = d1.dot(d2);
      const double denom = a * e - b * b;
      s = denom > 0.0 ? std::clamp((b * f - c * e) / denom, 0.0, 1.0) : 0.0;
      t = (b * s + f) / e;
      if (t < 0.0) {
        t = 0.0;
        s = std::clamp(-c / a, 0.0, 1.0);
      } else if (t > 1.0) {
        t = 1.0;
        s = std::clamp((b - c) / a, 0.0, 1.0);
      }
    }
  }
  c1 = p1 + s * d1;
  c2 = p2 + t * d2;
}

// Point-triangle closest point by projection and edge fall-back (a different route
// from the Voronoi-region code in gjk.hpp).
Vec3 closest_on_triangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 n = (b - a).cross(c - a);
  const double nn = n.squaredNorm();
  if (nn > 0.0) {
    const Vec3 q = p - (n.dot(p - a) / nn) * n;
    if (n.dot((b - a).cross(q - a)) >= 0.0 && n.dot((c - b).cross(q - b)) >= 0.0 &&
        n.dot((a - c).cross(q - c)) >= 0.0)
      return q;
  }
  Vec3 best = closest_on_segment(p, a, b);
  for (const Vec3& q : {closest_on_segment(p, b, c), closest_on_segment(p, c, a)})
    if ((q - p).squaredNorm() < (best - p).squaredNorm()) best = q;
  return best;
}

// Oracle answer for a pair of cores A, B.
struct Oracle {
  bool intersecting = false;
  double distance = 0.0;  // separated cores
  Vec3 point_a, point_b;  // closest points (one valid pair)
  Vec3 normal;            // from B to A
  double depth = 0.0;     // intersecting: penetration depth
  Vec3 depth_normal;      // intersecting: direction B -> A of the minimal translation
  double depth_runner_up = std::numeric_limits<double>::infinity();  // next candidate axis
};

void keep_closer(Oracle& o, const Vec3& pa, const Vec3& pb) {
  const double d = (pa - pb).norm();
  if (d < o.distance) {
    o.distance = d;
    o.point_a = pa;
    o.point_b = pb;
  }
}

// SAT over candidate axes on vertex projections. All overlaps >= 0 means the hulls
// intersect (the candidate set contains the CSO face normals); the smallest overlap is
// then the penetration depth. Axes closer than 1e-6 rad to the best one count as the
// same axis for the runner-up.
struct SatAnswer {
  bool overlap = true;
  double depth = std::numeric_limits<double>::infinity();
  Vec3 normal;
  double runner_up = std::numeric_limits<double>::infinity();
  double max_gap = -std::numeric_limits<double>::infinity();
};

SatAnswer sat_on_vertices(const std::vector<Vec3>& va, const std::vector<Vec3>& vb,
                          const std::vector<Vec3>& axes) {
  SatAnswer s;
  std::vector<std::pair<double, Vec3>> overlaps;
  for (const Vec3& l : axes) {
    double min_a = 1e300, max_a = -1e300, min_b = 1e300, max_b = -1e300;
    for (const Vec3& v : va) {
      min_a = std::min(min_a, v.dot(l));
      max_a = std::max(max_a, v.dot(l));
    }
    for (const Vec3& v : vb) {
      min_b = std::min(min_b, v.dot(l));
      max_b = std::max(max_b, v.dot(l));
    }
    // Pushing A along +l by max_b - min_a separates, or along -l by max_a - min_b.
    const double plus = max_b - min_a, minus = max_a - min_b;
    const double ov = std::min(plus, minus);
    s.max_gap = std::max(s.max_gap, -ov);
    if (ov < 0.0) s.overlap = false;
    overlaps.push_back({ov, plus <= minus ? l : Vec3(-l)});
  }
  if (!s.overlap) return s;
  for (const auto& [ov, n] : overlaps)
    if (ov < s.depth) {
      s.depth = ov;
      s.normal = n;
    }
  for (const auto& [ov, n] : overlaps)
    if (n.cross(s.normal).norm() > 1e-6 && ov < s.runner_up) s.runner_up = ov;
  return s;
}

std::vector<Vec3> box_axes(const Pose& pa, const Pose& pb) {
  std::vector<Vec3> axes;
  for (int i = 0; i < 3; ++i) axes.push_back(pa.rotation.col(i));
  for (int i = 0; i < 3; ++i) axes.push_back(pb.rotation.col(i));
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      const Vec3 l = pa.rotation.col(i).cross(pb.rotation.col(j));
      if (l.norm() > 1e-9) axes.push_back(l.normalized());
    }
  return axes;
}

Oracle box_box_oracle(const Box& a, const Box& b) {
  Oracle o;
  const std::vector<Vec3> va = box_vertices(a), vb = box_vertices(b);
  const SatAnswer sat = sat_on_vertices(va, vb, box_axes(a.pose, b.pose));
  if (sat.overlap) {
    o.intersecting = true;
    o.depth = sat.depth;
    o.depth_normal = sat.normal;
    o.depth_runner_up = sat.runner_up;
    return o;
  }
  o.distance = std::numeric_limits<double>::infinity();
  for (const Vec3& v : va) keep_closer(o, v, closest_in_box(b, v));
  for (const Vec3& v : vb) keep_closer(o, closest_in_box(a, v), v);
  for (const auto& ea : kBoxEdges)
    for (const auto& eb : kBoxEdges) {
      Vec3 ca, cb;
      closest_segments(va[ea[0]], va[ea[1]], vb[eb[0]], vb[eb[1]], ca, cb);
      keep_closer(o, ca, cb);
    }
  o.normal = (o.point_a - o.point_b) / o.distance;
  return o;
}

// Sphere core (a point) as A or B against a box core.
Oracle point_box_oracle(const Vec3& p, const Box& b, bool point_is_a) {
  Oracle o;
  const Vec3 l = b.pose.rotation.transpose() * (p - b.pose.position);
  if ((l.cwiseAbs() - b.half).maxCoeff() <= 0.0) {
    // Inside: depth to the nearest face; the point leaves through it.
    o.intersecting = true;
    std::array<double, 3> gaps;
    for (int i = 0; i < 3; ++i) gaps[i] = b.half[i] - std::abs(l[i]);
    const int i = int(std::min_element(gaps.begin(), gaps.end()) - gaps.begin());
    o.depth = gaps[i];
    const Vec3 out = (l[i] >= 0.0 ? 1.0 : -1.0) * b.pose.rotation.col(i);  // out of the box
    o.depth_normal = point_is_a ? out : Vec3(-out);
    std::array<double, 3> sorted = gaps;
    std::sort(sorted.begin(), sorted.end());
    o.depth_runner_up = sorted[1];
    return o;
  }
  const Vec3 q = closest_in_box(b, p);
  o.distance = (p - q).norm();
  o.point_a = point_is_a ? p : q;
  o.point_b = point_is_a ? q : p;
  o.normal = (o.point_a - o.point_b) / o.distance;
  return o;
}

// Convex hull of `hull` (world vertices) as A against a box core B.
Oracle hull_box_oracle(const std::vector<Vec3>& hull, const Box& b) {
  Oracle o;
  const std::vector<Vec3> vb = box_vertices(b);
  const int n = int(hull.size());
  std::vector<Vec3> axes;
  for (int i = 0; i < 3; ++i) axes.push_back(b.pose.rotation.col(i));
  for (int i = 0; i < n; ++i)
    for (int j = i + 1; j < n; ++j) {
      for (int k = j + 1; k < n; ++k) {
        const Vec3 m = (hull[j] - hull[i]).cross(hull[k] - hull[i]);
        if (m.norm() > 1e-12) axes.push_back(m.normalized());
      }
      for (int k = 0; k < 3; ++k) {
        const Vec3 m = (hull[j] - hull[i]).cross(b.pose.rotation.col(k));
        if (m.norm() > 1e-12) axes.push_back(m.normalized());
      }
    }
  const SatAnswer sat = sat_on_vertices(hull, vb, axes);
  if (sat.overlap) {
    o.intersecting = true;
    o.depth = sat.depth;
    o.depth_normal = sat.normal;
    o.depth_runner_up = sat.runner_up;
    return o;
  }
  o.distance = std::numeric_limits<double>::infinity();
  for (const Vec3& v : hull) keep_closer(o, v, closest_in_box(b, v));
  for (const Vec3& v : vb)
    for (int i = 0; i < n; ++i)
      for (int j = i + 1; j < n; ++j)
        for (int k = j + 1; k < n; ++k)
          keep_closer(o, closest_on_triangle(v, hull[i], hull[j], hull[k]), v);
  for (int i = 0; i < n; ++i)
    for (int j = i + 1; j < n; ++j)
      for (const auto& e : kBoxEdges) {
        Vec3 ca, cb;
        closest_segments(hull[i], hull[j], vb[e[0]], vb[e[1]], ca, cb);
        keep_closer(o, ca, cb);
      }
  o.normal = (o.point_a - o.point_b) / o.distance;
  return o;
}

// Golden-section minimiser of a convex function on [lo, hi]; returns the argmin.
double golden_min(const std::function<double(double)>& f, double lo, double hi, int iters,
                  double* fmin) {
  const double inv_phi = (std::sqrt(5.0) - 1.0) / 2.0;
  double x1 = hi - inv_phi * (hi - lo), x2 = lo + inv_phi * (hi - lo);
  double f1 = f(x1), f2 = f(x2);
  for (int i = 0; i < iters; ++i) {
    if (f1 <= f2) {
      hi = x2;
      x2 = x1;
      f2 = f1;
      x1 = hi - inv_phi * (hi - lo);
      f1 = f(x1);
    } else {
      lo = x1;
      x1 = x2;
      f1 = f2;
      x2 = lo + inv_phi * (hi - lo);
      f2 = f(x2);
    }
  }
  if (fmin != nullptr) *fmin = std::min(f1, f2);
  return f1 <= f2 ? x1 : x2;
}

// Cylinder core A against box core B. Separated convex sets reach their distance on
// the box's boundary, and dist(x, cylinder) is convex in x, so a nested golden-section
// search on each face finds it; the cylinder's own boundary needs no parametrisation.
// Callers centre the pair on the cylinder: in world coordinates of ~1 m the noise of
// the distance values (1e-16 m) leaves the minimiser loose by ~sqrt(noise x radius)
// along directions where the distance grows only quadratically, enough to tilt the
// normal by 1e-6 rad. (A long double version gave the same normals to 1e-8 rad.)
Oracle cylinder_box_oracle(const Cyl& c, const Box& b) {
  Oracle o;
  if ((closest_in_box(b, c.pose.position) - c.pose.position).norm() == 0.0) {
    o.intersecting = true;
    return o;
  }
  o.distance = std::numeric_limits<double>::infinity();
  for (int axis = 0; axis < 3; ++axis)
    for (double side : {-1.0, 1.0}) {
      const int j = (axis + 1) % 3, k = (axis + 2) % 3;
      auto point = [&](double u, double v) {
        Vec3 l;
        l[axis] = side * b.half[axis];
        l[j] = u;
        l[k] = v;
        return Vec3(b.pose.position + b.pose.rotation * l);
      };
      auto inner = [&](double u, double* fmin) {
        return golden_min(
            [&](double v) {
              const Vec3 x = point(u, v);
              return (x - closest_in_cylinder(c, x)).norm();
            },
            -b.half[k], b.half[k], 72, fmin);
      };
      const double u = golden_min(
          [&](double uu) {
            double f;
            inner(uu, &f);
            return f;
          },
          -b.half[j], b.half[j], 72, nullptr);
      const Vec3 x = point(u, inner(u, nullptr));
      keep_closer(o, closest_in_cylinder(c, x), x);
    }
  if (o.distance < 1e-12) {
    o.intersecting = true;
    return o;
  }
  o.normal = (o.point_a - o.point_b) / o.distance;
  return o;
}

// Number of vertices within kFeatureTol of the support plane of `verts` along -n
// (side = +1: the set lies above, minimising x.n) or +n (side = -1).
int support_feature(const std::vector<Vec3>& verts, const Vec3& n, double side,
                    std::vector<Vec3>* out) {
  double extreme = 1e300;
  for (const Vec3& v : verts) extreme = std::min(extreme, side * v.dot(n));
  int count = 0;
  for (const Vec3& v : verts)
    if (side * v.dot(n) <= extreme + kFeatureTol) {
      ++count;
      if (out != nullptr) out->push_back(v);
    }
  return count;
}

// Closest points of two polytopes are unique iff one side's closest feature is a
// vertex, or both are non-parallel edges.
bool unique_closest_points(const std::vector<Vec3>& va, const std::vector<Vec3>& vb,
                           const Vec3& n) {
  std::vector<Vec3> fa, fb;
  const int ka = support_feature(va, n, 1.0, &fa);
  const int kb = support_feature(vb, n, -1.0, &fb);
  if (ka == 1 || kb == 1) return true;
  if (ka == 2 && kb == 2)
    return (fa[1] - fa[0]).normalized().cross((fb[1] - fb[0]).normalized()).norm() > 1e-6;
  return false;
}

// ---------------------------------------------------------------------------------
// Shared checking and statistics
// ---------------------------------------------------------------------------------

struct Stats {
  const char* name;
  int pairs = 0;
  int separated = 0;
  int contact = 0;
  int cores_intersect = 0;
  int points_skipped = 0;  // closest points not unique: compared through membership only
  int normal_skipped = 0;  // core distance below kMinNormalDist
  int normal_relaxed = 0;  // core distance below kPositionTol / kNormalTol
  int ambiguous = 0;       // oracle too close to a decision boundary to judge
  int ccd_compared = 0;
  int ccd_capped = 0;
  int ccd_disagree = 0;
  int sharp_compared = 0;
  double err_distance = 0.0;
  double err_normal = 0.0;
  double err_normal_relaxed = 0.0;
  double err_points = 0.0;
  double err_on_core = 0.0;
  double err_contact_point = 0.0;
  double err_ccd_depth = 0.0;
  double err_ccd_normal = 0.0;
  double err_sharp_depth = 0.0;
  double err_fallback_depth = 0.0;
  double err_fallback_normal = 0.0;
  int fallback_compared = 0;
  int fallback_skipped = 0;  // penetration direction not unique

  void print() const {
    std::printf(
        "[%s] pairs %d: separated %d, contact %d, cores intersect %d; skipped: points %d, "
        "normal %d, ambiguous %d; normal at d < 1e-5 m: %d (max err %.2e rad)\n"
        "  max err: distance %.2e m, normal %.2e rad, closest points %.2e m, on core %.2e m, "
        "contact point %.2e m\n"
        "  libccd rounded: %d compared (%d capped, %d disagree), depth %.2e m, normal %.2e rad; "
        "sharp: %d compared, depth %.2e m\n"
        "  fallback: %d compared (%d direction not unique), depth %.2e m, normal %.2e rad\n",
        name, pairs, separated, contact, cores_intersect, points_skipped, normal_skipped, ambiguous,
        normal_relaxed, err_normal_relaxed, err_distance, err_normal, err_points, err_on_core,
        err_contact_point, ccd_compared, ccd_capped, ccd_disagree, err_ccd_depth, err_ccd_normal,
        sharp_compared, err_sharp_depth, fallback_compared, fallback_skipped, err_fallback_depth,
        err_fallback_normal);
  }
};

void track(double& worst, double err) { worst = std::max(worst, err); }

constexpr int kFpTrapped = FE_INVALID | FE_DIVBYZERO | FE_OVERFLOW;

// libccd computes 0/0 on degenerate segments of its EPA polytope (and copes with the
// NaN), so the traps are off while it runs.
class NoFpTraps {
 public:
  NoFpTraps() : saved_(fedisableexcept(kFpTrapped)) {}
  ~NoFpTraps() {
    feclearexcept(FE_ALL_EXCEPT);
    feenableexcept(saved_);
  }
  NoFpTraps(const NoFpTraps&) = delete;
  NoFpTraps& operator=(const NoFpTraps&) = delete;

 private:
  int saved_;
};

CcdPenetration untrapped_ccd_penetration(const ConvexPiece& a, const Pose& pa, const ConvexPiece& b,
                                         const Pose& pb, bool crust) {
  const NoFpTraps guard;
  return ccd_gjk_penetration(a, pa, b, pb, crust);
}

CrustContact untrapped_crust_contact(const ConvexPiece& a, const Pose& pa, const ConvexPiece& b,
                                     const Pose& pb) {
  const NoFpTraps guard;
  return ccd_crust_contact(a, pa, b, pb);
}

// Distance from a point to a core, for the membership checks.
using CoreDistance = std::function<double(const Vec3&)>;

// GJK + contact rule against a separated-cores oracle answer, and libccd on the
// rounded shapes for contacts.
void check_separated(const ConvexPiece& a, const Pose& pa, const ConvexPiece& b, const Pose& pb,
                     const Oracle& o, bool points_unique, const CoreDistance& dist_a,
                     const CoreDistance& dist_b, Stats& st) {
  const GjkResult g = gjk_distance(a, pa, b, pb);
  const double reach = a.crust + b.crust;
  ASSERT_FALSE(g.intersecting) << st.name << ": oracle distance " << o.distance;
  const double e_d = std::abs(g.distance - o.distance);
  track(st.err_distance, e_d);
  EXPECT_LE(e_d, kDistTol) << st.name << ": d " << g.distance << " oracle " << o.distance;

  const double e_on = std::max(dist_a(g.point_a), dist_b(g.point_b));
  track(st.err_on_core, e_on);
  EXPECT_LE(e_on, kOnCoreTol) << st.name;

  if (o.distance > kMinNormalDist) {
    const double e_n = angle_between(g.normal, o.normal);
    const double tol_n = std::max(kNormalTol, kPositionTol / o.distance);
    if (tol_n > kNormalTol) {
      ++st.normal_relaxed;
      track(st.err_normal_relaxed, e_n);
    } else {
      track(st.err_normal, e_n);
    }
    EXPECT_LE(e_n, tol_n) << st.name << ": d " << o.distance;
    // Any pair on the cores whose difference is d n is a pair of closest points.
    const double e_diff = ((g.point_a - g.point_b) - o.distance * o.normal).norm();
    EXPECT_LE(e_diff, kDistTol) << st.name;
  } else {
    ++st.normal_skipped;
  }

  const CrustContact c = crust_contact(g, a.crust, b.crust);
  if (std::abs(o.distance - reach) <= kDistTol) {
    ++st.ambiguous;
  } else {
    const bool oracle_contact = o.distance < reach;
    EXPECT_EQ(c.status == ContactStatus::Contact, oracle_contact)
        << st.name << ": d " << o.distance;
  }
  if (c.status == ContactStatus::Contact) {
    ++st.contact;
    EXPECT_NEAR(c.delta, reach - o.distance, kDistTol);
  } else {
    ++st.separated;
  }

  if (points_unique) {
    const double e_p = std::max((g.point_a - o.point_a).norm(), (g.point_b - o.point_b).norm());
    track(st.err_points, e_p);
    EXPECT_LE(e_p, kPointTol) << st.name;
    if (c.status == ContactStatus::Contact) {
      const Vec3 c_oracle =
          0.5 * ((o.point_a - a.crust * o.normal) + (o.point_b + b.crust * o.normal));
      const double e_c = (c.point - c_oracle).norm();
      track(st.err_contact_point, e_c);
      EXPECT_LE(e_c, kPointTol) << st.name;
    }
  } else {
    ++st.points_skipped;
  }

  // libccd on the rounded shapes: same contact decision, and EPA's depth is the crust
  // overlap. libccd has failure modes of its own on rounded shapes (a missed overlap
  // or a "touching" answer of depth ~0 from its absolute-epsilon tests, a reversed
  // normal): they are counted as disagreements, which must stay rare; the brute-force
  // oracle above is the precise reference.
  const double delta = reach - o.distance;
  if (std::abs(delta) < kCcdMinDepth) return;
  const CcdPenetration p = untrapped_ccd_penetration(a, pa, b, pb, true);
  if (p.capped) {
    ++st.ccd_capped;
    return;
  }
  ++st.ccd_compared;
  if (delta < 0.0) {
    st.ccd_disagree += p.intersect;
    return;
  }
  const double e_cd = std::abs(p.depth - delta);
  const double e_cn = angle_between(p.normal, o.normal);
  if (!p.intersect || e_cd > kCcdDepthTol || e_cn > kCcdNormalTol) {
    ++st.ccd_disagree;
    return;
  }
  track(st.err_ccd_depth, e_cd);
  track(st.err_ccd_normal, e_cn);
}

// Deep overlap: GJK must flag the cores and the fallback must match the oracle depth.
void check_intersecting(const ConvexPiece& a, const Pose& pa, const ConvexPiece& b, const Pose& pb,
                        const Oracle& o, Stats& st) {
  const GjkResult g = gjk_distance(a, pa, b, pb);
  if (o.depth <= kDistTol) {
    ++st.ambiguous;
    return;
  }
  ++st.cores_intersect;
  EXPECT_TRUE(g.intersecting) << st.name << ": oracle depth " << o.depth << " gjk d " << g.distance;
  EXPECT_EQ(crust_contact(g, a.crust, b.crust).status, ContactStatus::CoresIntersect);
  const CrustContact c = untrapped_crust_contact(a, pa, b, pb);
  EXPECT_EQ(c.status, ContactStatus::Contact);
  const double reach = a.crust + b.crust;
  const double e_d = std::abs(c.delta - (reach + o.depth));
  track(st.err_fallback_depth, e_d);
  EXPECT_LE(e_d, kDistTol) << st.name << ": depth " << o.depth;
  EXPECT_TRUE(c.point.allFinite());
  if (o.depth_runner_up - o.depth > 1e-7) {
    ++st.fallback_compared;
    const double e_n = angle_between(c.normal, o.depth_normal);
    track(st.err_fallback_normal, e_n);
    EXPECT_LE(e_n, kNormalTol) << st.name << ": depth " << o.depth;
  } else {
    ++st.fallback_skipped;
  }
}

// Largest s in [0, s_max] with f(s) <= target for f non-decreasing in s (bisection).
double bisect(const std::function<double(double)>& f, double target, double s_max) {
  double lo = 0.0, hi = s_max;
  for (int i = 0; i < 44; ++i) {
    const double mid = 0.5 * (lo + hi);
    (f(mid) <= target ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

// Core distance by our GJK along a placement ray, used only to place test pairs (the
// oracles judge the result): B at pb.position + s u.
std::function<double(double)> gjk_distance_along(const ConvexPiece& a, const Pose& pa,
                                                 const ConvexPiece& b, const Pose& pb,
                                                 const Vec3& u) {
  return [&a, pa, &b, pb, u](double s) {
    const GjkResult g = gjk_distance(a, pa, b, Pose{pb.position + s * u, pb.rotation});
    return g.intersecting ? 0.0 : g.distance;
  };
}

// Oracle answer computed with the pair shifted by -shift (world coordinates of ~1 m
// would add 1e-16 m noise to the golden-section search), moved back.
Oracle shifted_back(Oracle o, const Vec3& shift) {
  o.point_a += shift;
  o.point_b += shift;
  return o;
}

void expect_libccd_agrees(const Stats& st) {
  EXPECT_LE(st.ccd_disagree, std::max(2, st.ccd_compared / 100)) << st.name;
  EXPECT_LE(st.ccd_capped, std::max(1, st.ccd_compared / 1000)) << st.name;
}

// Target core distance: a third separated, a third touching within 1e-7 m of the crust
// reach, a third overlapping inside the crust.
double target_distance(Rng& rng, double reach) {
  switch (rng() % 3) {
    case 0:
      return reach + uniform(rng, 1e-6, 3e-3);
    case 1:
      return reach + (rng() & 1 ? 1.0 : -1.0) * uniform(rng, 1e-8, 1e-7);
    default:
      return uniform(rng, 1e-6, reach - 1e-6);
  }
}

Vec3 random_position(Rng& rng) {
  return Vec3(uniform(rng, 0, 1), uniform(rng, 0, 0.3), uniform(rng, 0, 0.5));
}

// ---------------------------------------------------------------------------------
// Tests
// ---------------------------------------------------------------------------------

// Floating-point traps on for every test here (STYLE.md, errors): a NaN, a division by
// zero or an overflow in the kernels or the oracles aborts the test.
class FpTraps : public ::testing::Environment {
 public:
  void SetUp() override { feenableexcept(kFpTrapped); }
  void TearDown() override { fedisableexcept(kFpTrapped); }
};
const ::testing::Environment* const kFpTraps = ::testing::AddGlobalTestEnvironment(new FpTraps);

TEST(ConvexShapes, SupportMappings) {
  const ConvexPiece box = make_box(kSpacerHalf, kSpacerCrust);
  EXPECT_DOUBLE_EQ(box.core_half_extents.x(), 13.25e-3);
  Pose pose{Vec3(1.0, 2.0, 3.0), Eigen::AngleAxisd(0.5 * M_PI, Vec3::UnitZ()).toRotationMatrix()};
  // Local x maps to world y: the support along world +y is the local +x face.
  const Vec3 s = support_core(box, pose, Vec3(0.1, 1.0, 0.2));
  EXPECT_NEAR(s.y() - 2.0, 13.25e-3, 1e-15);
  EXPECT_NEAR(support_shape(box, pose, Vec3(0.0, 1.0, 0.0)).y() - 2.0, 13.5e-3, 1e-15);

  const ConvexPiece cyl = make_cylinder(2e-3, 3e-3, 0.5e-3);
  const Vec3 c = support_core_local(cyl, Vec3(3.0, 4.0, -1.0));
  EXPECT_NEAR(c.x(), 1.5e-3 * 0.6, 1e-18);
  EXPECT_NEAR(c.y(), 1.5e-3 * 0.8, 1e-18);
  EXPECT_DOUBLE_EQ(c.z(), -2.5e-3);
  EXPECT_DOUBLE_EQ(support_core_local(cyl, Vec3(0.0, 0.0, 1.0)).z(), 2.5e-3);

  const ConvexPiece sphere = make_sphere(1e-3);
  EXPECT_EQ(support_core(sphere, pose, Vec3(1, 1, 1)), pose.position);
  EXPECT_NEAR((support_shape(sphere, pose, Vec3(0, 0, 2)) - pose.position).z(), 1e-3, 1e-15);

  const std::array<Vec3, 4> tet = {Vec3(0, 0, 0), Vec3(1e-3, 0, 0), Vec3(0, 1e-3, 0),
                                   Vec3(0, 0, 1e-3)};
  const ConvexPiece poly = make_polyhedron(tet, 1e-4);
  EXPECT_EQ(support_core_local(poly, Vec3(-1, 2, 1)), tet[2]);
  EXPECT_NEAR(bounding_radius(poly), 1.1e-3, 1e-18);
}

TEST(Gjk, AnalyticStackedBoxesAndSpheres) {
  // Two flat spacer arms stacked along z with their sharp faces 0.1 mm interpenetrating:
  // core gap 0.4 mm, delta 0.1 mm, normal -z (B is above A), C midway in the overlap.
  const ConvexPiece box = make_box(kSpacerHalf, kSpacerCrust);
  const Pose pa{Vec3(0.2, 0.1, 0.05), Mat3::Identity()};
  const Pose pb{pa.position + Vec3(1e-3, 0.0, 2.9e-3), Mat3::Identity()};
  const GjkResult g = gjk_distance(box, pa, box, pb);
  ASSERT_FALSE(g.intersecting);
  EXPECT_NEAR(g.distance, 0.4e-3, 1e-15);
  EXPECT_NEAR(angle_between(g.normal, -Vec3::UnitZ()), 0.0, 1e-12);
  const CrustContact c = crust_contact(g, box.crust, box.crust);
  ASSERT_EQ(c.status, ContactStatus::Contact);
  EXPECT_NEAR(c.delta, 0.1e-3, 1e-15);
  EXPECT_NEAR(c.point.z() - pa.position.z(), 1.45e-3, 1e-15);

  const ConvexPiece s1 = make_sphere(1e-3), s2 = make_sphere(2e-3);
  const Pose q1{Vec3(0.1, 0.1, 0.1), Mat3::Identity()};
  const Pose q2{Vec3(0.1 + 1e-3, 0.1 + 2e-3, 0.1 - 2e-3), Mat3::Identity()};
  const GjkResult gs = gjk_distance(s1, q1, s2, q2);
  EXPECT_NEAR(gs.distance, 3e-3, 1e-15);
  const CrustContact cs = crust_contact(gs, s1.crust, s2.crust);
  EXPECT_EQ(cs.status, ContactStatus::Separated);
  const Pose q3{Vec3(0.1 + 2.5e-3, 0.1, 0.1), Mat3::Identity()};
  const CrustContact cs3 = crust_contact(gjk_distance(s1, q1, s2, q3), s1.crust, s2.crust);
  ASSERT_EQ(cs3.status, ContactStatus::Contact);
  EXPECT_NEAR(cs3.delta, 0.5e-3, 1e-15);
  EXPECT_NEAR(angle_between(cs3.normal, -Vec3::UnitX()), 0.0, 1e-12);
  EXPECT_NEAR(cs3.point.x(), 0.1 + 0.75e-3, 1e-15);  // midway between the two surfaces
}

TEST(Gjk, BoxBoxAgainstOracleAndLibccd) {
  Rng rng(20240611);
  const ConvexPiece box = make_box(kSpacerHalf, kSpacerCrust);
  const ConvexPiece sharp = make_box(kSpacerHalf, 0.0);
  const double reach = 2.0 * kSpacerCrust;
  const double s_max = 2.0 * bounding_radius(box) + 5e-3;
  Stats st{"box-box"};
  int aligned = 0;
  for (int k = 0; k < kBoxBoxPairs; ++k) {
    Pose pa{random_position(rng), random_rotation(rng)};
    Pose pb{pa.position, random_rotation(rng)};
    // One pair in 20 has parallel faces (a settled packing has many).
    if (rng() % 20 == 0) {
      pb.rotation = pa.rotation * random_axis_permutation(rng);
      ++aligned;
    }
    const Vec3 u = random_unit(rng);
    auto core_distance = [&](double s) {
      const Oracle o =
          box_box_oracle({pa, box.core_half_extents},
                         {Pose{pa.position + s * u, pb.rotation}, box.core_half_extents});
      return o.intersecting ? 0.0 : o.distance;
    };
    pb.position = pa.position + bisect(core_distance, target_distance(rng, reach), s_max) * u;
    ++st.pairs;
    const Box core_a{pa, box.core_half_extents}, core_b{pb, box.core_half_extents};
    const Oracle o = box_box_oracle(core_a, core_b);
    if (o.intersecting) {
      check_intersecting(box, pa, box, pb, o, st);
      continue;
    }
    const std::vector<Vec3> va = box_vertices(core_a), vb = box_vertices(core_b);
    const bool unique = unique_closest_points(va, vb, o.normal);
    check_separated(
        box, pa, box, pb, o, unique,
        [&](const Vec3& p) { return (closest_in_box(core_a, p) - p).norm(); },
        [&](const Vec3& p) { return (closest_in_box(core_b, p) - p).norm(); }, st);

    // Sharp boxes: libccd EPA against the SAT depth; the rounded boxes lie inside the
    // sharp ones, so a crust contact implies sharp overlap at least as deep.
    const Box sharp_a{pa, kSpacerHalf}, sharp_b{pb, kSpacerHalf};
    const SatAnswer sat =
        sat_on_vertices(box_vertices(sharp_a), box_vertices(sharp_b), box_axes(pa, pb));
    const double delta = reach - o.distance;
    if (delta > kDistTol) {
      EXPECT_TRUE(sat.overlap);
      EXPECT_GE(sat.depth, delta - kDistTol);
    }
    if (sat.overlap && sat.depth > kCcdDepthTol) {
      const CcdPenetration p = untrapped_ccd_penetration(sharp, pa, sharp, pb, false);
      ASSERT_FALSE(p.capped);
      ASSERT_TRUE(p.intersect);
      ++st.sharp_compared;
      const double e = std::abs(p.depth - sat.depth);
      track(st.err_sharp_depth, e);
      EXPECT_LE(e, kCcdDepthTol);
      if (sat.runner_up - sat.depth > 1e-7) {
        EXPECT_LE(angle_between(p.normal, sat.normal), kCcdSharpNormalTol);
      }
    }
  }
  st.print();
  std::printf("  aligned (parallel-face) pairs: %d\n", aligned);
  EXPECT_EQ(st.ambiguous, 0);
  EXPECT_GT(st.contact, kBoxBoxPairs / 4);
  EXPECT_GT(st.separated, kBoxBoxPairs / 4);
  // Non-unique closest points come from the parallel-face pairs only.
  EXPECT_LE(st.points_skipped, aligned + kBoxBoxPairs / 100);
  EXPECT_LE(st.points_skipped, kBoxBoxPairs / 10);
  EXPECT_EQ(st.normal_skipped, 0);
  expect_libccd_agrees(st);
}

TEST(Gjk, SphereBoxAgainstOracleAndLibccd) {
  Rng rng(7);
  const ConvexPiece box = make_box(kSpacerHalf, kSpacerCrust);
  Stats st{"sphere-box"};
  for (int k = 0; k < kSphereBoxPairs; ++k) {
    const ConvexPiece sphere = make_sphere(uniform(rng, 0.5e-3, 3e-3));
    const bool sphere_is_a = rng() & 1;
    const Pose pbox{random_position(rng), random_rotation(rng)};
    const Vec3 u = random_unit(rng);
    const Box core{pbox, box.core_half_extents};
    const double reach = sphere.crust + box.crust;
    auto core_distance = [&](double s) {
      return (closest_in_box(core, pbox.position + s * u) - (pbox.position + s * u)).norm();
    };
    // One pair in ten with the centre inside the box core: the fallback case.
    double s;
    if (k % 10 == 0) {
      s = uniform(rng, 0.0, 0.999) * bisect(core_distance, 0.0, 0.1);
    } else {
      s = bisect(core_distance, target_distance(rng, reach), 0.1);
    }
    const Pose psph{pbox.position + s * u, random_rotation(rng)};
    ++st.pairs;
    const Oracle o = point_box_oracle(psph.position, core, sphere_is_a);
    const ConvexPiece& a = sphere_is_a ? sphere : box;
    const ConvexPiece& b = sphere_is_a ? box : sphere;
    const Pose& pa = sphere_is_a ? psph : pbox;
    const Pose& pb = sphere_is_a ? pbox : psph;
    if (o.intersecting) {
      check_intersecting(a, pa, b, pb, o, st);
      continue;
    }
    auto on_sphere = [&](const Vec3& p) { return (p - psph.position).norm(); };
    auto on_box = [&](const Vec3& p) { return (closest_in_box(core, p) - p).norm(); };
    check_separated(a, pa, b, pb, o, true,
                    sphere_is_a ? CoreDistance(on_sphere) : CoreDistance(on_box),
                    sphere_is_a ? CoreDistance(on_box) : CoreDistance(on_sphere), st);
  }
  st.print();
  EXPECT_EQ(st.ambiguous, 0);
  EXPECT_EQ(st.points_skipped, 0);
  EXPECT_EQ(st.normal_skipped, 0);
  EXPECT_GT(st.cores_intersect, kSphereBoxPairs / 20);
  EXPECT_GT(st.contact, kSphereBoxPairs / 4);
  EXPECT_LE(st.fallback_skipped, st.cores_intersect / 10);
  expect_libccd_agrees(st);
}

TEST(Gjk, CylinderBoxAgainstOracleAndLibccd) {
  Rng rng(99);
  const ConvexPiece box = make_box(kSpacerHalf, kSpacerCrust);
  Stats st{"cylinder-box"};
  int oracle_intersecting = 0;
  for (int k = 0; k < kCylinderBoxPairs; ++k) {
    const ConvexPiece cyl =
        make_cylinder(uniform(rng, 1e-3, 3e-3), uniform(rng, 1e-3, 5e-3), kSpacerCrust);
    const Pose pc{random_position(rng), random_rotation(rng)};
    Pose pbox{pc.position, random_rotation(rng)};
    const Vec3 u = random_unit(rng);
    const double reach = cyl.crust + box.crust;
    pbox.position +=
        bisect(gjk_distance_along(cyl, pc, box, pbox, u), target_distance(rng, reach), 0.05) * u;
    ++st.pairs;
    const Cyl core_c{pc, cyl.core_radius, cyl.core_half_height};
    const Box core_b{pbox, box.core_half_extents};
    const Oracle o =
        shifted_back(cylinder_box_oracle(
                         {Pose{Vec3::Zero(), pc.rotation}, cyl.core_radius, cyl.core_half_height},
                         {Pose{pbox.position - pc.position, pbox.rotation}, box.core_half_extents}),
                     pc.position);
    if (o.intersecting || o.distance < 1e-7) {
      // The oracle has no penetration depth for cylinders; GJK must agree on overlap.
      ++oracle_intersecting;
      const GjkResult g = gjk_distance(cyl, pc, box, pbox);
      if (o.intersecting) {
        EXPECT_TRUE(g.intersecting || g.distance < 1e-9);
      }
      continue;
    }
    check_separated(
        cyl, pc, box, pbox, o, false,
        [&](const Vec3& p) { return (closest_in_cylinder(core_c, p) - p).norm(); },
        [&](const Vec3& p) { return (closest_in_box(core_b, p) - p).norm(); }, st);
  }
  st.print();
  std::printf("  oracle intersecting or within 1e-7 m: %d\n", oracle_intersecting);
  EXPECT_EQ(st.ambiguous, 0);
  EXPECT_EQ(st.normal_skipped, 0);
  EXPECT_GT(st.contact, kCylinderBoxPairs / 3);
  EXPECT_GT(st.separated, kCylinderBoxPairs / 4);
  EXPECT_LE(oracle_intersecting, kCylinderBoxPairs / 100);
  expect_libccd_agrees(st);
}

TEST(Gjk, PolyhedronBoxAgainstOracleAndLibccd) {
  Rng rng(4242);
  const ConvexPiece box = make_box(kSpacerHalf, kSpacerCrust);
  constexpr double kCrust = 0.2e-3;
  Stats st{"polyhedron-box"};
  for (int k = 0; k < kPolyhedronBoxPairs; ++k) {
    // Points on an ellipsoid are all hull vertices; one polyhedron in five is a box
    // given by its eight corners.
    std::vector<Vec3> local;
    if (k % 5 == 0) {
      const Vec3 h(uniform(rng, 1e-3, 3e-3), uniform(rng, 1e-3, 3e-3), uniform(rng, 1e-3, 3e-3));
      for (int i = 0; i < 8; ++i)
        local.emplace_back((i & 1) ? h.x() : -h.x(), (i & 2) ? h.y() : -h.y(),
                           (i & 4) ? h.z() : -h.z());
    } else {
      const Vec3 axes(uniform(rng, 1e-3, 3e-3), uniform(rng, 1e-3, 3e-3), uniform(rng, 1e-3, 3e-3));
      const int n = 8 + int(rng() % 5);
      for (int i = 0; i < n; ++i) local.push_back(random_unit(rng).cwiseProduct(axes));
    }
    const ConvexPiece poly = make_polyhedron(local, kCrust);
    const Pose pp{random_position(rng), random_rotation(rng)};
    Pose pbox{pp.position, random_rotation(rng)};
    const Vec3 u = random_unit(rng);
    const auto along = gjk_distance_along(poly, pp, box, pbox, u);
    // One pair in eight with intersecting cores: the fallback against the SAT depth.
    const double s = k % 8 == 0 ? bisect(along, 0.0, 0.05) - uniform(rng, 1e-6, 5e-4)
                                : bisect(along, target_distance(rng, kCrust + box.crust), 0.05);
    pbox.position += s * u;
    ++st.pairs;
    std::vector<Vec3> hull;
    for (const Vec3& v : local) hull.push_back(pp.position + pp.rotation * v);
    const Box core_b{pbox, box.core_half_extents};
    const Oracle o = hull_box_oracle(hull, core_b);
    if (o.intersecting) {
      check_intersecting(poly, pp, box, pbox, o, st);
      continue;
    }
    const bool unique = unique_closest_points(hull, box_vertices(core_b), o.normal);
    // On the polyhedron core: the closest point lies on A's supporting plane along -n
    // (membership in the hull itself holds by construction: a convex combination of
    // support points).
    const Vec3 n = o.normal;
    double h_min = 1e300;
    for (const Vec3& v : hull) h_min = std::min(h_min, v.dot(n));
    check_separated(
        poly, pp, box, pbox, o, unique, [&](const Vec3& p) { return std::abs(p.dot(n) - h_min); },
        [&](const Vec3& p) { return (closest_in_box(core_b, p) - p).norm(); }, st);
  }
  st.print();
  EXPECT_EQ(st.ambiguous, 0);
  EXPECT_EQ(st.normal_skipped, 0);
  EXPECT_LE(st.points_skipped, kPolyhedronBoxPairs / 100);
  EXPECT_GT(st.contact, kPolyhedronBoxPairs / 3);
  EXPECT_GT(st.cores_intersect, kPolyhedronBoxPairs / 10);
  EXPECT_LE(st.fallback_skipped, st.cores_intersect / 10);
  expect_libccd_agrees(st);
}

TEST(CcdFallback, DeepBoxBoxOverlapMatchesSatDepth) {
  Rng rng(31337);
  const ConvexPiece box = make_box(kSpacerHalf, kSpacerCrust);
  Stats st{"box-box deep"};
  for (int k = 0; k < 500; ++k) {
    const Pose pa{random_position(rng), random_rotation(rng)};
    Pose pb{pa.position, random_rotation(rng)};
    if (k % 10 == 0) pb.rotation = pa.rotation * random_axis_permutation(rng);
    const Vec3 u = random_unit(rng);
    auto core_distance = [&](double s) {
      const Oracle o =
          box_box_oracle({pa, box.core_half_extents},
                         {Pose{pa.position + s * u, pb.rotation}, box.core_half_extents});
      return o.intersecting ? 0.0 : o.distance;
    };
    const double s_touch = bisect(core_distance, 0.0, 0.05);
    pb.position = pa.position + (s_touch - uniform(rng, 1e-6, 1e-3)) * u;
    ++st.pairs;
    const Oracle o = box_box_oracle({pa, box.core_half_extents}, {pb, box.core_half_extents});
    ASSERT_TRUE(o.intersecting);
    check_intersecting(box, pa, box, pb, o, st);
  }
  st.print();
  EXPECT_LE(st.ambiguous, 5);
  EXPECT_LE(st.fallback_skipped, st.pairs / 10);
}

// A slowly moving pair over 1000 steps: the warm start from last step's simplex gives
// the cold answer.
void run_warm_start(const ConvexPiece& a, const ConvexPiece& b, std::uint64_t seed,
                    const char* name) {
  Rng rng(seed);
  const Vec3 omega_a = 0.4 * random_unit(rng),
             omega_b = 0.7 * random_unit(rng);  // rad per 1000 steps
  const Mat3 ra0 = random_rotation(rng), rb0 = random_rotation(rng);
  const Vec3 xa(0.3, 0.1, 0.2);
  const Vec3 u = random_unit(rng), lateral = random_unit(rng).cross(u).normalized();
  auto pose_a = [&](double tau) {
    return Pose{
        xa, Eigen::AngleAxisd(omega_a.norm() * tau, omega_a.normalized()).toRotationMatrix() * ra0};
  };
  auto pose_b = [&](double tau, double s) {
    return Pose{
        xa + s * u + 2e-3 * tau * lateral,
        Eigen::AngleAxisd(omega_b.norm() * tau, omega_b.normalized()).toRotationMatrix() * rb0};
  };
  // Approach from 3 mm beyond the touching of the cores at mid-run to 0.3 mm inside
  // it, and back, with a lateral drift: separated, crust contact, intersecting cores.
  const Pose mid_b = pose_b(0.5, 0.0);
  const double s_touch = bisect(gjk_distance_along(a, pose_a(0.5), b, mid_b, u), 0.0, 0.05);
  GjkSimplex simplex;
  int cold_iterations = 0, warm_iterations = 0, contacts = 0, intersecting = 0;
  double err_d = 0.0, err_n = 0.0, err_p = 0.0;
  for (int step = 0; step < 1000; ++step) {
    const double tau = step / 1000.0;
    const Pose pa = pose_a(tau);
    const Pose pb = pose_b(tau, s_touch + 3e-3 - 3.3e-3 * (1.0 - std::abs(2.0 * tau - 1.0)));
    const GjkResult cold = gjk_distance(a, pa, b, pb);
    const GjkResult warm = gjk_distance(a, pa, b, pb, simplex);
    cold_iterations += cold.iterations;
    warm_iterations += warm.iterations;
    ASSERT_EQ(warm.intersecting, cold.intersecting) << name << " step " << step;
    simplex = warm.simplex;
    if (cold.intersecting) {
      ++intersecting;
      continue;
    }
    if (cold.distance < a.crust + b.crust) ++contacts;
    err_d = std::max(err_d, std::abs(warm.distance - cold.distance));
    err_n = std::max(err_n, angle_between(warm.normal, cold.normal));
    err_p = std::max(err_p, std::max((warm.point_a - cold.point_a).norm(),
                                     (warm.point_b - cold.point_b).norm()));
  }
  std::printf(
      "[warm start %s] contact %d, intersecting %d of 1000 steps; mean iterations cold %.2f, "
      "warm %.2f; max diff distance %.1e m, normal %.1e rad, points %.1e m\n",
      name, contacts, intersecting, cold_iterations / 1000.0, warm_iterations / 1000.0, err_d,
      err_n, err_p);
  EXPECT_LE(err_d, 1e-12);
  EXPECT_LE(err_n, 1e-7);
  EXPECT_LE(err_p, kPointTol);
  EXPECT_GT(contacts, 100);
  EXPECT_LT(warm_iterations, cold_iterations);
}

TEST(Gjk, WarmStartMatchesColdOver1000Steps) {
  const ConvexPiece box = make_box(kSpacerHalf, kSpacerCrust);
  run_warm_start(box, box, 1, "box-box");
  run_warm_start(make_cylinder(2e-3, 3e-3, kSpacerCrust), box, 2, "cylinder-box");
  const std::array<Vec3, 6> octa = {Vec3(2e-3, 0, 0),  Vec3(-2e-3, 0, 0), Vec3(0, 1e-3, 0),
                                    Vec3(0, -1e-3, 0), Vec3(0, 0, 3e-3),  Vec3(0, 0, -3e-3)};
  run_warm_start(make_polyhedron(octa, 0.2e-3), box, 3, "octahedron-box");
  run_warm_start(make_sphere(1.5e-3), box, 4, "sphere-box");
}

// Random spacer pairs within bounding-sphere distance; one in twenty parallel.
struct BoxPair {
  Pose pa, pb;
};

BoxPair random_box_pair(Rng& rng, double range) {
  BoxPair p;
  p.pa = Pose{random_position(rng), random_rotation(rng)};
  p.pb.rotation =
      rng() % 20 == 0 ? Mat3(p.pa.rotation * random_axis_permutation(rng)) : random_rotation(rng);
  p.pb.position = p.pa.position + uniform(rng, 0.0, range) * random_unit(rng);
  return p;
}

TEST(BoxSat, ExactOnSharpBoxesAndNeverRejectsAContact) {
  Rng rng(5);
  const ConvexPiece box = make_box(kSpacerHalf, kSpacerCrust);
  const Vec3 half = sharp_half_extents(box);
  const double range = 2.0 * half.norm();
  int separated = 0, contacts = 0, margin_checked = 0;
  constexpr double kMargin = 0.5e-3;
  for (int k = 0; k < 20000; ++k) {
    const BoxPair p = random_box_pair(rng, range);
    const BoxSatResult sat = box_sat(half, p.pa, half, p.pb, 0.0);
    const SatAnswer brute = sat_on_vertices(box_vertices({p.pa, half}), box_vertices({p.pb, half}),
                                            box_axes(p.pa, p.pb));
    if (std::abs(brute.max_gap) > 1e-12) {
      EXPECT_EQ(sat.separated, !brute.overlap) << "pair " << k;
    }
    if (sat.separated) {
      ++separated;
      EXPECT_TRUE(box_separated_on_axis(half, p.pa, half, p.pb, sat.axis, 0.0));
      // The reported gap is the projection gap along the reported unit axis.
      double min_a = 1e300, max_a = -1e300, min_b = 1e300, max_b = -1e300;
      for (const Vec3& v : box_vertices({p.pa, half})) {
        min_a = std::min(min_a, v.dot(sat.axis_world));
        max_a = std::max(max_a, v.dot(sat.axis_world));
      }
      for (const Vec3& v : box_vertices({p.pb, half})) {
        min_b = std::min(min_b, v.dot(sat.axis_world));
        max_b = std::max(max_b, v.dot(sat.axis_world));
      }
      EXPECT_NEAR(sat.gap, std::max(min_b - max_a, min_a - max_b), 1e-13);
    }
    const GjkResult g = gjk_distance(box, p.pa, box, p.pb);
    if (g.intersecting || g.distance < 2.0 * kSpacerCrust) {
      ++contacts;
      EXPECT_FALSE(sat.separated) << "pair " << k << ": SAT rejects a crust contact";
      for (int axis = 0; axis < kBoxSatAxisCount; ++axis)
        EXPECT_FALSE(box_separated_on_axis(half, p.pa, half, p.pb, axis, 0.0)) << "axis " << axis;
    }
    // A margin m rejects only boxes more than m apart.
    const BoxSatResult sat_m = box_sat(half, p.pa, half, p.pb, kMargin);
    if (sat_m.separated) {
      ++margin_checked;
      const Oracle o = box_box_oracle({p.pa, half}, {p.pb, half});
      ASSERT_FALSE(o.intersecting);
      EXPECT_GT(o.distance, kMargin - 1e-12);
    }
  }
  std::printf("[box SAT] 20000 pairs: separated %d, crust contacts %d, margin rejects %d\n",
              separated, contacts, margin_checked);
  EXPECT_GT(contacts, 1000);
  EXPECT_GT(separated, 5000);
}

TEST(BoxSat, CachedAxisKeepsSeparatingAndNeverRejectsAContact) {
  Rng rng(6);
  const ConvexPiece box = make_box(kSpacerHalf, kSpacerCrust);
  const Vec3 half = sharp_half_extents(box);
  int cached = 0, still = 0;
  for (int k = 0; k < 2000; ++k) {
    BoxPair p = random_box_pair(rng, 2.0 * half.norm());
    // Relative motion per step: 1e-5 m and 1e-3 rad (1 m/s, 100 rad/s at dt = 1e-5 s).
    const Vec3 dx = 1e-5 * random_unit(rng);
    const Mat3 dr = Eigen::AngleAxisd(1e-3, random_unit(rng)).toRotationMatrix();
    int axis = -1;
    for (int step = 0; step < 50; ++step) {
      if (axis >= 0) {
        ++cached;
        const bool sep = box_separated_on_axis(half, p.pa, half, p.pb, axis, 0.0);
        still += sep;
        if (sep) {
          const GjkResult g = gjk_distance(box, p.pa, box, p.pb);
          EXPECT_TRUE(!g.intersecting && g.distance >= 2.0 * kSpacerCrust);
          p.pb.position += dx;
          p.pb.rotation = dr * p.pb.rotation;
          continue;
        }
      }
      const BoxSatResult sat = box_sat(half, p.pa, half, p.pb, 0.0);
      axis = sat.separated ? sat.axis : -1;
      p.pb.position += dx;
      p.pb.rotation = dr * p.pb.rotation;
    }
  }
  std::printf("[box SAT cache] %d re-tests, %.3f %% still separated\n", cached,
              100.0 * still / cached);
  EXPECT_GT(double(still) / cached, 0.99);
}

TEST(BoxSat, ParallelEdgesDoNotBreakTheTest) {
  // Identical orientation: all nine edge axes are degenerate and skipped; the face
  // axes alone must decide.
  const Vec3 half = kSpacerHalf;
  const Mat3 r = Eigen::AngleAxisd(0.3, Vec3(1, 2, 3).normalized()).toRotationMatrix();
  const Pose pa{Vec3(0.5, 0.5, 0.5), r};
  for (double gap : {-1e-4, 1e-4}) {
    const Pose pb{pa.position + r * Vec3(0.0, 2.0 * half.y() + gap, 0.0), r};
    const BoxSatResult s = box_sat(half, pa, half, pb, 0.0);
    EXPECT_EQ(s.separated, gap > 0.0);
    if (s.separated) {
      EXPECT_EQ(s.axis, 1);
      EXPECT_NEAR(s.gap, gap, 1e-15);
    }
    // A_i x B_i vanish (skipped); A_i x B_j for i != j are face normals again.
    for (int i = 0; i < 3; ++i)
      EXPECT_FALSE(box_separated_on_axis(half, pa, half, pb, 6 + 4 * i, 0.0));
    EXPECT_EQ(box_separated_on_axis(half, pa, half, pb, 6 + 3 * 2 + 0, 0.0),
              gap > 0.0);  // z x x = y
  }
}

// The closed-form face / edge test (box_distance.hpp) where it answers: the exact
// distance, normal and closest points of the oracle, on random spacer pairs (as in
// BoxBoxAgainstOracleAndLibccd, one in twenty with parallel faces) and on the pairs of
// a settled packing of crosses: two arms lying nearly flat on each other, crossed at
// any heading, tilted by 1e-6 to 0.1 rad, at core distances about the crust reach.
// It must answer most of the latter (their closest features are an edge on an edge,
// or a corner on a face) and never the intersecting ones.
// Tolerances: distance and points 1e-9 m (kDistTol, kPointTol), the normal 1e-6 rad,
// as for GJK; the closest points are checked to lie on their cores (1e-10 m) and to
// differ by d n, which holds whether or not they are unique.
TEST(BoxFaceDistance, ExactWhereItAnswers) {
  Rng rng(424242);
  const ConvexPiece box = make_box(kSpacerHalf, kSpacerCrust);
  const Vec3 h = box.core_half_extents;
  const double reach = 2.0 * kSpacerCrust;
  const double s_max = 2.0 * bounding_radius(box) + 5e-3;
  int answered[2] = {0, 0}, separated[2] = {0, 0}, intersecting = 0, edge_edge = 0, hinted = 0;
  double worst_d = 0.0, worst_n = 0.0, worst_gjk = 0.0;
  for (int family = 0; family < 2; ++family) {
    for (int k = 0; k < 3000; ++k) {
      Pose pa{random_position(rng), random_rotation(rng)};
      Pose pb{pa.position, random_rotation(rng)};
      Vec3 u = random_unit(rng);
      if (family == 0) {
        if (rng() % 20 == 0) pb.rotation = pa.rotation * random_axis_permutation(rng);
      } else {
        // Both arms with their 2 mm axis (y) vertical, B above A, crossed at a heading,
        // each tilted by a small angle about a random horizontal axis.
        auto tilt = [&](Rng& g) {
          const double a = std::pow(10.0, uniform(g, -6.0, -1.0));
          const double phi = uniform(g, 0.0, 2.0 * M_PI);
          return Mat3(Eigen::AngleAxisd(a, Vec3(std::cos(phi), 0.0, std::sin(phi))));
        };
        const Mat3 base = pa.rotation;
        pa.rotation = base * tilt(rng);
        pb.rotation = base * Mat3(Eigen::AngleAxisd(uniform(rng, 0.0, 2.0 * M_PI), Vec3::UnitY())) *
                      tilt(rng);
        const Vec3 off(uniform(rng, -12e-3, 12e-3), 0.0, uniform(rng, -12e-3, 12e-3));
        pa.position -= base * off;
        u = base.col(1);
      }
      auto core_distance = [&](double s) {
        const Oracle o = box_box_oracle({pa, h}, {Pose{pa.position + s * u, pb.rotation}, h});
        return o.intersecting ? 0.0 : o.distance;
      };
      // One pair in ten touching, then pushed in: cores intersecting.
      const double target = k % 10 == 0 ? 1e-9 : target_distance(rng, reach);
      pb.position = pa.position + bisect(core_distance, target, s_max) * u;
      if (k % 10 == 0) pb.position -= uniform(rng, 1e-6, 2e-4) * u;
      const Box core_a{pa, h}, core_b{pb, h};
      const Oracle o = box_box_oracle(core_a, core_b);
      GjkResult f;
      const bool ok = box_face_distance(h, pa, h, pb, f);
      if (o.intersecting) {
        ++intersecting;
        EXPECT_FALSE(ok) << "family " << family << " pair " << k;
        continue;
      }
      ++separated[family];
      if (!ok) continue;
      ++answered[family];
      const double ed = std::abs(f.distance - o.distance);
      const double en = angle_between(f.normal, o.normal);
      worst_d = std::max(worst_d, ed);
      worst_n = std::max(worst_n, en);
      EXPECT_LE(ed, kDistTol) << "family " << family << " pair " << k;
      if (o.distance > kMinNormalDist) {
        EXPECT_LE(en, kNormalTol) << "family " << family << " pair " << k;
      }
      EXPECT_LE((closest_in_box(core_a, f.point_a) - f.point_a).norm(), kOnCoreTol);
      EXPECT_LE((closest_in_box(core_b, f.point_b) - f.point_b).norm(), kOnCoreTol);
      EXPECT_LE((f.point_a - f.point_b - f.distance * f.normal).norm(), kPointTol);
      const std::vector<Vec3> va = box_vertices(core_a), vb = box_vertices(core_b);
      if (unique_closest_points(va, vb, o.normal)) {
        EXPECT_LE((f.point_a - o.point_a).norm(), kPointTol);
        EXPECT_LE((f.point_b - o.point_b).norm(), kPointTol);
      }
      // An edge pair's normal is along no face axis of either box.
      if (std::max((pa.rotation.transpose() * f.normal).cwiseAbs().maxCoeff(),
                   (pb.rotation.transpose() * f.normal).cwiseAbs().maxCoeff()) < 1.0 - 1e-12)
        ++edge_edge;
      // Any axis whose witness holds is exact: a hint (last step's axis in the narrow
      // phase) changes the cost only.
      for (int hint = 0; hint < 15; ++hint) {
        GjkResult fh;
        int axis = hint;
        if (!box_face_distance(h, pa, h, pb, fh, axis)) continue;
        ++hinted;
        EXPECT_LE(std::abs(fh.distance - o.distance), kDistTol);
        if (o.distance > kMinNormalDist) {
          EXPECT_LE(angle_between(fh.normal, o.normal), kNormalTol);
        }
        EXPECT_LE((fh.point_a - fh.point_b - fh.distance * fh.normal).norm(), kPointTol);
      }
      const GjkResult g = gjk_distance(box, pa, box, pb);
      ASSERT_FALSE(g.intersecting);
      worst_gjk = std::max(worst_gjk, std::abs(g.distance - f.distance));
      EXPECT_LE(std::abs(g.distance - f.distance), kDistTol);
      if (o.distance > kMinNormalDist) {
        EXPECT_LE(angle_between(g.normal, f.normal), kNormalTol);
      }
    }
  }
  std::printf("  random pairs: %d of %d separated answered; crossed arms: %d of %d; "
              "%d edge-edge; %d intersecting (none answered); worst |d - oracle| %.2e m, normal %.2e rad, |d - GJK| %.2e m\n",
              answered[0], separated[0], answered[1], separated[1], edge_edge, intersecting, worst_d, worst_n,
              worst_gjk);
  EXPECT_GT(answered[0], separated[0] / 4);
  EXPECT_GT(answered[1], 8 * separated[1] / 10);
  EXPECT_GT(edge_edge, answered[1] / 10);
  EXPECT_GT(intersecting, 300);
  EXPECT_GE(hinted, answered[0] + answered[1]);
}

// A wall rectangle (the box's floor, sides and gate) is a box core of zero thickness
// (System's plates). The 15-axis witness holds for such a degenerate box too: the
// proof needs convexity only, and its degenerate faces and edges can only make a
// witness fail, never pass wrongly. Pairs: an arm at random orientations near a
// 20 x 10 cm plate, and an arm lying nearly flat on it (tilts 1e-6 to 0.1 rad),
// the floor contacts of a pile; against the feature oracle and GJK.
TEST(BoxFaceDistance, ExactAgainstAWallRectangle) {
  Rng rng(777);
  const ConvexPiece arm = make_box(kSpacerHalf, kSpacerCrust);
  const Vec3 h = arm.core_half_extents;
  const Vec3 hp(0.0, 0.10, 0.05);
  const ConvexPiece plate = make_box(hp, 0.0);
  const double reach = kSpacerCrust;
  int answered[2] = {0, 0}, separated[2] = {0, 0};
  double worst_d = 0.0, worst_n = 0.0;
  for (int family = 0; family < 2; ++family) {
    for (int k = 0; k < 2000; ++k) {
      const Pose pp{random_position(rng), random_rotation(rng)};
      Mat3 ra = random_rotation(rng);
      if (family == 1) {
        // The arm's 2 mm axis (y) along the plate's normal (x), turned about it, tilted.
        const double a = std::pow(10.0, uniform(rng, -6.0, -1.0));
        const double phi = uniform(rng, 0.0, 2.0 * M_PI);
        const Mat3 lie = (Mat3() << Vec3::UnitY(), Vec3::UnitX(), -Vec3::UnitZ()).finished();
        ra = pp.rotation * Mat3(Eigen::AngleAxisd(uniform(rng, 0.0, 2.0 * M_PI), Vec3::UnitX())) *
             Mat3(Eigen::AngleAxisd(a, Vec3(0.0, std::cos(phi), std::sin(phi)))) * lie;
      }
      // Above the plate (along its normal), over its face or near an edge of it.
      const Vec3 over(0.0, uniform(rng, -0.12, 0.12), uniform(rng, -0.07, 0.07));
      const Vec3 u = pp.rotation.col(0);
      const Vec3 base = pp.position + pp.rotation * over;
      auto core_distance = [&](double s) {
        const Oracle o = box_box_oracle({Pose{base + s * u, ra}, h}, {pp, hp});
        return o.intersecting ? 0.0 : o.distance;
      };
      const double target = target_distance(rng, reach);
      const Pose pa{base + bisect(core_distance, target, 0.05) * u, ra};
      const Oracle o = box_box_oracle({pa, h}, {pp, hp});
      if (o.intersecting) continue;
      ++separated[family];
      GjkResult f;
      if (!box_face_distance(h, pa, hp, pp, f)) continue;
      ++answered[family];
      const double ed = std::abs(f.distance - o.distance);
      worst_d = std::max(worst_d, ed);
      EXPECT_LE(ed, kDistTol) << "family " << family << " pair " << k;
      if (o.distance > kMinNormalDist) {
        const double en = angle_between(f.normal, o.normal);
        worst_n = std::max(worst_n, en);
        EXPECT_LE(en, kNormalTol) << "family " << family << " pair " << k;
      }
      EXPECT_LE((closest_in_box({pa, h}, f.point_a) - f.point_a).norm(), kOnCoreTol);
      EXPECT_LE((closest_in_box({pp, hp}, f.point_b) - f.point_b).norm(), kOnCoreTol);
      EXPECT_LE((f.point_a - f.point_b - f.distance * f.normal).norm(), kPointTol);
      const GjkResult g = gjk_distance(arm, pa, plate, pp);
      EXPECT_LE(std::abs(g.distance - f.distance), kDistTol) << "family " << family << " pair " << k;
    }
  }
  std::printf("  box-rectangle: random %d of %d separated answered, lying %d of %d; "
              "worst |d - oracle| %.2e m, normal %.2e rad\n",
              answered[0], separated[0], answered[1], separated[1], worst_d, worst_n);
  EXPECT_GT(answered[0], separated[0] / 2);
  EXPECT_GT(answered[1], 9 * separated[1] / 10);
}

}  // namespace
}  // namespace tangle

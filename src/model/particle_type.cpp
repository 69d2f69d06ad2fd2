#include "model/particle_type.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

#include "kernels/gjk.hpp"

namespace tangle {

namespace {

// Volume, first moment and second moment (integral of x x^T) of a shape.
struct Moments {
  double v = 0.0;
  Vec3 s = Vec3::Zero();
  Mat3 ss = Mat3::Zero();
  Moments& operator+=(const Moments& o) {
    v += o.v;
    s += o.s;
    ss += o.ss;
    return *this;
  }
  Moments scaled(double k) const { return {k * v, k * s, k * ss}; }
};

// Moments of an axis-aligned box [lo, hi].
Moments aabb_moments(const Vec3& lo, const Vec3& hi) {
  Moments m;
  const Vec3 e = (hi - lo).cwiseMax(Vec3::Zero());
  m.v = e.prod();
  if (m.v <= 0.0) return Moments{};
  const Vec3 c = 0.5 * (lo + hi);
  m.s = m.v * c;
  // integral x_i x_j = V (c_i c_j + delta_ij e_i^2 / 12)
  m.ss = m.v * (c * c.transpose());
  for (int i = 0; i < 3; ++i) m.ss(i, i) += m.v * e[i] * e[i] / 12.0;
  return m;
}

// A rotation that only permutes and flips axes maps a box to an axis-aligned box.
bool is_signed_permutation(const Mat3& r) {
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      const double a = std::abs(r(i, j));
      if (a > 1e-12 && std::abs(a - 1.0) > 1e-12) return false;
    }
  return true;
}

bool contains(const Piece& p, const Vec3& x_body) {
  const Vec3 l = p.rotation.transpose() * (x_body - p.position);
  switch (p.kind) {
    case PieceKind::Sphere: return l.squaredNorm() <= p.radius * p.radius;
    case PieceKind::Box: return (l.cwiseAbs() - p.half_extents).maxCoeff() <= 0.0;
    case PieceKind::Cylinder: {
      const double r = p.shape.core_radius + p.shape.crust;
      return std::abs(l.z()) <= p.half_height && l.x() * l.x() + l.y() * l.y() <= r * r;
    }
    case PieceKind::Polyhedron: {
      // Inside hull(core) + ball(crust) iff the point is within crust of the core.
      const ConvexPiece pt = make_sphere(1e-300);
      Pose pose_pt;
      pose_pt.position = l;
      const GjkResult g = gjk_distance(p.shape, Pose{}, pt, pose_pt);
      return g.distance <= p.shape.crust;
    }
  }
  return false;
}

// Half size of the piece's axis-aligned bounding box in the body frame.
Vec3 piece_aabb_half(const Piece& p) {
  const Mat3 ar = p.rotation.cwiseAbs();
  switch (p.kind) {
    case PieceKind::Sphere: return Vec3::Constant(p.radius);
    case PieceKind::Box: return ar * p.half_extents;
    case PieceKind::Cylinder: {
      const double r = p.shape.core_radius + p.shape.crust;
      return ar * Vec3(r, r, p.half_height);
    }
    case PieceKind::Polyhedron: {
      Vec3 h = Vec3::Zero();
      for (int i = 0; i < p.shape.polyhedron.count; ++i)
        h = h.cwiseMax((p.rotation * p.shape.polyhedron.vertices[i]).cwiseAbs());
      return h + Vec3::Constant(p.shape.crust);
    }
  }
  return Vec3::Constant(p.radius);
}

double piece_local_reach(const Piece& p) {
  // Distance from the piece origin to its farthest physical point.
  return p.radius;
}

// Midpoint-rule moments on a grid over [lo, hi] with kMassGrid cells per axis: of the
// union (excess = false) or of the excess count c(x) - 1 where c(x) >= 2 (excess = true).
Moments grid_moments(const std::vector<Piece>& pieces, const Vec3& lo, const Vec3& hi, bool excess) {
  Moments m;
  const Vec3 h = (hi - lo) / kMassGrid;
  const double dv = h.prod();
  for (int i = 0; i < kMassGrid; ++i)
    for (int j = 0; j < kMassGrid; ++j)
      for (int k = 0; k < kMassGrid; ++k) {
        const Vec3 x = lo + Vec3((i + 0.5) * h.x(), (j + 0.5) * h.y(), (k + 0.5) * h.z());
        int count = 0;
        for (const Piece& p : pieces)
          if ((x - p.position).squaredNorm() <= p.radius * p.radius && contains(p, x)) ++count;
        const double w = excess ? std::max(0, count - 1) : (count > 0 ? 1 : 0);
        if (w == 0.0) continue;
        m.v += w * dv;
        m.s += w * dv * x;
        m.ss += w * dv * (x * x.transpose());
        // The cell's own second moment (h^2/12 per axis) keeps the midpoint rule unbiased.
        m.ss.diagonal() += w * dv * h.cwiseProduct(h) / 12.0;
      }
  return m;
}

// Moments of one piece in the body frame: closed forms for sphere, box and cylinder
// in the piece frame, then rotated and shifted; a polyhedron on its own grid.
Moments piece_moments(const Piece& p) {
  if (p.kind == PieceKind::Polyhedron) {
    const Vec3 h = piece_aabb_half(p);
    return grid_moments({p}, p.position - h, p.position + h, false);
  }
  Moments l;
  if (p.kind == PieceKind::Sphere) {
    l.v = 4.0 / 3.0 * std::numbers::pi * std::pow(p.radius, 3);
    l.ss = Mat3::Identity() * (l.v * p.radius * p.radius / 5.0);
  } else if (p.kind == PieceKind::Box) {
    l = aabb_moments(-p.half_extents, p.half_extents);
  } else {
    const double r = p.shape.core_radius + p.shape.crust, hh = 2.0 * p.half_height;
    l.v = std::numbers::pi * r * r * hh;
    l.ss.diagonal() = Vec3(l.v * r * r / 4.0, l.v * r * r / 4.0, l.v * hh * hh / 12.0);
  }
  Moments m;
  m.v = l.v;
  m.s = l.v * p.position;
  m.ss = p.rotation * l.ss * p.rotation.transpose() + l.v * (p.position * p.position.transpose());
  return m;
}

}  // namespace

Piece sphere_piece(double radius) {
  Piece p;
  p.kind = PieceKind::Sphere;
  p.shape = make_sphere(radius);
  p.radius = radius;
  return p;
}

Piece box_piece(const Vec3& half_extents, double crust) {
  Piece p;
  p.kind = PieceKind::Box;
  p.shape = make_box(half_extents, crust);
  p.half_extents = half_extents;
  p.radius = half_extents.norm();
  return p;
}

Piece cylinder_piece(double radius, double half_height, double crust) {
  Piece p;
  p.kind = PieceKind::Cylinder;
  p.shape = make_cylinder(radius, half_height, crust);
  p.half_height = half_height;
  p.radius = std::hypot(radius, half_height);
  return p;
}

Piece polyhedron_piece(const std::vector<Vec3>& core_vertices, double crust) {
  if (core_vertices.size() < 4 || core_vertices.size() > std::size_t(kMaxPolyhedronVertices))
    throw std::invalid_argument("a polyhedron needs 4 to 64 vertices");
  Piece p;
  p.kind = PieceKind::Polyhedron;
  p.shape = make_polyhedron(core_vertices, crust);
  p.radius = bounding_radius(p.shape);
  return p;
}

namespace {
// Faces of box cores that an earlier box piece's coplanar face covers in a band across
// the whole face (FaceSplit): the centre square of a cross on its second arm's broad
// faces. Works in piece j's frame, where piece i must be axis-aligned too.
void find_face_splits(std::vector<Piece>& pieces) {
  for (std::size_t j = 0; j < pieces.size(); ++j) {
    Piece& pj = pieces[j];
    if (pj.kind != PieceKind::Box) continue;
    const Vec3 hj = pj.shape.core_half_extents;
    const double tol = 1e-9 * hj.maxCoeff();
    for (std::size_t i = 0; i < j; ++i) {
      const Piece& pi = pieces[i];
      if (pi.kind != PieceKind::Box) continue;
      const Mat3 r = pj.rotation.transpose() * pi.rotation;
      if (!is_signed_permutation(r.array().round().matrix()) ||
          (r - r.array().round().matrix()).cwiseAbs().maxCoeff() > 1e-12)
        continue;
      const Vec3 c = pj.rotation.transpose() * (pi.position - pj.position);
      const Vec3 hi = r.cwiseAbs() * pi.shape.core_half_extents;
      for (int m = 0; m < 3; ++m)
        for (int side = 0; side < 2; ++side) {
          const double sg = side ? 1.0 : -1.0;
          FaceSplit& f = pj.face_split[2 * m + side];
          if (f.along >= 0 || std::abs(c[m] + sg * hi[m] - sg * hj[m]) > tol) continue;
          for (int k = 1; k <= 2; ++k) {
            const int a = (m + k) % 3, b = (m + 3 - k) % 3;
            const bool full_width = c[b] - hi[b] <= -hj[b] + tol && c[b] + hi[b] >= hj[b] - tol;
            const double lo = std::max(c[a] - hi[a], -hj[a]), up = std::min(c[a] + hi[a], hj[a]);
            if (!full_width || !(lo < up) || (lo <= -hj[a] + tol && up >= hj[a] - tol)) continue;
            f = FaceSplit{a, lo, up};
            pj.has_face_split = true;
            break;
          }
        }
    }
  }
}

// The plane of each box core face among the particle's (Piece::face_plane), in the
// body frame: outward normals within 1e-12, offsets within 1e-9 of the pieces' size.
void find_face_planes(std::vector<Piece>& pieces) {
  struct Plane {
    Vec3 n;
    double c;
  };
  auto plane = [](const Piece& p, int f) {
    const int m = f / 2;
    const double sg = f % 2 ? 1.0 : -1.0;
    const Vec3 n = sg * p.rotation.col(m);
    return Plane{n, n.dot(p.position) + p.shape.core_half_extents[m]};
  };
  double size = 0.0;
  for (const Piece& p : pieces)
    if (p.kind == PieceKind::Box) size = std::max(size, p.shape.core_half_extents.maxCoeff());
  for (std::size_t j = 0; j < pieces.size(); ++j) {
    if (pieces[j].kind != PieceKind::Box) continue;
    for (int f = 0; f < 6; ++f) {
      const Plane pj = plane(pieces[j], f);
      std::int16_t id = static_cast<std::int16_t>(6 * j + f);
      for (std::size_t i = 0; i < j && id == static_cast<std::int16_t>(6 * j + f); ++i) {
        if (pieces[i].kind != PieceKind::Box) continue;
        for (int g = 0; g < 6; ++g) {
          const Plane pi = plane(pieces[i], g);
          if ((pi.n - pj.n).cwiseAbs().maxCoeff() <= 1e-12 && std::abs(pi.c - pj.c) <= 1e-9 * size) {
            id = pieces[i].face_plane[g];
            break;
          }
        }
      }
      pieces[j].face_plane[f] = id;
    }
  }
}
}  // namespace

ParticleType make_composite_type(const std::string& name, std::vector<Piece> pieces,
                                 double density) {
  if (pieces.empty()) throw std::invalid_argument("particle type '" + name + "' has no pieces");
  ParticleType t;
  t.name = name;
  t.density = density;

  Moments m;
  bool boxes_in_frame = true;
  for (const Piece& p : pieces)
    boxes_in_frame = boxes_in_frame && p.kind == PieceKind::Box && is_signed_permutation(p.rotation);
  if (boxes_in_frame && pieces.size() <= 12) {
    // Inclusion-exclusion over every subset: the intersection of axis-aligned boxes is
    // an axis-aligned box, so the union's moments are exact.
    const std::size_t n = pieces.size();
    std::vector<Vec3> lo(n), hi(n);
    for (std::size_t i = 0; i < n; ++i) {
      const Vec3 h = piece_aabb_half(pieces[i]);
      lo[i] = pieces[i].position - h;
      hi[i] = pieces[i].position + h;
    }
    for (std::size_t mask = 1; mask < (std::size_t(1) << n); ++mask) {
      Vec3 a = Vec3::Constant(-1e300), b = Vec3::Constant(1e300);
      int bits = 0;
      for (std::size_t i = 0; i < n; ++i)
        if (mask >> i & 1u) {
          a = a.cwiseMax(lo[i]);
          b = b.cwiseMin(hi[i]);
          ++bits;
        }
      m += aabb_moments(a, b).scaled(bits % 2 ? 1.0 : -1.0);
    }
  } else {
    // Each piece exactly (a polyhedron on its own grid), minus what the overlaps count
    // more than once: the integral of (c(x) - 1) where c(x) >= 2 pieces contain x,
    // on a grid over the overlap region only. The grid error then scales with the
    // overlap volume, not with the particle's.
    for (const Piece& p : pieces) {
      const Moments l = piece_moments(p);
      m += l;
      if (p.kind == PieceKind::Polyhedron) t.exact_mass = false;
    }
    Vec3 lo = Vec3::Constant(1e300), hi = Vec3::Constant(-1e300);
    bool overlap = false;
    for (std::size_t i = 0; i < pieces.size(); ++i)
      for (std::size_t j = i + 1; j < pieces.size(); ++j) {
        const Vec3 a = (pieces[i].position - piece_aabb_half(pieces[i]))
                           .cwiseMax(pieces[j].position - piece_aabb_half(pieces[j]));
        const Vec3 b = (pieces[i].position + piece_aabb_half(pieces[i]))
                           .cwiseMin(pieces[j].position + piece_aabb_half(pieces[j]));
        if ((b - a).minCoeff() <= 0.0) continue;
        overlap = true;
        lo = lo.cwiseMin(a);
        hi = hi.cwiseMax(b);
      }
    if (overlap) {
      t.exact_mass = false;
      m += grid_moments(pieces, lo, hi, /*excess=*/true).scaled(-1.0);
    }
  }
  if (!(m.v > 0.0)) throw std::invalid_argument("particle type '" + name + "' has no volume");

  const Vec3 com = m.s / m.v;
  // Inertia about the centre of mass: J = rho (tr(S) I - S), S the second moment about com.
  const Mat3 s = m.ss - m.v * (com * com.transpose());
  Mat3 j = density * (s.trace() * Mat3::Identity() - s);
  Mat3 frame = Mat3::Identity();
  const double off = std::abs(j(0, 1)) + std::abs(j(0, 2)) + std::abs(j(1, 2));
  Vec3 moments = j.diagonal();
  // Already principal (the cross, by symmetry): keep the frame, whose degenerate axes
  // an eigen-solver would turn arbitrarily.
  if (off > 1e-12 * j.trace()) {
    Eigen::SelfAdjointEigenSolver<Mat3> es(j);
    frame = es.eigenvectors();
    if (frame.determinant() < 0.0) frame.col(2) = -frame.col(2);
    moments = es.eigenvalues();
  }
  t.volume = m.v;
  t.mass = density * m.v;
  t.inertia = moments;
  const double imax = moments.maxCoeff();
  t.isotropic = (moments.maxCoeff() - moments.minCoeff()) <= 1e-12 * imax;
  for (Piece& p : pieces) {
    p.position = frame.transpose() * (p.position - com);
    p.rotation = frame.transpose() * p.rotation;
    t.bounding_radius = std::max(t.bounding_radius, p.position.norm() + piece_local_reach(p));
  }
  find_face_splits(pieces);
  find_face_planes(pieces);
  t.single_sphere = pieces.size() == 1 && pieces[0].kind == PieceKind::Sphere &&
                    pieces[0].position.norm() == 0.0;
  t.rotation_arm = t.single_sphere ? 0.0 : t.bounding_radius;
  t.pieces = std::move(pieces);
  return t;
}

ParticleType make_sphere_type(const std::string& name, double radius, double density) {
  ParticleType t = make_composite_type(name, {sphere_piece(radius)}, density);
  t.isotropic = true;  // exactly, whatever the round-off of the closed form
  const double i = 0.4 * t.mass * radius * radius;
  t.inertia = Vec3(i, i, i);
  return t;
}

ParticleType make_cross_type(const std::string& name, double arm_length, double arm_width,
                             double thickness, double density, double crust) {
  const double c = crust >= 0.0 ? crust : default_crust(std::min(arm_width, thickness));
  const Vec3 h(0.5 * arm_length, 0.5 * arm_width, 0.5 * thickness);
  Piece a = box_piece(h, c);
  Piece b = box_piece(h, c);
  b.rotation = Eigen::AngleAxisd(0.5 * std::numbers::pi, Vec3::UnitZ()).toRotationMatrix();
  // Snap the rotation to exact 0 / +-1 so the union stays "boxes in one frame".
  b.rotation = b.rotation.array().round().matrix();
  return make_composite_type(name, {a, b}, density);
}

}  // namespace tangle

// Convex pieces and their support mappings (DESIGN.md decision 4).
//
// A piece is a convex core plus a crust of thickness r: the physical shape is the
// Minkowski sum core + ball(r) (Grains3D's shrink-GJK-reconstruct). GJK runs on the
// cores only; the crust turns their distance d into the overlap r_a + r_b - d.
//
// Units: SI (m). Frames: a piece is described in its local frame; a Pose maps it to
// the world, x_world = position + rotation * x_local.
// Reads: the piece, the pose and a direction. Writes: nothing.
#pragma once

#include <algorithm>
#include <array>
#include <cassert>
#include <cmath>
#include <cstdint>
#include <span>

#include "kernels/vec.hpp"

namespace tangle {

// World placement of a piece: local -> world.
struct Pose {
  Vec3 position = Vec3::Zero();      // [m] origin of the local frame, world
  Mat3 rotation = Mat3::Identity();  // orthonormal, local -> world
};

inline constexpr int kMaxPolyhedronVertices = 64;

// Vertex list of a convex polytope core, stored inline so a piece never touches the
// heap. Only the convex hull matters: interior points are harmless but slow the scan.
struct ConvexPolyhedron {
  std::array<Vec3, kMaxPolyhedronVertices> vertices;  // [m], local frame
  int count = 0;
};

// One convex piece of a particle. Kind-specific fields are ignored by other kinds.
// A face of a box core that another piece of the same particle covers in part: the
// covered band, lo < t < hi along the face's local axis `along`, spans the face's
// whole width in the other in-plane axis (the centre square of a cross on its second
// arm's broad faces). That band belongs to the other piece's face; a flat contact there
// is that piece's, so the face counts as the two strips on either side of it
// (contact_patch.hpp). along = -1: the face is whole.
struct FaceSplit {
  int along = -1;
  double lo = 0.0, hi = 0.0;
};

// The hot fields (kind, crust, box and cylinder core) come first, so a box pair reads
// one cache line per piece; the polyhedron table follows and is read only for
// polyhedra.
struct ConvexPiece {
  enum Kind : std::uint8_t { Sphere, Box, Cylinder, Polyhedron };

  Kind kind = Sphere;
  double crust = 0.0;                     // r [m]: core + ball(r) is the physical shape
  Vec3 core_half_extents = Vec3::Zero();  // Box: half extents of the core [m]
  double core_radius = 0.0;               // Cylinder: radius of the core [m]
  double core_half_height = 0.0;          // Cylinder: half height of the core along local z [m]
  double core_bounding_radius = 0.0;      // max |x| over the core, local frame [m]
  ConvexPolyhedron polyhedron;            // Polyhedron: core vertices
};

// Sphere of the given radius: its core is the centre point and the crust is the
// whole radius, so sphere contacts never need the deep-overlap fallback.
inline ConvexPiece make_sphere(double radius) {
  assert(radius > 0.0 && "make_sphere: radius must be positive");
  ConvexPiece p;
  p.kind = ConvexPiece::Sphere;
  p.crust = radius;
  return p;
}

// Box of full half extents `half_extents`; the core is the box shrunk by `crust` on
// every side, so core + ball(crust) is the box with edges rounded by `crust`.
inline ConvexPiece make_box(const Vec3& half_extents, double crust) {
  assert(crust >= 0.0 && crust <= half_extents.minCoeff() &&
         "make_box: crust must lie in [0, smallest half extent]");
  ConvexPiece p;
  p.kind = ConvexPiece::Box;
  p.crust = crust;
  p.core_half_extents = half_extents - Vec3::Constant(crust);
  p.core_bounding_radius = p.core_half_extents.norm();
  return p;
}

// Cylinder along local z of radius `radius` and half height `half_height`; the core is
// shrunk by `crust` radially and axially.
inline ConvexPiece make_cylinder(double radius, double half_height, double crust) {
  assert(crust >= 0.0 && crust <= std::min(radius, half_height) &&
         "make_cylinder: crust must lie in [0, min(radius, half height)]");
  ConvexPiece p;
  p.kind = ConvexPiece::Cylinder;
  p.crust = crust;
  p.core_radius = radius - crust;
  p.core_half_height = half_height - crust;
  p.core_bounding_radius = std::hypot(p.core_radius, p.core_half_height);
  return p;
}

// Convex polyhedron given directly by its core vertices (local frame) and its crust:
// the physical shape is hull(core_vertices) + ball(crust).
inline ConvexPiece make_polyhedron(std::span<const Vec3> core_vertices, double crust) {
  assert(!core_vertices.empty() && core_vertices.size() <= std::size_t(kMaxPolyhedronVertices) &&
         "make_polyhedron: 1 to kMaxPolyhedronVertices vertices");
  assert(crust >= 0.0 && "make_polyhedron: crust must be non-negative");
  ConvexPiece p;
  p.kind = ConvexPiece::Polyhedron;
  p.crust = crust;
  p.polyhedron.count = int(core_vertices.size());
  double r2 = 0.0;
  for (int i = 0; i < p.polyhedron.count; ++i) {
    p.polyhedron.vertices[i] = core_vertices[i];
    r2 = std::max(r2, core_vertices[i].squaredNorm());
  }
  p.core_bounding_radius = std::sqrt(r2);
  return p;
}

// Radius of the sphere about the local origin that holds the physical shape [m].
inline double bounding_radius(const ConvexPiece& p) { return p.core_bounding_radius + p.crust; }

// Support point of the core in the local frame: argmax over the core of x . d.
// d need not be unit; ties go to the + side (box, cylinder) or the first vertex
// (polyhedron) so the result is deterministic.
inline Vec3 support_core_local(const ConvexPiece& p, const Vec3& d) {
  switch (p.kind) {
    case ConvexPiece::Sphere:
      return Vec3::Zero();
    case ConvexPiece::Box: {
      const Vec3& h = p.core_half_extents;
      return Vec3(d.x() >= 0.0 ? h.x() : -h.x(), d.y() >= 0.0 ? h.y() : -h.y(),
                  d.z() >= 0.0 ? h.z() : -h.z());
    }
    case ConvexPiece::Cylinder: {
      // Rim point of the cap facing d: (R d_xy / |d_xy|, sign(d_z) h). For d along the
      // axis every cap point is a support; the cap centre is a valid one.
      const double rho = std::hypot(d.x(), d.y());
      const double z = d.z() >= 0.0 ? p.core_half_height : -p.core_half_height;
      if (rho > 0.0) return Vec3(p.core_radius * d.x() / rho, p.core_radius * d.y() / rho, z);
      return Vec3(0.0, 0.0, z);
    }
    case ConvexPiece::Polyhedron: {
      // Linear scan: with <= 64 vertices it beats hill climbing, which needs adjacency.
      const ConvexPolyhedron& poly = p.polyhedron;
      int best = 0;
      double best_dot = poly.vertices[0].dot(d);
      for (int i = 1; i < poly.count; ++i) {
        const double s = poly.vertices[i].dot(d);
        if (s > best_dot) {
          best_dot = s;
          best = i;
        }
      }
      return poly.vertices[best];
    }
  }
  return Vec3::Zero();
}

// World-space support point of the core of `p` placed at `pose`, direction d in world.
inline Vec3 support_core(const ConvexPiece& p, const Pose& pose, const Vec3& d) {
  return pose.position + pose.rotation * support_core_local(p, pose.rotation.transpose() * d);
}

// World-space support point of the physical (rounded) shape core + ball(r): the core's
// support plus r along d. d must be non-zero.
inline Vec3 support_shape(const ConvexPiece& p, const Pose& pose, const Vec3& d) {
  return support_core(p, pose, d) + (p.crust / d.norm()) * d;
}

}  // namespace tangle

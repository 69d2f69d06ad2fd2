// A particle type: a rigid body glued from convex pieces, with its mass
// properties in the principal (body) frame. Spheres are the one-piece case.
//
// Mass properties are those of the sharp shapes (boxes with square edges, as the
// paper counts the cross's 0.312 cm^3); the crust only rounds the contact geometry.
// They are exact for unions of boxes that share the body frame (inclusion-exclusion
// over the pieces' intersections, the cross) and for single spheres, boxes and
// cylinders. Any other union is the sum of its pieces (closed forms; a polyhedron
// on a kMassGrid^3 grid) minus the multiply-counted overlaps, integrated on a
// kMassGrid^3 grid over the overlap region only: for the cross turned by a hair,
// within 0.1 % on volume and inertia (see the tests).
#pragma once
#include <array>
#include <string>
#include <vector>

#include "kernels/convex_shapes.hpp"
#include "kernels/vec.hpp"

namespace tangle {

enum class PieceKind : unsigned char { Sphere, Box, Cylinder, Polyhedron };

// One convex piece in the body frame.
struct Piece {
  PieceKind kind = PieceKind::Sphere;
  ConvexPiece shape;                   // core + crust, in the piece frame
  Vec3 position = Vec3::Zero();        // piece frame origin in the body frame [m]
  Mat3 rotation = Mat3::Identity();    // piece frame -> body frame
  double radius = 0.0;                 // bounding radius of the piece about its origin [m]
  Vec3 half_extents = Vec3::Zero();    // Box: sharp half extents [m]
  double half_height = 0.0;            // Cylinder: sharp half height [m]
  // Box: per face of the core (index 2 axis + (outward sign > 0)), the band another
  // piece's coplanar face covers (make_composite_type finds them).
  std::array<FaceSplit, 6> face_split{};
  bool has_face_split = false;
  // Box: per face of the core (same index), the plane it lies in among the particle's
  // box faces: faces of several pieces in one plane with one outward normal (the
  // cross's broad faces) share the id, the lowest 6 piece + face of them. A flat
  // contact is one bed over the faces of a plane (system.cpp). -1: not a box.
  std::array<std::int16_t, 6> face_plane{-1, -1, -1, -1, -1, -1};
};

struct ParticleType {
  std::string name;
  std::vector<Piece> pieces;
  double density = 0.0;          // [kg/m^3]
  double volume = 0.0;           // [m^3]
  double mass = 0.0;             // [kg]
  Vec3 inertia = Vec3::Zero();   // principal moments [kg m^2]
  bool isotropic = false;        // all three moments equal: no rotor splitting needed
  bool exact_mass = true;        // mass properties in closed form (else the grid)
  double bounding_radius = 0.0;  // radius about the centre of mass enclosing every piece [m]
  // Largest distance from the centre of mass of any point whose motion under a
  // rotation matters to contact detection: 0 for a centred sphere, whose surface
  // does not move when it spins. Feeds the neighbour-list displacement bound.
  double rotation_arm = 0.0;
  bool single_sphere = false;    // one sphere centred at the centre of mass: fast paths
};

inline constexpr int kMassGrid = 96;

// Piece constructors (sharp dimensions, crust as given).
Piece sphere_piece(double radius);
Piece box_piece(const Vec3& half_extents, double crust);
Piece cylinder_piece(double radius, double half_height, double crust);
Piece polyhedron_piece(const std::vector<Vec3>& core_vertices, double crust);

// Builds a type from pieces posed in any frame: computes volume, mass, centre of
// mass and inertia, moves the pieces to the principal frame (diagonal inertia), and
// sets the bounding radius and the rotation arm.
ParticleType make_composite_type(const std::string& name, std::vector<Piece> pieces,
                                 double density);

// A solid sphere of the given radius and density.
ParticleType make_sphere_type(const std::string& name, double radius, double density);

// The paper's cross (Fig. 4b): two orthogonal arm_length x arm_width x thickness boxes
// glued at their centres. crust < 0: the default, 5 % of the arm width.
ParticleType make_cross_type(const std::string& name, double arm_length, double arm_width,
                             double thickness, double density, double crust = -1.0);

// Default crust of a piece whose smallest full dimension is `smallest`: 5 %. For the
// 2 mm arms of the cross that is 0.1 mm, twice the paper's delta_max of 5e-5 m, so the
// cores rarely intersect (DESIGN.md decision 4).
inline double default_crust(double smallest) { return 0.05 * smallest; }

}  // namespace tangle

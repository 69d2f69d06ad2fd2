// A particle type: a rigid body glued from convex pieces, with its mass
// properties in the principal (body) frame. Spheres are the one-piece case.
#pragma once
#include <string>
#include <vector>

#include "kernels/vec.hpp"

namespace tangle {

enum class PieceKind : unsigned char { Sphere };

// One convex piece in the body frame. For a sphere only `radius` is used.
struct Piece {
  PieceKind kind = PieceKind::Sphere;
  Vec3 position = Vec3::Zero();       // centre in the body frame [m]
  Mat3 rotation = Mat3::Identity();   // piece frame -> body frame
  double radius = 0.0;                // sphere radius [m]
};

struct ParticleType {
  std::string name;
  std::vector<Piece> pieces;
  double density = 0.0;          // [kg/m^3]
  double mass = 0.0;             // [kg]
  Vec3 inertia = Vec3::Zero();   // principal moments [kg m^2]
  bool isotropic = false;        // all three moments equal: no rotor splitting needed
  double bounding_radius = 0.0;  // radius about the centre of mass enclosing every piece [m]
  // Largest distance from the centre of mass of any point whose motion under a
  // rotation matters to contact detection: 0 for a centred sphere, whose surface
  // does not move when it spins. Feeds the neighbour-list displacement bound.
  double rotation_arm = 0.0;
  bool single_sphere = false;    // one sphere centred at the centre of mass: fast paths
};

// A solid sphere of the given radius and density.
ParticleType make_sphere_type(const std::string& name, double radius, double density);

}  // namespace tangle

#include "model/particle_type.hpp"

#include <numbers>

namespace tangle {

ParticleType make_sphere_type(const std::string& name, double radius, double density) {
  ParticleType t;
  t.name = name;
  Piece p;
  p.kind = PieceKind::Sphere;
  p.radius = radius;
  t.pieces.push_back(p);
  t.density = density;
  t.mass = density * 4.0 / 3.0 * std::numbers::pi * radius * radius * radius;
  const double i = 0.4 * t.mass * radius * radius;
  t.inertia = Vec3(i, i, i);
  t.isotropic = true;
  t.bounding_radius = radius;
  t.rotation_arm = 0.0;
  t.single_sphere = true;
  return t;
}

}  // namespace tangle

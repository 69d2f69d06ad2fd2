// Walls: infinite planes (half-spaces) and finite rectangles (two-sided thin
// plates, the gate). Walls are bodies of infinite mass that may translate with a
// prescribed velocity; they take the same contact law and history as particles.
#pragma once
#include <algorithm>
#include <string>

#include "kernels/vec.hpp"

namespace tangle {

enum class WallKind : unsigned char { Plane, Rectangle };

struct Wall {
  std::string name;
  WallKind kind = WallKind::Plane;
  Vec3 point = Vec3::Zero();    // a point of the plane; the centre of a rectangle [m]
  Vec3 normal = Vec3::UnitZ();  // unit normal; a plane's solid side is behind it
  Vec3 u = Vec3::UnitX();       // rectangle in-plane unit axes
  Vec3 v = Vec3::UnitY();
  double half_u = 0.0, half_v = 0.0;  // rectangle half sizes [m]
  Vec3 velocity = Vec3::Zero();       // [m/s]
  bool active = true;                 // a removed gate is inactive
  bool frictional = true;             // false: the wall exerts normal force only
};

// Closest point of the wall to p and the unit normal pointing from the wall to p
// side. For a plane, d is the signed distance (negative behind the plane).
struct WallProximity {
  Vec3 normal;
  double distance;
};

inline WallProximity wall_proximity(const Wall& w, const Vec3& p) {
  if (w.kind == WallKind::Plane) return {w.normal, (p - w.point).dot(w.normal)};
  const Vec3 rel = p - w.point;
  const double a = std::clamp(rel.dot(w.u), -w.half_u, w.half_u);
  const double b = std::clamp(rel.dot(w.v), -w.half_v, w.half_v);
  const Vec3 diff = rel - a * w.u - b * w.v;
  const double d = diff.norm();
  if (d > 1e-300) return {diff / d, d};
  return {rel.dot(w.normal) >= 0.0 ? w.normal : Vec3(-w.normal), 0.0};
}

}  // namespace tangle

// Time integration of one rigid body: velocity Verlet for translation (the
// paper's integrator, Section II A) and, for rotation, the same kick-drift-kick
// structure with the free-rotor drift split into exact rotations about the
// principal axes (Dullweber, Leimkuhler & McLachlan 1997, "symplectic splitting"):
//   X(h/2) Y(h/2) Z(h) Y(h/2) X(h/2).
// Each sub-rotation is exact, so |L| is conserved to round-off and the scheme is
// symmetric, hence time-reversible and second-order; kinetic energy has no
// secular drift. An isotropic body (a sphere) needs no splitting at all.
//
// State: q maps body to world; omega is the world-frame angular velocity;
// inertia is the principal (body-frame, diagonal) moment of inertia [kg m^2].
#pragma once
#include <cmath>

#include "kernels/vec.hpp"

namespace tangle {

// First half of velocity Verlet for translation: v(t+h/2) = v(t) + h/2 F/m; x += h v.
inline void kick_drift(Vec3& x, Vec3& v, const Vec3& f, double inv_m, double dt) {
  v += (0.5 * dt * inv_m) * f;
  x += dt * v;
}
inline void kick(Vec3& v, const Vec3& f, double inv_m, double dt) { v += (0.5 * dt * inv_m) * f; }

// cos and sin of a small angle: below 1e-3 rad (every sub-rotation of a DEM step)
// the series to x^5 / x^6 is exact to round-off (next terms below 2e-25 relative).
inline void cos_sin(double x, double& c, double& s) {
  const double x2 = x * x;
  if (x2 < 1e-6) {
    c = 1.0 - x2 * (0.5 - x2 * (1.0 / 24.0 - x2 / 720.0));
    s = x * (1.0 - x2 * (1.0 / 6.0 - x2 / 120.0));
  } else {
    c = std::cos(x);
    s = std::sin(x);
  }
}

// Rotation of q by the body-axis rotation angle phi about principal axis k, and
// the matching counter-rotation of the body-frame angular momentum lb.
inline void rotate_about_body_axis(Quat& q, Vec3& lb, int k, double phi) {
  double c, s;
  cos_sin(phi, c, s);
  const int i = (k + 1) % 3, j = (k + 2) % 3;
  const double li = lb[i], lj = lb[j];
  // In the rotated body frame the fixed world vector L appears turned by -phi.
  lb[i] = c * li + s * lj;
  lb[j] = -s * li + c * lj;
  double ch, sh;
  cos_sin(0.5 * phi, ch, sh);
  // q * (cos(phi/2) + sin(phi/2) e_k), written out: the right factor has one vector
  // component, so the product needs 8 multiplications, not 16.
  const double w = q.w();
  const Vec3 v = q.vec();
  Vec3 e = Vec3::Zero();
  e[k] = sh;
  const Vec3 nv = ch * v + w * e + v.cross(e);
  q = Quat(ch * w - sh * v[k], nv.x(), nv.y(), nv.z());
}

// rotate_kick_drift of an isotropic body (a sphere), with its kick coefficient
// kick_w = 0.5 dt / I computed by the caller (once per particle type, not per body).
inline void rotate_kick_drift_isotropic(Quat& q, Vec3& omega, const Vec3& torque, double kick_w,
                                        double dt) {
  omega += kick_w * torque;
  // Exact rotation by |omega| dt about omega. For the half angle h below 1e-3 (every
  // DEM step: omega dt is tiny) the Taylor series to h^5 is exact to round-off
  // (the next term is h^7/5040 < 2e-25) and saves the trigonometric calls.
  const double w2 = omega.squaredNorm();
  const double h2 = 0.25 * dt * dt * w2;
  double c, s_over_w;  // cos(h), sin(h) / |omega|
  if (h2 < 1e-6) {
    c = 1.0 - h2 * (0.5 - h2 * (1.0 / 24.0 - h2 / 720.0));
    s_over_w = 0.5 * dt * (1.0 - h2 * (1.0 / 6.0 - h2 / 120.0));
  } else {
    const double w = std::sqrt(w2), h = 0.5 * w * dt;
    c = std::cos(h);
    s_over_w = std::sin(h) / w;
  }
  const Vec3 axis = omega * s_over_w;
  q = Quat(c, axis.x(), axis.y(), axis.z()) * q;
  // One Newton step towards |q| = 1 instead of a square root and a division: q is
  // a product of unit quaternions, off by round-off only, and the step squares it.
  q.coeffs() *= 1.5 - 0.5 * q.squaredNorm();
}

// Half kick of the angular momentum by the world torque, then the free-rotor
// drift over dt. omega is updated to the end-of-drift value.
inline void rotate_kick_drift(Quat& q, Vec3& omega, const Vec3& torque, const Vec3& inertia,
                              double dt, bool isotropic) {
  if (isotropic) {
    rotate_kick_drift_isotropic(q, omega, torque, 0.5 * dt / inertia[0], dt);
    return;
  }
  const Mat3 r = q.toRotationMatrix();
  Vec3 lb = r.transpose() * omega;       // body angular velocity
  lb = lb.cwiseProduct(inertia);         // body angular momentum
  lb += r.transpose() * (0.5 * dt * torque);
  rotate_about_body_axis(q, lb, 0, 0.5 * dt * lb[0] / inertia[0]);
  rotate_about_body_axis(q, lb, 1, 0.5 * dt * lb[1] / inertia[1]);
  rotate_about_body_axis(q, lb, 2, dt * lb[2] / inertia[2]);
  rotate_about_body_axis(q, lb, 1, 0.5 * dt * lb[1] / inertia[1]);
  rotate_about_body_axis(q, lb, 0, 0.5 * dt * lb[0] / inertia[0]);
  q.normalize();
  omega = q.toRotationMatrix() * lb.cwiseQuotient(inertia);
}

// Second half kick of the angular momentum: L += h/2 T, in the world frame.
inline void rotate_kick(const Quat& q, Vec3& omega, const Vec3& torque, const Vec3& inertia,
                        double dt, bool isotropic) {
  if (isotropic) {
    omega += (0.5 * dt / inertia[0]) * torque;
    return;
  }
  const Mat3 r = q.toRotationMatrix();
  Vec3 lb = (r.transpose() * omega).cwiseProduct(inertia);
  lb += r.transpose() * (0.5 * dt * torque);
  omega = r * lb.cwiseQuotient(inertia);
}

}  // namespace tangle

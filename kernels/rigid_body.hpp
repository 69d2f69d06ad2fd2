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

// Rotation of q by the body-axis rotation angle phi about principal axis K, and the
// matching counter-rotation of the body-frame angular momentum lb. K is a template
// parameter so that each of the five sub-rotations of a step compiles to its own
// straight-line code (called out of line with a run-time axis, the five were 6 % of a
// poured pile's step). cos and sin of phi come from those of phi / 2 by the double-angle
// formulas: one series (or one cos/sin pair) per sub-rotation instead of two.
template <int K>
inline void rotate_about_body_axis(Quat& q, Vec3& lb, double phi) {
  constexpr int i = (K + 1) % 3, j = (K + 2) % 3;
  double ch, sh;
  cos_sin(0.5 * phi, ch, sh);
  const double c = (ch - sh) * (ch + sh), s = 2.0 * sh * ch;
  const double li = lb[i], lj = lb[j];
  // In the rotated body frame the fixed world vector L appears turned by -phi.
  lb[i] = c * li + s * lj;
  lb[j] = -s * li + c * lj;
  // q * (cos(phi/2) + sin(phi/2) e_K), written out: the right factor has one vector
  // component, so the product needs 8 multiplications, not 16.
  const double w = q.w();
  const Vec3 v = q.vec();
  Vec3 nv;
  nv[K] = ch * v[K] + w * sh;
  nv[i] = ch * v[i] + v[j] * sh;
  nv[j] = ch * v[j] - v[i] * sh;
  q = Quat(ch * w - sh * v[K], nv.x(), nv.y(), nv.z());
}

// The drift of an isotropic body's orientation on plain components, for T = double or
// a GCC vector of doubles (the sphere kick-drift, sphere_forces.cpp, runs it on eight
// bodies at once; one formula, so both give the same bits). With the half angle
// h = |omega| dt / 2 below 1e-3 (h2 = h^2 < 1e-6: every DEM step, omega dt is tiny) the
// Taylor series to h^5 is exact to round-off (the next term is h^7/5040 < 2e-25) and
// saves the trigonometric calls; cos_h = cos(h), s = sin(h) / |omega|.
template <class T>
inline void isotropic_series(const T& h2, double half_dt, T& cos_h, T& s) {
  cos_h = 1.0 - h2 * (0.5 - h2 * (1.0 / 24.0 - h2 / 720.0));
  s = half_dt * (1.0 - h2 * (1.0 / 6.0 - h2 / 120.0));
}
// q <- (cos_h, s omega) q, the exact rotation by |omega| dt about omega, then one Newton
// step towards |q| = 1 instead of a square root and a division: q is a product of unit
// quaternions, off by round-off only, and the step squares that error.
template <class T>
inline void isotropic_rotate(T& qx, T& qy, T& qz, T& qw, const T& wx, const T& wy, const T& wz,
                             const T& cos_h, const T& s) {
  const T ax = wx * s, ay = wy * s, az = wz * s;
  const T nw = cos_h * qw - ((ax * qx + ay * qy) + az * qz);
  const T nx = (cos_h * qx + qw * ax) + (ay * qz - az * qy);
  const T ny = (cos_h * qy + qw * ay) + (az * qx - ax * qz);
  const T nz = (cos_h * qz + qw * az) + (ax * qy - ay * qx);
  const T g = 1.5 - 0.5 * (((nx * nx + ny * ny) + nz * nz) + nw * nw);
  qx = nx * g;
  qy = ny * g;
  qz = nz * g;
  qw = nw * g;
}
template <class T>
inline T squared_norm(const T& x, const T& y, const T& z) {
  return (x * x + y * y) + z * z;
}

// The free drift of an isotropic body over dt (omega already kicked).
inline void rotate_drift_isotropic(Quat& q, const Vec3& omega, double dt) {
  const double w2 = squared_norm(omega.x(), omega.y(), omega.z());
  const double h2 = 0.25 * dt * dt * w2;
  double c, s_over_w;
  if (h2 < 1e-6) {
    isotropic_series(h2, 0.5 * dt, c, s_over_w);
  } else {
    const double w = std::sqrt(w2), h = 0.5 * w * dt;
    c = std::cos(h);
    s_over_w = std::sin(h) / w;
  }
  double qx = q.x(), qy = q.y(), qz = q.z(), qw = q.w();
  isotropic_rotate(qx, qy, qz, qw, omega.x(), omega.y(), omega.z(), c, s_over_w);
  q = Quat(qw, qx, qy, qz);
}

// rotate_kick_drift of an isotropic body (a sphere), with its kick coefficient
// kick_w = 0.5 dt / I computed by the caller (once per particle type, not per body).
inline void rotate_kick_drift_isotropic(Quat& q, Vec3& omega, const Vec3& torque, double kick_w,
                                        double dt) {
  omega += kick_w * torque;
  rotate_drift_isotropic(q, omega, dt);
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
  // The five sub-rotations are a chain (each angle depends on lb as the one before left
  // it): their angular speeds lb_k / I_k by a product with 1 / I_k, whose divisions run
  // off the chain, at the start (measured: the rotor is latency-bound, ~300 cycles).
  const Vec3 hdt_inv = (0.5 * dt) * inertia.cwiseInverse();
  rotate_about_body_axis<0>(q, lb, lb[0] * hdt_inv[0]);
  rotate_about_body_axis<1>(q, lb, lb[1] * hdt_inv[1]);
  rotate_about_body_axis<2>(q, lb, 2.0 * (lb[2] * hdt_inv[2]));
  rotate_about_body_axis<1>(q, lb, lb[1] * hdt_inv[1]);
  rotate_about_body_axis<0>(q, lb, lb[0] * hdt_inv[0]);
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

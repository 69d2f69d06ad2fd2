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
#include <type_traits>

#include "kernels/lanes8.hpp"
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
template <class T>
inline void cos_sin_series(const T& x, const T& x2, T& c, T& s) {
  c = 1.0 - x2 * (0.5 - x2 * (1.0 / 24.0 - x2 / 720.0));
  s = x * (1.0 - x2 * (1.0 / 6.0 - x2 / 120.0));
}
inline void cos_sin(double x, double& c, double& s) {
  const double x2 = x * x;
  if (x2 < 1e-6) {
    cos_sin_series(x, x2, c, s);
  } else {
    c = std::cos(x);
    s = std::sin(x);
  }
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

// The anisotropic kick-drift on plain components, for T = double or a GCC vector of
// doubles (the step runs it on eight bodies at once, kernels/lanes8.hpp; one formula, so
// both give the same bits). q = (x, y, z, w) maps body to world; omega and torque are
// world vectors; inertia the principal moments I and hdt_inv = (dt/2) / I. cs(h, c, s)
// gives cos and sin of a sub-rotation's half angle h (cos_sin for doubles; the vector
// caller takes the series and flags any lane beyond it).
template <class T, class CosSin>
inline void anisotropic_kick_drift(T q[4], T omega[3], const T torque[3], const T inertia[3],
                                   const T hdt_inv[3], double dt, CosSin cs) {
  // R(q), Eigen's toRotationMatrix written out.
  auto rot = [](const T* q4, T r[3][3]) {
    const T tx = 2.0 * q4[0], ty = 2.0 * q4[1], tz = 2.0 * q4[2];
    const T twx = tx * q4[3], twy = ty * q4[3], twz = tz * q4[3];
    const T txx = tx * q4[0], txy = ty * q4[0], txz = tz * q4[0];
    const T tyy = ty * q4[1], tyz = tz * q4[1], tzz = tz * q4[2];
    r[0][0] = 1.0 - (tyy + tzz); r[0][1] = txy - twz; r[0][2] = txz + twy;
    r[1][0] = txy + twz; r[1][1] = 1.0 - (txx + tzz); r[1][2] = tyz - twx;
    r[2][0] = txz - twy; r[2][1] = tyz + twx; r[2][2] = 1.0 - (txx + tyy);
  };
  T r[3][3];
  rot(q, r);
  // Body angular momentum, then the half kick by the torque in the body frame.
  T lb[3], ht[3];
  for (int k = 0; k < 3; ++k) ht[k] = (0.5 * dt) * torque[k];
  for (int k = 0; k < 3; ++k) {
    const T wb = (r[0][k] * omega[0] + r[1][k] * omega[1]) + r[2][k] * omega[2];
    lb[k] = wb * inertia[k] + ((r[0][k] * ht[0] + r[1][k] * ht[1]) + r[2][k] * ht[2]);
  }
  // X(h/2) Y(h/2) Z(h) Y(h/2) X(h/2): each an exact rotation by phi about body axis K
  // (rotate_about_body_axis, on components). The angular speeds lb_K / I_K come from
  // products with hdt_inv, whose divisions lie off this chain (the rotor is
  // latency-bound).
  auto sub = [&](auto axis, const T& phi) {
    constexpr int K = decltype(axis)::value, i = (K + 1) % 3, j = (K + 2) % 3;
    T ch, sh;
    cs(0.5 * phi, ch, sh);
    const T c = (ch - sh) * (ch + sh), s = 2.0 * sh * ch;
    const T li = lb[i], lj = lb[j];
    lb[i] = c * li + s * lj;
    lb[j] = c * lj - s * li;
    const T w = q[3], vk = q[K], vi = q[i], vj = q[j];
    q[K] = ch * vk + w * sh;
    q[i] = ch * vi + vj * sh;
    q[j] = ch * vj - vi * sh;
    q[3] = ch * w - sh * vk;
  };
  using X = std::integral_constant<int, 0>;
  using Y = std::integral_constant<int, 1>;
  using Z = std::integral_constant<int, 2>;
  sub(X{}, lb[0] * hdt_inv[0]);
  sub(Y{}, lb[1] * hdt_inv[1]);
  sub(Z{}, 2.0 * (lb[2] * hdt_inv[2]));
  sub(Y{}, lb[1] * hdt_inv[1]);
  sub(X{}, lb[0] * hdt_inv[0]);
  const T norm = sqrt_of(((q[0] * q[0] + q[1] * q[1]) + q[2] * q[2]) + q[3] * q[3]);
  for (int k = 0; k < 4; ++k) q[k] = q[k] / norm;
  rot(q, r);
  T wb[3];
  for (int k = 0; k < 3; ++k) wb[k] = lb[k] / inertia[k];
  for (int k = 0; k < 3; ++k) omega[k] = (r[k][0] * wb[0] + r[k][1] * wb[1]) + r[k][2] * wb[2];
}

// Half kick of the angular momentum by the world torque, then the free-rotor
// drift over dt. omega is updated to the end-of-drift value.
inline void rotate_kick_drift(Quat& q, Vec3& omega, const Vec3& torque, const Vec3& inertia,
                              double dt, bool isotropic) {
  if (isotropic) {
    rotate_kick_drift_isotropic(q, omega, torque, 0.5 * dt / inertia[0], dt);
    return;
  }
  double qc[4] = {q.x(), q.y(), q.z(), q.w()};
  double w[3] = {omega.x(), omega.y(), omega.z()};
  const double t[3] = {torque.x(), torque.y(), torque.z()};
  const double in[3] = {inertia.x(), inertia.y(), inertia.z()};
  const double hi[3] = {(0.5 * dt) / in[0], (0.5 * dt) / in[1], (0.5 * dt) / in[2]};
  anisotropic_kick_drift(qc, w, t, in, hi, dt,
                         [](double h, double& c, double& s) { cos_sin(h, c, s); });
  q = Quat(qc[3], qc[0], qc[1], qc[2]);
  omega = Vec3(w[0], w[1], w[2]);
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

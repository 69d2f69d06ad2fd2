// The rigid-body integrator of kernels/rigid_body.hpp against the invariants and
// closed forms of the free (Euler) rotor: conservation of kinetic energy and of the
// angular momentum, the instability of the intermediate axis (tennis-racket / Dzhanibekov
// effect) and the stability of the other two, the exact rotation of an isotropic body,
// and exact momentum balance under a constant torque or force.
#include "kernels/rigid_body.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "support/fp_exceptions.hpp"

namespace tangle {
namespace {

const Vec3 kInertia = Vec3(1.0, 2.0, 3.0) * 1e-6;  // [kg m^2], principal, asymmetric

double energy(const Quat& q, const Vec3& omega, const Vec3& inertia) {
  const Vec3 wb = q.conjugate() * omega;
  return 0.5 * wb.dot(inertia.cwiseProduct(wb));
}
Vec3 momentum(const Quat& q, const Vec3& omega, const Vec3& inertia) {
  return q * inertia.cwiseProduct(q.conjugate() * omega);
}

// One torque-free step, as System::step does it: half kick + drift, then half kick.
void free_step(Quat& q, Vec3& omega, const Vec3& inertia, double dt, bool isotropic = false) {
  rotate_kick_drift(q, omega, Vec3::Zero(), inertia, dt, isotropic);
  rotate_kick(q, omega, Vec3::Zero(), inertia, dt, isotropic);
}

// Generic initial state: all three body rates comparable, a tilted orientation.
// Tolerances 1e-6 relative (from the brief) on |L| and on the energy, over 1e5 steps
// of dt = 1e-4 s (10 s, about six revolutions). The splitting conserves L exactly
// (each sub-step is a rotation), so the world vector itself is checked to 1e-10
// (round-off accumulated over 1e5 steps). The energy error of this second-order
// symplectic scheme is bounded, with no drift (measured 3.0e-10).
TEST(RigidBody, TorqueFreeAsymmetricConservesEnergyAndMomentum) {
  Quat q = Quat(Eigen::AngleAxisd(0.7, Vec3(1, -2, 0.5).normalized()));
  Vec3 omega = q * Vec3(1.3, -2.1, 2.9);
  const double e0 = energy(q, omega, kInertia);
  const Vec3 l0 = momentum(q, omega, kInertia);
  const double dt = 1e-4;
  double e_err = 0, l_err = 0, lvec_err = 0;
  for (int s = 0; s < 100000; ++s) {
    free_step(q, omega, kInertia, dt);
    const Vec3 l = momentum(q, omega, kInertia);
    e_err = std::max(e_err, std::abs(energy(q, omega, kInertia) / e0 - 1.0));
    l_err = std::max(l_err, std::abs(l.norm() / l0.norm() - 1.0));
    lvec_err = std::max(lvec_err, (l - l0).norm() / l0.norm());
  }
  std::printf("[rigid body] max relative error over 1e5 steps: energy %.3e, |L| %.3e, L %.3e\n",
              e_err, l_err, lvec_err);
  EXPECT_LT(e_err, 1e-6);
  EXPECT_LT(l_err, 1e-6);
  EXPECT_LT(lvec_err, 1e-10);
  EXPECT_NEAR(q.norm(), 1.0, 1e-14);
}

// The energy error is the scheme's, second order: halving dt quarters it
// (tolerance 10 %). Checked at dt = 4e-4 and 2e-4 s over 10 s, where it is 4.3e-9
// and 1.1e-9: at dt = 1e-4 (3.0e-10) and below, a round-off drift of about 4e-16
// per step (cos/sin pairs of the sub-rotations not exactly on the unit circle)
// becomes comparable and the ratio no longer measures the order.
TEST(RigidBody, TorqueFreeEnergyErrorIsSecondOrder) {
  double err[2];
  for (int k = 0; k < 2; ++k) {
    const double dt = 4e-4 / (1 << k);
    Quat q = Quat(Eigen::AngleAxisd(0.7, Vec3(1, -2, 0.5).normalized()));
    Vec3 omega = q * Vec3(1.3, -2.1, 2.9);
    const double e0 = energy(q, omega, kInertia);
    err[k] = 0.0;
    for (int s = 0; s < static_cast<int>(std::lround(10.0 / dt)); ++s) {
      free_step(q, omega, kInertia, dt);
      err[k] = std::max(err[k], std::abs(energy(q, omega, kInertia) / e0 - 1.0));
    }
  }
  EXPECT_NEAR(err[0] / err[1], 4.0, 0.4) << err[0] << " " << err[1];
}

// Spin about the intermediate axis (I_2) with a perturbation of 1e-4: the linearised
// Euler equations grow it at lambda = w0 sqrt((I2 - I1)(I3 - I2) / (I1 I3)) = 5.8 1/s
// for w0 = 10 rad/s, so the body flips (the body-frame rate about axis 2 changes
// sign) after about ln(1e4) / lambda = 1.6 s. Required: a flip within 2 x that, and a
// nearly complete one (the rate about axis 2 reaches -0.9 w0: the motion returns
// close to the unstable axis, upside down).
TEST(RigidBody, IntermediateAxisFlips) {
  const double w0 = 10.0, eps = 1e-4 * w0;
  Quat q = Quat::Identity();
  Vec3 omega(eps, w0, eps);
  const double lambda = w0 * std::sqrt((kInertia[1] - kInertia[0]) * (kInertia[2] - kInertia[1]) /
                                       (kInertia[0] * kInertia[2]));
  const double t_flip = std::log(w0 / eps) / lambda;
  const double dt = 1e-4;
  double t_first = -1.0, w2_min = w0;
  for (int s = 0; s * dt < 2.0 * t_flip; ++s) {
    free_step(q, omega, kInertia, dt);
    const double w2 = (q.conjugate() * omega)[1];
    w2_min = std::min(w2_min, w2);
    if (t_first < 0.0 && w2 < 0.0) t_first = (s + 1) * dt;
  }
  std::printf("[tennis racket] first flip at %.3f s (estimate %.3f s), min w_2 / w0 = %.4f\n",
              t_first, t_flip, w2_min / w0);
  ASSERT_GT(t_first, 0.0) << "no flip within " << 2.0 * t_flip << " s";
  EXPECT_GT(t_first, 0.5 * t_flip);  // the growth is exponential from 1e-4: not instant
  EXPECT_LT(w2_min, -0.9 * w0);
}

// Spin about the minor (I_1) or the major (I_3) axis with the same perturbation
// stays there: the perturbation precesses on an ellipse whose axis ratio is
// sqrt(|(I_k - I_i)/I_j| / |(I_i - I_j)/I_k|) <= sqrt(3) for these moments, so it
// never exceeds 2 x its initial size (bound: 3 x) over 4 s (about 40 periods).
TEST(RigidBody, MajorAndMinorAxesAreStable) {
  const double w0 = 10.0, eps = 1e-4 * w0;
  for (int axis : {0, 2}) {
    Quat q = Quat::Identity();
    Vec3 omega = Vec3::Constant(eps);
    omega[axis] = w0;
    const double perp0 = std::hypot(omega[(axis + 1) % 3], omega[(axis + 2) % 3]);
    double perp_max = 0.0, along_min = w0;
    for (int s = 0; s < 40000; ++s) {
      free_step(q, omega, kInertia, 1e-4);
      const Vec3 wb = q.conjugate() * omega;
      perp_max = std::max(perp_max, std::hypot(wb[(axis + 1) % 3], wb[(axis + 2) % 3]));
      along_min = std::min(along_min, wb[axis]);
    }
    std::printf("[stable axis %d] max perturbation / initial = %.3f\n", axis, perp_max / perp0);
    EXPECT_LT(perp_max, 3.0 * perp0) << "axis " << axis;
    EXPECT_GT(along_min, 0.999 * w0) << "axis " << axis;
  }
}

// Isotropic body: omega is constant and the exact motion is the rotation
// q(t) = exp(t omega / 2) q0. The isotropic path applies exactly that per step, so
// after 1e4 steps it agrees to round-off (tolerance 1e-11 rad: 1e4 quaternion
// products of ~1e-16 error each). With a torque along omega the rate grows linearly,
// and the kick-drift-kick midpoint rule integrates the angle of a linear rate exactly.
TEST(RigidBody, IsotropicPathIsTheExactRotation) {
  const Vec3 inertia = Vec3::Constant(4e-7);
  const Vec3 w0(3.0, -1.0, 2.0);
  const Quat q0 = Quat(Eigen::AngleAxisd(0.4, Vec3(0, 1, 1).normalized()));
  const double dt = 1e-4;
  const int n = 10000;
  Quat q = q0;
  Vec3 omega = w0;
  for (int s = 0; s < n; ++s) free_step(q, omega, inertia, dt, true);
  const Quat exact = Quat(Eigen::AngleAxisd(w0.norm() * n * dt, w0.normalized())) * q0;
  EXPECT_LT(q.angularDistance(exact), 1e-11);
  EXPECT_LT((omega - w0).norm(), 1e-15 * w0.norm());

  // Constant torque T along omega: omega(t) = w0 + T t / I, angle w0 t + T t^2 / (2 I).
  const Vec3 torque = 2e-7 * w0.normalized();  // alpha = 0.5 rad/s^2
  q = q0;
  omega = w0;
  for (int s = 0; s < n; ++s) {
    rotate_kick_drift(q, omega, torque, inertia, dt, true);
    rotate_kick(q, omega, torque, inertia, dt, true);
  }
  const double t = n * dt, alpha = torque.norm() / inertia[0];
  const Quat exact2 =
      Quat(Eigen::AngleAxisd(w0.norm() * t + 0.5 * alpha * t * t, w0.normalized())) * q0;
  EXPECT_LT(q.angularDistance(exact2), 1e-11);
  EXPECT_LT((omega - (w0 + alpha * t * w0.normalized())).norm(), 1e-12 * w0.norm());
}

// The general (split) path on a body with equal moments is not exact (the three
// sub-rotations do not commute) but second-order: its error against the exact
// rotation falls by 4 when dt halves (tolerance 10 %), and is small at dt = 1e-3.
TEST(RigidBody, SplitPathOnIsotropicBodyIsSecondOrder) {
  const Vec3 inertia = Vec3::Constant(4e-7);
  const Vec3 w0(3.0, -1.0, 2.0);
  const Quat q0 = Quat(Eigen::AngleAxisd(0.4, Vec3(0, 1, 1).normalized()));
  const double t = 1.0;
  const Quat exact = Quat(Eigen::AngleAxisd(w0.norm() * t, w0.normalized())) * q0;
  double err[2];
  for (int k = 0; k < 2; ++k) {
    const double dt = 1e-3 / (1 << k);
    Quat q = q0;
    Vec3 omega = w0;
    const int n = static_cast<int>(std::lround(t / dt));
    for (int s = 0; s < n; ++s) free_step(q, omega, inertia, dt);
    err[k] = q.angularDistance(exact);
    // L is conserved exactly by construction: omega stays w0 to round-off.
    EXPECT_LT((omega - w0).norm(), 1e-12 * w0.norm());
  }
  EXPECT_LT(err[0], 1e-4);
  EXPECT_NEAR(err[0] / err[1], 4.0, 0.4);
}

// Torque on an asymmetric body: the kicks change the world angular momentum by
// exactly T dt per step and the drifts keep it, so L(t) = L0 + T t to round-off
// (tolerance 1e-10 relative), whatever the tumbling in between.
TEST(RigidBody, ConstantTorqueGivesLinearMomentum) {
  Quat q = Quat(Eigen::AngleAxisd(1.1, Vec3(0.3, 0.2, -1).normalized()));
  Vec3 omega = q * Vec3(0.5, 4.0, -1.5);
  const Vec3 l0 = momentum(q, omega, kInertia);
  const Vec3 torque(3e-6, -1e-6, 2e-6);  // [N m]
  const double dt = 1e-4;
  const int n = 20000;
  for (int s = 0; s < n; ++s) {
    rotate_kick_drift(q, omega, torque, kInertia, dt, false);
    rotate_kick(q, omega, torque, kInertia, dt, false);
  }
  const Vec3 expect = l0 + torque * (n * dt);
  EXPECT_LT((momentum(q, omega, kInertia) - expect).norm(), 1e-10 * expect.norm());
}

// Translation: velocity Verlet is exact for a constant force (the free-fall
// parabola). Tolerance 1e-12 relative: 1e3 steps of rounding.
TEST(RigidBody, VerletIsExactUnderConstantForce) {
  Vec3 x(0.1, -0.2, 0.3), v(1.0, 0.5, 2.0);
  const Vec3 x0 = x, v0 = v;
  const double m = 2e-3, dt = 1e-3;
  const Vec3 f = m * Vec3(0.0, 0.0, -9.81);
  const int n = 1000;
  for (int s = 0; s < n; ++s) {
    kick_drift(x, v, f, 1.0 / m, dt);
    kick(v, f, 1.0 / m, dt);
  }
  const double t = n * dt;
  const Vec3 x_exact = x0 + v0 * t + 0.5 * (f / m) * t * t;
  const Vec3 v_exact = v0 + (f / m) * t;
  EXPECT_LT((x - x_exact).norm(), 1e-12 * x_exact.norm());
  EXPECT_LT((v - v_exact).norm(), 1e-12 * v_exact.norm());
}

}  // namespace
}  // namespace tangle

// Basic value types shared by every kernel. SI units throughout (DESIGN.md decision 1).
#pragma once
#include <Eigen/Core>
#include <Eigen/Geometry>

namespace tangle {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using Quat = Eigen::Quaterniond;  // unit quaternion, body frame -> world frame

}  // namespace tangle

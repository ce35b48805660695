#include "rafare/render/pose.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

namespace rafare::render {

Eigen::Matrix3d head_rotation(double yaw_deg, double pitch_deg, double roll_deg) {
  const double k = M_PI / 180.0;
  const Eigen::Matrix3d Ry = Eigen::AngleAxisd(yaw_deg * k, Eigen::Vector3d::UnitY()).toRotationMatrix();
  const Eigen::Matrix3d Rx = Eigen::AngleAxisd(pitch_deg * k, Eigen::Vector3d::UnitX()).toRotationMatrix();
  const Eigen::Matrix3d Rz = Eigen::AngleAxisd(roll_deg * k, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  return Rz * Rx * Ry;
}

HeadAngles head_angles(const Eigen::Matrix3d& R) {
  // R = Rz Rx Ry: its last row is Rx Ry's, (-cos p sin y, sin p, cos p cos y),
  // and its middle column is Rz (0, cos p, sin p) = (-sin r cos p, cos r cos p, sin p).
  const double d = 180.0 / M_PI;
  HeadAngles a;
  a.pitch = std::asin(std::clamp(R(2, 1), -1.0, 1.0)) * d;
  if (std::abs(R(2, 1)) > 1 - 1e-12) {
    // Gimbal lock: Rz and Ry turn about the same axis; put it all in yaw.
    a.roll = 0;
    a.yaw = std::atan2(R(0, 2), R(0, 0)) * d;
    return a;
  }
  a.yaw = std::atan2(-R(2, 0), R(2, 2)) * d;
  a.roll = std::atan2(-R(0, 1), R(1, 1)) * d;
  return a;
}

geometry::TriangleMesh rotated(const geometry::TriangleMesh& mesh, const Eigen::Matrix3d& R) {
  geometry::TriangleMesh out = mesh;
  for (auto& v : out.vertices) v = R * v;
  for (auto& n : out.normals) n = R * n;
  return out;
}

}  // namespace rafare::render

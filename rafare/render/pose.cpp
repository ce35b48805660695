#include "rafare/render/pose.h"

#include <Eigen/Geometry>
#include <cmath>

namespace rafare::render {

Eigen::Matrix3d head_rotation(double yaw_deg, double pitch_deg, double roll_deg) {
  const double k = M_PI / 180.0;
  const Eigen::Matrix3d Ry = Eigen::AngleAxisd(yaw_deg * k, Eigen::Vector3d::UnitY()).toRotationMatrix();
  const Eigen::Matrix3d Rx = Eigen::AngleAxisd(pitch_deg * k, Eigen::Vector3d::UnitX()).toRotationMatrix();
  const Eigen::Matrix3d Rz = Eigen::AngleAxisd(roll_deg * k, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  return Rz * Rx * Ry;
}

geometry::TriangleMesh rotated(const geometry::TriangleMesh& mesh, const Eigen::Matrix3d& R) {
  geometry::TriangleMesh out = mesh;
  for (auto& v : out.vertices) v = R * v;
  for (auto& n : out.normals) n = R * n;
  return out;
}

}  // namespace rafare::render

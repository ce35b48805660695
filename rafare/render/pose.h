#pragma once
// Head pose of the dataset generator and `rafare render`: a rotation of the
// mesh about the cube origin, in degrees,
//   R = Rz(roll) * Rx(pitch) * Ry(yaw)     (yaw first, then pitch, then roll),
// each a right-handed rotation about the named +axis of the cube frame (x right,
// y up, z toward the camera). A face looking along +z then
//   - yaw +90 looks along +x (turns to the image's right): R (0,0,1) = (1,0,0);
//   - pitch +90 looks along -y (down): R (0,0,1) = (0,-1,0);
//   - roll +90 turns +x into +y (counter-clockwise as the camera sees it).
#include <Eigen/Core>

#include "rafare/geometry/triangle_mesh.h"

namespace rafare::render {

Eigen::Matrix3d head_rotation(double yaw_deg, double pitch_deg, double roll_deg = 0.0);

struct HeadAngles {
  double yaw = 0, pitch = 0, roll = 0;  // degrees
};
// The inverse of head_rotation for a rotation matrix R: pitch in [-90, 90],
// yaw and roll in (-180, 180]; head_rotation(angles) == R up to rounding
// (at pitch +-90, gimbal lock, roll is 0 and yaw takes the whole turn).
HeadAngles head_angles(const Eigen::Matrix3d& R);

// Vertices become R v and normals R n; all other attributes are kept.
geometry::TriangleMesh rotated(const geometry::TriangleMesh& mesh, const Eigen::Matrix3d& R);

}  // namespace rafare::render

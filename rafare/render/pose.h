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

// Vertices become R v and normals R n; all other attributes are kept.
geometry::TriangleMesh rotated(const geometry::TriangleMesh& mesh, const Eigen::Matrix3d& R);

}  // namespace rafare::render

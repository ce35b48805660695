#pragma once
// Where a sample's head sits in the cube frame (datasets/README.md,
// meta.json): the pose make-dataset applies and the evaluation undoes.
#include <Eigen/Core>
#include <string>

#include "rafare/geometry/triangle_mesh.h"

namespace rafare::dataset {

struct SamplePose {
  double yaw = 0, pitch = 0, roll = 0;                       // degrees
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();    // R = Rz(roll) Rx(pitch) Ry(yaw)
  double mm_per_unit = 1;                                    // millimetres per cube unit
  Eigen::Vector3d head_center = Eigen::Vector3d::Zero();     // cube frame
};

// Reads yaw, pitch, roll, mm_per_unit and head_center (required) and
// rotation (optional; else built from the angles) from a meta.json. Throws
// rafare::Error naming the file and the key that is missing or malformed.
SamplePose read_sample_pose(const std::string& meta_json_path);

// make-dataset's placement of a head modelled in centimetres: rotated by R
// about its bounding-box centre, scaled to cube units (10 / mm_per_unit), the
// centre moved to head_center. In place.
void place_head(geometry::TriangleMesh* mesh_cm, const SamplePose& pose);

}  // namespace rafare::dataset

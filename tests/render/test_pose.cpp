#include "rafare/render/pose.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

using namespace rafare::render;

TEST(Pose, AxesAndSigns) {
  const Eigen::Vector3d z = Eigen::Vector3d::UnitZ();
  EXPECT_TRUE((head_rotation(90, 0, 0) * z).isApprox(Eigen::Vector3d::UnitX(), 1e-12));
  EXPECT_TRUE((head_rotation(0, 90, 0) * z).isApprox(-Eigen::Vector3d::UnitY(), 1e-12));
  EXPECT_TRUE((head_rotation(0, 0, 90) * Eigen::Vector3d::UnitX()).isApprox(Eigen::Vector3d::UnitY(), 1e-12));
  EXPECT_TRUE(head_rotation(0, 0, 0).isApprox(Eigen::Matrix3d::Identity()));
  // Yaw keeps the vertical axis; pitch keeps x; roll keeps z.
  EXPECT_TRUE((head_rotation(37, 0, 0) * Eigen::Vector3d::UnitY()).isApprox(Eigen::Vector3d::UnitY()));
  EXPECT_TRUE((head_rotation(0, 37, 0) * Eigen::Vector3d::UnitX()).isApprox(Eigen::Vector3d::UnitX()));
  EXPECT_TRUE((head_rotation(0, 0, 37) * z).isApprox(z));
}

TEST(Pose, CompositionIsRollPitchYaw) {
  const double yaw = 30, pitch = -20, roll = 10;
  const Eigen::Matrix3d R = head_rotation(yaw, pitch, roll);
  EXPECT_TRUE(R.isApprox(head_rotation(0, 0, roll) * head_rotation(0, pitch, 0) * head_rotation(yaw, 0, 0), 1e-12));
  EXPECT_FALSE(R.isApprox(head_rotation(yaw, 0, 0) * head_rotation(0, pitch, 0) * head_rotation(0, 0, roll), 1e-6));
  // Yaw 90 then pitch 90: the face (+z) first turns to +x, which pitch leaves alone.
  EXPECT_TRUE((head_rotation(90, 90, 0) * Eigen::Vector3d::UnitZ()).isApprox(Eigen::Vector3d::UnitX(), 1e-12));
  EXPECT_NEAR(R.determinant(), 1.0, 1e-12);
  EXPECT_TRUE((R * R.transpose()).isApprox(Eigen::Matrix3d::Identity(), 1e-12));
}

TEST(Pose, RotatedMovesVerticesAndNormals) {
  rafare::geometry::TriangleMesh m;
  m.vertices = {{0, 0, 1}, {1, 0, 0}, {0, 1, 0}};
  m.normals = {{0, 0, 1}, {0, 0, 1}, {0, 0, 1}};
  m.faces = {{0, 1, 2}};
  m.face_labels = {4};
  const Eigen::Matrix3d R = head_rotation(90, 0, 0);
  const auto r = rotated(m, R);
  EXPECT_TRUE(r.vertices[0].isApprox(Eigen::Vector3d(1, 0, 0), 1e-12));
  EXPECT_TRUE(r.normals[2].isApprox(Eigen::Vector3d(1, 0, 0), 1e-12));
  EXPECT_EQ(r.faces, m.faces);
  EXPECT_EQ(r.face_labels, m.face_labels);
}

TEST(Pose, HeadAnglesInvertHeadRotation) {
  for (double yaw : {-170.0, -90.0, -30.0, 0.0, 12.5, 89.0, 179.0})
    for (double pitch : {-80.0, -30.0, 0.0, 45.0, 89.0})
      for (double roll : {-150.0, -15.0, 0.0, 7.0, 120.0}) {
        const rafare::render::HeadAngles a = rafare::render::head_angles(rafare::render::head_rotation(yaw, pitch, roll));
        EXPECT_NEAR(a.yaw, yaw, 1e-9);
        EXPECT_NEAR(a.pitch, pitch, 1e-9);
        EXPECT_NEAR(a.roll, roll, 1e-9);
      }
  // Gimbal lock: the angles are not unique, the matrix is.
  for (double pitch : {-90.0, 90.0}) {
    const Eigen::Matrix3d R = rafare::render::head_rotation(40, pitch, 25);
    const rafare::render::HeadAngles a = rafare::render::head_angles(R);
    EXPECT_TRUE(rafare::render::head_rotation(a.yaw, a.pitch, a.roll).isApprox(R, 1e-9));
  }
}

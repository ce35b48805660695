#include "rafare/render/camera.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include "rafare/core/error.h"

using namespace rafare::render;

TEST(OrthographicCamera, CubeCornersLandOnCornerPixelCentres) {
  OrthographicCamera cam(512, 256);
  EXPECT_TRUE(cam.project({-1, 1, 0.3}).isApprox(Eigen::Vector3d(0, 0, 0.3)));
  EXPECT_TRUE(cam.project({1, -1, -0.5}).isApprox(Eigen::Vector3d(511, 255, -0.5)));
  const Eigen::Vector3d c = cam.project({0, 0, 0});
  EXPECT_DOUBLE_EQ(c.x(), 255.5);
  EXPECT_DOUBLE_EQ(c.y(), 127.5);
  EXPECT_TRUE(cam.view_direction({0.2, 0.1, 0}).isApprox(Eigen::Vector3d::UnitZ()));
}

TEST(OrthographicCamera, ScaleAndOffset) {
  OrthographicCamera cam(101, 101, 2.0, Eigen::Vector2d(0.5, -0.5));
  // x' = 2 * 0.25 + 0.5 = 1 -> col 100; y' = 2 * 0.25 - 0.5 = 0 -> row 50.
  const Eigen::Vector3d p = cam.project({0.25, 0.25, 0.1});
  EXPECT_NEAR(p.x(), 100, 1e-12);
  EXPECT_NEAR(p.y(), 50, 1e-12);
  EXPECT_NEAR(p.z(), 0.1, 1e-12);
}

TEST(PinholeCamera, ProjectsAndGivesViewFrame) {
  // Camera 3 units in front of the origin looking back at it (towards -z of the world):
  // camera x = world x, camera y = -world y, camera z = -world z.
  Eigen::Matrix3d R = Eigen::Vector3d(1, -1, -1).asDiagonal();
  PinholeCamera cam(640, 480, 500, 520, 320, 240, R, Eigen::Vector3d(0, 0, 3));
  const Eigen::Vector3d p = cam.project({0.3, 0.6, 0.0});
  EXPECT_NEAR(p.z(), 3.0, 1e-12);
  EXPECT_NEAR(p.x(), 320 + 500 * 0.3 / 3, 1e-9);
  EXPECT_NEAR(p.y(), 240 - 520 * 0.6 / 3, 1e-9);  // world up is image up
  EXPECT_TRUE(cam.center().isApprox(Eigen::Vector3d(0, 0, 3)));
  EXPECT_TRUE(cam.view_direction({0, 0, 0}).isApprox(Eigen::Vector3d::UnitZ()));
  // This camera sees the world like the orthographic one: view frame == world frame.
  EXPECT_TRUE(cam.to_view({0.1, 0.2, 0.3}).isApprox(Eigen::Vector3d(0.1, 0.2, 0.3)));
  Camera any(cam);
  EXPECT_TRUE(any.is_perspective());
  EXPECT_EQ(any.width(), 640);
  EXPECT_EQ(any.height(), 480);
  EXPECT_FALSE(Camera(OrthographicCamera(4, 4)).is_perspective());
}

TEST(Camera, ValidateRejectsBadParameters) {
  EXPECT_THROW(Camera(OrthographicCamera(0, 10)).validate(), rafare::Error);
  EXPECT_THROW(Camera(OrthographicCamera(10, 10, -1.0)).validate(), rafare::Error);
  EXPECT_THROW(Camera(PinholeCamera(10, 10, 0, 5, 5, 5)).validate(), rafare::Error);
  EXPECT_NO_THROW(Camera(PinholeCamera(10, 10, 5, 5, 5, 5)).validate());
}

// Placing cube-frame reconstructions in a photograph's pinhole camera.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <random>

#include "rafare/benchmark/cube_placement.h"
#include "tests/expect_error.h"

using rafare::benchmark::camera_to_cube;
using rafare::benchmark::cube_to_camera;
using rafare::benchmark::CubePlacement;
using rafare::benchmark::place_in_camera;
using rafare::testing::error_of;
using rafare::testing::expect_mentions;

namespace {

// A 640 x 480 photograph (centre square 480, offset 80 px), f 1200, the
// principal point off centre, a 512 px model input, the cube's origin at 600 mm.
CubePlacement landscape() {
  CubePlacement p;
  p.fx = 1200;
  p.fy = 1210;
  p.cx = 330;
  p.cy = 236;
  p.image_width = 640;
  p.image_height = 480;
  p.input_size = 512;
  p.depth = 600;
  return p;
}

Eigen::Vector2d project(const Eigen::Vector3d& X, const CubePlacement& p) {
  return {p.fx * X.x() / X.z() + p.cx, p.fy * X.y() / X.z() + p.cy};
}

double signed_volume(const rafare::geometry::TriangleMesh& m) {
  double v = 0;
  for (const auto& f : m.faces) v += m.vertices[f[0]].dot(m.vertices[f[1]].cross(m.vertices[f[2]])) / 6;
  return v;
}

}  // namespace

// The input's first and last pixel centres (x = -1 and 1) are the photo
// coordinates the resize maps them to: (i + 1/2) S / n - 1/2 + offset.
TEST(CubePlacement, ProjectsWhereTheCropPutsThePoint) {
  const CubePlacement p = landscape();
  const double step = 480.0 / 512;
  for (double z : {-0.7, 0.0, 0.4}) {
    const Eigen::Vector2d top_left = project(cube_to_camera({-1, 1, z}, p), p);
    EXPECT_NEAR(top_left.x(), 80 + 0.5 * step - 0.5, 1e-9);
    EXPECT_NEAR(top_left.y(), 0.5 * step - 0.5, 1e-9);
    const Eigen::Vector2d bottom_right = project(cube_to_camera({1, -1, z}, p), p);
    EXPECT_NEAR(bottom_right.x(), 80 + 511.5 * step - 0.5, 1e-9);
    EXPECT_NEAR(bottom_right.y(), 511.5 * step - 0.5, 1e-9);
  }
}

TEST(CubePlacement, OriginAtTheGivenDepthWithIsotropicUnitsThere) {
  const CubePlacement p = landscape();
  const Eigen::Vector3d o = cube_to_camera({0, 0, 0}, p);
  EXPECT_NEAR(o.z(), 600, 1e-9);
  // z toward the camera is -Z; a step in z changes Z as much as the same step in x changes X.
  const double h = 1e-3;
  const double dZ = cube_to_camera({0, 0, h}, p).z() - o.z(), dX = cube_to_camera({h, 0, 0}, p).x() - o.x();
  EXPECT_LT(dZ, 0);
  EXPECT_NEAR(-dZ / dX, 1.0, 1e-9);
}

TEST(CubePlacement, RoundTripAndOrientation) {
  const CubePlacement p = landscape();
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int t = 0; t < 100; ++t) {
    const Eigen::Vector3d q(u(rng), u(rng), u(rng));
    EXPECT_LT((camera_to_cube(cube_to_camera(q, p), p) - q).norm(), 1e-9);
  }
  // An octahedron, faces counter-clockwise from outside: positive volume before and after.
  rafare::geometry::TriangleMesh m;
  m.vertices = {{0.3, 0, 0}, {-0.3, 0, 0}, {0, 0.3, 0}, {0, -0.3, 0}, {0, 0, 0.3}, {0, 0, -0.3}};
  m.faces = {{0, 2, 4}, {2, 1, 4}, {1, 3, 4}, {3, 0, 4}, {2, 0, 5}, {1, 2, 5}, {3, 1, 5}, {0, 3, 5}};
  ASSERT_GT(signed_volume(m), 0);
  const auto placed = place_in_camera(m, p);
  EXPECT_EQ(placed.faces, m.faces);
  EXPECT_GT(signed_volume(placed), 0);
}

TEST(CubePlacement, ClearErrors) {
  CubePlacement p = landscape();
  p.depth = 0;
  expect_mentions(error_of([&] { cube_to_camera({0, 0, 0}, p); }), {"depth", "> 0"});
  p = landscape();
  p.fx = 0;
  expect_mentions(error_of([&] { cube_to_camera({0, 0, 0}, p); }), {"focal"});
  p = landscape();
  // z so far toward the camera that it passes it: Z = 600 (1 - z a / f), a = 239.53.
  expect_mentions(error_of([&] { cube_to_camera({0, 0, 6}, p); }), {"behind the camera"});
  expect_mentions(error_of([&] { camera_to_cube({0, 0, -1}, p); }), {"depth"});
}

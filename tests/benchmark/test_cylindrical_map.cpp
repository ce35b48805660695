#include "rafare/benchmark/cylindrical_map.h"

#include <gtest/gtest.h>

#include <cmath>

#include "rafare/core/error.h"
#include "tests/geometry/shapes.h"

namespace rafare::benchmark {
namespace {

TEST(CylindricalMap, RaysFollowTheBenchmarksLayout) {
  CylindricalMap m;
  m.size = 256;
  m.half_height = 150;
  EXPECT_DOUBLE_EQ(m.height(0), 150);
  EXPECT_DOUBLE_EQ(m.height(255), -150);
  EXPECT_TRUE(m.cell_point(0, 0, 1).isApprox(Eigen::Vector3d(0, 150, -1)));  // column 0: the back (-z)
  EXPECT_NEAR(m.cell_point(0, 255, 1).z(), -1, 1e-12);                     // column 255 closes the circle
  EXPECT_NEAR(m.angle(255), 2 * M_PI, 1e-12);
}

// A sphere of radius 60 mm about the head centre: rows with |y| < 60 hit at
// radius sqrt(60^2 - y^2), the others miss.
TEST(CylindricalMap, SphereRadiiMatchTheAnalyticProfile) {
  const auto sphere = test_shapes::geodesic_sphere(32, 60.0);
  const CylindricalMap m = unwrap_cylinder(geometry::AabbTree(sphere));
  ASSERT_EQ(m.radius.size(), 256u * 256u);
  for (int i = 0; i < 256; ++i) {
    const double y = m.height(i);
    for (int j = 0; j < 256; j += 17) {
      const int c = i * 256 + j;
      if (std::abs(y) > 59.5) continue;  // the polygon's silhouette differs from the sphere's there
      ASSERT_TRUE(m.hit(c)) << i << "," << j;
      EXPECT_NEAR(m.radius[c], std::sqrt(60.0 * 60 - y * y), 0.3) << i;
      EXPECT_NEAR(m.point[c].y(), y, 1e-9);
    }
    if (std::abs(y) > 60.5) EXPECT_FALSE(m.hit(i * 256)) << i;
  }
}

TEST(CylindricalMap, DepthMapMeshDropsJumpsAndUnkeptCells) {
  CylindricalMap m;
  m.size = 4;
  m.half_height = 10;
  m.radius.assign(16, 50);
  m.triangle.assign(16, 0);
  m.point.assign(16, Eigen::Vector3d::Zero());
  std::vector<int> cells;
  geometry::TriangleMesh all = cylinder_mesh(m, {}, 15, &cells);
  EXPECT_EQ(all.faces.size(), 2u * 3 * 3);
  EXPECT_EQ(all.vertices.size(), 16u);
  EXPECT_EQ(cells.size(), 16u);
  // Faces point away from the axis.
  const auto n = geometry::face_normals(all);
  for (size_t f = 0; f < all.faces.size(); ++f) {
    const Eigen::Vector3d c = (all.vertices[all.faces[f][0]] + all.vertices[all.faces[f][1]] +
                               all.vertices[all.faces[f][2]]) / 3;
    EXPECT_GT(n[f].dot(Eigen::Vector3d(c.x(), 0, c.z())), 0) << f;
  }
  m.radius[5] = 70;  // a 20 mm jump at cell (1, 1): the four blocks around it go
  EXPECT_EQ(cylinder_mesh(m, {}, 15).faces.size(), 2u * 5);
  std::vector<uint8_t> keep(16, 1);
  keep[0] = 0;
  EXPECT_EQ(cylinder_mesh(m, keep, 100).faces.size(), 2u * 8);
  EXPECT_THROW(cylinder_mesh(m, std::vector<uint8_t>(3, 1)), Error);
}

}  // namespace
}  // namespace rafare::benchmark

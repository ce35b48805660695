#include "rafare/geometry/aabb_tree.h"

#include <gtest/gtest.h>

#include <limits>
#include <random>

#include "rafare/core/error.h"
#include "tests/geometry/shapes.h"

namespace rafare::geometry {
namespace {

ClosestHit brute_force(const TriangleMesh& m, const Eigen::Vector3d& p) {
  ClosestHit best;
  for (size_t f = 0; f < m.faces.size(); ++f) {
    ClosestHit h = closest_point_on_triangle(p, m.vertices[m.faces[f][0]], m.vertices[m.faces[f][1]],
                                             m.vertices[m.faces[f][2]]);
    if (h.distance < best.distance) {
      best = h;
      best.triangle = static_cast<int>(f);
    }
  }
  return best;
}

TEST(ClosestPointOnTriangle, ClassifiesFaceEdgeAndVertexRegions) {
  const Eigen::Vector3d a(0, 0, 0), b(1, 0, 0), c(0, 1, 0);
  // Above the interior: the foot of the perpendicular.
  ClosestHit h = closest_point_on_triangle({0.2, 0.3, 0.5}, a, b, c);
  EXPECT_EQ(h.feature, Feature::kFace);
  EXPECT_NEAR(h.distance, 0.5, 1e-15);
  EXPECT_TRUE(h.point.isApprox(Eigen::Vector3d(0.2, 0.3, 0), 1e-15));
  // Below edge a-b (edge 0): projection onto the edge.
  h = closest_point_on_triangle({0.4, -2, 1}, a, b, c);
  EXPECT_EQ(h.feature, Feature::kEdge);
  EXPECT_EQ(h.local, 0);
  EXPECT_NEAR(h.distance, std::sqrt(5.0), 1e-14);
  // Beyond the hypotenuse b-c (edge 1).
  h = closest_point_on_triangle({1, 1, 0}, a, b, c);
  EXPECT_EQ(h.feature, Feature::kEdge);
  EXPECT_EQ(h.local, 1);
  EXPECT_NEAR(h.distance, std::sqrt(0.5), 1e-14);
  // Left of edge c-a (edge 2).
  h = closest_point_on_triangle({-1, 0.5, 0}, a, b, c);
  EXPECT_EQ(h.feature, Feature::kEdge);
  EXPECT_EQ(h.local, 2);
  EXPECT_NEAR(h.distance, 1.0, 1e-14);
  // Beyond each corner.
  h = closest_point_on_triangle({-1, -1, 0}, a, b, c);
  EXPECT_EQ(h.feature, Feature::kVertex);
  EXPECT_EQ(h.local, 0);
  h = closest_point_on_triangle({2, -1, 3}, a, b, c);
  EXPECT_EQ(h.feature, Feature::kVertex);
  EXPECT_EQ(h.local, 1);
  EXPECT_NEAR(h.distance, std::sqrt(1 + 1 + 9.0), 1e-14);
  h = closest_point_on_triangle({-0.5, 2, 0}, a, b, c);
  EXPECT_EQ(h.feature, Feature::kVertex);
  EXPECT_EQ(h.local, 2);
  // Exactly above a vertex or an edge midpoint snaps to that feature.
  h = closest_point_on_triangle({0, 0, 1}, a, b, c);
  EXPECT_EQ(h.feature, Feature::kVertex);
  EXPECT_EQ(h.local, 0);
  h = closest_point_on_triangle({0.5, 0.5, 1}, a, b, c);
  EXPECT_EQ(h.feature, Feature::kEdge);
  EXPECT_EQ(h.local, 1);
}

TEST(ClosestPointOnTriangle, DegenerateTriangleUsesItsSegment) {
  const Eigen::Vector3d a(0, 0, 0), b(1, 0, 0), c(2, 0, 0);
  ClosestHit h = closest_point_on_triangle({1.5, 1, 0}, a, b, c);
  EXPECT_NEAR(h.distance, 1.0, 1e-14);
  EXPECT_TRUE(h.point.isApprox(Eigen::Vector3d(1.5, 0, 0), 1e-14));
}

TEST(AabbTree, MatchesBruteForceOnASphere) {
  const TriangleMesh m = test_shapes::geodesic_sphere(8, 0.6);
  const AabbTree tree(m);
  EXPECT_EQ(tree.num_triangles(), m.faces.size());
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1.2, 1.2);
  for (int n = 0; n < 2000; ++n) {
    const Eigen::Vector3d p(u(rng), u(rng), u(rng));
    const ClosestHit want = brute_force(m, p);
    const ClosestHit got = tree.closest(p);
    ASSERT_GE(got.triangle, 0);
    EXPECT_NEAR(got.distance, want.distance, 1e-12);
    EXPECT_NEAR((got.point - p).norm(), got.distance, 1e-12);
    // Bounded queries: the same answer under a loose bound, nothing under a tight one.
    const ClosestHit loose = tree.closest(p, want.distance * 1.01 + 1e-9);
    EXPECT_EQ(loose.triangle, got.triangle);
    EXPECT_EQ(loose.distance, got.distance);
    EXPECT_EQ(tree.closest(p, want.distance * 0.99).triangle, -1);
  }
}

TEST(AabbTree, ExactOnAFlatPatchAndBoundsCoverTheMesh) {
  const TriangleMesh m = test_shapes::planar_patch(0.5, 10);
  const AabbTree tree(m, 1);
  EXPECT_TRUE(tree.lower().isApprox(Eigen::Vector3d(-0.5, -0.5, 0)));
  EXPECT_TRUE(tree.upper().isApprox(Eigen::Vector3d(0.5, 0.5, 0)));
  for (double z : {-0.3, 0.01, 0.7}) {
    ClosestHit h = tree.closest({0.123, -0.211, z});
    EXPECT_NEAR(h.distance, std::abs(z), 1e-15);
    EXPECT_EQ(h.feature, Feature::kFace);
  }
  // Beyond the rim at x = 0.5: distance to the boundary edge.
  ClosestHit h = tree.closest({0.8, 0.13, 0.4});
  EXPECT_NEAR(h.distance, 0.5, 1e-14);
  EXPECT_EQ(h.feature, Feature::kEdge);
}

TEST(AabbTree, WindingNumberCountsShellsAndMatchesExactSum) {
  const TriangleMesh m = test_shapes::geodesic_sphere(10, 0.5);
  const AabbTree tree(m);
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int n = 0; n < 300; ++n) {
    const Eigen::Vector3d p(u(rng), u(rng), u(rng));
    // Exact sum (beta = infinity: no dipoles) against the hierarchical one.
    const double exact = tree.winding_number(p, std::numeric_limits<double>::infinity());
    const double fast = tree.winding_number(p);
    EXPECT_NEAR(fast, exact, 0.05);  // first-order far field at beta = 2
    const double rho = p.norm();
    if (rho < 0.49) EXPECT_NEAR(exact, 1.0, 1e-9);
    if (rho > 0.51) EXPECT_NEAR(exact, 0.0, 1e-9);
  }
  // Half a sphere seen from its centre: one half of the full solid angle.
  TriangleMesh half;
  half.vertices = m.vertices;
  for (const auto& f : m.faces)
    if ((m.vertices[f[0]] + m.vertices[f[1]] + m.vertices[f[2]]).z() > 0) half.faces.push_back(f);
  const AabbTree half_tree(half);
  EXPECT_NEAR(half_tree.winding_number(Eigen::Vector3d::Zero(), 1e30), 0.5, 0.02);
}

TEST(AabbTree, RejectsEmptyMeshes) {
  TriangleMesh m;
  EXPECT_THROW(AabbTree{m}, Error);
  m.vertices = {{0, 0, 0}, {1, 0, 0}};
  m.faces = {{0, 1, 2}};
  EXPECT_THROW(AabbTree{m}, Error);
}

}  // namespace
}  // namespace rafare::geometry

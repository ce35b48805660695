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

void expect_same_hit(const ClosestHit& got, const ClosestHit& want, const Eigen::Vector3d& p) {
  ASSERT_EQ(got.triangle, want.triangle) << p.transpose();
  ASSERT_EQ(got.distance, want.distance) << p.transpose();  // bit for bit
  if (want.triangle < 0) return;
  ASSERT_EQ(got.point, want.point) << p.transpose();
  ASSERT_EQ(got.feature, want.feature) << p.transpose();
  ASSERT_EQ(got.local, want.local) << p.transpose();
}

TEST(AabbTree, ClusterQueriesEqualPointQueries) {
  // A flat patch with a zero-area triangle and a needle added (their bounds are 0).
  TriangleMesh patch = test_shapes::planar_patch(0.5, 6, 0.1);
  const int nv = static_cast<int>(patch.vertices.size());
  patch.vertices.push_back({0.1, 0.2, 0.3});
  patch.vertices.push_back({0.3, 0.2, 0.3});
  patch.vertices.push_back({0.5, 0.2, 0.3});
  patch.vertices.push_back({0.3, 0.2 + 1e-9, 0.3});
  patch.faces.emplace_back(nv, nv + 1, nv + 2);
  patch.faces.emplace_back(nv, nv + 2, nv + 3);
  const std::vector<TriangleMesh> meshes = {test_shapes::geodesic_sphere(6, 0.6), test_shapes::bumpy_head(8),
                                            test_shapes::box({-0.5, -0.5, -0.5}, {0.5, 0.5, 0.5}, 4), patch};
  const double inf = std::numeric_limits<double>::infinity();
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1, 1), unit(0, 1);
  AabbTree::ClusterWorkspace ws;
  for (const auto& m : meshes) {
    const AabbTree tree(m);
    for (int trial = 0; trial < 300; ++trial) {
      // Grid-node bricks (nodes of a 32^3 or 40^3 grid: exactly on the box's
      // faces, edges and corners, many equidistant triangles; 4^3 or 8^3 as
      // bounded_nodes makes them, whole or half) and random clouds of 30 or 90.
      std::vector<Eigen::Vector3d> pts;
      const int R = trial % 2 ? 32 : 40;
      const double h = 2.0 / R;
      const int side = trial % 4 < 2 ? 4 : 8;
      const int i0 = static_cast<int>(unit(rng) * (R - side)), j0 = static_cast<int>(unit(rng) * (R - side)),
                k0 = static_cast<int>(unit(rng) * (R - side));
      if (trial % 3 != 2) {
        for (int i = i0; i < i0 + side; ++i)
          for (int j = j0; j < j0 + side; ++j)
            for (int k = k0; k < k0 + side; ++k)
              if (trial % 3 == 0 || unit(rng) < 0.5) pts.emplace_back(-1 + h * i, -1 + h * j, -1 + h * k);
      } else {
        const Eigen::Vector3d c(u(rng), u(rng), u(rng));
        const double size = 0.2 * unit(rng);
        const int count = trial % 4 < 2 ? 30 : 90;
        for (int n = 0; n < count; ++n) pts.push_back(c + size * Eigen::Vector3d(u(rng), u(rng), u(rng)));
      }
      for (const double bound : {inf, 0.05, 0.2}) {
        std::vector<ClosestHit> got(pts.size());
        tree.closest_cluster(pts.data(), static_cast<int>(pts.size()), bound, got.data(), &ws);
        for (size_t n = 0; n < pts.size(); ++n) expect_same_hit(got[n], tree.closest(pts[n], bound), pts[n]);
      }
    }
  }
}

TEST(AabbTree, RejectsEmptyMeshes) {
  TriangleMesh m;
  EXPECT_THROW(AabbTree{m}, Error);
  m.vertices = {{0, 0, 0}, {1, 0, 0}};
  m.faces = {{0, 1, 2}};
  EXPECT_THROW(AabbTree{m}, Error);
}


// Rays from inside a sphere leave through exactly one crossing at the radius;
// from outside, the last of the two crossings is the far side.
TEST(AabbTree, LastRayHitOfASphere) {
  const TriangleMesh sphere = test_shapes::geodesic_sphere(16, 2.0);
  const AabbTree tree(sphere);
  std::mt19937 rng(3);
  std::normal_distribution<double> g;
  for (int k = 0; k < 200; ++k) {
    Eigen::Vector3d dir(g(rng), g(rng), g(rng));
    dir.normalize();
    const RayHit h = tree.last_ray_hit(Eigen::Vector3d::Zero(), dir);
    ASSERT_GE(h.triangle, 0);
    EXPECT_NEAR(h.t, 2.0, 2.0 * (1 - std::cos(0.12)));  // the polygonal sphere lies within a small sag of r
    EXPECT_TRUE(h.point.isApprox(h.t * dir, 1e-12));
    // The hit triangle really contains the point: its plane passes through it.
    const auto& f = sphere.faces[h.triangle];
    const Eigen::Vector3d a = sphere.vertices[f[0]], b = sphere.vertices[f[1]], c = sphere.vertices[f[2]];
    EXPECT_NEAR((b - a).cross(c - a).normalized().dot(h.point - a), 0.0, 1e-9);
  }
  // From outside along -x: enters near x = +2, leaves near x = -2; the last hit is the far one.
  const RayHit far = tree.last_ray_hit(Eigen::Vector3d(5, 0.01, 0.02), Eigen::Vector3d(-1, 0, 0));
  ASSERT_GE(far.triangle, 0);
  EXPECT_NEAR(far.point.x(), -2.0, 0.02);
  // Pointing away, and a miss beside the sphere.
  EXPECT_EQ(tree.last_ray_hit(Eigen::Vector3d(5, 0, 0), Eigen::Vector3d(1, 0, 0)).triangle, -1);
  EXPECT_EQ(tree.last_ray_hit(Eigen::Vector3d(5, 3, 0), Eigen::Vector3d(-1, 0, 0)).triangle, -1);
  // A non-unit direction scales t, not the point.
  const RayHit half = tree.last_ray_hit(Eigen::Vector3d::Zero(), Eigen::Vector3d(0, 0, 0.5));
  EXPECT_NEAR(half.point.z(), 2.0, 0.01);
  EXPECT_NEAR(half.t, 4.0, 0.02);
}

// Axis-parallel rays (infinite reciprocal direction components) and rays
// through shared edges of a flat grid still hit.
TEST(AabbTree, LastRayHitAxisParallelAndThroughEdges) {
  TriangleMesh plane;
  const int n = 4;
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) plane.vertices.emplace_back(i, j, 1.0);
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const int a = j * (n + 1) + i;
      plane.faces.emplace_back(a, a + 1, a + n + 2);
      plane.faces.emplace_back(a, a + n + 2, a + n + 1);
    }
  const AabbTree tree(plane);
  for (double x : {0.5, 1.0, 2.0, 2.5, 3.75})
    for (double y : {0.25, 1.0, 2.0, 3.5}) {
      const RayHit h = tree.last_ray_hit(Eigen::Vector3d(x, y, -1), Eigen::Vector3d(0, 0, 1));
      ASSERT_GE(h.triangle, 0) << x << "," << y;
      EXPECT_DOUBLE_EQ(h.t, 2.0);
    }
  EXPECT_EQ(tree.last_ray_hit(Eigen::Vector3d(5.5, 1, -1), Eigen::Vector3d(0, 0, 1)).triangle, -1);
}

}  // namespace
}  // namespace rafare::geometry

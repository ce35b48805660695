// Boundary loops and their caps: analytic open shapes closed back into solids.
#include "rafare/geometry/boundary_caps.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <vector>

#include "rafare/core/error.h"
#include "rafare/geometry/signed_distance.h"
#include "tests/expect_error.h"
#include "tests/geometry/shapes.h"

namespace rafare::geometry {
namespace {

double volume(const TriangleMesh& m) {
  double v = 0;
  for (const auto& f : m.faces) v += m.vertices[f[0]].dot(m.vertices[f[1]].cross(m.vertices[f[2]])) / 6;
  return v;
}

// Drops the faces whose centroid satisfies `drop`.
template <class F>
TriangleMesh without(const TriangleMesh& m, F drop) {
  TriangleMesh out = m;
  out.faces.clear();
  out.face_labels.clear();
  for (size_t f = 0; f < m.faces.size(); ++f) {
    const auto& t = m.faces[f];
    if (drop((m.vertices[t[0]] + m.vertices[t[1]] + m.vertices[t[2]]) / 3)) continue;
    out.faces.push_back(t);
    if (!m.face_labels.empty()) out.face_labels.push_back(m.face_labels[f]);
  }
  return out;
}

// A box without its top and bottom is a tube with two square loops; the
// caps are flat, so the closed tube has the box's volume exactly.
TEST(BoundaryCaps, AnOpenTubeClosesToTheBoxVolume) {
  const Eigen::Vector3d lo(-0.3, -0.5, -0.2), hi(0.4, 0.6, 0.3);
  const TriangleMesh tube = without(test_shapes::box(lo, hi, 4), [&](const Eigen::Vector3d& c) {
    return std::abs(c.y() - lo.y()) < 1e-9 || std::abs(c.y() - hi.y()) < 1e-9;
  });
  EXPECT_FALSE(is_watertight_and_oriented(tube));
  const auto loops = boundary_loops(tube);
  ASSERT_EQ(loops.size(), 2u);
  EXPECT_EQ(loops[0].size(), 16u);
  EXPECT_EQ(loops[1].size(), 16u);
  const TriangleMesh closed = cap_boundary_loops(tube, loops);
  EXPECT_TRUE(is_watertight_and_oriented(closed));
  EXPECT_EQ(euler_characteristic(closed), 2);
  EXPECT_EQ(closed.vertices.size(), tube.vertices.size() + 2);
  const Eigen::Vector3d ext = hi - lo;
  EXPECT_NEAR(volume(closed), ext.x() * ext.y() * ext.z(), 1e-12);
  EXPECT_TRUE(boundary_loops(closed).empty());
}

// A sphere cut open above y = 0.7: one loop; closed, inside and outside are
// right everywhere, the points beyond the cut included.
TEST(BoundaryCaps, ACutSphereHasItsInsideBack) {
  TriangleMesh sphere = test_shapes::geodesic_sphere(8);
  sphere.face_labels.assign(sphere.faces.size(), 1);
  for (size_t f = 0; f < sphere.faces.size(); ++f)
    if (sphere.vertices[sphere.faces[f][0]].y() > 0.5) sphere.face_labels[f] = 17;
  const TriangleMesh open = without(sphere, [](const Eigen::Vector3d& c) { return c.y() > 0.7; });
  const auto loops = boundary_loops(open);
  ASSERT_EQ(loops.size(), 1u);
  const TriangleMesh closed = cap_boundary_loops(open, loops);
  ASSERT_TRUE(is_watertight_and_oriented(closed));
  // The cap takes the label of the faces along the loop.
  ASSERT_EQ(closed.face_labels.size(), closed.faces.size());
  for (size_t f = open.faces.size(); f < closed.faces.size(); ++f) EXPECT_EQ(closed.face_labels[f], 17);
  // A given label wins.
  EXPECT_EQ(cap_boundary_loops(open, loops, {{9}}).face_labels.back(), 9);
  const SignedDistance sdf(closed);
  EXPECT_LT(sdf({0, 0, 0}), -0.5);
  EXPECT_LT(sdf({0, 0.6, 0}), 0);          // under the cap
  EXPECT_GT(sdf({0, 0.9, 0}), 0);          // above it, where the sphere was
  EXPECT_GT(sdf({0.2, 0.95, 0.1}), 0);
  EXPECT_GT(sdf({0, -1.1, 0}), 0);
  // The loop runs against the faces' edges, so the cap is seen from outside.
  EXPECT_GT(volume(closed), 0);
}

// Two triangles that share only a vertex (a bow tie): the plane around them is
// one hole, pinched at the shared vertex, so its loop is a figure eight that
// passes the vertex twice, turning into the next triangle there.
TEST(BoundaryCaps, ABowTieOfTwoFacesIsOneFigureEight) {
  TriangleMesh m;
  m.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {-1, 0, 0}, {0, -1, 0}};
  m.faces = {{0, 1, 2}, {0, 3, 4}};
  const auto loops = boundary_loops(m);
  ASSERT_EQ(loops.size(), 1u);
  EXPECT_EQ(loops[0], (std::vector<int>{0, 1, 2, 0, 3, 4}));
}

// A box's top cut by two holes that touch at one vertex (two diagonal squares
// of its 4 x 4 grid, meeting at a corner): two loops of 4, the shared corner in
// both; the flat caps give the box back, its volume exactly and its inside.
TEST(BoundaryCaps, HolesTouchingAtAVertexCloseToTheBox) {
  const Eigen::Vector3d lo(-0.4, -0.3, -0.5), hi(0.4, 0.5, 0.3);
  const double w = (hi.x() - lo.x()) / 4, d = (hi.z() - lo.z()) / 4;
  // squares (1, 1) and (2, 2) of the top's grid: they share the corner at grid (2, 2)
  auto in_square = [&](const Eigen::Vector3d& c, int i, int k) {
    return c.x() > lo.x() + i * w && c.x() < lo.x() + (i + 1) * w && c.z() > lo.z() + k * d &&
           c.z() < lo.z() + (k + 1) * d;
  };
  const TriangleMesh open = without(test_shapes::box(lo, hi, 4), [&](const Eigen::Vector3d& c) {
    return std::abs(c.y() - hi.y()) < 1e-9 && (in_square(c, 1, 1) || in_square(c, 2, 2));
  });
  const auto loops = boundary_loops(open);
  ASSERT_EQ(loops.size(), 2u);
  ASSERT_EQ(loops[0].size(), 4u);
  ASSERT_EQ(loops[1].size(), 4u);
  const Eigen::Vector3d corner(lo.x() + 2 * w, hi.y(), lo.z() + 2 * d);
  int shared = -1;
  for (int v : loops[0])
    if ((open.vertices[v] - corner).norm() < 1e-9) shared = v;
  ASSERT_GE(shared, 0) << "the touching corner is not on the first loop";
  EXPECT_NE(std::find(loops[1].begin(), loops[1].end(), shared), loops[1].end());
  for (const auto& loop : loops) {  // simple: no vertex twice
    std::vector<int> sorted = loop;
    std::sort(sorted.begin(), sorted.end());
    EXPECT_EQ(std::adjacent_find(sorted.begin(), sorted.end()), sorted.end());
  }
  const TriangleMesh closed = cap_boundary_loops(open, loops);
  EXPECT_TRUE(is_watertight_and_oriented(closed));
  EXPECT_TRUE(boundary_loops(closed).empty());
  const Eigen::Vector3d ext = hi - lo;
  EXPECT_NEAR(volume(closed), ext.x() * ext.y() * ext.z(), 1e-12);
  const SignedDistance sdf(closed);
  EXPECT_NEAR(sdf({0, 0, 0}), -0.3, 1e-12);  // its nearest sides, y = -0.3 and z = 0.3, are 0.3 away
  EXPECT_LT(sdf({lo.x() + 1.5 * w, hi.y() - 0.05, lo.z() + 1.5 * d}), 0);  // under a cap
  EXPECT_GT(sdf({lo.x() + 1.5 * w, hi.y() + 0.05, lo.z() + 1.5 * d}), 0);  // above it
  EXPECT_LT(sdf({lo.x() + 2.5 * w, hi.y() - 0.05, lo.z() + 2.5 * d}), 0);
  EXPECT_GT(sdf({lo.x() + 2.5 * w, hi.y() + 0.05, lo.z() + 2.5 * d}), 0);
  EXPECT_NEAR(sdf({lo.x() + 1.5 * w, hi.y() + 0.05, lo.z() + 1.5 * d}), 0.05, 1e-12);
}

TEST(BoundaryCaps, InconsistentBoundariesAreNamed) {
  TriangleMesh flipped;
  flipped.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}};
  flipped.faces = {{0, 1, 2}, {0, 1, 3}};
  testing::expect_mentions(testing::error_of([&] { boundary_loops(flipped); }), {"0 -> 1", "used twice"});
  // Two faces at vertex 0 that overlap seen along their normal: no hole lies
  // between their edges there.
  TriangleMesh overlap;
  overlap.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 0.2, 0.1}, {-0.2, 1, 0.1}};
  overlap.faces = {{0, 1, 2}, {0, 3, 4}};
  testing::expect_mentions(testing::error_of([&] { boundary_loops(overlap); }), {"vertex 0", "overlap"});
  TriangleMesh m;
  m.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  m.faces = {{0, 1, 2}};
  EXPECT_THROW(cap_boundary_loops(m, {{0, 1}}), Error);
}

}  // namespace
}  // namespace rafare::geometry

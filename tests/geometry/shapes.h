#pragma once
// Small analytic meshes for tests and benchmarks: geodesic spheres, ellipsoids,
// subdivided boxes and planar patches. All closed ones are watertight and
// oriented counter-clockwise seen from outside; vertices shared by
// construction (welded on quantised positions).
#include <Eigen/Geometry>
#include <array>
#include <cmath>
#include <map>
#include <tuple>

#include "rafare/geometry/triangle_mesh.h"

namespace rafare::test_shapes {

using geometry::TriangleMesh;

// Adds vertices, reusing an existing one at the same position (to 1e-9).
class Welder {
 public:
  explicit Welder(TriangleMesh* m) : m_(m) {}
  int add(const Eigen::Vector3d& p) {
    auto q = [](double x) { return static_cast<long long>(std::llround(x * 1e9)); };
    auto key = std::make_tuple(q(p.x()), q(p.y()), q(p.z()));
    auto it = index_.find(key);
    if (it != index_.end()) return it->second;
    m_->vertices.push_back(p);
    return index_[key] = static_cast<int>(m_->vertices.size()) - 1;
  }

 private:
  TriangleMesh* m_;
  std::map<std::tuple<long long, long long, long long>, int> index_;
};

// Geodesic sphere: each icosahedron face split into n^2 triangles, then
// projected onto the sphere. 20 n^2 faces.
inline TriangleMesh geodesic_sphere(int n, double radius = 1.0,
                                    const Eigen::Vector3d& center = Eigen::Vector3d::Zero()) {
  const double t = (1 + std::sqrt(5.0)) / 2;
  const std::array<Eigen::Vector3d, 12> v = {
      Eigen::Vector3d(-1, t, 0), {1, t, 0},  {-1, -t, 0}, {1, -t, 0}, {0, -1, t},  {0, 1, t},
      {0, -1, -t},               {0, 1, -t}, {t, 0, -1},  {t, 0, 1},  {-t, 0, -1}, {-t, 0, 1}};
  const int f[20][3] = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
                        {11, 10, 2}, {10, 7, 6}, {7, 1, 8},   {3, 9, 4},  {3, 4, 2},   {3, 2, 6}, {3, 6, 8},
                        {3, 8, 9},  {4, 9, 5},  {2, 4, 11},  {6, 2, 10}, {8, 6, 7},   {9, 8, 1}};
  TriangleMesh m;
  // Weld on the flat icosahedron (exact shared edge points), project after.
  Welder w(&m);
  for (const auto& tri : f) {
    const Eigen::Vector3d a = v[tri[0]], b = v[tri[1]], c = v[tri[2]];
    auto P = [&](int i, int j) { return w.add(a + (b - a) * (double(i) / n) + (c - a) * (double(j) / n)); };
    for (int i = 0; i < n; ++i)
      for (int j = 0; i + j < n; ++j) {
        m.faces.emplace_back(P(i, j), P(i + 1, j), P(i, j + 1));
        if (i + j + 2 <= n) m.faces.emplace_back(P(i + 1, j), P(i + 1, j + 1), P(i, j + 1));
      }
  }
  for (auto& p : m.vertices) p = center + radius * p.normalized();
  return m;
}

// Axis-aligned box [lo, hi], each side split into n x n squares (2 triangles each).
inline TriangleMesh box(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, int n = 1) {
  TriangleMesh m;
  Welder w(&m);
  for (int axis = 0; axis < 3; ++axis)
    for (int side = 0; side < 2; ++side) {
      // Side frame (u, v) with u x v = outward normal.
      const int a1 = (axis + 1) % 3, a2 = (axis + 2) % 3;
      const int u = side ? a1 : a2, vv = side ? a2 : a1;
      auto P = [&](int s, int t) {
        Eigen::Vector3d p;
        p[axis] = side ? hi[axis] : lo[axis];
        p[u] = lo[u] + (hi[u] - lo[u]) * s / n;
        p[vv] = lo[vv] + (hi[vv] - lo[vv]) * t / n;
        return w.add(p);
      };
      for (int s = 0; s < n; ++s)
        for (int t = 0; t < n; ++t) {
          m.faces.emplace_back(P(s, t), P(s + 1, t), P(s + 1, t + 1));
          m.faces.emplace_back(P(s, t), P(s + 1, t + 1), P(s, t + 1));
        }
    }
  return m;
}

// Open square [-half, half]^2 in the plane z = z0, n x n squares, normals +z.
inline TriangleMesh planar_patch(double half, int n, double z0 = 0) {
  TriangleMesh m;
  Welder w(&m);
  auto P = [&](int s, int t) { return w.add({-half + 2 * half * s / n, -half + 2 * half * t / n, z0}); };
  for (int s = 0; s < n; ++s)
    for (int t = 0; t < n; ++t) {
      m.faces.emplace_back(P(s, t), P(s + 1, t), P(s + 1, t + 1));
      m.faces.emplace_back(P(s, t), P(s + 1, t + 1), P(s, t + 1));
    }
  return m;
}

// A head-sized closed surface: a geodesic sphere (20 n^2 faces) stretched to
// radii (0.55, 0.72, 0.62) with smooth bumps of amplitude ~3%, inside [-1,1]^3.
inline TriangleMesh bumpy_head(int n) {
  TriangleMesh m = geodesic_sphere(n);
  for (auto& p : m.vertices) {
    const double bump = 1 + 0.03 * std::sin(7 * p.x()) * std::sin(5 * p.y()) * std::cos(6 * p.z());
    p = Eigen::Vector3d(0.55 * p.x(), 0.72 * p.y(), 0.62 * p.z()) * bump;
  }
  return m;
}

}  // namespace rafare::test_shapes

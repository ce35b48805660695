#pragma once
// Analytic test meshes for the render tests, built in code (no files).
#include <Eigen/Core>
#include <cmath>
#include <map>
#include <utility>

#include "rafare/geometry/triangle_mesh.h"

namespace rafare::render::test {

// Icosphere of `radius` about `center`, counter-clockwise seen from outside.
inline geometry::TriangleMesh icosphere(double radius, int subdivisions,
                                        const Eigen::Vector3d& center = Eigen::Vector3d::Zero()) {
  const double t = (1.0 + std::sqrt(5.0)) / 2.0;
  std::vector<Eigen::Vector3d> v = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0}, {0, -1, t}, {0, 1, t},
                                    {0, -1, -t}, {0, 1, -t}, {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
  for (auto& p : v) p.normalize();
  std::vector<Eigen::Vector3i> f = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                                    {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                                    {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                                    {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
  for (int s = 0; s < subdivisions; ++s) {
    std::map<std::pair<int, int>, int> mid;
    auto midpoint = [&](int a, int b) {
      auto key = std::minmax(a, b);
      auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      v.push_back((v[a] + v[b]).normalized());
      return mid[key] = int(v.size()) - 1;
    };
    std::vector<Eigen::Vector3i> g;
    for (const auto& tri : f) {
      int a = midpoint(tri[0], tri[1]), b = midpoint(tri[1], tri[2]), c = midpoint(tri[2], tri[0]);
      g.push_back({tri[0], a, c});
      g.push_back({tri[1], b, a});
      g.push_back({tri[2], c, b});
      g.push_back({a, b, c});
    }
    f.swap(g);
  }
  geometry::TriangleMesh m;
  for (const auto& p : v) {
    m.vertices.push_back(center + radius * p);
    m.normals.push_back(p);
  }
  m.faces = f;
  return m;
}

// Latitude-longitude sphere with 2 * slices * (stacks - 1) triangles.
inline geometry::TriangleMesh uv_sphere(double radius, int stacks, int slices) {
  geometry::TriangleMesh m;
  m.vertices.push_back({0, radius, 0});
  for (int i = 1; i < stacks; ++i) {
    const double th = M_PI * i / stacks;
    for (int j = 0; j < slices; ++j) {
      const double ph = 2 * M_PI * j / slices;
      m.vertices.push_back(radius * Eigen::Vector3d(std::sin(th) * std::sin(ph), std::cos(th), std::sin(th) * std::cos(ph)));
    }
  }
  m.vertices.push_back({0, -radius, 0});
  const int south = int(m.vertices.size()) - 1;
  auto id = [&](int i, int j) { return 1 + (i - 1) * slices + (j % slices); };
  for (int j = 0; j < slices; ++j) m.faces.push_back({0, id(1, j), id(1, j + 1)});
  for (int i = 1; i < stacks - 1; ++i)
    for (int j = 0; j < slices; ++j) {
      m.faces.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1)});
      m.faces.push_back({id(i, j), id(i + 1, j + 1), id(i, j + 1)});
    }
  for (int j = 0; j < slices; ++j) m.faces.push_back({south, id(stacks - 1, j + 1), id(stacks - 1, j)});
  return m;
}

// n x n grid of quads (2 triangles each) spanning [x0,x1] x [y0,y1] at z, facing +z,
// with uvs (0,0) at (x0,y0) and (1,1) at (x1,y1).
inline geometry::TriangleMesh grid_plane(int n, double x0, double x1, double y0, double y1, double z = 0) {
  geometry::TriangleMesh m;
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) {
      const double u = double(i) / n, w = double(j) / n;
      m.vertices.push_back({x0 + u * (x1 - x0), y0 + w * (y1 - y0), z});
      m.uvs.push_back(Eigen::Vector2f(float(u), float(w)));
      m.normals.push_back({0, 0, 1});
    }
  auto id = [&](int i, int j) { return j * (n + 1) + i; };
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      m.faces.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1)});
      m.faces.push_back({id(i, j), id(i + 1, j + 1), id(i, j + 1)});
    }
  return m;
}

}  // namespace rafare::render::test

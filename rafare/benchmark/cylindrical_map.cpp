#include "rafare/benchmark/cylindrical_map.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "rafare/core/error.h"

namespace rafare::benchmark {

namespace {
constexpr double kPi = 3.14159265358979323846;
}

int CylindricalMap::count() const {
  return static_cast<int>(std::count_if(triangle.begin(), triangle.end(), [](int t) { return t >= 0; }));
}

double CylindricalMap::height(int row) const { return half_height - 2 * half_height * row / (size - 1); }

double CylindricalMap::angle(int col) const { return 2 * kPi * col / (size - 1); }

Eigen::Vector3d CylindricalMap::cell_point(int row, int col, double r) const {
  const double phi = angle(col);
  return {-r * std::sin(phi), height(row), -r * std::cos(phi)};
}

CylindricalMap unwrap_cylinder(const geometry::AabbTree& tree, const CylinderOptions& o) {
  if (o.size < 2) throw Error("unwrap_cylinder: size is " + std::to_string(o.size) + ", expected >= 2");
  if (!(o.half_height > 0))
    throw Error("unwrap_cylinder: half_height is " + std::to_string(o.half_height) + ", expected > 0");
  CylindricalMap m;
  m.size = o.size;
  m.half_height = o.half_height;
  const size_t n = static_cast<size_t>(o.size) * o.size;
  m.radius.assign(n, 0.0);
  m.triangle.assign(n, -1);
  m.point.assign(n, Eigen::Vector3d::Zero());
#pragma omp parallel for schedule(dynamic, 4)
  for (int row = 0; row < o.size; ++row) {
    for (int col = 0; col < o.size; ++col) {
      const Eigen::Vector3d origin(0, m.height(row), 0);
      const Eigen::Vector3d dir = m.cell_point(row, col, 1.0) - origin;
      const geometry::RayHit h = tree.last_ray_hit(origin, dir);
      if (h.triangle < 0) continue;
      const size_t cell = static_cast<size_t>(row) * o.size + col;
      m.triangle[cell] = h.triangle;
      m.point[cell] = h.point;
      m.radius[cell] = std::hypot(h.point.x(), h.point.z());
    }
  }
  return m;
}

geometry::TriangleMesh cylinder_mesh(const CylindricalMap& map, const std::vector<uint8_t>& keep, double jump,
                                     std::vector<int>* cell_of_vertex) {
  const int N = map.size;
  const size_t n = static_cast<size_t>(N) * N;
  if (!keep.empty() && keep.size() != n)
    throw Error("cylinder_mesh: keep has " + std::to_string(keep.size()) + " entries, expected " +
                std::to_string(n));
  auto kept = [&](int i, int j) {
    const size_t c = static_cast<size_t>(i) * N + j;
    return map.triangle[c] >= 0 && (keep.empty() || keep[c]);
  };
  std::vector<int> vertex_of(n, -1);
  geometry::TriangleMesh mesh;
  std::vector<int> cells;
  auto vertex = [&](int i, int j) {
    const size_t c = static_cast<size_t>(i) * N + j;
    if (vertex_of[c] < 0) {
      vertex_of[c] = static_cast<int>(mesh.vertices.size());
      mesh.vertices.push_back(map.cell_point(i, j, map.radius[c]));
      cells.push_back(static_cast<int>(c));
    }
    return vertex_of[c];
  };
  for (int i = 0; i + 1 < N; ++i)
    for (int j = 0; j + 1 < N; ++j) {
      if (!kept(i, j) || !kept(i, j + 1) || !kept(i + 1, j) || !kept(i + 1, j + 1)) continue;
      const double r00 = map.radius[static_cast<size_t>(i) * N + j];
      const double r01 = map.radius[static_cast<size_t>(i) * N + j + 1];
      const double r10 = map.radius[static_cast<size_t>(i + 1) * N + j];
      const double r11 = map.radius[static_cast<size_t>(i + 1) * N + j + 1];
      const double lo = std::min({r00, r01, r10, r11}), hi = std::max({r00, r01, r10, r11});
      if (hi - lo >= jump) continue;
      // Outward (away from the axis) counter-clockwise: rows go down in y, columns
      // turn from -z through -x, so (i, j) -> (i+1, j) -> (i, j+1) faces outward.
      const int a = vertex(i, j), b = vertex(i, j + 1), c = vertex(i + 1, j), d = vertex(i + 1, j + 1);
      mesh.faces.emplace_back(a, c, b);
      mesh.faces.emplace_back(d, b, c);
    }
  if (cell_of_vertex) *cell_of_vertex = std::move(cells);
  return mesh;
}

}  // namespace rafare::benchmark

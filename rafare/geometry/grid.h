#pragma once
// Dense scalar grids over the cube [-1,1)^3 (FACTS.md): node [i,j,k] of an R^3
// grid sits at (-1 + 2i/R, -1 + 2j/R, -1 + 2k/R), stored C order (k fastest),
// as the NPY files float32 [R,R,R] users open with numpy.
#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

namespace rafare::geometry {

struct Grid {
  int resolution = 0;        // R nodes per axis
  std::vector<float> values; // R^3, index (i*R + j)*R + k

  Grid() = default;
  Grid(int r, float fill) : resolution(r), values(static_cast<size_t>(r) * r * r, fill) {}
  size_t index(int i, int j, int k) const {
    return (static_cast<size_t>(i) * resolution + j) * resolution + k;
  }
  float& at(int i, int j, int k) { return values[index(i, j, k)]; }
  float at(int i, int j, int k) const { return values[index(i, j, k)]; }
  double spacing() const { return 2.0 / resolution; }
  Eigen::Vector3d point(int i, int j, int k) const {
    const double h = spacing();
    return {-1 + h * i, -1 + h * j, -1 + h * k};
  }
};

// NPY float32 [R,R,R]; errors name the file and the shape found.
Grid read_grid(const std::string& path);
void write_grid(const std::string& path, const Grid& grid);

}  // namespace rafare::geometry

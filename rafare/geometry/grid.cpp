#include "rafare/geometry/grid.h"

#include "rafare/core/error.h"
#include "rafare/core/npy.h"

namespace rafare::geometry {

Grid read_grid(const std::string& path) {
  std::vector<int64_t> shape;
  Grid g;
  g.values = read_npy_as<float>(path, &shape, {-1, -1, -1});
  if (shape[0] != shape[1] || shape[1] != shape[2] || shape[0] < 2)
    throw Error(path + ": grid shape is " + shape_string(shape) + ", expected a cube [R, R, R] with R >= 2");
  g.resolution = static_cast<int>(shape[0]);
  return g;
}

void write_grid(const std::string& path, const Grid& grid) {
  const int64_t r = grid.resolution;
  if (grid.values.size() != static_cast<size_t>(r * r * r))
    throw Error("write_grid('" + path + "'): " + std::to_string(grid.values.size()) + " values for resolution " +
                std::to_string(r));
  write_npy<float>(path, grid.values, {r, r, r});
}

}  // namespace rafare::geometry

#include "rafare/benchmark/cube_placement.h"

#include <algorithm>
#include <string>

#include "rafare/core/error.h"

namespace rafare::benchmark {
namespace {

void check(const CubePlacement& p) {
  if (!(p.fx > 0 && p.fy > 0))
    throw Error("cube placement: focal lengths " + std::to_string(p.fx) + ", " + std::to_string(p.fy) +
                " px; expected > 0");
  if (p.image_width < 1 || p.image_height < 1 || p.input_size < 2)
    throw Error("cube placement: image " + std::to_string(p.image_width) + "x" + std::to_string(p.image_height) +
                ", model input " + std::to_string(p.input_size) + "; expected an image of at least 1x1 and an input >= 2");
  if (!(p.depth > 0)) throw Error("cube placement: depth of the cube's origin " + std::to_string(p.depth) + "; expected > 0");
}

struct Crop {
  double ox, oy, step, a;  // offsets, photo pixels per input pixel, photo pixels per cube unit
};

Crop crop_of(const CubePlacement& p) {
  const int s = std::min(p.image_width, p.image_height);
  const double step = double(s) / p.input_size;
  return {double((p.image_width - s) / 2), double((p.image_height - s) / 2), step, step * (p.input_size - 1) / 2};
}

}  // namespace

Eigen::Vector3d cube_to_camera(const Eigen::Vector3d& q, const CubePlacement& p) {
  check(p);
  const Crop c = crop_of(p);
  const double column = c.ox - 0.5 + c.step * 0.5 + c.a * (q.x() + 1);
  const double row = c.oy - 0.5 + c.step * 0.5 + c.a * (1 - q.y());
  const double z = p.depth - q.z() * c.a * p.depth / p.fx;
  if (!(z > 0))
    throw Error("cube placement: cube point z = " + std::to_string(q.z()) + " lands at or behind the camera (depth " +
                std::to_string(z) + ")");
  return {(column - p.cx) * z / p.fx, (row - p.cy) * z / p.fy, z};
}

Eigen::Vector3d camera_to_cube(const Eigen::Vector3d& X, const CubePlacement& p) {
  check(p);
  if (!(X.z() > 0)) throw Error("cube placement: camera point at depth " + std::to_string(X.z()) + "; expected > 0");
  const Crop c = crop_of(p);
  const double column = p.fx * X.x() / X.z() + p.cx, row = p.fy * X.y() / X.z() + p.cy;
  const double base = -0.5 + c.step * 0.5;
  return {(column - c.ox - base) / c.a - 1, 1 - (row - c.oy - base) / c.a, (p.depth - X.z()) * p.fx / (c.a * p.depth)};
}

geometry::TriangleMesh place_in_camera(const geometry::TriangleMesh& mesh, const CubePlacement& p) {
  check(p);
  geometry::TriangleMesh out = mesh;
  for (auto& v : out.vertices) v = cube_to_camera(v, p);
  return out;
}

}  // namespace rafare::benchmark

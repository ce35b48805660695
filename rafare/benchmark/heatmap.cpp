#include "rafare/benchmark/heatmap.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "rafare/core/error.h"

namespace rafare::benchmark {

Eigen::Vector3f jet(double t) {
  t = std::isfinite(t) ? std::clamp(t, 0.0, 1.0) : 1.0;
  // Piecewise-linear jet: each channel is a trapezoid centred a quarter apart.
  auto ramp = [&](double centre) { return static_cast<float>(std::clamp(1.5 - 4 * std::abs(t - centre), 0.0, 1.0)); };
  return {ramp(0.75), ramp(0.5), ramp(0.25)};
}

geometry::TriangleMesh heat_mesh(const geometry::TriangleMesh& mesh, const std::vector<double>& error,
                                 double max_value) {
  if (error.size() != mesh.vertices.size())
    throw Error("heat_mesh: " + std::to_string(error.size()) + " errors for " +
                std::to_string(mesh.vertices.size()) + " vertices");
  if (!(max_value > 0)) throw Error("heat_mesh: max_value is " + std::to_string(max_value) + ", expected > 0");
  geometry::TriangleMesh out = mesh;
  out.colors.resize(mesh.vertices.size());
  for (size_t v = 0; v < error.size(); ++v)
    out.colors[v] = jet(std::isfinite(error[v]) ? error[v] / max_value : 1.0);
  return out;
}

}  // namespace rafare::benchmark

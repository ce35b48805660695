#pragma once
// Error heatmaps as vertex colours (the benchmark's heat meshes): the jet
// colour map from blue (0) to red (max_value and above); undefined (NaN)
// errors get the colour of max_value, as the benchmark draws them.
#include <Eigen/Core>
#include <vector>

#include "rafare/geometry/triangle_mesh.h"

namespace rafare::benchmark {

// Jet colour (RGB in [0, 1]) of t in [0, 1] (clamped).
Eigen::Vector3f jet(double t);

// A copy of `mesh` with colors[v] = jet(error[v] / max_value). error: #V
// values (mm); max_value > 0. Throws rafare::Error on a size mismatch.
geometry::TriangleMesh heat_mesh(const geometry::TriangleMesh& mesh, const std::vector<double>& error,
                                 double max_value = 5.0);

}  // namespace rafare::benchmark

#include "rafare/benchmark/mean_shape_baseline.h"

namespace rafare::benchmark {

geometry::TriangleMesh mean_shape_baseline(const face::MorphableModel& model, const dataset::SamplePose& pose) {
  face::FaceCoefficients zero;
  zero.identity.assign(model.num_identity(), 0.0);
  zero.expression.assign(model.num_expression(), 0.0);
  geometry::TriangleMesh mesh = model.instance(zero);  // DetailParams{} has zero amplitudes
  dataset::place_head(&mesh, pose);
  return mesh;
}

}  // namespace rafare::benchmark

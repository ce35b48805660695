#include "rafare/synth/fitted_face.h"

#include "rafare/core/error.h"

namespace rafare::synth {

geometry::TriangleMesh fitted_head_in_cube(const face::MorphableModel& model, const FitResult& fit,
                                           const FitCamera& camera, const face::DetailParams& detail) {
  if (camera.type != FitCamera::Type::kOrthographic)
    throw Error("fitted_head_in_cube: only the orthographic camera is supported (the cube frame's)");
  if (camera.width != camera.height || camera.width < 2)
    throw Error("fitted_head_in_cube: the image is " + std::to_string(camera.width) + "x" +
                std::to_string(camera.height) + ", expected a square image");
  face::FaceCoefficients c;
  c.identity = fit.identity;
  c.expression = fit.expression;
  c.detail = detail;
  geometry::TriangleMesh mesh = model.instance(c);
  const double half = (camera.width - 1) / 2.0;  // pixels per cube unit
  for (auto& v : mesh.vertices) {
    const Eigen::Vector3d Y = fit.pose.rotation * v;
    const double col = fit.pose.scale * Y.x() + fit.pose.translation.x();
    const double row = -fit.pose.scale * Y.y() + fit.pose.translation.y();
    v = Eigen::Vector3d(col / half - 1, 1 - row / half, fit.pose.scale * Y.z() / half);
  }
  mesh.normals.clear();  // recomputed by whoever needs them
  return mesh;
}

}  // namespace rafare::synth

#include "rafare/synth/fitted_face.h"

#include "rafare/core/error.h"

namespace rafare::synth {

namespace {
void check_camera(const FitCamera& camera) {
  if (camera.type != FitCamera::Type::kOrthographic)
    throw Error("fitted_head_in_cube: only the orthographic camera is supported (the cube frame's)");
  if (camera.width != camera.height || camera.width < 2)
    throw Error("fitted_head_in_cube: the image is " + std::to_string(camera.width) + "x" +
                std::to_string(camera.height) + ", expected a square image");
}
}  // namespace

Eigen::Vector3d fitted_point_in_cube(const Eigen::Vector3d& v, const FitResult& fit, const FitCamera& camera) {
  check_camera(camera);
  const double half = (camera.width - 1) / 2.0;  // pixels per cube unit
  const Eigen::Vector3d Y = fit.pose.rotation * v;
  const double col = fit.pose.scale * Y.x() + fit.pose.translation.x();
  const double row = -fit.pose.scale * Y.y() + fit.pose.translation.y();
  return Eigen::Vector3d(col / half - 1, 1 - row / half, fit.pose.scale * Y.z() / half);
}

geometry::TriangleMesh fitted_head_in_cube(const face::MorphableModel& model, const FitResult& fit,
                                           const FitCamera& camera, const face::DetailParams& detail) {
  check_camera(camera);
  face::FaceCoefficients c;
  c.identity = fit.identity;
  c.expression = fit.expression;
  c.detail = detail;
  return mesh_in_cube(model.instance(c), fit, camera);
}

geometry::TriangleMesh mesh_in_cube(geometry::TriangleMesh mesh, const FitResult& fit, const FitCamera& camera) {
  check_camera(camera);
  for (auto& v : mesh.vertices) v = fitted_point_in_cube(v, fit, camera);
  mesh.normals.clear();  // recomputed by whoever needs them
  return mesh;
}

}  // namespace rafare::synth

#include "rafare/dataset/random_face.h"

#include "rafare/dataset/scene_random.h"
#include "rafare/render/pose.h"

namespace rafare::dataset {

nlohmann::json detail_meta(const face::DetailParams& d) {
  return {{"seed", d.seed},
          {"bumps", d.bumps},
          {"forehead_wrinkles", d.forehead_wrinkles},
          {"wrinkle_spacing", d.wrinkle_spacing},
          {"nasolabial", d.nasolabial},
          {"nasolabial_width", d.nasolabial_width},
          {"crows_feet", d.crows_feet},
          {"mentolabial", d.mentolabial},
          {"eyelid", d.eyelid},
          {"tear_trough", d.tear_trough},
          {"glabella", d.glabella}};
}

RandomFace random_face(const face::MorphableModel& model, Random& rng, const PoseRange& range, int resolution) {
  RandomFace f;
  nlohmann::json& meta = f.meta;
  // Shape and appearance.
  const face::FaceCoefficients coeffs = model.sample(rng);
  geometry::TriangleMesh mesh = model.instance(coeffs);
  const face::TextureParams tex = face::TextureParams::sample(rng);
  const cv::Mat texture = face::procedural_texture(tex, 512);
  mesh.colors = face::bake_vertex_colors(model.head(), texture, tex);

  // Pose about the head's bounding-box centre, then into the cube.
  const double yaw = rng.uniform(-range.max_yaw, range.max_yaw), pitch = rng.uniform(-range.max_pitch, range.max_pitch),
               roll = rng.uniform(-range.max_roll, range.max_roll);
  const Eigen::Matrix3d R = render::head_rotation(yaw, pitch, roll);
  Eigen::Vector3d lo, hi;
  geometry::bounds(mesh, &lo, &hi);
  const Eigen::Vector3d centre = 0.5 * (lo + hi);
  double radius = 0;
  for (const auto& v : mesh.vertices) radius = std::max(radius, (v - centre).norm());
  const Eigen::Vector2d offset(rng.uniform(-0.04, 0.04), rng.uniform(-0.04, 0.04));
  // Frame the face as the paper's crops (face 50-90% of the frame) while the
  // whole head stays inside the cube, away from the grid border.
  const double radius_mm = 10.0 * radius;
  const double mm_per_unit = std::max(rng.uniform(118.0, 135.0), radius_mm / (0.97 - offset.norm()));
  SamplePose pose;
  pose.rotation = R;
  pose.mm_per_unit = mm_per_unit;
  pose.head_center = Eigen::Vector3d(offset.x(), offset.y(), 0.0);
  place_head(&mesh, pose);
  meta["yaw"] = yaw;
  meta["pitch"] = pitch;
  meta["roll"] = roll;
  meta["rotation"] = {{R(0, 0), R(0, 1), R(0, 2)}, {R(1, 0), R(1, 1), R(1, 2)}, {R(2, 0), R(2, 1), R(2, 2)}};
  meta["mm_per_unit"] = mm_per_unit;
  meta["head_center"] = {offset.x(), offset.y(), 0.0};
  meta["model"]["identity"] = coeffs.identity;
  meta["model"]["identity_names"] = model.identity_names();
  meta["model"]["expression"] = coeffs.expression;
  meta["model"]["expression_names"] = model.expression_names();
  meta["model"]["detail"] = detail_meta(coeffs.detail);
  meta["texture"] = {{"seed", tex.seed}, {"skin_bgr", {tex.skin[0], tex.skin[1], tex.skin[2]}},
                     {"hair_bgr", {tex.hair[0], tex.hair[1], tex.hair[2]}}};

  // Images.
  render::RenderOptions ro;
  nlohmann::json light_meta;
  ro.lighting = random_lighting(rng, &light_meta);
  meta["lighting"] = light_meta;
  ro.background_image = random_background(rng, resolution);
  f.coefficients = coeffs;
  f.texture_params = tex;
  f.texture = texture;
  f.pose = pose;
  f.render_options = ro;
  f.mesh = std::move(mesh);
  return f;
}

}  // namespace rafare::dataset

#include "rafare/dataset/synthetic_clip.h"

#include <cmath>

#include "rafare/core/error.h"
#include "rafare/core/random.h"
#include "rafare/dataset/random_face.h"
#include "rafare/dataset/scene_random.h"
#include "rafare/face/face_texture.h"
#include "rafare/render/camera.h"
#include "rafare/render/pose.h"
#include "rafare/render/renderer.h"

namespace rafare::dataset {

std::vector<ClipFrame> make_clip(const face::MorphableModel& model, const ClipOptions& o) {
  if (o.frames < 1) throw Error("clip frames " + std::to_string(o.frames) + ": expected at least 1");
  if (o.head_pixels < 16) throw Error("clip head_pixels " + std::to_string(o.head_pixels) + ": expected at least 16");
  if (o.head_pixels + std::abs(o.drift) > o.width || o.head_pixels + std::abs(o.drift) / 4 > o.height)
    throw Error("clip of " + std::to_string(o.width) + "x" + std::to_string(o.height) + " frames: a crop of " +
                std::to_string(o.head_pixels) + " pixels drifting " + std::to_string(o.drift) +
                " pixels leaves the frame; expected a larger frame");
  if (o.noise < 0) throw Error("clip noise " + std::to_string(o.noise) + ": expected >= 0");
  Random rng(mix_seed(o.seed, 0xC11F));
  const RandomFace face = random_face(model, rng, PoseRange{0, 0, 0}, o.head_pixels);
  const int side = std::max(o.width, o.height);
  const cv::Mat background = random_background(rng, side)(cv::Rect(0, 0, o.width, o.height)).clone();
  const std::vector<Eigen::Vector3f> colors = face::bake_vertex_colors(model.head(), face.texture, face.texture_params);
  SamplePose placement = face.pose;
  if (o.mm_per_unit > 0) {
    // random_face's rule for the smallest scale that keeps the head in the cube.
    const geometry::TriangleMesh neutral = model.instance(face.coefficients);
    Eigen::Vector3d lo, hi;
    geometry::bounds(neutral, &lo, &hi);
    double radius = 0;
    for (const auto& v : neutral.vertices) radius = std::max(radius, (v - 0.5 * (lo + hi)).norm());
    placement.mm_per_unit = std::max(o.mm_per_unit, 10.0 * radius / 0.97);
    placement.head_center = Eigen::Vector3d::Zero();
  }
  int jaw = -1;
  for (int k = 0; k < model.num_expression(); ++k)
    if (model.expression_names()[k] == "jaw_open") jaw = k;
  if (jaw < 0) throw Error("the morphable model has no jaw_open expression");

  std::vector<ClipFrame> clip;
  for (int i = 0; i < o.frames; ++i) {
    const double s = o.still || o.frames == 1 ? 0.0 : double(i) / (o.frames - 1);
    ClipFrame f;
    f.yaw = o.yaw_from + (o.yaw_to - o.yaw_from) * s;
    f.jaw_open = o.still ? 0.5 * o.jaw_open : o.jaw_open * std::pow(std::sin(M_PI * s), 2);
    face::FaceCoefficients c = face.coefficients;
    c.expression[jaw] = f.jaw_open;
    geometry::TriangleMesh mesh = model.instance(c);
    mesh.colors = colors;
    SamplePose pose = placement;
    pose.rotation = render::head_rotation(f.yaw, 0, 0);
    pose.yaw = f.yaw, pose.pitch = 0, pose.roll = 0;
    place_head(&mesh, pose);
    // The true crop: integer pixels, centred at the start, drifting right and up.
    const int x0 = static_cast<int>(std::lround((o.width - o.head_pixels - o.drift) / 2.0 + o.drift * s));
    const int y0 = static_cast<int>(std::lround((o.height - o.head_pixels + o.drift / 4) / 2.0 - o.drift / 4 * s));
    const cv::Rect box(x0, y0, o.head_pixels, o.head_pixels);
    render::RenderOptions ro = face.render_options;
    ro.background_image = background(box).clone();
    const render::RenderOutputs out = render::render(mesh, render::OrthographicCamera(o.head_pixels, o.head_pixels), ro);
    f.image = background.clone();
    out.rgb.copyTo(f.image(box));
    if (o.noise > 0) {
      for (int r = 0; r < f.image.rows; ++r)
        for (int col = 0; col < f.image.cols; ++col)
          for (int ch = 0; ch < 3; ++ch) {
            uint8_t& v = f.image.at<cv::Vec3b>(r, col)[ch];
            v = cv::saturate_cast<uint8_t>(v + rng.normal(0, o.noise));
          }
    }
    f.cx = x0 + (o.head_pixels - 1) / 2.0;
    f.cy = y0 + (o.head_pixels - 1) / 2.0;
    f.size = o.head_pixels;
    f.mm_per_unit = pose.mm_per_unit;
    f.mesh = std::move(mesh);
    clip.push_back(std::move(f));
  }
  return clip;
}

}  // namespace rafare::dataset

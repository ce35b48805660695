#pragma once
// One random embedded face scene: a morphable-model head with a procedural
// texture baked into its vertex colours, posed and framed in the cube as the
// paper's crops (face 50-90% of the frame, the whole head inside the cube),
// with random lighting and background. The pair generator renders it as a
// training sample; `make-hosts` renders it as a synthesis host.
#include <nlohmann/json.hpp>

#include "rafare/core/random.h"
#include "rafare/dataset/sample_pose.h"
#include "rafare/face/face_texture.h"
#include "rafare/face/morphable_model.h"
#include "rafare/render/renderer.h"

namespace rafare::dataset {

struct PoseRange {
  double max_yaw = 90, max_pitch = 30, max_roll = 15;  // degrees, uniform in [-max, max]
};

struct RandomFace {
  geometry::TriangleMesh mesh;          // cube frame, vertex colours, face labels; vertices 0..467 are MediaPipe's
  face::FaceCoefficients coefficients;
  face::TextureParams texture_params;
  cv::Mat texture;                      // the procedural UV texture (CV_8UC3, 512 x 512)
  SamplePose pose;
  render::RenderOptions render_options; // lighting and a resolution x resolution background
  nlohmann::json meta;                  // datasets/README.md meta.json keys: pose, model, texture, lighting
};

// meta.json's model.detail: every field of d, by name.
nlohmann::json detail_meta(const face::DetailParams& d);

// Draws shape, texture, pose, lighting and background from rng, in that order.
RandomFace random_face(const face::MorphableModel& model, Random& rng, const PoseRange& range, int resolution);

}  // namespace rafare::dataset

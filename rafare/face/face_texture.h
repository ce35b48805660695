#pragma once
// Procedural UV textures of the embedded faces and their baking onto the head.
//
// A texture is an 8-bit BGR image in MediaPipe's texture space (column = u *
// size, row = v * size, v running DOWN the image): skin tone with low-frequency
// tint, cheek redness, blemishes and freckles, pores, brows, lips, the mouth
// interior and eyes (sclera, iris, pupil), all drawn inside the MediaPipe
// contours so labels and colours agree.
#include <opencv2/core.hpp>

#include "rafare/face/head_template.h"
#include "rafare/core/random.h"
#include "rafare/face/noise.h"

namespace rafare::face {

struct TextureParams {
  uint64_t seed = 0;
  cv::Vec3d skin{0.55, 0.65, 0.82};   // BGR in [0,1]
  cv::Vec3d hair{0.08, 0.10, 0.14};
  cv::Vec3d lips{0.35, 0.35, 0.70};
  cv::Vec3d iris{0.20, 0.35, 0.45};
  double tint = 0.06;        // amplitude of low-frequency skin variation
  double redness = 0.08;     // cheek and nose redness
  int blemishes = 10;
  int freckles = 0;
  double pores = 0.03;       // amplitude of pore noise
  double brow_density = 0.9;

  static TextureParams sample(Random& rng);
};

// The texture, size x size.
cv::Mat procedural_texture(const TextureParams& p, int size = 512);

// Per-vertex colours (RGB in [0,1], TriangleMesh::colors order) of the head:
// the texture looked up at each vertex's MediaPipe uv on the face patch,
// hair on the cap above the ears and skin below, blended by face_weight.
std::vector<Eigen::Vector3f> bake_vertex_colors(const HeadTemplate& head, const cv::Mat& texture,
                                                const TextureParams& p);

}  // namespace rafare::face

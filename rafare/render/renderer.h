#pragma once
// One render of a mesh: colour, depth, front/back normal maps, face parsing
// labels and the face mask, all [H, W] at the camera's size, pixel (row, col)
// sampling the pixel centre (no anti-aliasing, so labels and masks stay crisp
// and every map agrees with `coverage`).
#include <Eigen/Core>
#include <optional>
#include <opencv2/core.hpp>
#include <string>

#include "rafare/core/labels.h"
#include "rafare/geometry/triangle_mesh.h"
#include "rafare/render/camera.h"
#include "rafare/render/shading.h"

namespace rafare::render {

struct RenderOptions {
  // CV_8UC3 BGR texture looked up at the mesh's per-vertex uvs (required then);
  // takes precedence over vertex colours.
  std::optional<cv::Mat> texture;
  Lighting lighting;
  // Albedo (RGB [0,1]) when there is neither a texture nor vertex colours.
  Eigen::Vector3f default_albedo = Eigen::Vector3f::Constant(0.8f);
  // Background of `rgb`: the image (CV_8UC3 BGR, exactly the camera's size) if
  // given, else the colour (RGB [0,1]).
  Eigen::Vector3f background_rgb = Eigen::Vector3f::Zero();
  std::optional<cv::Mat> background_image;
  // Normals of the normal maps and the shading: interpolated vertex normals
  // (mesh.normals, or area-weighted ones when absent), or the faces' own.
  enum class Normals { kSmooth, kFlat };
  Normals normals = Normals::kSmooth;
};

struct RenderOutputs {
  cv::Mat rgb;           // CV_8UC3, BGR, lit colour; background where uncovered
  cv::Mat depth;         // CV_32F, nearest surface's camera depth (camera.h), NaN where empty
  cv::Mat depth_back;    // CV_32F, farthest surface's camera depth, NaN where empty
  // CV_8UC3 stored B,G,R = enc(n_z), enc(n_y), enc(n_x) so that cv::imwrite gives a
  // PNG with R = n_x, G = n_y, B = n_z; enc(v) = round((v + 1) * 127.5); 0 where
  // empty. n is the mesh's outward unit normal in the view frame (camera.h) of
  // the nearest (front) and farthest (back) surface at the pixel.
  cv::Mat normal_front;
  cv::Mat normal_back;
  cv::Mat labels;        // CV_8U, CelebAMask-HQ id of the nearest face (mesh.face_labels, 1 if absent), 0 bg
  cv::Mat mask;          // CV_8U, 255 where labels is a face label (is_face_label), else 0
  cv::Mat coverage;      // CV_8U, 255 where any triangle covers the pixel centre
};

// Throws rafare::Error on an invalid mesh or camera, a texture without uvs, or a
// background image of the wrong size or type.
RenderOutputs render(const geometry::TriangleMesh& mesh, const Camera& camera,
                     const RenderOptions& options = {});

// Writes into `dir` (created if missing), each file atomically:
// image.png (rgb), depth.npy (float32 [H, W], NaN where empty), normal_front.png,
// normal_back.png, parsing.png (labels), mask.png.
void write_render_outputs(const RenderOutputs& outputs, const std::string& dir);

// The face mask of a label map (CV_8U labels 0..18): CV_8U, 255 where the
// label is a face label (is_face_label), else 0; the `mask` render() gives.
cv::Mat face_mask(const cv::Mat& labels);

// The 8-bit normal code above: a view-frame normal -> the stored BGR pixel, and back.
cv::Vec3b encode_normal(const Eigen::Vector3d& n);
Eigen::Vector3d decode_normal(const cv::Vec3b& bgr);

// FACTS.md face mask: skin, nose, eye_g, l_eye, r_eye, l_brow, r_brow, mouth,
// u_lip, l_lip = {1, 2, 3, 4, 5, 6, 7, 10, 11, 12}.

}  // namespace rafare::render

#pragma once
// Depth alignment of the FaceScape benchmark (FACTS.md 2): no ICP, no
// landmarks. Both meshes are rendered to depth maps from the image's camera
// and the prediction is moved along the viewing direction by the single value
// that minimises the L1 depth difference over the pixels both cover.
#include <opencv2/core.hpp>

#include "rafare/geometry/triangle_mesh.h"
#include "rafare/render/camera.h"

namespace rafare::benchmark {

struct DepthOffset {
  double offset = 0;    // delta minimising sum |depth_gt - delta - depth_pred| (camera depth units)
  int common = 0;       // pixels both maps cover
  int gt_pixels = 0;    // pixels the ground truth covers
  double mean_gt = 0;   // mean ground-truth depth over the common pixels
};

// depth_gt, depth_pred: CV_32F of one size, NaN where empty (render::RenderOutputs::depth).
// The minimiser of an L1 sum over one offset is the median of the
// differences (the lower median for an even count, so the answer is one of
// them and exact). No common pixel gives offset 0 and common 0.
DepthOffset solve_depth_offset(const cv::Mat& depth_gt, const cv::Mat& depth_pred);

// How the prediction is aligned to the ground truth.
enum class Alignment {
  kNone,
  // Orthographic camera (FaceScape-wild, the embedded data): pred.z += offset,
  // where depth is the cube z (camera.h: larger is nearer).
  kDepthOffset,
  // Pinhole camera (FaceScape-lab): the prediction is scaled about the camera
  // centre by mean_gt / (mean_gt - offset) (depth is the distance along the
  // optical axis, so the prediction's mean depth is about mean_gt - offset):
  // the benchmark's way of turning the depth offset into a scale that keeps
  // the projection.
  kScaleAboutCamera,
};

// Renders both meshes with `camera` (depth only), solves the offset and
// returns the moved prediction. `camera` must be an OrthographicCamera for
// kDepthOffset and a PinholeCamera for kScaleAboutCamera (rafare::Error otherwise).
geometry::TriangleMesh align_prediction(const geometry::TriangleMesh& gt, const geometry::TriangleMesh& pred,
                                        const render::Camera& camera, Alignment alignment,
                                        DepthOffset* solved = nullptr);

}  // namespace rafare::benchmark

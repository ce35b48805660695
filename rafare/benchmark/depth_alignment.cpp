#include "rafare/benchmark/depth_alignment.h"

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "rafare/core/error.h"
#include "rafare/render/renderer.h"

namespace rafare::benchmark {

DepthOffset solve_depth_offset(const cv::Mat& depth_gt, const cv::Mat& depth_pred) {
  if (depth_gt.type() != CV_32F || depth_pred.type() != CV_32F || depth_gt.size() != depth_pred.size())
    throw Error("solve_depth_offset: expected two CV_32F depth maps of one size");
  DepthOffset out;
  std::vector<double> diff;
  double sum_gt = 0;
  for (int r = 0; r < depth_gt.rows; ++r)
    for (int c = 0; c < depth_gt.cols; ++c) {
      const float g = depth_gt.at<float>(r, c), p = depth_pred.at<float>(r, c);
      if (std::isnan(g)) continue;
      ++out.gt_pixels;
      if (std::isnan(p)) continue;
      diff.push_back(static_cast<double>(g) - p);
      sum_gt += g;
    }
  out.common = static_cast<int>(diff.size());
  if (diff.empty()) return out;
  const size_t mid = (diff.size() - 1) / 2;
  std::nth_element(diff.begin(), diff.begin() + static_cast<std::ptrdiff_t>(mid), diff.end());
  out.offset = diff[mid];
  out.mean_gt = sum_gt / static_cast<double>(diff.size());
  return out;
}

geometry::TriangleMesh align_prediction(const geometry::TriangleMesh& gt, const geometry::TriangleMesh& pred,
                                        const render::Camera& camera, Alignment alignment, DepthOffset* solved) {
  geometry::TriangleMesh out = pred;
  if (alignment == Alignment::kNone) {
    if (solved) *solved = DepthOffset{};
    return out;
  }
  const bool ortho = !camera.is_perspective();
  if (alignment == Alignment::kDepthOffset && !ortho)
    throw Error("align_prediction: the depth-offset alignment needs an orthographic camera");
  if (alignment == Alignment::kScaleAboutCamera && ortho)
    throw Error("align_prediction: the scale alignment needs a pinhole camera");
  const DepthOffset d = solve_depth_offset(render::render(gt, camera).depth, render::render(pred, camera).depth);
  if (solved) *solved = d;
  if (d.common == 0) return out;
  if (alignment == Alignment::kDepthOffset) {
    for (auto& v : out.vertices) v.z() += d.offset;
  } else {
    const auto& cam = std::get<render::PinholeCamera>(camera.variant());
    // Depth of the prediction is mean_gt - offset on average; scaling about the
    // camera centre by mean_gt / (mean_gt - offset) brings it to mean_gt.
    const double denom = d.mean_gt - d.offset;
    if (!(denom > 0)) throw Error("align_prediction: the prediction lies behind the camera");
    const double s = d.mean_gt / denom;
    const Eigen::Vector3d centre = cam.center();
    for (auto& v : out.vertices) v = centre + s * (v - centre);
  }
  return out;
}

}  // namespace rafare::benchmark

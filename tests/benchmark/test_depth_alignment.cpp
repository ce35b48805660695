#include "rafare/benchmark/depth_alignment.h"

#include <gtest/gtest.h>

#include <cmath>

#include "rafare/core/error.h"
#include "tests/geometry/shapes.h"

namespace rafare::benchmark {
namespace {

TEST(DepthAlignment, OffsetIsTheL1MinimiserOverCommonPixels) {
  cv::Mat gt(2, 3, CV_32F, cv::Scalar(NAN)), pred(2, 3, CV_32F, cv::Scalar(NAN));
  gt.at<float>(0, 0) = 1;   pred.at<float>(0, 0) = 0.5f;   // +0.5
  gt.at<float>(0, 1) = 2;   pred.at<float>(0, 1) = 1.0f;   // +1
  gt.at<float>(0, 2) = 3;   pred.at<float>(0, 2) = -7.0f;  // +10, an outlier the L1 ignores
  gt.at<float>(1, 0) = 4;                                  // gt only
  pred.at<float>(1, 1) = 9;                                // pred only
  const DepthOffset d = solve_depth_offset(gt, pred);
  EXPECT_EQ(d.common, 3);
  EXPECT_EQ(d.gt_pixels, 4);
  EXPECT_DOUBLE_EQ(d.offset, 1.0);
  EXPECT_DOUBLE_EQ(d.mean_gt, 2.0);
  // Any other offset has a larger L1 sum.
  auto l1 = [&](double z) { return std::abs(0.5 - z) + std::abs(1 - z) + std::abs(10 - z); };
  for (double z : {0.5, 0.9, 1.1, 5.0}) EXPECT_GT(l1(z), l1(d.offset));
  EXPECT_EQ(solve_depth_offset(cv::Mat(2, 2, CV_32F, cv::Scalar(NAN)), cv::Mat(2, 2, CV_32F, cv::Scalar(1))).common,
            0);
  EXPECT_THROW(solve_depth_offset(gt, cv::Mat(3, 3, CV_32F)), Error);
}

// Perspective: a prediction at the right place but scaled about the camera
// centre by 1.1 projects the same; the scale alignment undoes it.
TEST(DepthAlignment, ScaleAboutTheCameraCentre) {
  const auto gt = test_shapes::geodesic_sphere(24, 80.0, Eigen::Vector3d(5, -3, 600));
  render::PinholeCamera cam(256, 256, 300, 300, 128, 128);
  geometry::TriangleMesh pred = gt;
  for (auto& v : pred.vertices) v *= 1.1;  // camera centre at the origin
  DepthOffset d;
  const geometry::TriangleMesh aligned = align_prediction(gt, pred, cam, Alignment::kScaleAboutCamera, &d);
  EXPECT_NEAR(d.offset, -0.1 * 520, 6.0);  // the visible cap's depth differences
  double worst = 0;
  for (size_t i = 0; i < gt.vertices.size(); ++i) worst = std::max(worst, (aligned.vertices[i] - gt.vertices[i]).norm());
  EXPECT_LT(worst, 8.0);  // 1% of the depth
  EXPECT_THROW(align_prediction(gt, pred, cam, Alignment::kDepthOffset), Error);
  EXPECT_THROW(align_prediction(gt, pred, render::OrthographicCamera(64, 64), Alignment::kScaleAboutCamera), Error);
}

}  // namespace
}  // namespace rafare::benchmark

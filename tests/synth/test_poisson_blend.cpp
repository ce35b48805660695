#include "rafare/synth/poisson_blend.h"

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include "rafare/core/error.h"

namespace rafare::synth {
namespace {

cv::Mat gradient_image(int w, int h, int a, int b) {
  cv::Mat m(h, w, CV_8UC3);
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c)
      m.at<cv::Vec3b>(r, c) = cv::Vec3b(static_cast<uint8_t>(a + c / 4), static_cast<uint8_t>(b + r / 4), 90);
  return m;
}

// Outside the mask the host is untouched; inside, the face's structure
// (its gradients) is kept while its overall level meets the host's.
TEST(PoissonBlend, KeepsTheHostOutsideAndTheFaceGradientsInside) {
  const cv::Mat host = gradient_image(160, 120, 150, 150);  // bright enough that the feature is not clipped at 0
  cv::Mat face(120, 160, CV_8UC3, cv::Scalar(200, 180, 160));
  cv::circle(face, cv::Point(80, 60), 8, cv::Scalar(40, 40, 40), -1);  // a dark feature inside the face
  cv::Mat mask(120, 160, CV_8UC1, cv::Scalar(0));
  cv::ellipse(mask, cv::Point(80, 60), cv::Size(40, 30), 0, 0, 360, cv::Scalar(255), -1);
  const cv::Mat out = poisson_blend(host, face, mask);
  ASSERT_EQ(out.size(), host.size());
  cv::Mat diff;
  cv::absdiff(out, host, diff);
  cv::Mat outside;
  cv::cvtColor(diff, outside, cv::COLOR_BGR2GRAY);
  outside.setTo(0, mask);
  EXPECT_EQ(cv::countNonZero(outside), 0) << "host pixels changed outside the mask";
  // Inside: the dark feature is still clearly darker than its surroundings.
  const cv::Vec3b centre = out.at<cv::Vec3b>(60, 80), ring = out.at<cv::Vec3b>(60, 100);
  EXPECT_GT(static_cast<int>(ring[0]) - centre[0], 120);  // 160 in the face
  // ...and the flat bright face took the host's level near the edge (no hard seam).
  const cv::Vec3b edge_in = out.at<cv::Vec3b>(60, 118), edge_out = out.at<cv::Vec3b>(60, 122);
  EXPECT_LT(std::abs(static_cast<int>(edge_in[0]) - edge_out[0]), 20);
}

TEST(PoissonBlend, EmptyMaskAndBadInput) {
  const cv::Mat host = gradient_image(32, 32, 0, 0);
  const cv::Mat face(32, 32, CV_8UC3, cv::Scalar::all(255));
  EXPECT_EQ(cv::norm(poisson_blend(host, face, cv::Mat(32, 32, CV_8UC1, cv::Scalar(0))), host, cv::NORM_INF), 0);
  EXPECT_THROW(poisson_blend(host, face, cv::Mat(16, 16, CV_8UC1, cv::Scalar(0))), Error);
  EXPECT_THROW(poisson_blend(host, cv::Mat(32, 32, CV_8UC1), cv::Mat(32, 32, CV_8UC1)), Error);
}

}  // namespace
}  // namespace rafare::synth

#include "rafare/render/image_resize.h"

#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/core.hpp>
#include <string>

#include "rafare/core/error.h"
#include "rafare/core/labels.h"

using namespace rafare::render;

namespace {

// A linear ramp in the cube frame: value 100 + 80 x at column c, x = 2c / (S - 1) - 1.
cv::Mat ramp(int size) {
  cv::Mat m(size, size, CV_32F);
  for (int r = 0; r < size; ++r)
    for (int c = 0; c < size; ++c) m.at<float>(r, c) = 100.f + 80.f * (2.f * c / (size - 1) - 1.f);
  return m;
}

}  // namespace

// Border pixel centres map onto each other, so a ramp in x stays the same ramp
// at any size, in both directions (cv::resize would shift it by half a pixel).
TEST(ImageResize, KeepsTheCubeFramesBorderCentres) {
  for (auto [from, to] : {std::pair{64, 32}, std::pair{32, 64}, std::pair{512, 256}, std::pair{100, 37}}) {
    const cv::Mat out = resize_square(ramp(from), to, ResizeMode::kImage);
    ASSERT_EQ(out.rows, to);
    ASSERT_EQ(out.cols, to);
    ASSERT_EQ(out.type(), CV_32F);
    const cv::Mat want = ramp(to);
    const int edge = from > to ? 3 : 0;  // the prefilter's replicated border bends the ramp there
    // warpAffine quantises positions and weights to 1/32 pixel (OpenCV's INTER_BITS).
    const double tol = 160.0 / (from - 1) / 32;
    for (int r = 0; r < to; ++r)
      for (int c = edge; c < to - edge; ++c)
        ASSERT_NEAR(out.at<float>(r, c), want.at<float>(r, c), tol) << from << "->" << to << " at " << c;
  }
}

TEST(ImageResize, LabelsTakeTheNearestSourcePixelAndNoNewValues) {
  cv::Mat labels(9, 9, CV_8U);
  for (int r = 0; r < 9; ++r)
    for (int c = 0; c < 9; ++c) labels.at<uint8_t>(r, c) = static_cast<uint8_t>((r * 9 + c) % 19);
  const cv::Mat out = resize_square(labels, 5, ResizeMode::kLabels);  // f = 2: source 0, 2, 4, 6, 8
  for (int r = 0; r < 5; ++r)
    for (int c = 0; c < 5; ++c) ASSERT_EQ(out.at<uint8_t>(r, c), labels.at<uint8_t>(2 * r, 2 * c));
}

TEST(ImageResize, SmoothsWhenShrinking) {
  // A one-pixel checkerboard shrunk by 4 averages out instead of aliasing.
  cv::Mat check(257, 257, CV_8U);
  for (int r = 0; r < 257; ++r)
    for (int c = 0; c < 257; ++c) check.at<uint8_t>(r, c) = ((r + c) % 2) ? 200 : 0;
  const cv::Mat out = resize_square(check, 65, ResizeMode::kImage);
  double lo = 0, hi = 0;
  cv::minMaxLoc(out(cv::Rect(4, 4, 57, 57)), &lo, &hi);
  EXPECT_GT(lo, 80);
  EXPECT_LT(hi, 120);
}

TEST(ImageResize, SameSizeIsACopyAndBadInputIsAnError) {
  const cv::Mat m = ramp(16);
  const cv::Mat out = resize_square(m, 16, ResizeMode::kImage);
  EXPECT_EQ(cv::norm(m, out, cv::NORM_INF), 0.0);
  EXPECT_NE(out.data, m.data);
  EXPECT_THROW(resize_square(cv::Mat(4, 6, CV_8U), 3, ResizeMode::kImage), rafare::Error);
  EXPECT_THROW(resize_square(cv::Mat(), 3, ResizeMode::kImage), rafare::Error);
  EXPECT_THROW(resize_square(m, 1, ResizeMode::kImage), rafare::Error);
  EXPECT_EQ(center_square(cv::Mat(4, 6, CV_8U)).cols, 4);
}

// Mirroring moves pixel (r, c) to (r, W - 1 - c) and swaps left and right
// labels; twice is the identity.
TEST(ImageResize, FlipParsingMirrorsAndSwapsLeftAndRight) {
  cv::Mat m(3, 5, CV_8U, cv::Scalar(rafare::kSkin));
  m.at<uint8_t>(1, 0) = rafare::kLeftEye;
  m.at<uint8_t>(2, 1) = rafare::kRightBrow;
  m.at<uint8_t>(0, 4) = rafare::kNose;
  const cv::Mat f = flip_parsing(m);
  ASSERT_EQ(f.size(), m.size());
  ASSERT_EQ(f.type(), CV_8UC1);
  for (int r = 0; r < m.rows; ++r)
    for (int c = 0; c < m.cols; ++c)
      EXPECT_EQ(f.at<uint8_t>(r, c), rafare::flip_label(m.at<uint8_t>(r, m.cols - 1 - c)));
  EXPECT_EQ(f.at<uint8_t>(1, 4), rafare::kRightEye);
  EXPECT_EQ(f.at<uint8_t>(2, 3), rafare::kLeftBrow);
  EXPECT_EQ(f.at<uint8_t>(0, 0), rafare::kNose);
  EXPECT_EQ(cv::norm(flip_parsing(f), m, cv::NORM_INF), 0.0);
  EXPECT_THROW(flip_parsing(cv::Mat()), rafare::Error);
  EXPECT_THROW(flip_parsing(cv::Mat(3, 3, CV_8UC3)), rafare::Error);
}

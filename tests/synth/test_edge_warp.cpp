#include "rafare/synth/edge_warp.h"

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include "rafare/core/error.h"

namespace rafare::synth {
namespace {

cv::Mat ellipse_mask(int size, cv::Point c, cv::Size axes) {
  cv::Mat m = cv::Mat::zeros(size, size, CV_8U);
  cv::ellipse(m, c, axes, 0, 0, 360, cv::Scalar(255), cv::FILLED);
  return m;
}

double iou(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat i, u;
  cv::bitwise_and(a, b, i);
  cv::bitwise_or(a, b, u);
  return static_cast<double>(cv::countNonZero(i)) / cv::countNonZero(u);
}

cv::Mat binary(const cv::Mat& m) { return m > 0; }

// The host's face edge lands on the target's: the warped host mask is the
// target, and the image beyond the warp's reach is untouched.
TEST(EdgeWarp, MovesTheHostFaceEdgeOntoTheTarget) {
  const int n = 256;
  const cv::Mat host = ellipse_mask(n, {128, 124}, {70, 90});
  const cv::Mat target = ellipse_mask(n, {122, 130}, {52, 70});  // inside the host, off-centre
  EXPECT_LT(iou(host, target), 0.6);
  const EdgeWarp w = face_edge_warp(host, target);
  EXPECT_GT(iou(binary(w.warp_labels(host)), target), 0.97);
  // Beyond reach * edge radius nothing moves.
  cv::Mat image(n, n, CV_8UC3);
  cv::randu(image, 0, 255);
  const cv::Mat warped = w.warp_image(image);
  const cv::Mat far = ellipse_mask(n, {122, 130}, {160, 160}) == 0;  // > 1.6 * 90 from the centre
  cv::Mat diff;
  cv::absdiff(warped, image, diff);
  cv::Mat diff1;
  cv::cvtColor(diff, diff1, cv::COLOR_BGR2GRAY);
  EXPECT_EQ(cv::countNonZero(diff1 & far), 0);
  EXPECT_GT(cv::countNonZero(diff1), 1000);
}

// A target equal to the host face, or an empty one, leaves the image as it is.
TEST(EdgeWarp, IsTheIdentityWhenThereIsNothingToMove) {
  const int n = 128;
  const cv::Mat host = ellipse_mask(n, {64, 60}, {30, 40});
  cv::Mat image(n, n, CV_8UC3);
  cv::randu(image, 0, 255);
  for (const cv::Mat& target : {host, cv::Mat(cv::Mat::zeros(n, n, CV_8U))}) {
    const EdgeWarp w = face_edge_warp(host, target);
    cv::Mat diff;
    cv::absdiff(w.warp_image(image), image, diff);
    EXPECT_LE(cv::norm(diff, cv::NORM_INF), 1.0);
    EXPECT_EQ(iou(binary(w.warp_labels(host)), host), 1.0);
  }
}

TEST(EdgeWarp, RejectsMismatchedMasksAndReach) {
  const cv::Mat a = cv::Mat::zeros(32, 32, CV_8U), b = cv::Mat::zeros(16, 16, CV_8U);
  EXPECT_THROW(face_edge_warp(a, b), Error);
  EXPECT_THROW(face_edge_warp(a, cv::Mat(cv::Mat::zeros(32, 32, CV_32F))), Error);
  EXPECT_THROW(face_edge_warp(a, a, EdgeWarpOptions{1.0}), Error);
  EXPECT_THROW(face_edge_warp(a, a, EdgeWarpOptions{1.6, 0.5}), Error);
}

// Stray face pixels of a bad parsing far from the target move nothing.
TEST(EdgeWarp, IgnoresHostFacePartsAwayFromTheTarget) {
  const int n = 256;
  const cv::Mat target = ellipse_mask(n, {128, 128}, {50, 60});
  cv::Mat host = ellipse_mask(n, {128, 128}, {50, 60});
  cv::circle(host, {30, 30}, 12, cv::Scalar(255), cv::FILLED);  // a stray blob
  const EdgeWarp w = face_edge_warp(host, target);
  cv::Mat image(n, n, CV_8UC3);
  cv::randu(image, 0, 255);
  cv::Mat diff;
  cv::absdiff(w.warp_image(image), image, diff);
  EXPECT_LE(cv::norm(diff, cv::NORM_INF), 1.0);
}

}  // namespace
}  // namespace rafare::synth

// rafare/video/video_file: the lossless writer gives back the frames it was
// given, bit for bit, and refuses a container it cannot fill; the default
// writer's frames come back of the same count, size and rate.
#include <gtest/gtest.h>

#include <vector>

#include <opencv2/core.hpp>

#include "rafare/video/video_file.h"
#include "tests/expect_error.h"
#include "tests/temp_dir.h"

namespace {

namespace rv = rafare::video;
using rafare::testing::error_of;
using rafare::testing::expect_mentions;
using rafare::testing::TempDir;

// Uniform noise: the hardest content for a codec, and what a lossy one changes most.
std::vector<cv::Mat> noise_frames(int n, cv::Size size) {
  cv::RNG rng(7);
  std::vector<cv::Mat> frames;
  for (int i = 0; i < n; ++i) {
    cv::Mat m(size, CV_8UC3);
    rng.fill(m, cv::RNG::UNIFORM, 0, 256);
    frames.push_back(m);
  }
  return frames;
}

TEST(VideoWriter, LosslessFramesComeBackBitForBit) {
  TempDir dir("rafare_video_file");
  const auto frames = noise_frames(6, {96, 80});
  for (const char* name : {"a.mkv", "a.avi"}) {
    rv::VideoWriter w(dir.path(name), frames[0].size(), 12, /*lossless=*/true);
    EXPECT_EQ(w.codec(), "FFV1");
    for (const auto& f : frames) w.write(f);
    w.close();
    rv::VideoReader r(dir.path(name));
    EXPECT_EQ(r.size(), frames[0].size()) << name;
    EXPECT_NEAR(r.fps(), 12, 1e-6) << name;
    cv::Mat f;
    int n = 0;
    while (r.read(&f)) {
      ASSERT_LT(n, 6) << name;
      EXPECT_EQ(cv::norm(f, frames[n], cv::NORM_INF), 0) << name << " frame " << n;
      ++n;
    }
    EXPECT_EQ(n, 6) << name;
  }
}

TEST(VideoWriter, TheDefaultCodecKeepsCountSizeAndRateButNotThePixels) {
  TempDir dir("rafare_video_file");
  const auto frames = noise_frames(6, {96, 80});
  rv::VideoWriter w(dir.path("a.mp4"), frames[0].size(), 25);
  for (const auto& f : frames) w.write(f);
  w.close();
  rv::VideoReader r(dir.path("a.mp4"));
  EXPECT_EQ(r.size(), frames[0].size());
  EXPECT_NEAR(r.fps(), 25, 1e-6);
  cv::Mat f;
  int n = 0;
  double worst = 0;
  while (r.read(&f)) worst = std::max(worst, cv::norm(f, frames[n++], cv::NORM_INF));
  EXPECT_EQ(n, 6);
  // Why the lossless writer exists: a lossy codec does not give noise back.
  EXPECT_GT(worst, 0);
}

TEST(VideoWriter, LosslessRefusesOtherContainersAndWrongFrames) {
  TempDir dir("rafare_video_file");
  expect_mentions(error_of([&] { rv::VideoWriter(dir.path("a.mp4"), {32, 32}, 25, true); }),
                  {"a.mp4", ".mkv or .avi", "'.mp4'"});
  rv::VideoWriter w(dir.path("a.mkv"), {32, 32}, 25, true);
  expect_mentions(error_of([&] { w.write(cv::Mat(16, 32, CV_8UC3)); }), {"a.mkv", "another size or type"});
}

}  // namespace

// rafare/video: BlazeFace as run here (anchors, decoding, NMS), and the
// training framing it and the face mask give, measured on random embedded
// faces of a seed the calibration never saw.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "rafare/core/random.h"
#include "rafare/dataset/random_face.h"
#include "rafare/render/camera.h"
#include "rafare/render/renderer.h"
#include "rafare/video/face_detector.h"
#include "rafare/video/face_framing.h"
#include "rafare/video/face_tracker.h"
#include "tests/expect_error.h"

namespace {

namespace rv = rafare::video;

TEST(FaceDetector, LoadsBothModelsWithMediaPipesAnchors) {
  rv::FaceDetector front;
  EXPECT_EQ(front.input_size(), 128);
  EXPECT_EQ(front.num_anchors(), 896);
  rv::FaceDetectorOptions o;
  o.model = std::string(RAFARE_SOURCE_DIR) + "/third_party/blazeface/face_detection_back_256x256_barracuda.onnx";
  rv::FaceDetector back(o);
  EXPECT_EQ(back.input_size(), 256);
  EXPECT_EQ(back.num_anchors(), 896);
}

TEST(FaceDetector, MissingOrWrongModelIsAClearError) {
  rv::FaceDetectorOptions o;
  o.model = "/nonexistent/blazeface.onnx";
  rafare::testing::expect_mentions(rafare::testing::error_of([&] { rv::FaceDetector d(o); }),
                                   {"/nonexistent/blazeface.onnx", "tools/setup.sh", "--detector"});
}

// scikit-image's astronaut (a real photograph) has a face; a blank image none.
TEST(FaceDetector, FindsTheAstronautsFaceAndNothingInABlankImage) {
  const cv::Mat astronaut = cv::imread("/usr/lib/python3/dist-packages/skimage/data/astronaut.png", cv::IMREAD_COLOR);
  ASSERT_FALSE(astronaut.empty()) << "python3-skimage's astronaut.png";
  rv::FaceDetector d;
  const std::vector<rv::FaceDetection> found = d.detect(astronaut);
  ASSERT_EQ(found.size(), 1u);
  // Her face: about x 170..250, y 70..170 of the 512 x 512 photograph.
  const cv::Point2d c = 0.5 * (found[0].box.tl() + found[0].box.br());
  EXPECT_NEAR(c.x, 210, 25);
  EXPECT_NEAR(c.y, 120, 30);
  EXPECT_GT(found[0].keypoints[1].x, found[0].keypoints[0].x);  // her left eye on the image's right
  EXPECT_TRUE(d.detect(cv::Mat(256, 256, CV_8UC3, cv::Scalar::all(128))).empty());
}

TEST(WeightedNms, MergesOverlapsWeightedByScoreAndKeepsSeparateFaces) {
  rv::FaceDetection a, b, c;
  a.box = {0, 0, 10, 10}, a.score = 0.9f;
  b.box = {2, 0, 10, 10}, b.score = 0.3f;  // IoU 8/12 with a
  c.box = {50, 50, 10, 10}, c.score = 0.6f;
  const auto out = rv::weighted_nms({b, c, a}, 0.3f);
  ASSERT_EQ(out.size(), 2u);
  EXPECT_FLOAT_EQ(out[0].score, 0.9f);
  EXPECT_NEAR(out[0].box.x, (0.9 * 0 + 0.3 * 2) / 1.2, 1e-6);
  EXPECT_NEAR(out[0].box.width, 10, 1e-6);
  EXPECT_FLOAT_EQ(out[1].score, 0.6f);
}

TEST(ExtractCrop, RepeatsTheBorderOutsideTheFrameAndKeepsPixelCentres) {
  cv::Mat frame(20, 30, CV_8UC3);
  for (int r = 0; r < 20; ++r)
    for (int c = 0; c < 30; ++c) frame.at<cv::Vec3b>(r, c) = cv::Vec3b(c, r, 7);
  const rv::CropBox inside{14.5, 9.5, 10};  // columns 10..19, rows 5..14
  const cv::Mat same = rv::extract_crop(frame, inside, 10);
  EXPECT_EQ(same.at<cv::Vec3b>(0, 0), cv::Vec3b(10, 5, 7));
  EXPECT_EQ(same.at<cv::Vec3b>(9, 9), cv::Vec3b(19, 14, 7));
  const cv::Mat out = rv::extract_crop(frame, rv::CropBox{1.5, 1.5, 8}, 8);  // columns -2..5
  EXPECT_EQ(out.at<cv::Vec3b>(0, 0), cv::Vec3b(0, 0, 7));
  EXPECT_EQ(out.at<cv::Vec3b>(7, 7), cv::Vec3b(5, 5, 7));
  const cv::Point2d p = rv::crop_to_frame(inside, 10, {9, 0});
  EXPECT_DOUBLE_EQ(p.x, 19);
  EXPECT_DOUBLE_EQ(p.y, 5);
}

// A still measurement stays put; a step is followed, faster with more beta.
TEST(CropSmoother, HoldsStillBoxesAndFollowsAStep) {
  rv::CropSmoother s;
  for (int i = 0; i < 10; ++i) s.filter({50, 50, 100}, i / 25.0);
  rv::CropBox b = s.filter({50, 50, 100}, 10 / 25.0);
  EXPECT_DOUBLE_EQ(b.cx, 50);
  double x = 50;
  for (int i = 11; i < 60; ++i) {
    b = s.filter({60, 50, 100}, i / 25.0);
    EXPECT_GE(b.cx, x - 1e-12);  // monotone toward the step
    x = b.cx;
  }
  EXPECT_NEAR(b.cx, 60, 0.1);
}

// The framing on 120 random embedded faces of seed 11 (the calibration used
// the embedded dataset of seed 0), rendered as training images at 256 px.
// Truth: the crop centred on the head (meta.json head_center) whose side
// frames it at the calibration's mean 127.98 mm per cube unit.
TEST(FaceFraming, DetectionAndMaskGiveTheTrainingFramingOnUnseenFaces) {
  const rafare::face::MorphableModel model(1);
  rafare::Random rng(11);
  rv::FaceDetector detector;
  const int n = 256;
  double det_c = 0, det_s = 0, mask_c = 0, mask_s = 0;
  int count = 0, missed = 0;
  for (int i = 0; i < 120; ++i) {
    const rafare::dataset::RandomFace f = rafare::dataset::random_face(model, rng, {35, 10, 10}, n);
    const rafare::render::RenderOutputs out =
        rafare::render::render(f.mesh, rafare::render::OrthographicCamera(n, n), f.render_options);
    const double tx = (f.pose.head_center.x() + 1) / 2 * (n - 1), ty = (1 - f.pose.head_center.y()) / 2 * (n - 1);
    const double side = n * 127.98 / f.pose.mm_per_unit;
    const std::optional<rv::CropBox> d = rv::FaceTracker::detect_crop(detector, out.rgb);
    if (!d) {
      ++missed;
      continue;
    }
    const rv::CropBox whole{(n - 1) / 2.0, (n - 1) / 2.0, double(n)};
    const std::optional<rv::CropBox> m = rv::crop_from_mask(out.mask, whole);
    ASSERT_TRUE(m);
    det_c += (std::pow(d->cx - tx, 2) + std::pow(d->cy - ty, 2)) / (side * side);
    det_s += std::pow(std::log(d->size / side), 2);
    mask_c += (std::pow(m->cx - tx, 2) + std::pow(m->cy - ty, 2)) / (side * side);
    mask_s += std::pow(std::log(m->size / side), 2);
    ++count;
  }
  const double dc = std::sqrt(det_c / count), ds = std::sqrt(det_s / count), mc = std::sqrt(mask_c / count),
               ms = std::sqrt(mask_s / count);
  std::printf("%d faces (%d missed): detection centre %.3f, side %.3f; mask centre %.3f, side %.3f (rms, of the side)\n",
              count, missed, dc, ds, mc, ms);
  EXPECT_EQ(missed, 0);
  // rafare/video/face_framing.h states these (measured 0.031, 0.062, 0.025, 0.059).
  EXPECT_LT(dc, 0.035);
  EXPECT_LT(ds, 0.065);
  EXPECT_LT(mc, 0.03);
  EXPECT_LT(ms, 0.065);
}

}  // namespace

namespace {

// The tracker's mask path: after a detection, frames the detector cannot
// read (blank) are placed by the parsing's face mask, which here moves 6 px
// right per frame; when the mask is gone the track is lost and, with no face
// in the frame, the frame is skipped.
TEST(FaceTracker, FollowsTheFaceMaskWhereTheDetectorMissesAndLosesItWithoutOne) {
  const rafare::face::MorphableModel model(1);
  rafare::Random rng(3);
  const int n = 256;
  const rafare::dataset::RandomFace f = rafare::dataset::random_face(model, rng, {10, 5, 5}, n);
  const rafare::render::RenderOutputs out =
      rafare::render::render(f.mesh, rafare::render::OrthographicCamera(n, n), f.render_options);
  rv::FaceDetector detector;
  int frame = 0;
  rv::FaceTrackerOptions o;
  o.input_size = 128;
  o.smooth = false;
  rv::CropBox current;  // the crop the tracker parses next (the last one it returned)
  // The parsing of that crop: the rendered labels moved 6 px right per frame; none from frame 4 on.
  const rv::ParseFn parse = [&](const cv::Mat&) -> cv::Mat {
    if (frame >= 4) return cv::Mat(o.input_size, o.input_size, CV_8UC1, cv::Scalar::all(0));
    const cv::Mat shift = (cv::Mat_<double>(2, 3) << 1, 0, 6.0 * frame, 0, 1, 0);
    cv::Mat labels;
    cv::warpAffine(out.labels, labels, shift, out.labels.size(), cv::INTER_NEAREST, cv::BORDER_CONSTANT, 0);
    return rv::extract_crop(labels, current, o.input_size, rafare::render::ResizeMode::kLabels);
  };
  rv::FaceTracker tracker(&detector, o, parse);
  // Frame 0: the face; the detector places the crop (and the parse above reads it there).
  const std::optional<rv::CropBox> first = rv::FaceTracker::detect_crop(detector, out.rgb);
  ASSERT_TRUE(first);
  current = *first;
  rv::TrackedFrame t = tracker.track(out.rgb, 0.0);
  ASSERT_TRUE(t.found);
  EXPECT_EQ(t.source, "detector");
  const double x0 = t.crop.cx;
  const cv::Mat blank(n, n, CV_8UC3, cv::Scalar::all(128));
  for (frame = 1; frame < 4; ++frame) {
    current = t.crop;
    t = tracker.track(blank, frame / 25.0);
    ASSERT_TRUE(t.found) << "frame " << frame;
    EXPECT_EQ(t.source, "mask") << "frame " << frame;
    EXPECT_NEAR(t.crop.cx - x0, 6.0 * frame, 1.5) << "frame " << frame;
    EXPECT_NEAR(t.crop.size, first->size, 0.03 * first->size) << "frame " << frame;
  }
  current = t.crop;
  t = tracker.track(blank, 4 / 25.0);
  EXPECT_FALSE(t.found);
  EXPECT_EQ(t.reason, "no face found");
}

}  // namespace

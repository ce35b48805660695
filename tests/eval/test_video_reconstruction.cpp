// rafare/eval/video_reconstruction.h (`rafare reconstruct --video`) on
// synthetic clips (rafare/dataset/synthetic_clip.h) with a model and a
// parsing network trained here: every frame gets a mesh about as good as
// the same decoded frames reconstructed one by one with their true crops,
// smoothing lowers the frame-to-frame motion of a still head, video.mp4 has
// the input's frames and rate, and bad input is a clean refusal.
#include <gtest/gtest.h>

#include <torch/types.h>

#include <cmath>
#include <cstdlib>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include "rafare/core/config.h"
#include "rafare/core/rafare_schema.h"
#include "rafare/dataset/generator.h"
#include "rafare/dataset/synthetic_clip.h"
#include "rafare/engine/checkpoint.h"
#include "rafare/engine/model_bundle.h"
#include "rafare/engine/rafare_trainer.h"
#include "rafare/engine/synth_nets.h"
#include "rafare/eval/grid_evaluator.h"
#include "rafare/eval/reconstructor.h"
#include "rafare/eval/video_reconstruction.h"
#include "rafare/geometry/mesh_io.h"
#include "rafare/render/image_resize.h"
#include "rafare/video/face_framing.h"
#include "rafare/video/face_tracker.h"
#include "rafare/video/video_file.h"
#include "tests/expect_error.h"
#include "tests/subprocess.h"
#include "tests/eval/test_bundles.h"
#include "tests/temp_dir.h"

namespace {

namespace fs = std::filesystem;
namespace re = rafare::eval;
namespace rv = rafare::video;
using rafare::testing::error_of;
using rafare::testing::expect_mentions;
using rafare::testing::run_command;
using rafare::testing::TempDir;

// f_base trained as the demo trains it (tests/eval/test_bundles.h) and a
// parsing network (300 iterations), on one small dataset; RAFARE_TEST_VIDEO_CACHE=DIR
// keeps them in DIR and reuses them (for work on these tests).
struct Trained {
  TempDir dir{"rafare_video"};
  std::string bundle, parser;
  Trained() {
    std::string cache;
    if (const char* c = std::getenv("RAFARE_TEST_VIDEO_CACHE")) {
      cache = c;
      bundle = cache + "/bundle", parser = cache + "/parser";
      if (fs::exists(bundle) && fs::exists(parser)) return;
    }
    const std::string made = rafare::testing::trained_base_bundle(dir, 45);
    const std::string parser_dir = dir.path("parser");
    int status = 0;
    const std::string out = run_command(std::string(RAFARE_BINARY_DIR) + "/bin/rafare train-synth --task parsing --data " +
                                            dir.path("data") + " --work-dir " + parser_dir +
                                            " --iters 300 --batch 4 --resolution 128",
                                        &status);
    if (status != 0) throw std::runtime_error("train-synth failed: " + out);
    if (cache.empty()) {
      bundle = made, parser = parser_dir;
    } else {
      fs::create_directories(cache);
      fs::copy(made, bundle, fs::copy_options::recursive);
      fs::copy(parser_dir, parser, fs::copy_options::recursive);
    }
  }
};

// The clip written as a video file (as a user's would be).
std::string write_clip(const std::vector<rafare::dataset::ClipFrame>& clip, const std::string& path,
                       bool lossless = false) {
  rv::VideoWriter w(path, clip[0].image.size(), 25, lossless);
  for (const auto& f : clip) w.write(f.image);
  w.close();
  return path;
}

// A crop-cube-frame mesh in frame pixels (docs/video.md).
rafare::geometry::TriangleMesh to_frame(rafare::geometry::TriangleMesh m, double cx, double cy, double size) {
  const double h = (size - 1) / 2;
  for (auto& v : m.vertices) v = Eigen::Vector3d(cx + v.x() * h, cy - v.y() * h, v.z() * h);
  return m;
}

std::vector<std::map<std::string, std::string>> read_csv(const std::string& path) {
  std::ifstream f(path);
  std::string line;
  std::getline(f, line);
  std::vector<std::string> head;
  std::stringstream hs(line);
  for (std::string c; std::getline(hs, c, ',');) head.push_back(c);
  std::vector<std::map<std::string, std::string>> rows;
  while (std::getline(f, line)) {
    std::stringstream ls(line);
    std::map<std::string, std::string> row;
    std::string cell;
    for (size_t k = 0; k < head.size(); ++k) {
      std::getline(ls, cell, ',');
      row[head[k]] = cell;
    }
    rows.push_back(row);
  }
  return rows;
}

// The head turns from -30 to 30 degrees and opens its mouth while it moves
// 16 px across the frame: every frame has a mesh, within 10% of the same
// decoded frames reconstructed one by one as single images (`reconstruct
// --image --detect`: the face found and framed in each frame alone; Chamfer
// to each frame's ground truth, mm). Beside it, the same frames cropped where
// the head truly is: what the detector's framing costs this small model
// (docs/video.md prints 1.34x).
void turning_head(const Trained& t) {
  TempDir dir("rafare_video_clip");
  const rafare::face::MorphableModel model(1);
  rafare::dataset::ClipOptions co;
  co.seed = 5;
  co.frames = 24;
  const auto clip = rafare::dataset::make_clip(model, co);
  const std::string video = write_clip(clip, dir.path("clip.mp4"));

  re::Reconstructor rec(t.bundle);
  const rafare::SynthNet parser = rafare::SynthNet::load(t.parser);
  const rv::ParseFn parse = [&](const cv::Mat& m) { return parser.parse(m); };
  rv::FaceDetector detector;
  re::VideoReconstructOptions o;
  o.reconstruct.resolution = 128;
  const re::VideoReconstructSummary s = re::reconstruct_video(rec, detector, parse, video, dir.path("out"), o);
  EXPECT_EQ(s.frames_considered, 24);
  EXPECT_EQ(s.reconstructed, 24);
  const auto rows = read_csv(dir.path("out/poses.csv"));
  ASSERT_EQ(rows.size(), 24u);

  // The same decoded frames, one by one, cropped where the head truly is.
  rv::VideoReader reader(video);
  double cd_video = 0, cd_single = 0, cd_true = 0;
  cv::Mat frame;
  for (int i = 0; i < 24; ++i) {
    ASSERT_TRUE(reader.read(&frame));
    const auto& f = clip[i];
    const auto& row = rows[i];
    ASSERT_EQ(row.at("status"), "ok") << "frame " << i << ": " << row.at("reason");
    char name[32];
    std::snprintf(name, sizeof name, "%05d.obj", i);
    const auto mesh = rafare::geometry::read_mesh(dir.path("out/frames/") + name);
    ASSERT_GT(mesh.num_faces(), 100u) << "frame " << i;
    const double mm_per_px = f.mm_per_unit * 2 / (f.size - 1);
    const auto gt = to_frame(f.mesh, f.cx, f.cy, f.size);
    cd_video += re::chamfer_distance(
                    to_frame(mesh, std::stod(row.at("crop_cx")), std::stod(row.at("crop_cy")), std::stod(row.at("crop_size"))), gt) *
                mm_per_px;
    re::ReconstructOptions ro;
    ro.resolution = 128;
    auto reconstruct_at = [&](const rv::CropBox& box) {
      const cv::Mat image = rv::extract_crop(frame, box, rec.input_resolution());
      const re::Reconstruction r = rec.reconstruct(image, parser.parse(image), ro);
      return re::chamfer_distance(to_frame(r.mesh, box.cx, box.cy, box.size), gt) * mm_per_px;
    };
    const std::optional<rv::CropBox> found = rv::FaceTracker::detect_crop(detector, frame);
    ASSERT_TRUE(found) << "frame " << i;
    const double one = reconstruct_at(*found), at_truth = reconstruct_at(rv::CropBox{f.cx, f.cy, f.size});
    cd_single += one;
    cd_true += at_truth;
    if (std::getenv("RAFARE_TEST_VERBOSE"))
      std::printf("frame %d %s: crop (%s, %s, %s) alone (%.1f, %.1f, %.1f) truth (%.1f, %.1f, %.1f); alone %.2f mm, "
                  "true crop %.2f mm\n",
                  i, row.at("source").c_str(), row.at("crop_cx").c_str(), row.at("crop_cy").c_str(),
                  row.at("crop_size").c_str(), found->cx, found->cy, found->size, f.cx, f.cy, f.size, one, at_truth);
  }
  cd_video /= 24, cd_single /= 24, cd_true /= 24;
  std::printf("24 frames: Chamfer %.3f mm tracked, %.3f mm as single images (%.3fx), %.3f mm with the true crops "
              "(%.3fx); %.2f frames/s\n",
              cd_video, cd_single, cd_video / cd_single, cd_true, cd_video / cd_true, s.frames_per_second);
  // docs/video.md prints 1.06x (the target is 1.10x) and 1.34x; the
  // figures were identical in every run here, the margin is for other CPUs.
  EXPECT_LE(cd_video, 1.08 * cd_single);
  EXPECT_LE(cd_video, 1.36 * cd_true);

  // video.mp4: input | reconstruction, the input's frames and rate.
  rv::VideoReader out(dir.path("out/video.mp4"));
  EXPECT_EQ(out.frame_count(), 24);
  EXPECT_NEAR(out.fps(), 25, 1e-6);
  EXPECT_EQ(out.size(), cv::Size(2 * co.width, co.height));
}

// A still head with sensor noise: smoothing (the crop's One Euro filter and
// the SDF's moving average) lowers the motion between consecutive meshes
// (docs/video.md: 2.06 -> 0.55 mm per frame, 0.27x). The clip is lossless
// (FFV1): as H.264 its bytes, and so this figure, varied from run to run.
void still_head(const Trained& t) {
  TempDir dir("rafare_video_still");
  const rafare::face::MorphableModel model(1);
  rafare::dataset::ClipOptions co;
  co.seed = 6;
  co.frames = 12;
  co.still = true;
  co.yaw_from = 15;
  co.noise = 6;
  const auto clip = rafare::dataset::make_clip(model, co);
  const std::string video = write_clip(clip, dir.path("still.mkv"), /*lossless=*/true);
  re::Reconstructor rec(t.bundle);
  const rafare::SynthNet parser = rafare::SynthNet::load(t.parser);
  const rv::ParseFn parse = [&](const cv::Mat& m) { return parser.parse(m); };
  rv::FaceDetector detector;
  double motion[2] = {0, 0};
  for (int smooth = 0; smooth < 2; ++smooth) {
    re::VideoReconstructOptions o;
    o.reconstruct.resolution = 128;
    o.tracker.smooth = smooth;
    o.temporal_smoothing = smooth ? 0.6 : 0.0;
    o.write_video = false;
    const std::string out = dir.path(smooth ? "on" : "off");
    re::reconstruct_video(rec, detector, parse, video, out, o);
    const auto rows = read_csv(out + "/poses.csv");
    ASSERT_EQ(rows.size(), 12u);
    rafare::geometry::TriangleMesh previous;
    for (int i = 0; i < 12; ++i) {
      char name[32];
      std::snprintf(name, sizeof name, "/frames/%05d.obj", i);
      const auto& r = rows[i];
      const auto m = to_frame(rafare::geometry::read_mesh(out + name), std::stod(r.at("crop_cx")),
                              std::stod(r.at("crop_cy")), std::stod(r.at("crop_size")));
      if (i > 0) motion[smooth] += re::chamfer_distance(previous, m) * clip[i].mm_per_unit * 2 / (co.head_pixels - 1) / 11;
      previous = m;
    }
  }
  std::printf("still head: mean motion between frames %.3f mm per frame alone, %.3f mm smoothed\n", motion[0], motion[1]);
  EXPECT_LT(motion[1], 0.29 * motion[0]);
}

// One test, so that ctest's process trains the model once.
TEST(VideoReconstruction, TracksATurningHeadAndSteadiesAStillOne) {
  const Trained t;
  turning_head(t);
  still_head(t);
}

TEST(VideoReconstruction, BadInputIsACleanRefusal) {
  TempDir dir("rafare_video_bad");
  re::Reconstructor rec(rafare::testing::untrained_tiny_bundle(dir));
  rv::FaceDetector detector;
  const rv::ParseFn parse = [](const cv::Mat& m) { return cv::Mat(m.size(), CV_8UC1, cv::Scalar::all(0)); };
  re::VideoReconstructOptions o;
  o.reconstruct.resolution = 64;
  // Not a video.
  std::ofstream(dir.path("not_a_video.mp4")) << "hello";
  expect_mentions(error_of([&] { re::reconstruct_video(rec, detector, parse, dir.path("not_a_video.mp4"), dir.path("a"), o); }),
                  {"not_a_video.mp4", "cannot be opened"});
  expect_mentions(error_of([&] { re::reconstruct_video(rec, detector, parse, dir.path("missing.mp4"), dir.path("a"), o); }),
                  {"missing.mp4", "not found"});
  // No face in any frame: nothing written.
  {
    rv::VideoWriter w(dir.path("blank.mp4"), {96, 96}, 25);
    for (int i = 0; i < 5; ++i) w.write(cv::Mat(96, 96, CV_8UC3, cv::Scalar(30, 120, 200)));
    w.close();
  }
  expect_mentions(error_of([&] { re::reconstruct_video(rec, detector, parse, dir.path("blank.mp4"), dir.path("b"), o); }),
                  {"blank.mp4", "no face found in any of its 5 frames", "nothing written"});
  EXPECT_FALSE(fs::exists(dir.path("b")));
  // Nothing in range; options out of range; an output folder in use.
  o.start = 10;
  expect_mentions(error_of([&] { re::reconstruct_video(rec, detector, parse, dir.path("blank.mp4"), dir.path("c"), o); }),
                  {"no frame between --start and --end"});
  o.start = 0;
  o.every = 0;
  expect_mentions(error_of([&] { re::reconstruct_video(rec, detector, parse, dir.path("blank.mp4"), dir.path("c"), o); }),
                  {"--every 0"});
  o.every = 1;
  fs::create_directories(dir.path("busy"));
  std::ofstream(dir.path("busy/keep.txt")) << "mine";
  expect_mentions(error_of([&] { re::reconstruct_video(rec, detector, parse, dir.path("blank.mp4"), dir.path("busy"), o); }),
                  {"busy", "not empty"});
  EXPECT_TRUE(fs::exists(dir.path("busy/keep.txt")));
}

}  // namespace

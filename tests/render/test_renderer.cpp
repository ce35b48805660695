#include "rafare/render/renderer.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>

#include "rafare/core/error.h"
#include "rafare/core/npy.h"
#include "rafare/render/pose.h"
#include "tests/render/meshes.h"

using namespace rafare::render;
using rafare::geometry::TriangleMesh;

namespace {

double angle_deg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)) * 180 / M_PI;
}

// Two overlapping squares: the nearer (z = 0.5) left half labelled skin (1),
// right half hair (13); a farther square (z = -0.5) labelled neck (17).
TriangleMesh labelled_planes() {
  TriangleMesh m;
  auto add = [&](const TriangleMesh& part, uint8_t label) {
    const int off = int(m.vertices.size());
    for (size_t i = 0; i < part.vertices.size(); ++i) {
      m.vertices.push_back(part.vertices[i]);
      m.normals.push_back(part.normals[i]);
    }
    for (const auto& f : part.faces) {
      m.faces.push_back(f + Eigen::Vector3i::Constant(off));
      m.face_labels.push_back(label);
    }
  };
  add(test::grid_plane(2, -0.6, 0.0, -0.6, 0.6, 0.5), 1);
  add(test::grid_plane(2, 0.0, 0.6, -0.6, 0.6, 0.5), 13);
  add(test::grid_plane(2, -0.9, 0.9, -0.9, 0.9, -0.5), 17);
  return m;
}

}  // namespace

TEST(Renderer, SphereNormalMapsDecodeToAnalyticNormals) {
  const int W = 256, H = 256;
  const double r = 0.8;
  const RenderOutputs o = render(test::icosphere(r, 5), OrthographicCamera(W, H));
  double sum_front = 0, max_front = 0, sum_back = 0, max_back = 0;
  int n = 0;
  for (int row = 0; row < H; ++row)
    for (int c = 0; c < W; ++c) {
      const double x = 2.0 * c / (W - 1) - 1, y = 1 - 2.0 * row / (H - 1);
      if (x * x + y * y > 0.9 * 0.9 * r * r) continue;
      const double z = std::sqrt(r * r - x * x - y * y);
      const double ef = angle_deg(decode_normal(o.normal_front.at<cv::Vec3b>(row, c)), {x, y, z});
      const double eb = angle_deg(decode_normal(o.normal_back.at<cv::Vec3b>(row, c)), {x, y, -z});
      sum_front += ef;
      sum_back += eb;
      max_front = std::max(max_front, ef);
      max_back = std::max(max_back, eb);
      ++n;
      EXPECT_NEAR(o.depth.at<float>(row, c), z, 2e-3);
      EXPECT_NEAR(o.depth_back.at<float>(row, c), -z, 2e-3);
    }
  EXPECT_LT(sum_front / n, 0.6);  // 8-bit quantisation alone is ~0.3 degrees
  EXPECT_LT(sum_back / n, 0.6);
  EXPECT_LT(max_front, 2.0);
  EXPECT_LT(max_back, 2.0);
  // Background: 0 in the normal maps, NaN depth, no coverage.
  EXPECT_EQ(o.normal_front.at<cv::Vec3b>(0, 0), cv::Vec3b(0, 0, 0));
  EXPECT_EQ(o.normal_back.at<cv::Vec3b>(0, 0), cv::Vec3b(0, 0, 0));
  EXPECT_TRUE(std::isnan(o.depth.at<float>(0, 0)));
  EXPECT_EQ(o.coverage.at<uchar>(0, 0), 0);
  EXPECT_EQ(o.coverage.at<uchar>(H / 2, W / 2), 255);
  // Channel order: stored B,G,R = n_z, n_y, n_x; the right of the sphere has n_x > 0.
  const cv::Vec3b right = o.normal_front.at<cv::Vec3b>(H / 2, W / 2 + int(0.7 * r * (W - 1) / 2));
  EXPECT_GT(right[2], 200);
  EXPECT_NEAR(right[1], 128, 2);
}

TEST(Renderer, NormalsOfATiltedPlaneAreConstant) {
  TriangleMesh plane = test::grid_plane(6, -0.7, 0.7, -0.7, 0.7);
  plane.normals.clear();  // use area-weighted vertex normals of the mesh itself
  const Eigen::Matrix3d R = Eigen::AngleAxisd(35 * M_PI / 180, Eigen::Vector3d(1, 0.5, 0).normalized()).toRotationMatrix();
  const TriangleMesh tilted = rotated(plane, R);
  const Eigen::Vector3d n = R * Eigen::Vector3d::UnitZ();
  for (auto mode : {RenderOptions::Normals::kSmooth, RenderOptions::Normals::kFlat}) {
    RenderOptions opt;
    opt.normals = mode;
    const RenderOutputs o = render(tilted, OrthographicCamera(128, 128), opt);
    const cv::Vec3b want = encode_normal(n);
    int covered = 0;
    for (int r = 0; r < 128; ++r)
      for (int c = 0; c < 128; ++c) {
        if (!o.coverage.at<uchar>(r, c)) continue;
        ++covered;
        const cv::Vec3b got = o.normal_front.at<cv::Vec3b>(r, c);
        for (int k = 0; k < 3; ++k) ASSERT_LE(std::abs(int(got[k]) - int(want[k])), 1);
        ASSERT_EQ(o.normal_back.at<cv::Vec3b>(r, c), got);  // one layer
      }
    EXPECT_GT(covered, 3000);
  }
}

TEST(Renderer, LabelsAndMaskOfTheNearestFace) {
  const int W = 64, H = 64;
  const RenderOutputs o = render(labelled_planes(), OrthographicCamera(W, H));
  auto px = [&](double x, double y) { return cv::Point(int(std::lround((x + 1) / 2 * (W - 1))), int(std::lround((1 - y) / 2 * (H - 1)))); };
  EXPECT_EQ(o.labels.at<uchar>(px(-0.3, 0.1)), 1);
  EXPECT_EQ(o.mask.at<uchar>(px(-0.3, 0.1)), 255);
  EXPECT_EQ(o.labels.at<uchar>(px(0.3, 0.1)), 13);
  EXPECT_EQ(o.mask.at<uchar>(px(0.3, 0.1)), 0);
  EXPECT_EQ(o.labels.at<uchar>(px(0.8, 0.8)), 17);  // only the far plane there
  EXPECT_EQ(o.mask.at<uchar>(px(0.8, 0.8)), 0);
  EXPECT_EQ(o.labels.at<uchar>(px(0.99, 0.99)), 0);  // background
  for (int r = 0; r < H; ++r)
    for (int c = 0; c < W; ++c) {
      const int l = o.labels.at<uchar>(r, c);
      EXPECT_EQ(o.mask.at<uchar>(r, c), rafare::is_face_label(l) ? 255 : 0);
      EXPECT_EQ(o.coverage.at<uchar>(r, c) == 255, l != 0);
    }
  // Without face_labels every covered pixel is skin.
  TriangleMesh unlabelled = labelled_planes();
  unlabelled.face_labels.clear();
  const RenderOutputs u = render(unlabelled, OrthographicCamera(W, H));
  EXPECT_EQ(cv::countNonZero(u.labels == 1), cv::countNonZero(u.coverage));
  EXPECT_EQ(cv::countNonZero(u.mask), cv::countNonZero(u.coverage));
  EXPECT_TRUE(rafare::is_face_label(12) && rafare::is_face_label(3) && !rafare::is_face_label(8) && !rafare::is_face_label(13) && !rafare::is_face_label(0));
}

TEST(Renderer, VertexColoursAndBackground) {
  TriangleMesh m = test::grid_plane(1, -0.5, 0.5, -0.5, 0.5);
  m.colors.assign(m.vertices.size(), Eigen::Vector3f(1.0f, 0.5f, 0.0f));
  RenderOptions opt;
  opt.lighting.model = Lighting::Model::kUnlit;
  opt.background_rgb = Eigen::Vector3f(0, 0, 1);
  RenderOutputs o = render(m, OrthographicCamera(32, 32), opt);
  EXPECT_EQ(o.rgb.at<cv::Vec3b>(16, 16), cv::Vec3b(0, 128, 255));  // BGR of RGB (1, .5, 0)
  EXPECT_EQ(o.rgb.at<cv::Vec3b>(0, 0), cv::Vec3b(255, 0, 0));
  opt.background_image = cv::Mat(32, 32, CV_8UC3, cv::Scalar(7, 8, 9));
  o = render(m, OrthographicCamera(32, 32), opt);
  EXPECT_EQ(o.rgb.at<cv::Vec3b>(0, 0), cv::Vec3b(7, 8, 9));
  opt.background_image = cv::Mat(16, 32, CV_8UC3);
  EXPECT_THROW(render(m, OrthographicCamera(32, 32), opt), rafare::Error);
}

TEST(Renderer, PinholeNormalsAreInTheViewFrame) {
  // A sphere 3 units in front of a camera at the world origin (OpenCV frame).
  const TriangleMesh s = test::icosphere(0.5, 4, Eigen::Vector3d(0, 0, 3));
  const PinholeCamera cam(128, 128, 200, 200, 63.5, 63.5);
  const RenderOutputs o = render(s, cam);
  // The centre pixel sees the sphere's pole facing the camera: view-frame n = +z.
  const Eigen::Vector3d n = decode_normal(o.normal_front.at<cv::Vec3b>(64, 64));
  EXPECT_LT(angle_deg(n, {0, 0, 1}), 2.0);
  EXPECT_NEAR(o.depth.at<float>(64, 64), 2.5, 0.01);
  EXPECT_NEAR(o.depth_back.at<float>(64, 64), 3.5, 0.01);
  // Image top (camera -y, world -y here) is view-frame up: n_y > 0 near the top rim.
  int top = 0;
  while (!o.coverage.at<uchar>(top, 64)) ++top;
  EXPECT_GT(decode_normal(o.normal_front.at<cv::Vec3b>(top + 2, 64)).y(), 0.5);
}

TEST(Renderer, WritesTheOutputFiles) {
  const auto dir = std::filesystem::temp_directory_path() / ("rafare_render_test_" + std::to_string(::getpid()));
  const RenderOutputs o = render(test::icosphere(0.8, 3), OrthographicCamera(64, 48));
  write_render_outputs(o, (dir / "sub").string());
  for (const char* name : {"image.png", "depth.npy", "normal_front.png", "normal_back.png", "parsing.png", "mask.png"})
    EXPECT_TRUE(std::filesystem::exists(dir / "sub" / name)) << name;
  std::vector<int64_t> shape;
  const std::vector<float> depth = rafare::read_npy_as<float>((dir / "sub" / "depth.npy").string(), &shape);
  EXPECT_EQ(shape, (std::vector<int64_t>{48, 64}));
  EXPECT_FLOAT_EQ(depth[24 * 64 + 32], o.depth.at<float>(24, 32));
  EXPECT_TRUE(std::isnan(depth[0]));
  const cv::Mat nf = cv::imread((dir / "sub" / "normal_front.png").string(), cv::IMREAD_UNCHANGED);
  ASSERT_EQ(nf.type(), CV_8UC3);
  EXPECT_EQ(cv::norm(nf, o.normal_front, cv::NORM_INF), 0);
  const cv::Mat parsing = cv::imread((dir / "sub" / "parsing.png").string(), cv::IMREAD_UNCHANGED);
  ASSERT_EQ(parsing.type(), CV_8U);
  EXPECT_EQ(cv::norm(parsing, o.labels, cv::NORM_INF), 0);
  const cv::Mat mask = cv::imread((dir / "sub" / "mask.png").string(), cv::IMREAD_UNCHANGED);
  EXPECT_EQ(cv::norm(mask, o.mask, cv::NORM_INF), 0);
  // No temporaries left behind.
  int files = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir / "sub")) files += e.is_regular_file();
  EXPECT_EQ(files, 6);
  std::filesystem::remove_all(dir);
}

TEST(Encoding, NormalCodeRoundTrips) {
  EXPECT_EQ(encode_normal({0, 0, 1}), cv::Vec3b(255, 128, 128));  // round(127.5) = 128
  EXPECT_EQ(encode_normal({-1, 0, 0}), cv::Vec3b(128, 128, 0));
  const Eigen::Vector3d n = Eigen::Vector3d(0.3, -0.4, 0.5).normalized();
  EXPECT_LT((decode_normal(encode_normal(n)) - n).cwiseAbs().maxCoeff(), 0.5 / 127.5 + 1e-9);
}

TEST(Renderer, FaceMaskOfALabelMapIsTheFaceLabels) {
  cv::Mat labels(1, rafare::kNumLabels, CV_8U);
  for (int l = 0; l < rafare::kNumLabels; ++l) labels.at<uint8_t>(0, l) = static_cast<uint8_t>(l);
  const cv::Mat m = rafare::render::face_mask(labels);
  for (int l = 0; l < rafare::kNumLabels; ++l) EXPECT_EQ(m.at<uint8_t>(0, l), rafare::is_face_label(l) ? 255 : 0) << l;
  EXPECT_THROW(rafare::render::face_mask(cv::Mat(2, 2, CV_32F)), rafare::Error);
}

// PairDataset, collate and the data loader on tiny synthetic datasets written
// here after datasets/README.md: a sphere of radius 0.5 at the cube origin,
// seen by the orthographic camera as a disc of radius 0.5 (cube units).
#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <map>
#include <random>
#include <set>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <torch/types.h>

#include "rafare/core/error.h"
#include "rafare/core/npy.h"
#include "rafare/core/random.h"
#include "rafare/data/augmentation.h"
#include "rafare/data/pair_dataset.h"
#include "rafare/data/pair_loader.h"
#include "rafare/geometry/mesh_io.h"
#include "rafare/geometry/signed_distance.h"
#include "tests/python_reference.h"
#include "tests/subprocess.h"
#include "tests/temp_dir.h"

namespace fs = std::filesystem;
using namespace rafare;

namespace {

constexpr int kRes = 64;
constexpr int kRows = 3000;  // rows of sdf_samples.npy

double px_to_x(int c) { return 2.0 * c / (kRes - 1) - 1.0; }
double px_to_y(int r) { return 1.0 - 2.0 * r / (kRes - 1); }

// Label layout: skin disc (r < 0.5) with l_eye (+x) / r_eye (-x) patches,
// brows above them, a mouth; ears (+x l_ear) and hair outside the disc.
int label_at(double x, double y) {
  const double r = std::hypot(x, y);
  if (r < 0.5) {
    if (std::abs(y - 0.1) < 0.1 && x > 0.1 && x < 0.4) return 4;
    if (std::abs(y - 0.1) < 0.1 && x < -0.1 && x > -0.4) return 5;
    if (std::abs(y - 0.3) < 0.06 && x > 0.1 && x < 0.4) return 6;
    if (std::abs(y - 0.3) < 0.06 && x < -0.1 && x > -0.4) return 7;
    if (std::abs(y + 0.25) < 0.08 && std::abs(x) < 0.2) return 10;
    return 1;
  }
  if (std::abs(y) < 0.15 && x > 0.5 && x < 0.7) return 8;
  if (std::abs(y) < 0.15 && x < -0.5 && x > -0.7) return 9;
  if (r < 0.75 && y > 0) return 13;
  return 0;
}

// Colour: a linear gradient over the whole frame (R with x, G with y) so that
// bilinear resampling reproduces it; B tells samples apart.
cv::Vec3b rgb_at(double x, double y, int k) {
  return {static_cast<uint8_t>(std::lround(128 + 100 * x)), static_cast<uint8_t>(std::lround(128 + 100 * y)),
          static_cast<uint8_t>(40 + 30 * k)};
}

cv::Vec3b encode_normal(double nx, double ny, double nz) {
  auto e = [](double v) { return static_cast<uint8_t>(std::lround((v + 1.0) * 127.5)); };
  return {e(nz), e(ny), e(nx)};  // BGR for cv::imwrite
}

void write_text(const fs::path& p, const std::string& s) {
  fs::create_directories(p.parent_path());
  std::ofstream(p) << s;
}

void write_sample(const fs::path& root, const std::string& id, int k) {
  const fs::path dir = root / "samples" / id;
  fs::create_directories(dir);
  cv::Mat image(kRes, kRes, CV_8UC3), parsing(kRes, kRes, CV_8UC1), nf(kRes, kRes, CV_8UC3, cv::Scalar::all(0)),
      nb(kRes, kRes, CV_8UC3, cv::Scalar::all(0));
  for (int r = 0; r < kRes; ++r)
    for (int c = 0; c < kRes; ++c) {
      const double x = px_to_x(c), y = px_to_y(r);
      const cv::Vec3b rgb = rgb_at(x, y, k);
      image.at<cv::Vec3b>(r, c) = {rgb[2], rgb[1], rgb[0]};
      parsing.at<uint8_t>(r, c) = static_cast<uint8_t>(label_at(x, y));
      if (x * x + y * y < 0.25) {
        const double z = std::sqrt(0.25 - x * x - y * y);
        nf.at<cv::Vec3b>(r, c) = encode_normal(x / 0.5, y / 0.5, z / 0.5);
        nb.at<cv::Vec3b>(r, c) = encode_normal(x / 0.5, y / 0.5, -z / 0.5);
      }
    }
  cv::imwrite((dir / "image.png").string(), image);
  cv::imwrite((dir / "parsing.png").string(), parsing);
  cv::imwrite((dir / "normal_front.png").string(), nf);
  cv::imwrite((dir / "normal_back.png").string(), nb);
  std::mt19937_64 rng(100 + k);
  std::normal_distribution<float> g(0.f, 1.f);
  std::uniform_real_distribution<float> band(-0.04f, 0.04f);
  std::vector<float> rows;
  for (int i = 0; i < kRows; ++i) {
    float v[3] = {g(rng), g(rng), g(rng)};
    const float len = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    const float radius = 0.5f + (i % 4 == 0 ? 0.0f : band(rng));  // a quarter on the surface
    for (float& c : v) c *= radius / len;
    const float d = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]) - 0.5f;
    rows.insert(rows.end(), {v[0], v[1], v[2], d, d + 0.001f * static_cast<float>(k + 1)});
  }
  write_npy<float>((dir / "sdf_samples.npy").string(), rows, {kRows, 5});
  write_text(dir / "meta.json", "{\"id\": \"" + id +
                                    "\", \"yaw\": 0.0, \"pitch\": 0.0, \"roll\": 0.0, "
                                    "\"rotation\": [[1,0,0],[0,1,0],[0,0,1]], \"mm_per_unit\": 128.0, "
                                    "\"head_center\": [0.0, 0.0, 0.0], \"seed\": " +
                                    std::to_string(k) + "}");
}

// A closed sphere of radius 0.5 at the origin, 48 stacks x 96 slices.
geometry::TriangleMesh fine_sphere() {
  geometry::TriangleMesh sphere;
  const int st = 48, sl = 96;
  for (int i = 0; i <= st; ++i)
    for (int j = 0; j < sl; ++j) {
      const double th = M_PI * i / st, ph = 2 * M_PI * j / sl;
      sphere.vertices.emplace_back(0.5 * std::sin(th) * std::cos(ph), 0.5 * std::cos(th), 0.5 * std::sin(th) * std::sin(ph));
    }
  for (int i = 0; i < st; ++i)
    for (int j = 0; j < sl; ++j) {
      const int a = i * sl + j, b = i * sl + (j + 1) % sl, c = a + sl, e = b + sl;
      if (i > 0) sphere.faces.emplace_back(a, b, c);
      if (i + 1 < st) sphere.faces.emplace_back(b, e, c);
    }
  // The poles' rings collapse to repeated vertices: weld them by reusing the first of each ring.
  for (auto& f : sphere.faces)
    for (int k = 0; k < 3; ++k) {
      if (f[k] < sl) f[k] = 0;
      if (f[k] >= st * sl) f[k] = st * sl;
    }
  return sphere;
}

std::vector<std::string> make_ids(int n) {
  std::vector<std::string> ids;
  for (int i = 0; i < n; ++i) ids.push_back("s" + std::to_string(1000 + i));
  return ids;
}

void write_dataset(const fs::path& root, const std::vector<std::string>& ids, int resolution = kRes) {
  write_text(root / "dataset.yaml", "generator: test\ngenerator_version: 1\ncount: " + std::to_string(ids.size()) +
                                        "\nresolution: " + std::to_string(resolution) +
                                        "\ngrid: 64\nband: 0.04\npoints: " + std::to_string(kRows) + "\nseed: 0\n");
  std::string list;
  for (size_t i = 0; i < ids.size(); ++i) {
    write_sample(root, ids[i], static_cast<int>(i));
    list += ids[i] + "\n";
  }
  write_text(root / "splits" / "train.txt", list);
  write_text(root / "splits" / "val.txt", ids.front() + "\n");
  write_text(root / "splits" / "test.txt", ids.back() + "\n");
}

class PairDatasetTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    root_ = fs::temp_directory_path() /
            ("rafare_pair_" + std::to_string(::getpid()) + "_" + info->name());
    fs::remove_all(root_);
  }
  void TearDown() override { fs::remove_all(root_); }

  PairDatasetOptions opts(int64_t points = 500) const {
    return PairDatasetOptions(root_.string(), "train").resolution(kRes).points_per_item(points).seed(7);
  }
  std::string sample_file(const std::string& id, const std::string& f) const {
    return (root_ / "samples" / id / f).string();
  }

  fs::path root_;
};

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "<no rafare::Error thrown>";
}

// Samples [C, H, W] at cube points through calib, as the networks do.
torch::Tensor sample_at(const torch::Tensor& chw, const torch::Tensor& points, const torch::Tensor& calib,
                        bool nearest) {
  const auto n = points.size(0);
  auto homo = torch::cat({points, torch::ones({n, 1})}, 1);      // [N, 4]
  auto uvz = torch::matmul(homo, calib.transpose(0, 1));          // [N, 4]
  auto grid = uvz.slice(1, 0, 2).reshape({1, 1, n, 2});
  auto out = torch::grid_sampler(chw.unsqueeze(0).to(torch::kFloat32), grid, nearest ? 1 : 0, 0, true);
  return out.reshape({chw.size(0), n});  // [C, N]
}

torch::Tensor uv_of(const torch::Tensor& points, const torch::Tensor& calib) {
  auto homo = torch::cat({points, torch::ones({points.size(0), 1})}, 1);
  return torch::matmul(homo, calib.transpose(0, 1)).slice(1, 0, 2);
}

}  // namespace

// The draws: each factor in torchvision's range from its own uniform, the
// identity where an option is 0 or augmentation is off.
TEST(ColorJitter, DrawsEachFactorInItsRangeFromItsOwnUniform) {
  const AugmentOptions all = AugmentOptions().enabled(true).brightness(0.3).contrast(1.0).saturation(0.5).hue(0.2);
  double lo[4] = {9, 9, 9, 9}, hi[4] = {-9, -9, -9, -9};
  for (uint64_t i = 0; i < 2000; ++i) {
    std::mt19937_64 a = make_rng({i}), b = make_rng({i});
    const ColorJitter j = draw_color_jitter(all, a);
    const double v[4] = {j.brightness, j.contrast, j.saturation, j.hue};
    for (int k = 0; k < 4; ++k) lo[k] = std::min(lo[k], v[k]), hi[k] = std::max(hi[k], v[k]);
    // Turning brightness off leaves the other three draws as they were.
    const ColorJitter k = draw_color_jitter(AugmentOptions(all).brightness(0.0), b);
    ASSERT_EQ(k.brightness, 1.0);
    ASSERT_EQ(k.contrast, j.contrast);
    ASSERT_EQ(k.saturation, j.saturation);
    ASSERT_EQ(k.hue, j.hue);
  }
  const double want_lo[4] = {0.7, 0.0, 0.5, -0.2}, want_hi[4] = {1.3, 2.0, 1.5, 0.2};
  for (int k = 0; k < 4; ++k) {
    EXPECT_GE(lo[k], want_lo[k]);
    EXPECT_LT(lo[k], want_lo[k] + 0.01);
    EXPECT_LE(hi[k], want_hi[k]);
    EXPECT_GT(hi[k], want_hi[k] - 0.01);
  }
  std::mt19937_64 zeros = make_rng({1}), disabled = make_rng({1});
  EXPECT_TRUE(draw_color_jitter(AugmentOptions().enabled(true), zeros).is_identity());
  EXPECT_TRUE(draw_color_jitter(AugmentOptions(all).enabled(false), disabled).is_identity());
  EXPECT_TRUE(disabled == make_rng({1}));  // nothing drawn when off
  EXPECT_FALSE(zeros == make_rng({1}));    // the four draws all the same
}

// Each adjustment on its own, against its definition.
TEST(ColorJitter, AppliesEachAdjustmentAsDefined) {
  const std::vector<float> px = {0.2f, 0.4f, 0.6f, 0.9f, 0.1f, 0.3f, 0.5f, 0.5f, 0.5f, 0.0f, 0.0f, 0.0f};
  const size_t n = px.size() / 3;
  auto applied = [&](ColorJitter j) {
    std::vector<float> out = px;
    j.apply(out.data(), n);
    return out;
  };
  auto grey = [](const float* p) { return 0.2989f * p[0] + 0.587f * p[1] + 0.114f * p[2]; };
  ColorJitter j;
  EXPECT_EQ(applied(j), px);  // the identity
  j.brightness = 1.5;
  std::vector<float> out = applied(j);
  for (size_t k = 0; k < px.size(); ++k) EXPECT_FLOAT_EQ(out[k], std::min(1.0f, 1.5f * px[k]));
  j = ColorJitter();
  j.contrast = 0.0;  // every pixel the mean grey
  out = applied(j);
  float mean = 0;
  for (size_t i = 0; i < n; ++i) mean += grey(&px[3 * i]) / n;
  for (float v : out) EXPECT_NEAR(v, mean, 1e-6);
  j = ColorJitter();
  j.saturation = 0.0;  // every pixel its own grey
  out = applied(j);
  for (size_t i = 0; i < n; ++i)
    for (int ch = 0; ch < 3; ++ch) EXPECT_NEAR(out[3 * i + ch], grey(&px[3 * i]), 1e-6);
  // Hue: a turn keeps the HSV value (max) and saturation ((max - min) / max),
  // greys stay grey, +h then -h returns the colour, and a third of a turn
  // moves red to green to blue.
  j = ColorJitter();
  j.hue = 0.23;
  out = applied(j);
  for (size_t i = 0; i < n; ++i) {
    const float* a = &px[3 * i];
    const float* b = &out[3 * i];
    const float amax = std::max({a[0], a[1], a[2]}), bmax = std::max({b[0], b[1], b[2]});
    const float amin = std::min({a[0], a[1], a[2]}), bmin = std::min({b[0], b[1], b[2]});
    EXPECT_NEAR(bmax, amax, 1e-6);
    EXPECT_NEAR(bmax - bmin, amax - amin, 1e-5);
  }
  for (int k = 6; k < 12; ++k) EXPECT_FLOAT_EQ(out[k], px[k]);
  ColorJitter back;
  back.hue = -0.23;
  back.apply(out.data(), n);
  for (size_t k = 0; k < px.size(); ++k) EXPECT_NEAR(out[k], px[k], 1e-5);
  std::vector<float> red = {0.8f, 0.1f, 0.1f};
  ColorJitter third;
  third.hue = 1.0 / 3.0;
  third.apply(red.data(), 1);
  EXPECT_NEAR(red[0], 0.1f, 1e-5);
  EXPECT_NEAR(red[1], 0.8f, 1e-5);
  EXPECT_NEAR(red[2], 0.1f, 1e-5);
  // Out-of-range options are refused by name.
  EXPECT_NE(error_of([] { validate(AugmentOptions().brightness(1.5)); }).find("augment.brightness is 1.5, expected a value in [0, 1]"),
            std::string::npos);
  EXPECT_NE(error_of([] { validate(AugmentOptions().saturation(-0.1)); }).find("augment.saturation"), std::string::npos);
  EXPECT_NE(error_of([] { validate(AugmentOptions().hue(0.6)); }).find("augment.hue is 0.6, expected a value in [0, 0.5]"),
            std::string::npos);
}

// Parity with torchvision.transforms.functional (adjust_brightness, _contrast,
// _saturation, _hue in that order) on a random image, for several draws.
TEST(ColorJitterParity, MatchesTorchvision) {
  int status = 0;
  rafare::testing::run_command(std::string(rafare::testing::kPython) + " -c 'import torchvision' 2>/dev/null", &status);
  if (status != 0) GTEST_SKIP() << "/usr/bin/python3 cannot import torchvision";
  at::manual_seed(3);
  const int64_t h = 24, w = 20;
  const at::Tensor image = at::rand({3, h, w});
  c10::List<at::Tensor> outs;
  c10::List<double> factors;
  const AugmentOptions o = AugmentOptions().enabled(true).brightness(0.5).contrast(0.5).saturation(0.8).hue(0.5);
  for (uint64_t i = 0; i < 6; ++i) {
    std::mt19937_64 rng = make_rng({i});
    const ColorJitter j = draw_color_jitter(o, rng);
    for (double f : {j.brightness, j.contrast, j.saturation, j.hue}) factors.push_back(f);
    at::Tensor hwc = image.permute({1, 2, 0}).contiguous();
    j.apply(hwc.data_ptr<float>(), static_cast<size_t>(h * w));
    outs.push_back(hwc.permute({2, 0, 1}).contiguous());
  }
  c10::impl::GenericDict cas(c10::StringType::get(), c10::AnyType::get());
  cas.insert(c10::IValue("image"), c10::IValue(image));
  cas.insert(c10::IValue("factors"), c10::IValue(factors));
  cas.insert(c10::IValue("outputs"), c10::IValue(outs));
  const auto ref = rafare::testing::run_python_reference("color_jitter_reference.py", c10::IValue(cas), "max_abs_diff");
  std::cout << ref.output;
  ASSERT_EQ(ref.status, 0) << ref.output;
  ASSERT_TRUE(ref.value) << ref.output;
  EXPECT_LT(*ref.value, 1e-5) << ref.output;
}

TEST_F(PairDatasetTest, ShapesAndDtypes) {
  write_dataset(root_, make_ids(3));
  PairDataset ds(opts(321));
  ASSERT_EQ(ds.size().value(), 3u);
  EXPECT_EQ(ds.id(1), "s1001");
  PairSample s = ds.get(1);
  auto check = [](const torch::Tensor& t, std::vector<int64_t> shape, torch::Dtype dt, const char* name) {
    ASSERT_TRUE(t.defined()) << name;
    EXPECT_EQ(t.sizes().vec(), shape) << name;
    EXPECT_EQ(t.scalar_type(), dt) << name;
    EXPECT_TRUE(t.is_contiguous()) << name;
  };
  check(s.input, {4, kRes, kRes}, torch::kFloat32, "input");
  check(s.image, {3, kRes, kRes}, torch::kFloat32, "image");
  check(s.mask, {1, kRes, kRes}, torch::kFloat32, "mask");
  check(s.parsing, {kRes, kRes}, torch::kInt64, "parsing");
  check(s.points, {321, 3}, torch::kFloat32, "points");
  check(s.sdf, {321}, torch::kFloat32, "sdf");
  check(s.sdf_box, {321}, torch::kFloat32, "sdf_box");
  check(s.normal_front, {3, kRes, kRes}, torch::kFloat32, "normal_front");
  check(s.normal_back, {3, kRes, kRes}, torch::kFloat32, "normal_back");
  check(s.calib, {4, 4}, torch::kFloat32, "calib");
  check(s.augmentation, {4, 4}, torch::kFloat32, "augmentation");
  EXPECT_EQ(s.index, 1);
  EXPECT_EQ(s.id, "s1001");
  EXPECT_TRUE(torch::equal(s.calib, torch::diag(torch::tensor({1.f, -1.f, 1.f, 1.f}))));
  EXPECT_TRUE(torch::equal(s.augmentation, torch::eye(4)));
  // Unaugmented points are rows of the file: on the sphere band, d = |p| - 0.5.
  auto err = (s.points.norm(2, 1) - 0.5 - s.sdf).abs().max().item<float>();
  EXPECT_LT(err, 1e-5f);
  EXPECT_NEAR((s.sdf_box - s.sdf).mean().item<float>(), 0.002f, 1e-5f);  // sample k=1 stores d + 0.002
  EXPECT_GE(s.image.min().item<float>(), -1.f);
  EXPECT_LE(s.image.max().item<float>(), 1.f);
}

TEST_F(PairDatasetTest, InputIsMaskedRgbPlusSemanticGroup) {
  write_dataset(root_, make_ids(2));
  PairSample s = PairDataset(opts()).get(0);
  auto lbl = s.parsing.accessor<int64_t, 2>();
  auto in = s.input.accessor<float, 3>();
  auto im = s.image.accessor<float, 3>();
  auto mk = s.mask.accessor<float, 3>();
  int on = 0, off = 0;
  std::set<int64_t> seen;
  for (int r = 0; r < kRes; ++r)
    for (int c = 0; c < kRes; ++c) {
      const int64_t l = lbl[r][c];
      ASSERT_EQ(l, label_at(px_to_x(c), px_to_y(r)));
      seen.insert(l);
      const bool face = is_face_label(static_cast<int>(l));
      ASSERT_EQ(mk[0][r][c], face ? 1.f : 0.f);
      // RGB order, v / 127.5 - 1, against the colour written.
      const cv::Vec3b rgb = rgb_at(px_to_x(c), px_to_y(r), 0);
      for (int ch = 0; ch < 3; ++ch) ASSERT_FLOAT_EQ(im[ch][r][c], rgb[ch] / 127.5f - 1.f);
      if (face) {
        ++on;
        for (int ch = 0; ch < 3; ++ch) ASSERT_FLOAT_EQ(in[ch][r][c], im[ch][r][c]);
        ASSERT_FLOAT_EQ(in[3][r][c], kLabelGroup[l] * 20.f / 255.f);
      } else {
        ++off;
        for (int ch = 0; ch < 4; ++ch) ASSERT_EQ(in[ch][r][c], 0.f) << "label " << l;
      }
    }
  EXPECT_GT(on, 100);
  EXPECT_GT(off, 100);
  EXPECT_EQ(seen, (std::set<int64_t>{0, 1, 4, 5, 6, 7, 8, 9, 10, 13}));
  EXPECT_FLOAT_EQ(kLabelGroup[2] * 20.f / 255.f, 0.f);  // nose is group 0
}

// A dataset at 64 px read at 32 px: every map is resized in the cube frame's
// pixel convention, so pixel k of the small image sits where source position
// k * 63 / 31 does (both borders at x = -1 and +1).
TEST_F(PairDatasetTest, OtherResolutionsAreResizedInTheCubeFrame) {
  write_dataset(root_, make_ids(2));
  constexpr int kSmall = 32;
  PairSample s = PairDataset(opts().resolution(kSmall)).get(0);
  ASSERT_EQ(s.image.sizes().vec(), (std::vector<int64_t>{3, kSmall, kSmall}));
  ASSERT_EQ(s.parsing.sizes().vec(), (std::vector<int64_t>{kSmall, kSmall}));
  ASSERT_EQ(s.normal_front.sizes().vec(), (std::vector<int64_t>{3, kSmall, kSmall}));
  auto lbl = s.parsing.accessor<int64_t, 2>();
  auto im = s.image.accessor<float, 3>();
  const double f = static_cast<double>(kRes - 1) / (kSmall - 1);
  double worst = 0;
  for (int r = 0; r < kSmall; ++r)
    for (int c = 0; c < kSmall; ++c) {
      // Nearest for labels: exactly the source label at the rounded position.
      const int sr = static_cast<int>(std::lround(r * f)), sc = static_cast<int>(std::lround(c * f));
      ASSERT_EQ(lbl[r][c], label_at(px_to_x(sc), px_to_y(sr))) << r << "," << c;
      // The colour is linear in (x, y): the resized image keeps it away from the border.
      if (r < 2 || c < 2 || r >= kSmall - 2 || c >= kSmall - 2) continue;
      const double x = 2.0 * c / (kSmall - 1) - 1, y = 1 - 2.0 * r / (kSmall - 1);
      worst = std::max(worst, std::abs((im[0][r][c] + 1) * 127.5 - (128 + 100 * x)));
      worst = std::max(worst, std::abs((im[1][r][c] + 1) * 127.5 - (128 + 100 * y)));
    }
  EXPECT_LT(worst, 1.01);  // 8-bit rounding of source and result
  // The points and SDF are in the cube frame and do not change.
  PairSample big = PairDataset(opts()).get(0);
  EXPECT_TRUE(torch::equal(s.points, big.points));
  EXPECT_TRUE(torch::equal(s.sdf, big.sdf));
}

TEST_F(PairDatasetTest, NormalMapsDecodeAndBackgroundIsZero) {
  write_dataset(root_, make_ids(1));
  PairSample s = PairDataset(opts()).get(0);
  const int mid = kRes / 2;
  auto nf = s.normal_front.accessor<float, 3>();
  auto nb = s.normal_back.accessor<float, 3>();
  const double x = px_to_x(mid), y = px_to_y(mid), z = std::sqrt(0.25 - x * x - y * y);
  EXPECT_NEAR(nf[0][mid][mid], x / 0.5, 1.0 / 127.5);
  EXPECT_NEAR(nf[1][mid][mid], y / 0.5, 1.0 / 127.5);
  EXPECT_NEAR(nf[2][mid][mid], z / 0.5, 1.0 / 127.5);
  EXPECT_NEAR(nb[2][mid][mid], -z / 0.5, 1.0 / 127.5);
  for (int ch = 0; ch < 3; ++ch) {
    EXPECT_EQ(nf[ch][0][0], 0.f);
    EXPECT_EQ(nb[ch][0][0], 0.f);
  }
  // Valid pixels are unit length, background exactly zero.
  auto len = s.normal_front.norm(2, 0);
  auto valid = len > 0.5;
  EXPECT_LT((len.masked_select(valid) - 1).abs().max().item<float>(), 0.02f);
  EXPECT_EQ(len.masked_select(valid.logical_not()).abs().max().item<float>(), 0.f);
}

TEST_F(PairDatasetTest, PointDrawsAreSeededPerItemAndEpoch) {
  write_dataset(root_, make_ids(2));
  PairDataset a(opts()), b(opts());
  EXPECT_TRUE(torch::equal(a.get(0).points, b.get(0).points));
  EXPECT_TRUE(torch::equal(a.load(1, 3).points, b.load(1, 3).points));
  EXPECT_FALSE(torch::equal(a.load(0, 0).points, a.load(0, 1).points));
  EXPECT_FALSE(torch::equal(a.load(1, 0).points, a.load(0, 1).points));
  PairDataset c(opts().seed(8));
  EXPECT_FALSE(torch::equal(a.get(0).points, c.get(0).points));
  // set_epoch is shared by copies (the loader's workers hold copies).
  PairDataset copy = a;
  a.set_epoch(5);
  EXPECT_EQ(copy.epoch(), 5);
  EXPECT_TRUE(torch::equal(copy.get(0).points, b.load(0, 5).points));
  // Draws are with replacement from the file's rows: sdf stays consistent.
  PairSample big = a.load(0, 0);
  EXPECT_LT((big.points.norm(2, 1) - 0.5 - big.sdf).abs().max().item<float>(), 1e-5f);
}

// cache_mb: items are the same with and without the cache (any epoch,
// augmented), the cache is shared by copies, and a cached sample no longer
// needs its files; off (0), every load reads the files.
TEST_F(PairDatasetTest, CacheKeepsDecodedSamplesWithinItsBudget) {
  write_dataset(root_, make_ids(3));
  auto o = opts().augment(AugmentOptions().enabled(true));
  PairDataset plain(o), cached(o.cache_mb(64));
  for (int64_t e : {0, 1, 2})
    for (size_t i = 0; i < 3; ++i) {
      const PairSample a = plain.load(i, e), b = cached.load(i, e);
      EXPECT_TRUE(torch::equal(a.input, b.input) && torch::equal(a.points, b.points) && torch::equal(a.sdf, b.sdf) &&
                  torch::equal(a.normal_back, b.normal_back) && torch::equal(a.parsing, b.parsing))
          << "item " << i << " epoch " << e;
    }
  PairDataset copy = cached;
  for (const char* f : {"image.png", "sdf_samples.npy"}) fs::remove(sample_file(make_ids(3)[1], f));
  EXPECT_TRUE(torch::equal(copy.load(1, 4).points, cached.load(1, 4).points));  // from memory
  EXPECT_NE(error_of([&] { plain.load(1, 0); }).find("image.png"), std::string::npos);
  write_dataset(root_, make_ids(3));
  PairDataset tiny(opts().cache_mb(0));
  tiny.load(0, 0);
  fs::remove(sample_file(make_ids(3)[0], "image.png"));
  EXPECT_NE(error_of([&] { tiny.load(0, 1); }).find("image.png"), std::string::npos);
}

// face_columns: every point projects into the face mask dilated by 13 px at
// 512 (2 px at this 64 px size); here the face is the image's x > 0.2 part.
TEST_F(PairDatasetTest, FaceColumnsKeepPointsWhereTheReconstructionLooks) {
  write_dataset(root_, make_ids(2));
  for (const std::string& id : make_ids(2)) {
    cv::Mat parsing(kRes, kRes, CV_8UC1, cv::Scalar::all(13));  // hair
    for (int r = 0; r < kRes; ++r)
      for (int c = 0; c < kRes; ++c)
        if (px_to_x(c) > 0.2) parsing.at<uint8_t>(r, c) = 1;  // skin
    cv::imwrite(sample_file(id, "parsing.png"), parsing);
  }
  const double margin = 2 * 2.0 / (kRes - 1) + 1.0 / (kRes - 1);  // the dilation plus pixel rounding
  auto o = opts(400);
  const PairSample all = PairDataset(o).get(0);
  EXPECT_LT(all.points.select(1, 0).min().item<float>(), 0.0f);  // without: points everywhere on the sphere
  o.face_columns(true);
  const PairSample face = PairDataset(o).get(0);
  EXPECT_GE(face.points.select(1, 0).min().item<float>(), 0.2 - margin);
  // Still the file's rows, with their distances.
  EXPECT_LT((face.points.norm(2, 1) - 0.5 - face.sdf).abs().max().item<float>(), 1e-5f);
}

TEST_F(PairDatasetTest, FlipNegatesXSwapsLabelsAndNormals) {
  write_dataset(root_, make_ids(2));
  PairDataset plain(opts());
  auto o = opts();
  o.augment(AugmentOptions().enabled(true).flip_prob(1.0).scale_min(1.0).scale_max(1.0).translate(false));
  PairDataset flipped(o);
  for (int64_t epoch : {0, 1}) {
    PairSample p = plain.load(1, epoch), f = flipped.load(1, epoch);
    // Same rows drawn (the point stream ignores augmentation), x negated.
    EXPECT_TRUE(torch::allclose(f.points.select(1, 0), -p.points.select(1, 0)));
    EXPECT_TRUE(torch::equal(f.points.slice(1, 1, 3), p.points.slice(1, 1, 3)));
    EXPECT_TRUE(torch::equal(f.sdf, p.sdf));
    EXPECT_TRUE(torch::equal(f.sdf_box, p.sdf_box));
    EXPECT_LT((f.points.norm(2, 1) - 0.5 - f.sdf).abs().max().item<float>(), 1e-5f);
    EXPECT_FLOAT_EQ(f.augmentation[0][0].item<float>(), -1.f);
    // Image mirrored exactly; labels mirrored and left/right swapped.
    EXPECT_TRUE(torch::equal(f.image, p.image.flip({2})));
    auto pl = p.parsing.accessor<int64_t, 2>(), fl = f.parsing.accessor<int64_t, 2>();
    int swapped = 0;
    for (int r = 0; r < kRes; ++r)
      for (int c = 0; c < kRes; ++c) {
        ASSERT_EQ(fl[r][c], flip_label(static_cast<int>(pl[r][kRes - 1 - c])));
        swapped += pl[r][kRes - 1 - c] != fl[r][c];
      }
    EXPECT_GT(swapped, 50);
    // The mirror image is a face whose left eye is again at +x: the l_eye pixels
    // (4, at +x before) land at -x and become r_eye (5), so the layout is kept.
    EXPECT_EQ(pl[kRes / 2 - 3][kRes * 3 / 4 - 4], 4);
    EXPECT_EQ(pl[kRes / 2 - 3][kRes / 4 + 3], 5);
    EXPECT_EQ(fl[kRes / 2 - 3][kRes / 4 + 3], 5);
    EXPECT_EQ(fl[kRes / 2 - 3][kRes * 3 / 4 - 4], 4);
    // Normals: mirrored, n_x negated.
    EXPECT_TRUE(torch::equal(f.normal_front[0], -p.normal_front[0].flip({1})));
    EXPECT_TRUE(torch::equal(f.normal_front.slice(0, 1, 3), p.normal_front.slice(0, 1, 3).flip({2})));
    EXPECT_TRUE(torch::equal(f.input, p.input.flip({2})));  // groups are left/right symmetric
  }
}

// Colour jitter changes the image and the input's colours and nothing else:
// the points, SDF, labels, mask, normal maps and the similarity are those of
// the same augmentation without it, and the colours are the draw of the
// item's third stream (seed, item, epoch, 2) applied to the warped image.
TEST_F(PairDatasetTest, ColorJitterChangesTheColoursOnly) {
  write_dataset(root_, make_ids(3));
  const AugmentOptions geometric = AugmentOptions().enabled(true);
  const AugmentOptions coloured =
      AugmentOptions().enabled(true).brightness(0.4).contrast(0.4).saturation(0.4).hue(0.1);
  PairDataset plain(opts().augment(geometric)), jittered(opts().augment(coloured));
  PairDataset off(opts().augment(AugmentOptions(coloured).enabled(false))), none(opts());
  int differ = 0;
  for (int64_t epoch : {0, 1})
    for (size_t item = 0; item < 3; ++item) {
      const PairSample p = plain.load(item, epoch), j = jittered.load(item, epoch);
      for (const auto& [a, b] : std::vector<std::pair<at::Tensor, at::Tensor>>{
               {p.points, j.points}, {p.sdf, j.sdf}, {p.sdf_box, j.sdf_box}, {p.normal_front, j.normal_front},
               {p.normal_back, j.normal_back}, {p.mask, j.mask}, {p.augmentation, j.augmentation}})
        ASSERT_TRUE(torch::equal(a, b));
      ASSERT_TRUE(torch::equal(p.parsing, j.parsing));
      ASSERT_TRUE(torch::equal(p.input[3], j.input[3]));
      // The input's colours are the masked jittered image.
      ASSERT_TRUE(torch::equal(j.input.slice(0, 0, 3), j.image * j.mask));
      // The expected colours: the warped bytes (recovered from the plain
      // image's v = byte / 127.5 - 1) through the item's own draw.
      std::mt19937_64 rng = make_rng({7, item, static_cast<uint64_t>(epoch), 2});
      const ColorJitter draw = draw_color_jitter(coloured, rng);
      ASSERT_FALSE(draw.is_identity());
      const at::Tensor bytes = ((p.image + 1) * 127.5f).round().permute({1, 2, 0}).contiguous();
      std::vector<float> rgb(bytes.numel());
      for (int64_t k = 0; k < bytes.numel(); ++k) rgb[k] = bytes.data_ptr<float>()[k] / 255.0f;
      draw.apply(rgb.data(), rgb.size() / 3);
      const at::Tensor expected =
          torch::from_blob(rgb.data(), {kRes, kRes, 3}, torch::kFloat32).permute({2, 0, 1}) * 2 - 1;
      ASSERT_TRUE(torch::equal(j.image, expected)) << "item " << item << " epoch " << epoch;
      EXPECT_GE(j.image.min().item<float>(), -1.f);
      EXPECT_LE(j.image.max().item<float>(), 1.f);
      differ += !torch::equal(p.image, j.image);
      // Augmentation off (validation, test): no jitter either.
      EXPECT_TRUE(torch::equal(off.load(item, epoch).image, none.load(item, epoch).image));
    }
  EXPECT_EQ(differ, 6);
}

// uniform_fraction: the last points are uniform in the cube with the exact
// SDF of mesh.obj (here a fine sphere of radius 0.5), augmented like the rest;
// the band draws before them are those of uniform_fraction 0.
TEST_F(PairDatasetTest, UniformPointsCarryTheMeshSdf) {
  write_dataset(root_, make_ids(2));
  const geometry::TriangleMesh sphere = fine_sphere();
  for (const std::string& id : make_ids(2)) geometry::write_obj(sample_file(id, "mesh.obj"), sphere);
  const geometry::SignedDistance exact(geometry::read_mesh(sample_file(make_ids(2)[0], "mesh.obj")));

  PairSample band = PairDataset(opts(400)).get(0);
  auto o = opts(400);
  o.uniform_fraction(0.25);
  PairDataset mixed_set(o);
  PairSample mixed = mixed_set.get(0);
  EXPECT_TRUE(mixed_set.get(0).sdf.equal(mixed.sdf));  // the kept distance tree answers alike
  EXPECT_TRUE(mixed.points.slice(0, 0, 300).equal(band.points.slice(0, 0, 300)));
  const auto u = mixed.points.slice(0, 300), du = mixed.sdf.slice(0, 300);
  EXPECT_TRUE(mixed.sdf_box.slice(0, 300).equal(du));
  EXPECT_LE(u.abs().max().item<float>(), 1.0f);
  int outside = 0;
  for (int64_t i = 0; i < 100; ++i) {
    const Eigen::Vector3d q(u[i][0].item<float>(), u[i][1].item<float>(), u[i][2].item<float>());
    EXPECT_NEAR(du[i].item<float>(), exact(q), 1e-5);
    EXPECT_NEAR(du[i].item<float>(), q.norm() - 0.5, 2e-3);  // the tessellation's sagitta
    outside += du[i].item<float>() > 0.1f;
  }
  EXPECT_GT(outside, 50);  // most of the cube is far outside the sphere: the far field

  // Clamped: the same points, d clamped (the band's untouched).
  auto oc = o;
  oc.uniform_clamp(0.1);
  PairSample clamped = PairDataset(oc).get(0);
  EXPECT_TRUE(clamped.points.equal(mixed.points));
  EXPECT_TRUE(clamped.sdf.slice(0, 0, 300).equal(mixed.sdf.slice(0, 0, 300)));
  EXPECT_TRUE(clamped.sdf.slice(0, 300).equal(du.clamp(-0.1, 0.1)));

  // Augmented: the points are mapped and d scaled like the band's.
  o.augment(AugmentOptions().enabled(true).flip_prob(0.0).scale_min(0.8).scale_max(0.8).translate(false));
  PairSample scaled = PairDataset(o).get(0);
  EXPECT_TRUE(torch::allclose(scaled.points, 0.8f * mixed.points, 0, 1e-6));
  EXPECT_TRUE(torch::allclose(scaled.sdf, 0.8f * mixed.sdf, 0, 1e-6));

  // PIFu's sampling: surface points moved by N(0, sigma^2) per axis, then
  // uniform ones; on a sphere the offsets' radial part is d ~ N(0, sigma^2).
  auto os = opts(400);
  os.surface_fraction(0.75).uniform_fraction(0.25).surface_sigma(0.02);
  PairSample pifu = PairDataset(os).get(0);
  const auto sp = pifu.points.slice(0, 0, 300), sd = pifu.sdf.slice(0, 0, 300);
  EXPECT_TRUE(pifu.sdf_box.equal(pifu.sdf));
  double sum = 0, sum2 = 0;
  for (int64_t i = 0; i < 300; ++i) {
    const Eigen::Vector3d q(sp[i][0].item<float>(), sp[i][1].item<float>(), sp[i][2].item<float>());
    EXPECT_NEAR(sd[i].item<float>(), exact(q), 1e-5);
    sum += sd[i].item<float>(), sum2 += sd[i].item<float>() * sd[i].item<float>();
  }
  const double mean = sum / 300, sdev = std::sqrt(sum2 / 300 - mean * mean);
  EXPECT_NEAR(mean, 0.0, 0.004);  // 3 standard errors of the mean
  EXPECT_NEAR(sdev, 0.02, 0.003);
  EXPECT_GT(pifu.sdf.slice(0, 300).abs().min().item<float>(), 0.0f);
  int far = 0;
  for (int64_t i = 300; i < 400; ++i) far += std::abs(pifu.sdf[i].item<float>()) > 0.1f;
  EXPECT_GT(far, 50);  // the last quarter is uniform in the cube

  auto bad = opts(400);
  bad.uniform_fraction(1.0);
  EXPECT_NE(error_of([&] { PairDataset check(bad); }).find("uniform_fraction is 1"), std::string::npos);
  bad.uniform_fraction(0.5).surface_fraction(0.6);
  EXPECT_NE(error_of([&] { PairDataset check(bad); }).find("surface_fraction is 0.6"), std::string::npos);
  fs::remove(sample_file(make_ids(2)[1], "mesh.obj"));
  EXPECT_NE(error_of([&] { PairDataset(o).get(1); }).find("mesh.obj: missing"), std::string::npos);
}

// mesh_cache_mb: the meshes kept for uniform and surface points stay within
// the budget, and the points and distances are the same whether a sample's
// mesh was kept or built again (no budget, none kept, room for one).
TEST_F(PairDatasetTest, MeshCacheKeepsMeshesWithinItsBudgetAndThePointsAlike) {
  write_dataset(root_, make_ids(3));
  for (const std::string& id : make_ids(3)) geometry::write_obj(sample_file(id, "mesh.obj"), fine_sphere());
  auto o = opts(400).augment(AugmentOptions().enabled(true));
  o.uniform_fraction(0.2).surface_fraction(0.3).uniform_clamp(0.1);
  PairDataset all(o), none(PairDatasetOptions(o).mesh_cache_mb(0));
  const size_t one = [&] {
    PairDataset probe(o);
    probe.load(0, 0);
    return probe.kept_mesh_bytes();
  }();
  // the sphere's 9024 triangles: about 400 bytes each (SignedDistance::memory_bytes)
  EXPECT_GT(one, 9024u * 300);
  EXPECT_LT(one, 9024u * 700);
  const int64_t room_for_one = static_cast<int64_t>((one + (1u << 20) - 1) >> 20);  // MiB, rounded up
  ASSERT_LT(size_t(room_for_one) << 20, 2 * one) << "the budget must hold one mesh, not two";
  PairDataset budget(PairDatasetOptions(o).mesh_cache_mb(room_for_one));
  for (int64_t e : {0, 1})
    for (size_t i = 0; i < 3; ++i) {
      const PairSample a = all.load(i, e), b = none.load(i, e), c = budget.load(i, e);
      EXPECT_TRUE(torch::equal(a.points, b.points) && torch::equal(a.sdf, b.sdf) && torch::equal(a.sdf_box, b.sdf_box))
          << "item " << i << " epoch " << e;
      EXPECT_TRUE(torch::equal(a.points, c.points) && torch::equal(a.sdf, c.sdf)) << "item " << i << " epoch " << e;
    }
  EXPECT_EQ(all.kept_meshes(), 3u);
  EXPECT_EQ(all.kept_mesh_bytes(), 3 * one);
  EXPECT_EQ(none.kept_meshes(), 0u);
  EXPECT_EQ(none.kept_mesh_bytes(), 0u);
  EXPECT_EQ(budget.kept_meshes(), 1u);
  EXPECT_LE(budget.kept_mesh_bytes(), size_t(room_for_one) << 20);
  // A kept mesh no longer needs its file; one built at each use does.
  fs::remove(sample_file(make_ids(3)[0], "mesh.obj"));
  EXPECT_TRUE(torch::equal(all.load(0, 5).sdf, budget.load(0, 5).sdf));
  EXPECT_NE(error_of([&] { none.load(0, 5); }).find("mesh.obj: missing"), std::string::npos);
  EXPECT_NE(error_of([&] { PairDataset check(PairDatasetOptions(o).mesh_cache_mb(-2)); }).find("mesh_cache_mb is -2"),
            std::string::npos);
}

TEST_F(PairDatasetTest, ScaleAndTranslateKeepTheSphereSdfExact) {
  write_dataset(root_, make_ids(2));
  PairDataset plain(opts());
  auto o = opts();
  o.augment(AugmentOptions().enabled(true).flip_prob(0.0).scale_min(0.8).scale_max(0.8).translate(false));
  PairSample p = plain.get(0), s = PairDataset(o).get(0);
  EXPECT_TRUE(torch::allclose(s.points, 0.8f * p.points, 0, 1e-6));
  EXPECT_TRUE(torch::allclose(s.sdf, 0.8f * p.sdf, 0, 1e-7));
  EXPECT_TRUE(torch::allclose(s.sdf_box, 0.8f * p.sdf_box, 0, 1e-7));
  // The transformed sphere has radius 0.4: d' is its exact SDF.
  EXPECT_LT((s.points.norm(2, 1) - 0.4 - s.sdf).abs().max().item<float>(), 1e-5f);

  // Random similarity: sphere centre (tx, ty, 0), radius 0.5 s, for many draws.
  auto o2 = opts();
  o2.augment(AugmentOptions().enabled(true));
  PairDataset aug(o2);
  std::set<float> scales;
  bool any_flip = false, any_plain = false;
  for (int64_t epoch = 0; epoch < 12; ++epoch) {
    PairSample a = aug.load(1, epoch);
    auto m = a.augmentation;
    const float fs = m[0][0].item<float>(), sc = m[1][1].item<float>();
    const float tx = m[0][3].item<float>(), ty = m[1][3].item<float>();
    EXPECT_FLOAT_EQ(std::abs(fs), sc);
    EXPECT_GE(sc, 0.9f);
    EXPECT_LE(sc, 1.1f);
    EXPECT_LE(std::abs(tx), 0.2f + 1e-6f);
    EXPECT_LE(std::abs(ty), 0.2f + 1e-6f);
    EXPECT_FLOAT_EQ(m[2][2].item<float>(), sc);
    scales.insert(sc);
    (fs < 0 ? any_flip : any_plain) = true;
    auto centre = torch::tensor({tx, ty, 0.f});
    EXPECT_LT(((a.points - centre).norm(2, 1) - 0.5f * sc - a.sdf).abs().max().item<float>(), 2e-5f);
    // Points are the original rows mapped by the matrix.
    PairSample p0 = plain.load(1, epoch);
    auto homo = torch::cat({p0.points, torch::ones({p0.points.size(0), 1})}, 1);
    auto mapped = torch::matmul(homo, m.transpose(0, 1)).slice(1, 0, 3);
    EXPECT_TRUE(torch::allclose(mapped, a.points, 0, 1e-5));
    EXPECT_TRUE(torch::allclose(a.sdf, sc * p0.sdf, 0, 1e-6));
  }
  EXPECT_GT(scales.size(), 8u);
  EXPECT_TRUE(any_flip && any_plain);
}

TEST_F(PairDatasetTest, ProjectedSurfacePointsSeeTheSameColourAndLabel) {
  write_dataset(root_, make_ids(2));
  PairDataset plain(opts(6000));
  auto o = opts(6000);
  o.augment(AugmentOptions().enabled(true).scale_min(0.85).scale_max(1.15));
  PairDataset aug(o);
  for (int64_t epoch = 0; epoch < 6; ++epoch) {
    PairSample p = plain.load(0, epoch), a = aug.load(0, epoch);
    const float fs = a.augmentation[0][0].item<float>();
    auto surf = p.sdf.abs() < 1e-4;  // points on the sphere (the file's surface rows)
    auto pp = p.points.index({surf}), ap = a.points.index({surf});
    ASSERT_GT(pp.size(0), 200);
    // Keep points whose augmented projection is well inside the frame.
    auto uv = uv_of(ap, a.calib);
    auto inside = (uv.abs() < 0.9).all(1);
    pp = pp.index({inside});
    ap = ap.index({inside});
    auto col_p = sample_at(p.image, pp, p.calib, false), col_a = sample_at(a.image, ap, a.calib, false);
    // A linear gradient survives bilinear resampling up to 8-bit rounding.
    EXPECT_LT((col_p - col_a).abs().max().item<float>(), 3.5f / 127.5f) << "epoch " << epoch;
    // Labels where the original is constant over 5x5 pixels must agree exactly.
    auto lab_p = sample_at(p.parsing.unsqueeze(0), pp, p.calib, true)[0];
    auto lab_a = sample_at(a.parsing.unsqueeze(0), ap, a.calib, true)[0];
    auto uvp = uv_of(pp, p.calib);
    auto lbl = p.parsing.accessor<int64_t, 2>();
    int compared = 0, swapped = 0;
    for (int64_t i = 0; i < pp.size(0); ++i) {
      const int c = static_cast<int>(std::lround((uvp[i][0].item<float>() + 1) / 2 * (kRes - 1)));
      const int r = static_cast<int>(std::lround((uvp[i][1].item<float>() + 1) / 2 * (kRes - 1)));
      bool stable = true;
      for (int dr = -2; dr <= 2 && stable; ++dr)
        for (int dc = -2; dc <= 2 && stable; ++dc) {
          const int rr = std::clamp(r + dr, 0, kRes - 1), cc = std::clamp(c + dc, 0, kRes - 1);
          stable = lbl[rr][cc] == lbl[r][c];
        }
      if (!stable) continue;
      ++compared;
      const int want = fs < 0 ? flip_label(static_cast<int>(lab_p[i].item<float>()))
                              : static_cast<int>(lab_p[i].item<float>());
      swapped += want != static_cast<int>(lab_p[i].item<float>());
      ASSERT_EQ(static_cast<int>(lab_a[i].item<float>()), want) << "epoch " << epoch << " point " << i;
    }
    EXPECT_GT(compared, 100) << "epoch " << epoch;
    if (fs < 0) EXPECT_GT(swapped, 0);
    // Mask and input follow the warped labels.
    EXPECT_TRUE(torch::equal(a.input.slice(0, 0, 3) * (1 - a.mask), torch::zeros_like(a.input.slice(0, 0, 3))));
  }
}

// The trainer loads only what each stage reads (kPairInput | kPairPoints for
// the SDF stages, kPairImage | kPairMask | kPairNormals for the normal nets):
// those fields must be the ones every field gives, bit for bit, under
// augmentation, face columns and uniform points, and the others undefined.
TEST_F(PairDatasetTest, FieldsFillOnlyTheirTensorsBitForBit) {
  write_dataset(root_, make_ids(3));
  for (const std::string& id : make_ids(3)) geometry::write_obj(sample_file(id, "mesh.obj"), fine_sphere());
  auto o = opts(300);
  o.augment(AugmentOptions().enabled(true)).face_columns(true).uniform_fraction(0.2).uniform_clamp(0.04);
  PairDataset all(o);
  using Field = at::Tensor PairSample::*;
  const std::vector<std::pair<uint32_t, std::vector<Field>>> cases = {
      {kPairInput | kPairPoints, {&PairSample::input, &PairSample::points, &PairSample::sdf, &PairSample::sdf_box}},
      {kPairImage | kPairMask | kPairNormals,
       {&PairSample::image, &PairSample::mask, &PairSample::normal_front, &PairSample::normal_back}},
      {kPairParsing, {&PairSample::parsing}},
      {kPairPoints, {&PairSample::points, &PairSample::sdf, &PairSample::sdf_box}},
  };
  const std::vector<Field> every = {&PairSample::input,  &PairSample::image,        &PairSample::mask,
                                    &PairSample::parsing, &PairSample::points,      &PairSample::sdf,
                                    &PairSample::sdf_box, &PairSample::normal_front, &PairSample::normal_back};
  for (const auto& [fields, filled] : cases) {
    auto of = o;
    of.fields(fields);
    of.cache_mb(fields == kPairPoints ? 64 : 0);  // and from the decoded-sample cache
    PairDataset some(of);
    for (int64_t epoch : {0, 3})
      for (size_t i = 0; i < 3; ++i) {
        const PairSample a = all.load(i, epoch), b = some.load(i, epoch), again = some.load(i, epoch);
        for (Field f : every) {
          const bool want = std::find(filled.begin(), filled.end(), f) != filled.end();
          ASSERT_EQ((b.*f).defined(), want) << "fields " << fields << " item " << i;
          if (want) {
            EXPECT_TRUE(torch::equal(b.*f, a.*f)) << "fields " << fields << " item " << i << " epoch " << epoch;
            EXPECT_TRUE(torch::equal(again.*f, a.*f));
          }
        }
        EXPECT_TRUE(torch::equal(b.calib, a.calib));
        EXPECT_TRUE(torch::equal(b.augmentation, a.augmentation));
        EXPECT_EQ(b.id, a.id);
      }
    // A batch of such samples leaves the others undefined; a mix is refused by name.
    const PairBatch batch = collate({some.get(0), some.get(1)});
    EXPECT_EQ(batch.input.defined(), (fields & kPairInput) != 0);
    EXPECT_EQ(batch.normal_back.defined(), (fields & kPairNormals) != 0);
    EXPECT_TRUE(batch.calib.defined());
    const PairBatch part = slice_batch(batch, 1, 2);
    EXPECT_EQ(part.image.defined(), (fields & kPairImage) != 0);
  }
  auto oi = o;
  oi.fields(kPairImage);
  const std::string msg = error_of([&] { collate({PairDataset(oi).get(0), all.get(1)}); });
  EXPECT_NE(msg.find("collate: sample 's1000' has no input, sample 's1001' has one"), std::string::npos) << msg;
  for (uint32_t bad : {0u, kAllPairFields + 1}) {
    auto ob = o;
    ob.fields(bad);
    const std::string m = error_of([&] { PairDataset ds(ob); });
    EXPECT_NE(m.find("PairDatasetOptions::fields is " + std::to_string(bad)), std::string::npos) << m;
  }
  // Undecoded files are still checked at construction.
  auto on = o;
  on.fields(kPairPoints);
  fs::remove(sample_file("s1001", "normal_back.png"));
  EXPECT_NE(error_of([&] { PairDataset ds(on); }).find(sample_file("s1001", "normal_back.png") + ": missing file"),
            std::string::npos);
}

TEST_F(PairDatasetTest, CollateStacksEveryField) {
  write_dataset(root_, make_ids(3));
  PairDataset ds(opts(100));
  std::vector<PairSample> v = {ds.get(2), ds.get(0), ds.get(1)};
  PairBatch b = collate(v);
  EXPECT_EQ(b.size(), 3);
  EXPECT_EQ(b.input.sizes().vec(), (std::vector<int64_t>{3, 4, kRes, kRes}));
  EXPECT_EQ(b.image.sizes().vec(), (std::vector<int64_t>{3, 3, kRes, kRes}));
  EXPECT_EQ(b.mask.sizes().vec(), (std::vector<int64_t>{3, 1, kRes, kRes}));
  EXPECT_EQ(b.parsing.sizes().vec(), (std::vector<int64_t>{3, kRes, kRes}));
  EXPECT_EQ(b.parsing.scalar_type(), torch::kInt64);
  EXPECT_EQ(b.points.sizes().vec(), (std::vector<int64_t>{3, 100, 3}));
  EXPECT_EQ(b.sdf.sizes().vec(), (std::vector<int64_t>{3, 100}));
  EXPECT_EQ(b.sdf_box.sizes().vec(), (std::vector<int64_t>{3, 100}));
  EXPECT_EQ(b.normal_front.sizes().vec(), (std::vector<int64_t>{3, 3, kRes, kRes}));
  EXPECT_EQ(b.normal_back.sizes().vec(), (std::vector<int64_t>{3, 3, kRes, kRes}));
  EXPECT_EQ(b.calib.sizes().vec(), (std::vector<int64_t>{3, 4, 4}));
  EXPECT_EQ(b.augmentation.sizes().vec(), (std::vector<int64_t>{3, 4, 4}));
  EXPECT_TRUE(torch::equal(b.index, torch::tensor({2, 0, 1}, torch::kInt64)));
  EXPECT_EQ(b.ids, (std::vector<std::string>{"s1002", "s1000", "s1001"}));
  for (int i = 0; i < 3; ++i) {
    EXPECT_TRUE(torch::equal(b.input[i], v[i].input));
    EXPECT_TRUE(torch::equal(b.points[i], v[i].points));
    EXPECT_TRUE(torch::equal(b.parsing[i], v[i].parsing));
  }
  v[1] = PairDataset(opts(99)).get(0);
  const std::string msg = error_of([&] { collate(v); });
  EXPECT_NE(msg.find("points of sample 's1000' is [99, 3]"), std::string::npos) << msg;
  EXPECT_NE(msg.find("expected [100, 3]"), std::string::npos) << msg;
  EXPECT_NE(error_of([] { collate({}); }).find("empty batch"), std::string::npos);
}

TEST_F(PairDatasetTest, SliceBatchIsTheBatchOfThoseSamples) {
  write_dataset(root_, make_ids(3));
  PairDataset ds(opts(100));
  const PairBatch b = collate({ds.get(2), ds.get(0), ds.get(1)});
  const PairBatch s = slice_batch(b, 1, 3), whole = collate({ds.get(0), ds.get(1)});
  EXPECT_EQ(s.ids, whole.ids);
  for (at::Tensor PairBatch::*f : {&PairBatch::input, &PairBatch::image, &PairBatch::mask, &PairBatch::parsing,
                                   &PairBatch::points, &PairBatch::sdf, &PairBatch::sdf_box, &PairBatch::normal_front,
                                   &PairBatch::normal_back, &PairBatch::calib, &PairBatch::augmentation,
                                   &PairBatch::index})
    EXPECT_TRUE(torch::equal(s.*f, whole.*f));
  EXPECT_NE(error_of([&] { slice_batch(b, 2, 4); }).find("items [2, 4) of a batch of 3"), std::string::npos);
  EXPECT_NE(error_of([&] { slice_batch(b, 1, 1); }).find("items [1, 1)"), std::string::npos);
}

TEST_F(PairDatasetTest, LoaderVisitsEverySampleOncePerEpochInSeededOrder) {
  write_dataset(root_, make_ids(7));
  auto o = opts(50);
  o.augment(AugmentOptions().enabled(true));
  PairDataset ds(o);
  PairDataLoader loader = make_data_loader(ds, 2, 2, /*shuffle=*/true, /*seed=*/11);
  EXPECT_EQ(loader.batches_per_epoch(), 4u);
  std::vector<std::vector<int64_t>> orders;
  for (int64_t epoch = 0; epoch < 4; ++epoch) {
    loader.start_epoch(epoch);
    std::vector<int64_t> order;
    size_t batches = 0;
    while (auto batch = loader.next()) {
      ++batches;
      ASSERT_EQ(batch->points.size(1), 50);
      for (int64_t i = 0; i < batch->size(); ++i) {
        const int64_t idx = batch->index[i].item<int64_t>();
        order.push_back(idx);
        EXPECT_EQ(batch->ids[i], ds.id(idx));
        // Workers load with the epoch set: same content as a direct load.
        PairSample direct = ds.load(idx, epoch);
        EXPECT_TRUE(torch::equal(batch->points[i], direct.points));
        EXPECT_TRUE(torch::equal(batch->input[i], direct.input));
      }
    }
    EXPECT_EQ(batches, 4u);
    EXPECT_FALSE(loader.next().has_value());  // stays exhausted
    std::vector<int64_t> sorted = order;
    std::sort(sorted.begin(), sorted.end());
    EXPECT_EQ(sorted, (std::vector<int64_t>{0, 1, 2, 3, 4, 5, 6})) << "epoch " << epoch;
    std::vector<size_t> expect = SeededShuffleSampler::epoch_order(7, true, 11, epoch);
    EXPECT_EQ(order, std::vector<int64_t>(expect.begin(), expect.end()));
    orders.push_back(order);
  }
  EXPECT_TRUE(orders[0] != orders[1] || orders[1] != orders[2] || orders[2] != orders[3]);

  // Same seed, new loader (0 workers): same order and content for an epoch.
  PairDataset ds2(o);
  PairDataLoader again = make_data_loader(ds2, 3, 0, true, 11);
  again.start_epoch(2);
  std::vector<int64_t> order2;
  while (auto batch = again.next())
    for (int64_t i = 0; i < batch->size(); ++i) order2.push_back(batch->index[i].item<int64_t>());
  EXPECT_EQ(order2, orders[2]);

  // Unshuffled: in order; an abandoned epoch does not block the next one.
  PairDataLoader seq = make_data_loader(ds, 3, 2, false, 0, /*drop_last=*/true);
  EXPECT_EQ(seq.batches_per_epoch(), 2u);
  seq.start_epoch(0);
  auto first = seq.next();
  ASSERT_TRUE(first.has_value());
  EXPECT_TRUE(torch::equal(first->index, torch::tensor({0, 1, 2}, torch::kInt64)));
  seq.start_epoch(1);
  size_t n = 0;
  while (auto batch = seq.next()) n += batch->size();
  EXPECT_EQ(n, 6u);

  PairDataLoader unstarted = make_data_loader(ds, 2, 0, false, 0);
  EXPECT_NE(error_of([&] { unstarted.next(); }).find("start_epoch"), std::string::npos);
}

// A distributed run's shards: at world W and per-rank batch b, rank r's k-th
// batch is the r-th slice of the single-process run's k-th batch of b * W, so
// the ranks together see exactly what one process sees, disjointly.
TEST_F(PairDatasetTest, ShardsSplitEachGlobalBatchDisjointly) {
  write_dataset(root_, make_ids(11));
  PairDataset ds(opts(20));
  for (size_t world : {2u, 3u}) {
    PairDataLoader single = make_data_loader(ds, 2 * world, 1, true, 7, true);
    std::vector<PairDataLoader> ranks;
    for (size_t r = 0; r < world; ++r) ranks.push_back(make_data_loader(ds, 2, r % 2, true, 7, true, {r, world}));
    for (auto& l : ranks) EXPECT_EQ(l.batches_per_epoch(), single.batches_per_epoch()) << "world " << world;
    for (int64_t epoch : {0, 3}) {
      single.start_epoch(epoch);
      for (auto& l : ranks) l.start_epoch(epoch);
      size_t batches = 0;
      while (auto whole = single.next()) {
        ++batches;
        for (size_t r = 0; r < world; ++r) {
          auto part = ranks[r].next();
          ASSERT_TRUE(part.has_value()) << "rank " << r << ", batch " << batches;
          EXPECT_TRUE(torch::equal(part->index, whole->index.slice(0, 2 * r, 2 * r + 2)));
          EXPECT_TRUE(torch::equal(part->points, whole->points.slice(0, 2 * r, 2 * r + 2)))
              << "the same draws at any world size";
        }
      }
      EXPECT_EQ(batches, 11 / (2 * world));
      for (auto& l : ranks) EXPECT_FALSE(l.next().has_value()) << "no short global batch";
    }
  }
  const std::string msg = error_of([&] { make_data_loader(ds, 2, 0, true, 7, false, {0, 2}); });
  EXPECT_NE(msg.find("needs drop_last"), std::string::npos) << msg;
  EXPECT_NE(error_of([&] { make_data_loader(ds, 2, 0, true, 7, true, {2, 2}); }).find("rank 2 of world 2"),
            std::string::npos);
}

TEST_F(PairDatasetTest, WorkerErrorsSurfaceAsRafareErrors) {
  write_dataset(root_, make_ids(4));
  write_text(root_ / "samples" / "s1002" / "image.png", "not a png");
  PairDataset ds(opts(10));
  PairDataLoader loader = make_data_loader(ds, 1, 2, false, 0);
  loader.start_epoch(0);
  const std::string msg = error_of([&] {
    while (loader.next()) {
    }
  });
  EXPECT_NE(msg.find(sample_file("s1002", "image.png")), std::string::npos) << msg;
  EXPECT_NE(msg.find("cannot decode"), std::string::npos) << msg;
  loader.start_epoch(1);  // drains the failed epoch

  // A caller that catches the error and goes on gets every other sample once.
  for (size_t workers : {0, 2}) {
    PairDataLoader l = make_data_loader(ds, 1, workers, true, 3);
    l.start_epoch(0);
    std::multiset<std::string> seen;
    int errors = 0;
    for (;;) {
      try {
        auto batch = l.next();
        if (!batch) break;
        seen.insert(batch->ids[0]);
      } catch (const Error&) {
        ++errors;
      }
    }
    EXPECT_EQ(errors, 1) << workers << " workers";
    EXPECT_EQ(seen, (std::multiset<std::string>{"s1000", "s1001", "s1003"})) << workers << " workers";
  }
}

TEST_F(PairDatasetTest, ErrorsNameTheFileAndWhatWasWrong) {
  const auto ids = make_ids(2);
  write_dataset(root_, ids);
  const std::string id = ids[1];
  auto load = [&] { PairDataset(opts()).get(1); };

  // Missing file: caught at construction.
  fs::rename(sample_file(id, "image.png"), sample_file(id, "image.bak"));
  std::string msg = error_of([&] { PairDataset ds(opts()); });
  EXPECT_NE(msg.find(sample_file(id, "image.png") + ": missing file"), std::string::npos) << msg;
  fs::rename(sample_file(id, "image.bak"), sample_file(id, "image.png"));

  // Corrupt PNG (garbage and truncated).
  fs::copy_file(sample_file(id, "image.png"), sample_file(id, "image.bak"));
  write_text(sample_file(id, "image.png"), "\x89PNG garbage");
  msg = error_of(load);
  EXPECT_NE(msg.find(sample_file(id, "image.png") + ": cannot decode the PNG"), std::string::npos) << msg;
  {
    std::ifstream in(sample_file(id, "image.bak"), std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    write_text(sample_file(id, "image.png"), bytes.substr(0, bytes.size() / 2));
  }
  msg = error_of(load);
  EXPECT_NE(msg.find(sample_file(id, "image.png")), std::string::npos) << msg;
  fs::rename(sample_file(id, "image.bak"), sample_file(id, "image.png"));

  // Wrong image size.
  cv::imwrite(sample_file(id, "normal_back.png"), cv::Mat(32, 48, CV_8UC3, cv::Scalar::all(0)));
  msg = error_of(load);
  EXPECT_NE(msg.find(sample_file(id, "normal_back.png") + ": image is 48x32 (W x H), expected a square image"),
            std::string::npos)
      << msg;
  write_sample(root_, id, 1);

  // Wrong channel count.
  cv::imwrite(sample_file(id, "parsing.png"), cv::Mat(kRes, kRes, CV_8UC3, cv::Scalar::all(1)));
  msg = error_of(load);
  EXPECT_NE(msg.find(sample_file(id, "parsing.png") + ": PNG has 3 channel(s), expected 1"), std::string::npos)
      << msg;
  // Label out of range.
  cv::imwrite(sample_file(id, "parsing.png"), cv::Mat(kRes, kRes, CV_8UC1, cv::Scalar::all(19)));
  msg = error_of(load);
  EXPECT_NE(msg.find(sample_file(id, "parsing.png") + ": label 19 found"), std::string::npos) << msg;
  write_sample(root_, id, 1);

  // NPY of shape [N, 4] and of dtype float64.
  write_npy<float>(sample_file(id, "sdf_samples.npy"), std::vector<float>(40, 0.f), {10, 4});
  msg = error_of(load);
  EXPECT_NE(msg.find(sample_file(id, "sdf_samples.npy") + ": NPY shape is [10, 4], expected [N, 5]"),
            std::string::npos)
      << msg;
  write_npy<double>(sample_file(id, "sdf_samples.npy"), std::vector<double>(50, 0.0), {10, 5});
  msg = error_of(load);
  EXPECT_NE(msg.find(sample_file(id, "sdf_samples.npy") + ": NPY dtype is '<f8', expected '<f4'"),
            std::string::npos)
      << msg;
  std::vector<float> nan_rows(50, 0.f);
  nan_rows[17] = std::nanf("");
  write_npy<float>(sample_file(id, "sdf_samples.npy"), nan_rows, {10, 5});
  msg = error_of(load);
  EXPECT_NE(msg.find("row 3 column 2 is not finite"), std::string::npos) << msg;
  write_sample(root_, id, 1);

  // meta.json that does not parse, or names another sample.
  write_text(sample_file(id, "meta.json"), "{\"id\": ");
  msg = error_of(load);
  EXPECT_NE(msg.find(sample_file(id, "meta.json") + ": not valid JSON"), std::string::npos) << msg;
  write_text(sample_file(id, "meta.json"), "{\"id\": \"other\"}");
  msg = error_of(load);
  EXPECT_NE(msg.find("\"id\" is \"other\", expected the folder name \"" + id + "\""), std::string::npos) << msg;
  write_sample(root_, id, 1);
  EXPECT_NO_THROW(load());

  // Dataset-level: resolution, split file, duplicate and unknown ids, options.
  write_text(root_ / "dataset.yaml", "resolution: one\n");
  msg = error_of([&] { PairDataset ds(opts()); });
  EXPECT_NE(msg.find((root_ / "dataset.yaml").string() + ": resolution is 'one', expected an integer"),
            std::string::npos)
      << msg;
  write_dataset(root_, ids);
  msg = error_of([&] { PairDataset ds(opts().split("holdout")); });
  EXPECT_NE(msg.find((root_ / "splits" / "holdout.txt").string() + ": split file not found"), std::string::npos)
      << msg;
  write_text(root_ / "splits" / "dup.txt", ids[0] + "\n\n" + ids[0] + "\n");
  msg = error_of([&] { PairDataset ds(opts().split("dup")); });
  EXPECT_NE(msg.find("line 3: duplicate id '" + ids[0] + "' (first on line 1)"), std::string::npos) << msg;
  write_text(root_ / "splits" / "ghost.txt", "nobody\n");
  msg = error_of([&] { PairDataset ds(opts().split("ghost")); });
  EXPECT_NE(msg.find((root_ / "samples" / "nobody").string() + ": sample folder not found"), std::string::npos)
      << msg;
  msg = error_of([&] { PairDataset ds(opts().points_per_item(0)); });
  EXPECT_NE(msg.find("points_per_item is 0, expected >= 1"), std::string::npos) << msg;
  msg = error_of([&] { PairDataset ds(opts().augment(AugmentOptions().scale_min(1.2).scale_max(1.1))); });
  EXPECT_NE(msg.find("scale_min <= scale_max"), std::string::npos) << msg;
  EXPECT_NE(error_of([&] { PairDataset(opts()).id(5); }).find("index 5 out of range"), std::string::npos);
}

TEST_F(PairDatasetTest, SkipBadSamplesDropsAndReportsThem) {
  const auto ids = make_ids(8);
  write_dataset(root_, ids);
  fs::remove(sample_file(ids[0], "image.png"));                                     // missing
  write_text(sample_file(ids[2], "parsing.png"), "garbage");                         // corrupt
  write_npy<float>(sample_file(ids[3], "sdf_samples.npy"), std::vector<float>(8, 0.f), {2, 4});  // shape
  write_npy<double>(sample_file(ids[4], "sdf_samples.npy"), std::vector<double>(10, 0.0), {2, 5});  // dtype
  cv::imwrite(sample_file(ids[6], "image.png"), cv::Mat(32, 48, CV_8UC3, cv::Scalar::all(9)));    // not square

  // Without skipping, construction only sees the missing file.
  EXPECT_NE(error_of([&] { PairDataset ds(opts()); }).find("image.png: missing file"), std::string::npos);

  PairDataset ds(opts().skip_bad_samples(true));
  EXPECT_EQ(ds.skipped(), 5u);
  ASSERT_EQ(ds.size().value(), 3u);
  EXPECT_EQ(ds.ids(), (std::vector<std::string>{ids[1], ids[5], ids[7]}));
  const auto& sk = ds.skipped_samples();
  ASSERT_EQ(sk.size(), 5u);
  const std::vector<std::pair<std::string, std::string>> want = {
      {ids[0], "image.png: missing file"},
      {ids[2], "parsing.png: cannot decode"},
      {ids[3], "NPY shape is [2, 4], expected [N, 5]"},
      {ids[4], "NPY dtype is '<f8', expected '<f4'"},
      {ids[6], "image.png: image is 48x32 (W x H), expected a square image"}};
  for (size_t i = 0; i < want.size(); ++i) {
    EXPECT_EQ(sk[i].id, want[i].first);
    EXPECT_NE(sk[i].reason.find(want[i].second), std::string::npos) << sk[i].reason;
    EXPECT_NE(sk[i].reason.find(want[i].first), std::string::npos) << sk[i].reason;  // path names the sample
  }
  for (size_t i = 0; i < 3; ++i) EXPECT_NO_THROW(ds.get(i));
  EXPECT_EQ(ds.get(1).id, ids[5]);

  // All bad: an error, not an empty dataset.
  write_text(root_ / "splits" / "bad.txt", ids[2] + "\n" + ids[3] + "\n");
  const std::string msg = error_of([&] { PairDataset d(opts().split("bad").skip_bad_samples(true)); });
  EXPECT_NE(msg.find("split 'bad' has no samples left after skipping 2 bad one(s)"), std::string::npos) << msg;
}

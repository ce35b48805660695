#include "rafare/render/shading.h"

#include <gtest/gtest.h>

#include <cmath>

#include "rafare/core/error.h"
#include "rafare/render/renderer.h"
#include "tests/render/meshes.h"

using namespace rafare::render;

namespace {

// 8x8 texels in 4x4 checks: check (i, j) (i = column, j = row from the top) is
// white when (i + j) is even, black otherwise; the bottom-left check is red.
cv::Mat checkerboard(int texels = 8, int check = 2) {
  cv::Mat t(texels, texels, CV_8UC3);
  for (int r = 0; r < texels; ++r)
    for (int c = 0; c < texels; ++c) {
      const int i = c / check, j = r / check;
      t.at<cv::Vec3b>(r, c) = ((i + j) % 2 == 0) ? cv::Vec3b(255, 255, 255) : cv::Vec3b(0, 0, 0);
      if (i == 0 && j == texels / check - 1) t.at<cv::Vec3b>(r, c) = cv::Vec3b(0, 0, 255);  // BGR red
    }
  return t;
}

}  // namespace

TEST(Texture, BilinearLookupAtTexelCentresAndBetween) {
  cv::Mat t(2, 2, CV_8UC3);
  t.at<cv::Vec3b>(0, 0) = {0, 0, 0};      // top-left
  t.at<cv::Vec3b>(0, 1) = {0, 0, 200};    // top-right, red 200
  t.at<cv::Vec3b>(1, 0) = {100, 0, 0};    // bottom-left, blue 100
  t.at<cv::Vec3b>(1, 1) = {100, 0, 200};  // bottom-right
  // uv (0.25, 0.25) is the bottom-left texel centre.
  EXPECT_TRUE(sample_texture(t, {0.25f, 0.25f}).isApprox(Eigen::Vector3f(0, 0, 100 / 255.f)));
  EXPECT_TRUE(sample_texture(t, {0.75f, 0.75f}).isApprox(Eigen::Vector3f(200 / 255.f, 0, 0)));
  // Half-way between all four texels.
  EXPECT_TRUE(sample_texture(t, {0.5f, 0.5f}).isApprox(Eigen::Vector3f(100 / 255.f, 0, 50 / 255.f)));
  // Beyond the edge: clamped to the edge texels.
  EXPECT_TRUE(sample_texture(t, {-1.f, 2.f}).isApprox(Eigen::Vector3f(0, 0, 0)));
  EXPECT_THROW(sample_texture(cv::Mat(), {0.5f, 0.5f}), rafare::Error);
  EXPECT_THROW(sample_texture(cv::Mat(2, 2, CV_8UC1), {0.5f, 0.5f}), rafare::Error);
}

TEST(Texture, CheckerboardRendersWithObjUvOrientation) {
  const int W = 128, H = 128;
  RenderOptions opt;
  opt.texture = checkerboard();
  opt.lighting.model = Lighting::Model::kUnlit;
  const auto mesh = test::grid_plane(4, -1, 1, -1, 1);  // uv (0,0) at the bottom-left corner
  const RenderOutputs o = render(mesh, OrthographicCamera(W, H), opt);
  int checked = 0;
  for (int r = 0; r < H; ++r)
    for (int c = 0; c < W; ++c) {
      const double u = double(c) / (W - 1), v = 1.0 - double(r) / (H - 1);
      // Skip the bilinear blend within half a texel (1/4 check) of a check boundary.
      const double cu = u * 4, cv_ = v * 4;
      if (std::abs(cu - std::round(cu)) < 0.26 || std::abs(cv_ - std::round(cv_)) < 0.26) continue;
      const int i = int(cu), j_from_top = 3 - int(cv_);
      cv::Vec3b want = ((i + j_from_top) % 2 == 0) ? cv::Vec3b(255, 255, 255) : cv::Vec3b(0, 0, 0);
      if (i == 0 && j_from_top == 3) want = cv::Vec3b(0, 0, 255);
      ASSERT_EQ(o.rgb.at<cv::Vec3b>(r, c), want) << "col " << c << " row " << r;
      ++checked;
    }
  EXPECT_GT(checked, 3000);
  // The red check is the image's bottom-left.
  EXPECT_EQ(o.rgb.at<cv::Vec3b>(H - 5, 4), cv::Vec3b(0, 0, 255));
}

TEST(Texture, RequiresUvs) {
  RenderOptions opt;
  opt.texture = checkerboard();
  auto mesh = test::icosphere(0.5, 1);
  EXPECT_THROW(render(mesh, OrthographicCamera(16, 16), opt), rafare::Error);
}

TEST(Lighting, LambertSpherePeaksWhereTheNormalFacesTheLight) {
  const int W = 256, H = 256;
  RenderOptions opt;
  opt.default_albedo = Eigen::Vector3f::Ones();
  opt.lighting.model = Lighting::Model::kLambert;
  opt.lighting.ambient = Eigen::Vector3f::Zero();
  opt.lighting.light_color = Eigen::Vector3f::Ones();
  opt.lighting.light_direction = Eigen::Vector3f(0.5f, 0.3f, 0.8f);
  const Eigen::Vector3d l = opt.lighting.light_direction.cast<double>().normalized();
  const double radius = 0.8;
  const RenderOutputs o = render(test::icosphere(radius, 5), OrthographicCamera(W, H), opt);
  int best = -1, br = 0, bc = 0;
  double max_err = 0;
  for (int r = 0; r < H; ++r)
    for (int c = 0; c < W; ++c) {
      if (!o.coverage.at<uchar>(r, c)) continue;
      const int v = o.rgb.at<cv::Vec3b>(r, c)[1];
      if (v > best) best = v, br = r, bc = c;
      const double x = 2.0 * c / (W - 1) - 1, y = 1 - 2.0 * r / (H - 1);
      const double rho2 = x * x + y * y;
      if (rho2 > 0.9 * radius * radius) continue;
      const Eigen::Vector3d n = Eigen::Vector3d(x, y, std::sqrt(radius * radius - rho2)) / radius;
      max_err = std::max(max_err, std::abs(v / 255.0 - std::max(0.0, n.dot(l))));
    }
  EXPECT_GE(best, 253);
  const double x = 2.0 * bc / (W - 1) - 1, y = 1 - 2.0 * br / (H - 1);
  const Eigen::Vector3d n_peak = Eigen::Vector3d(x, y, std::sqrt(std::max(0.0, radius * radius - x * x - y * y))).normalized();
  EXPECT_GT(n_peak.dot(l), std::cos(4.0 * M_PI / 180));
  EXPECT_LT(max_err, 0.02);
}

TEST(Lighting, SphericalHarmonics) {
  // Orthonormality spot check of the basis and the default uniform light.
  const Eigen::Vector3f n = Eigen::Vector3f(0.3f, -0.5f, 0.7f).normalized();
  const auto Y = sh_basis(n);
  EXPECT_NEAR(Y[0], 0.2820948f, 1e-6f);
  EXPECT_NEAR(Y[3] / Y[1], n.x() / n.y(), 1e-5f);
  Lighting L;
  L.model = Lighting::Model::kSphericalHarmonics;
  EXPECT_TRUE(shade(Eigen::Vector3f(0.2f, 0.4f, 0.6f), n, L).isApprox(Eigen::Vector3f(0.2f, 0.4f, 0.6f), 1e-5f));
  // A band-1 light along +z: brightest facing the camera, dark facing away, linear in n_z.
  L.sh.fill(Eigen::Vector3f::Zero());
  L.sh[0] = Eigen::Vector3f::Constant(0.5f / 0.2820948f);
  L.sh[2] = Eigen::Vector3f::Constant(0.5f / 0.4886025f);
  const Eigen::Vector3f white = Eigen::Vector3f::Ones();
  EXPECT_NEAR(shade(white, {0, 0, 1}, L).x(), 1.0f, 1e-5f);
  EXPECT_NEAR(shade(white, {0, 0, -1}, L).x(), 0.0f, 1e-5f);
  EXPECT_NEAR(shade(white, {1, 0, 0}, L).x(), 0.5f, 1e-5f);
  // Per-channel coefficients act per channel.
  L.sh[0] = Eigen::Vector3f(1, 0, 0) / 0.2820948f;
  L.sh[2].setZero();
  EXPECT_TRUE(shade(white, n, L).isApprox(Eigen::Vector3f(1, 0, 0)));
}

TEST(Lighting, AmbientAndUnlit) {
  Lighting L;
  L.ambient = Eigen::Vector3f::Constant(0.25f);
  L.light_color = Eigen::Vector3f::Constant(0.5f);
  L.light_direction = Eigen::Vector3f(0, 0, 2);  // normalised on use
  const Eigen::Vector3f a(0.8f, 0.4f, 1.0f);
  EXPECT_TRUE(shade(a, {0, 0, 1}, L).isApprox(a * 0.75f));
  EXPECT_TRUE(shade(a, {0, 0, -1}, L).isApprox(a * 0.25f));
  L.model = Lighting::Model::kUnlit;
  EXPECT_TRUE(shade(a, {0, 0, -1}, L).isApprox(a));
  EXPECT_EQ(to_bgr8({1.0f, 0.5f, 0.0f}), cv::Vec3b(0, 128, 255));
}

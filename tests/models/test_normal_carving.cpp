// f_norm's normal carving: kernels, zero response to planes, gain on linear
// fields, the face-mask weight, the image -> grid frame and the half volumes.
#include <gtest/gtest.h>

#include <ATen/Context.h>
#include <ATen/ops/adaptive_avg_pool2d.h>
#include <ATen/ops/arange.h>
#include <ATen/ops/full.h>
#include <ATen/ops/ones.h>
#include <ATen/ops/randn.h>
#include <ATen/ops/stack.h>
#include <ATen/ops/zeros.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <functional>

#include "rafare/models/hierarchical_sdf.h"
#include "rafare/models/normal_carving.h"
#include "tests/expect_error.h"

namespace rafare::models {
namespace {

using rafare::testing::error_of;
using rafare::testing::expect_mentions;

constexpr CarvingKernel kBoth[] = {CarvingKernel::kSobel7, CarvingKernel::kSignRamp7};

// Normals [1, 3, n, n] with n_x = fx(row, col), n_y = fy(row, col), n_z = 1.
at::Tensor field(int64_t n, const std::function<double(double, double)>& fx,
                 const std::function<double(double, double)>& fy) {
  at::Tensor t = at::zeros({1, 3, n, n}, at::kDouble);
  auto a = t.accessor<double, 4>();
  for (int64_t r = 0; r < n; ++r) {
    for (int64_t c = 0; c < n; ++c) {
      a[0][0][r][c] = fx(r, c);
      a[0][1][r][c] = fy(r, c);
      a[0][2][r][c] = 1.0;
    }
  }
  return t;
}

at::Tensor interior(const at::Tensor& d, int64_t m) {  // d [B, 1, H, W]
  return d.narrow(2, m, d.size(2) - 2 * m).narrow(3, m, d.size(3) - 2 * m);
}

TEST(NormalCarving, KernelDefinitions) {
  const at::Tensor ramp = NormalCarvingImpl::kernels(CarvingKernel::kSignRamp7);
  const std::vector<double> row = {-1, -1, -1, 0, 1, 1, 1};
  for (int a = 0; a < 7; ++a) {
    for (int b = 0; b < 7; ++b) {
      EXPECT_EQ(ramp[0][a][b].item<double>(), row[b]);  // Kx = sign(b - 3)
      EXPECT_EQ(ramp[1][a][b].item<double>(), row[a]);  // Ky = sign(a - 3)
    }
  }
  const at::Tensor sobel = NormalCarvingImpl::kernels(CarvingKernel::kSobel7);
  const double g = 84.0 / 2048.0;
  EXPECT_NEAR(sobel[0][3][6].item<double>(), g * 20 * 1, 1e-12);
  EXPECT_NEAR(sobel[0][0][4].item<double>(), g * 1 * 5, 1e-12);
  EXPECT_NEAR(sobel[1][5][3].item<double>(), g * 4 * 20, 1e-12);
  EXPECT_TRUE(sobel[1].allclose(sobel[0].t()));  // Ky is Kx transposed
  for (auto k : kBoth) EXPECT_NEAR(NormalCarvingImpl::kernels(k).sum().item<double>(), 0.0, 1e-12);
  EXPECT_EQ(NormalCarvingImpl::disk(7).sum().item<double>(), 149.0);  // skimage's disk(7) area
}

TEST(NormalCarving, PlanesGiveZeroDisplacement) {
  for (auto k : kBoth) {
    NormalCarving carve(NormalCarvingOptions().kernel(k));
    const at::Tensor flat = field(32, [](double, double) { return 0.0; }, [](double, double) { return 0.0; });
    EXPECT_EQ(carve->raw_displacement(flat).abs().max().item<double>(), 0.0);
    // Any tilt: constant (n_x, n_y) is a plane, no detail to carve (borders included: replicated).
    const at::Tensor tilted = field(32, [](double, double) { return 0.6; }, [](double, double) { return -0.3; });
    EXPECT_LT(carve->raw_displacement(tilted).abs().max().item<double>(), 1e-12);
  }
}

TEST(NormalCarving, LinearFieldsGiveTheDocumentedConstant) {
  const double alpha = 0.01, beta = -0.02;
  EXPECT_TRUE(NormalCarvingOptions().flip_ny()) << "rafare's maps are y-up: the default carves bumps outward";
  for (auto k : kBoth) {
    NormalCarving carve(NormalCarvingOptions().kernel(k).flip_ny(false));  // the released code's literal terms
    // n_x growing to the right by alpha per pixel: disp = 84 alpha > 0 inside.
    const at::Tensor nx = field(40, [&](double, double c) { return alpha * (c - 20); }, [](double, double) { return 0.0; });
    const at::Tensor dx = interior(carve->raw_displacement(nx), 3);
    EXPECT_NEAR(dx.min().item<double>(), 84 * alpha, 1e-9);
    EXPECT_NEAR(dx.max().item<double>(), 84 * alpha, 1e-9);
    // n_y growing downwards (rows) by beta: disp = 84 beta; flip_ny negates it.
    const at::Tensor ny = field(40, [](double, double) { return 0.0; }, [&](double r, double) { return beta * (r - 20); });
    const at::Tensor dy = interior(carve->raw_displacement(ny), 3);
    EXPECT_NEAR(dy.mean().item<double>(), 84 * beta, 1e-9);
    EXPECT_NEAR((dy - 84 * beta).abs().max().item<double>(), 0.0, 1e-9);
    NormalCarving flipped(NormalCarvingOptions().kernel(k).flip_ny(true));
    EXPECT_NEAR(interior(flipped->raw_displacement(ny), 3).mean().item<double>(), -84 * beta, 1e-9);
    // A convex bump facing the camera (n = (x, y) up to scale, y up = -row):
    // with flip_ny both terms are positive, 2 * 84 * alpha.
    const at::Tensor bump = field(40, [&](double, double c) { return alpha * (c - 20); },
                                  [&](double r, double) { return -alpha * (r - 20); });
    EXPECT_NEAR(interior(flipped->raw_displacement(bump), 3).mean().item<double>(), 2 * 84 * alpha, 1e-9);
    EXPECT_NEAR(interior(carve->raw_displacement(bump), 3).abs().max().item<double>(), 0.0, 1e-9);
  }
}

TEST(NormalCarving, MaskWeightZeroesOffFaceAndBorderBand) {
  // Radii of 7 px of this 64 px map, in cube units.
  const double px = NormalCarvingImpl::pixel_size(64);
  EXPECT_DOUBLE_EQ(px, 2.0 / 63);
  NormalCarving carve(NormalCarvingOptions().erosion_radius(7 * px).blur_radius(7 * px));
  at::Tensor mask = at::zeros({1, 1, 64, 64});  // (mask_weight works at the mask's own size)
  mask.narrow(2, 8, 48).narrow(3, 8, 48).fill_(1.0);  // face on rows/cols 8..55
  const at::Tensor w = carve->mask_weight(mask);
  EXPECT_EQ(w.sizes(), mask.sizes());
  EXPECT_EQ((w * (1 - mask)).abs().max().item<double>(), 0.0);  // nothing off the face
  EXPECT_LT(w[0][0][32][8].item<double>(), 0.05);                // the face's edge: almost 0
  EXPECT_NEAR(w[0][0][32][32].item<double>(), 1.0, 1e-5);        // 14+ px inside: 1
  EXPECT_NEAR(w.narrow(2, 22, 20).narrow(3, 22, 20).min().item<double>(), 1.0, 1e-5);
  EXPECT_GE(w.min().item<double>(), 0.0);
  EXPECT_LE(w.max().item<double>(), 1.0);
  // Monotone from the edge inwards along a row.
  for (int c = 8; c < 22; ++c) EXPECT_LE(w[0][0][32][c].item<double>(), w[0][0][32][c + 1].item<double>() + 1e-7);
  // Radii 0: the binary mask itself.
  NormalCarving raw(NormalCarvingOptions().erosion_radius(0).blur_radius(0));
  EXPECT_TRUE(raw->mask_weight(mask).equal(mask));
  // A face touching the image border is not eroded there (outside replicated).
  EXPECT_NEAR(carve->mask_weight(at::ones({1, 64, 64})).min().item<double>(), 1.0, 1e-5);
  // The released defaults are 7 px at 512 px: disk(7) there, disk(3.49) at 256.
  EXPECT_NEAR(NormalCarvingOptions().erosion_radius() / NormalCarvingImpl::pixel_size(512), 7.0, 1e-12);
  EXPECT_EQ(NormalCarvingImpl::disk(7.0 * 255 / 511).sum().item<double>(), 37.0);  // skimage's disk(3)
}

// Normals [1, 3, W, W] of the field n(x, y) given in the cube frame, sampled at
// each pixel's centre (column (x + 1)/2 (W - 1), row (1 - y)/2 (W - 1)).
at::Tensor cube_field(int64_t w, const std::function<std::array<double, 3>(double, double)>& n) {
  at::Tensor t = at::zeros({1, 3, w, w}, at::kDouble);
  auto a = t.accessor<double, 4>();
  for (int64_t r = 0; r < w; ++r)
    for (int64_t c = 0; c < w; ++c) {
      const auto v = n(-1 + 2.0 * c / (w - 1), 1 - 2.0 * r / (w - 1));
      for (int ch = 0; ch < 3; ++ch) a[0][ch][r][c] = v[ch];
    }
  return t;
}

// Divergence per cube unit, whatever the map size: n = (a x^2, a y^2) has
// div = 2a(x + y) (flip_ny: n_y' = -n_y with rows going down, so its
// derivative along rows is +2a y per cube unit).
TEST(NormalCarving, DivergenceIsPerCubeUnit) {
  const double a = 0.3;
  for (int64_t w : {64, 128}) {
    NormalCarving carve(NormalCarvingOptions().map_resolution(0));  // at the map's own size
    const at::Tensor n = cube_field(w, [&](double x, double y) { return std::array<double, 3>{a * x * x, a * y * y, 1}; });
    const at::Tensor div = carve->divergence(n);
    double worst = 0;
    for (int64_t r = 4; r < w - 4; ++r)
      for (int64_t c = 4; c < w - 4; ++c) {
        const double x = -1 + 2.0 * c / (w - 1), y = 1 - 2.0 * r / (w - 1);
        worst = std::max(worst, std::abs(div[0][0][r][c].item<double>() - 2 * a * (x + y)));
      }
    EXPECT_LT(worst, 1e-9) << w;
  }
}

// Node (i, j) reads the map exactly where the queries see it: at
// (u, v) = (x_i, -y_j). A shift linear in (x, y) is read back exactly at every
// node, which a one-pixel registration error would break.
TEST(NormalCarving, GridNodesAreRegisteredToTheirPixels) {
  const double a = 0.3, gain = 1e-3;
  for (int64_t R : {16, 32}) {
    for (int64_t w : {32, 64, 100}) {
      NormalCarving carve(
          NormalCarvingOptions().resolution(R).gain(gain).erosion_radius(0).blur_radius(0).map_resolution(0));
      const at::Tensor n = cube_field(w, [&](double x, double y) { return std::array<double, 3>{a * x * x, a * y * y, 1}; });
      const at::Tensor g = carve->grid_displacement(n, at::ones({1, 1, w, w}, at::kDouble));
      ASSERT_EQ(g.sizes(), (at::IntArrayRef{1, R, R}));
      double worst = 0;
      for (int64_t i = 0; i < R; ++i)
        for (int64_t j = 0; j < R; ++j) {
          const double x = -1 + 2.0 * i / R, y = -1 + 2.0 * j / R;
          // The map's first and last 3 pixels see the replicated border.
          if (std::abs(x) > 1 - 8.0 / (w - 1) || std::abs(y) > 1 - 8.0 / (w - 1)) continue;
          worst = std::max(worst, std::abs(g[0][i][j].item<double>() - gain * 2 * a * (x + y)));
        }
      EXPECT_LT(worst, 1e-12) << "R " << R << " W " << w;
    }
  }
  // The image's top rows are the grid's top j (y up); its left columns the low i.
  NormalCarving carve(NormalCarvingOptions().resolution(16).erosion_radius(0).blur_radius(0).map_resolution(0));
  at::manual_seed(5);
  const at::Tensor n = at::randn({1, 3, 32, 32}).tanh();
  at::Tensor mask = at::ones({1, 1, 32, 32});
  mask.narrow(2, 0, 16).fill_(0.0);  // top half of the image off the face
  const at::Tensor g = carve->grid_displacement(n, mask);
  EXPECT_EQ(g[0].narrow(1, 9, 7).abs().max().item<double>(), 0.0);
  EXPECT_GT(g[0].narrow(1, 0, 7).abs().max().item<double>(), 0.0);
}

// A sphere of radius rho carved with its own exact front and back normals:
// both halves move outward by 2 gain / rho (the same divergence front and
// back), so the sphere keeps its centre and stays within 0.1 voxel.
TEST(NormalCarving, SphereKeepsItsPlace) {
  const int64_t R = 128, W = 256;
  const double rho = 0.6, voxel = 2.0 / R;
  NormalCarving carve(NormalCarvingOptions().resolution(R));  // the released gain and radii
  auto normals = [&](double sign) {
    return cube_field(W, [&](double x, double y) {
      const double q = rho * rho - x * x - y * y;
      if (q <= 0) return std::array<double, 3>{0, 0, 0};
      return std::array<double, 3>{x / rho, y / rho, sign * std::sqrt(q) / rho};
    });
  };
  at::Tensor mask = (normals(1).narrow(1, 2, 1) > 0).to(at::kDouble);
  at::Tensor sdf = at::zeros({R, R, R}, at::kDouble);
  {
    auto s = sdf.accessor<double, 3>();
    for (int64_t i = 0; i < R; ++i)
      for (int64_t j = 0; j < R; ++j)
        for (int64_t k = 0; k < R; ++k) {
          const double x = -1 + voxel * i, y = -1 + voxel * j, z = -1 + voxel * k;
          s[i][j][k] = std::sqrt(x * x + y * y + z * z) - rho;
        }
  }
  const at::Tensor carved = carve->forward(sdf, normals(1), normals(-1), mask);
  // On the face (weight 1), the shift is 2 gain / rho on both halves.
  const double expected = 2 * kReleasedGain / rho;
  EXPECT_LT(expected, 0.1 * voxel);
  const at::Tensor delta = sdf - carved;  // the outward shift of each half
  const int64_t c = R / 2;
  EXPECT_NEAR(delta[c][c][c + 10].item<double>(), expected, 1e-3 * expected);
  EXPECT_NEAR(delta[c][c][c - 10].item<double>(), expected, 1e-3 * expected);
  // Front and back shifts are equal column by column: the centre does not move.
  EXPECT_LT((delta.select(2, R - 1) - delta.select(2, 0)).abs().max().item<double>(), 1e-12);
  // Everywhere (mask border band included) the surface stays within 0.1 voxel.
  EXPECT_LT(delta.abs().max().item<double>(), 0.1 * voxel);
}

// The same field at 256 and 512 px carves the same SDF: gain and radii are in
// cube units, and both maps are worked on at 512 px. Tolerances (of the
// largest shift; measured 1.1% and 3.2%): 2% without a mask, where only the
// 256 px map's coarser sampling of the field differs; 5% with the face's
// border band, where the 256 px mask puts the edge up to a pixel apart.
TEST(NormalCarving, CarvingDoesNotDependOnTheMapResolution) {
  const int64_t R = 64;
  auto bumps = [](double x, double y) {  // normals of a height field with bumps on a dome
    const double hx = -0.6 * x + 0.05 * 20 * std::cos(20 * x) * std::sin(20 * y);
    const double hy = -0.6 * y + 0.05 * 20 * std::sin(20 * x) * std::cos(20 * y);
    const double norm = std::sqrt(hx * hx + hy * hy + 1);
    return std::array<double, 3>{-hx / norm, -hy / norm, 1 / norm};
  };
  auto disc = [](double x, double y) { return std::array<double, 3>{0, 0, x * x + y * y < 0.5 ? 1.0 : 0.0}; };
  for (bool border : {false, true}) {
    std::vector<at::Tensor> shifts;
    for (int64_t w : {256, 512}) {
      NormalCarving carve(NormalCarvingOptions().resolution(R));
      const at::Tensor mask = border ? cube_field(w, disc).narrow(1, 2, 1) : at::ones({1, 1, w, w}, at::kDouble);
      shifts.push_back(carve->grid_displacement(cube_field(w, bumps), mask));
    }
    // Nodes |x|, |y| <= 0.9 (away from the maps' replicated edges).
    const at::Tensor a = shifts[0].narrow(1, 3, R - 5).narrow(2, 3, R - 5);
    const at::Tensor b = shifts[1].narrow(1, 3, R - 5).narrow(2, 3, R - 5);
    const double scale = b.abs().max().item<double>();
    EXPECT_GT(scale, 0.0);
    std::printf("%s: largest shift %.3g, largest difference 256 vs 512 px %.3g (%.2f%%)\n",
                border ? "face mask" : "no mask", scale, (a - b).abs().max().item<double>(),
                100 * (a - b).abs().max().item<double>() / scale);
    EXPECT_LT((a - b).abs().max().item<double>(), (border ? 0.05 : 0.02) * scale) << border;
  }
}

// A box-filtered bumpy height field carved with the normals of the bumpy one
// moves toward the bumps: its normals' mean angle to the bumpy surface's falls.
// Gain h^2 (h = 2/R, the voxel) is what a 5^3 box filter takes away to second
// order (box5(h) = h + h^2 lap h), so it restores the bumps; the released
// gain is 2.7x that (measured below, not asserted: it over-sharpens).
TEST(NormalCarving, CarvingABoxFilteredSurfaceMovesItTowardTheBumps) {
  const int64_t R = 128, W = 256;
  const double voxel = 2.0 / R, amp = 0.01, omega = 25;
  auto height = [&](double x, double y) { return 0.3 + amp * std::sin(omega * x) * std::sin(omega * y); };
  auto normals = cube_field(W, [&](double x, double y) {
    const double hx = amp * omega * std::cos(omega * x) * std::sin(omega * y);
    const double hy = amp * omega * std::sin(omega * x) * std::cos(omega * y);
    const double norm = std::sqrt(hx * hx + hy * hy + 1);
    return std::array<double, 3>{-hx / norm, -hy / norm, 1 / norm};
  });
  // The front surface z = h(x, y) as an SDF (small slopes: z - h), box-filtered.
  at::Tensor sdf = at::zeros({R, R, R}, at::kDouble);
  {
    auto s = sdf.accessor<double, 3>();
    for (int64_t i = 0; i < R; ++i)
      for (int64_t j = 0; j < R; ++j)
        for (int64_t k = 0; k < R; ++k) s[i][j][k] = (-1 + voxel * k) - height(-1 + voxel * i, -1 + voxel * j);
  }
  const at::Tensor smooth = box_filter3d(sdf, 5);
  // Mean angle between the surface normals of a grid's zero level (as a
  // height field, from each column's crossing) and the bumpy surface's.
  auto mean_angle = [&](const at::Tensor& g) {
    auto a = g.accessor<double, 3>();
    std::vector<double> z(R * R);
    for (int64_t i = 0; i < R; ++i)
      for (int64_t j = 0; j < R; ++j)
        for (int64_t k = 0; k + 1 < R; ++k)
          if (a[i][j][k] <= 0 && a[i][j][k + 1] > 0) {
            z[i * R + j] = -1 + voxel * (k + a[i][j][k] / (a[i][j][k] - a[i][j][k + 1]));
            break;
          }
    double sum = 0;
    int n = 0;
    for (int64_t i = 16; i < R - 16; ++i)
      for (int64_t j = 16; j < R - 16; ++j) {
        const double x = -1 + voxel * i, y = -1 + voxel * j;
        const double gx = (z[(i + 1) * R + j] - z[(i - 1) * R + j]) / (2 * voxel);
        const double gy = (z[i * R + j + 1] - z[i * R + j - 1]) / (2 * voxel);
        const double tx = (height(x + 1e-6, y) - height(x - 1e-6, y)) / 2e-6;
        const double ty = (height(x, y + 1e-6) - height(x, y - 1e-6)) / 2e-6;
        const double dot = (gx * tx + gy * ty + 1) / std::sqrt((gx * gx + gy * gy + 1) * (tx * tx + ty * ty + 1));
        sum += std::acos(std::min(1.0, dot));
        ++n;
      }
    return sum / n;
  };
  const at::Tensor flat = at::zeros_like(normals);
  const at::Tensor mask = at::ones({1, 1, W, W}, at::kDouble);
  NormalCarving restore(NormalCarvingOptions().resolution(R).gain(voxel * voxel));
  const double before = mean_angle(smooth), exact = mean_angle(sdf);
  const double after = mean_angle(restore->forward(smooth, normals, flat, mask));
  NormalCarving released(NormalCarvingOptions().resolution(R));
  const double over = mean_angle(released->forward(smooth, normals, flat, mask));
  std::printf("mean angle to the bumpy surface: unfiltered %.4f, box5 %.4f, carved with gain h^2 %.4f, "
              "with the released gain %.4f rad\n", exact, before, after, over);
  EXPECT_LT(after, 0.5 * before);
}

TEST(NormalCarving, GradientsReachTheNormals) {
  NormalCarving carve(NormalCarvingOptions().resolution(8));
  const at::Tensor n = at::randn({1, 3, 32, 32}).requires_grad_(true);
  const at::Tensor out = carve->forward(at::zeros({8, 8, 8}), n, n * 0.5, at::ones({1, 32, 32}));
  (out * at::randn(out.sizes())).sum().backward();
  ASSERT_TRUE(n.grad().defined());
  EXPECT_GT(n.grad().narrow(1, 0, 2).abs().max().item<double>(), 0.0);
  EXPECT_EQ(n.grad().narrow(1, 2, 1).abs().max().item<double>(), 0.0);  // n_z unused
}

TEST(NormalCarving, FaceMaskFromLabelsAndErrors) {
  at::Tensor labels = at::zeros({1, 4, 4}, at::kLong);
  labels[0][1][1] = 1;   // skin
  labels[0][1][2] = 13;  // hair
  labels[0][2][2] = 12;  // lower lip
  const at::Tensor m = face_mask_from_labels(labels);
  EXPECT_EQ(m.sizes(), (at::IntArrayRef{1, 1, 4, 4}));
  EXPECT_EQ(m.sum().item<double>(), 2.0);
  EXPECT_EQ(m[0][0][1][1].item<double>(), 1.0);
  EXPECT_EQ(m[0][0][1][2].item<double>(), 0.0);
  labels[0][0][0] = 25;
  expect_mentions(error_of([&] { face_mask_from_labels(labels); }), {"labels", "0..18", "25"});

  NormalCarving carve(NormalCarvingOptions().resolution(16));
  const at::Tensor n = at::zeros({1, 3, 32, 32});
  expect_mentions(error_of([&] { carve->forward(at::zeros({8, 8, 8}), n, n, at::ones({1, 32, 32})); }),
                  {"sdf", "resolution 16", "[8, 8, 8]"});
  expect_mentions(error_of([&] { carve->forward(at::zeros({16, 16, 16}), at::zeros({1, 2, 32, 32}), n, at::ones({1, 32, 32})); }),
                  {"normal_front", "[1, 2, 32, 32]"});
  expect_mentions(error_of([&] { carve->forward(at::zeros({16, 16, 16}), n, n, at::ones({1, 16, 32})); }),
                  {"face_mask", "[1, 16, 32]"});
}

}  // namespace
}  // namespace rafare::models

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

#include <functional>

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
  NormalCarving carve;  // erosion 7, blur 7
  at::Tensor mask = at::zeros({1, 1, 64, 64});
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
}

TEST(NormalCarving, GridFrameMapping) {
  NormalCarving carve(NormalCarvingOptions().resolution(16).kernel(CarvingKernel::kSignRamp7));
  at::manual_seed(5);
  const at::Tensor n = at::randn({2, 3, 32, 32}).tanh();
  at::Tensor mask = at::ones({2, 1, 32, 32});
  mask[1].narrow(1, 0, 16).fill_(0.0);  // item 1: top half off the face
  const at::Tensor g = carve->grid_displacement(n, mask);
  ASSERT_EQ(g.sizes(), (at::IntArrayRef{2, 16, 16}));
  const at::Tensor d = at::adaptive_avg_pool2d(carve->raw_displacement(n) * carve->mask_weight(mask), {16, 16});
  for (int b = 0; b < 2; ++b)
    for (int i = 0; i < 16; ++i)
      for (int j = 0; j < 16; ++j)
        ASSERT_FLOAT_EQ(g[b][i][j].item<float>(), d[b][0][15 - j][i].item<float>()) << b << " " << i << " " << j;
  // Exact 2x2 block means.
  EXPECT_NEAR(d[0][0][3][5].item<double>(),
              (carve->raw_displacement(n)[0][0].narrow(0, 6, 2).narrow(1, 10, 2)).mean().item<double>(), 1e-5);
  // The image's top rows (off the face) are the grid's top j (y up).
  EXPECT_EQ(g[1].narrow(1, 8, 8).abs().max().item<double>(), 0.0);
  EXPECT_GT(g[1].narrow(1, 0, 4).abs().max().item<double>(), 0.0);
}

TEST(NormalCarving, FrontAndBackHalves) {
  const int64_t R = 16;
  const double alpha = 0.01;
  NormalCarving carve(NormalCarvingOptions().resolution(R).erosion_radius(0).blur_radius(0).scale(0.5));
  const at::Tensor ramp = field(32, [&](double, double c) { return alpha * c; }, [](double, double) { return 0.0; })
                              .to(at::kFloat);
  const at::Tensor flat = field(32, [](double, double) { return 0.0; }, [](double, double) { return 0.0; }).to(at::kFloat);
  const at::Tensor sdf = at::randn({R, R, R});
  const at::Tensor mask = at::ones({1, 1, 32, 32});
  // Front only: z_k = -1 + 2k/R >= 0 <=> k >= 8 lowered by scale * 84 alpha in the interior.
  const at::Tensor front = carve->forward(sdf, ramp, flat, mask);
  ASSERT_EQ(front.sizes(), sdf.sizes());
  const at::Tensor delta = front - sdf;
  EXPECT_EQ(delta.narrow(2, 0, 8).abs().max().item<double>(), 0.0);
  const at::Tensor inner = delta.narrow(0, 2, R - 4).narrow(1, 2, R - 4).narrow(2, 8, 8);
  EXPECT_NEAR(inner.max().item<double>(), -0.5 * 84 * alpha, 1e-5);
  EXPECT_NEAR(inner.min().item<double>(), -0.5 * 84 * alpha, 1e-5);
  // Constant along z within the half (the whole half volume, as released).
  EXPECT_TRUE(delta.narrow(2, 8, 8).allclose(delta.narrow(2, 8, 1).expand({R, R, 8})));
  // Back only: z < 0 raised by the same amount.
  const at::Tensor back = carve->forward(sdf, flat, ramp, mask) - sdf;
  EXPECT_EQ(back.narrow(2, 8, 8).abs().max().item<double>(), 0.0);
  EXPECT_NEAR(back.narrow(0, 2, R - 4).narrow(1, 2, R - 4).narrow(2, 0, 8).mean().item<double>(), 0.5 * 84 * alpha, 1e-5);
  // Batched volumes, and planes leave the SDF as it is.
  const at::Tensor sdf2 = at::randn({2, R, R, R});
  EXPECT_TRUE(carve->forward(sdf2, flat.expand({2, 3, 32, 32}), flat.expand({2, 3, 32, 32}), mask.expand({2, 1, 32, 32}))
                  .equal(sdf2));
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

// ConvBlock, HourGlass, HGFilter, EqualConv, SdfMlp, the pixel-aligned query
// and init_weights: shapes, registered names (= the released keys), the
// query's conventions, and the initialisation.
#include <gtest/gtest.h>

#include <ATen/ops/linspace.h>

#include <ATen/ops/arange.h>
#include <ATen/ops/conv1d.h>
#include <ATen/ops/eye.h>
#include <ATen/ops/full.h>
#include <ATen/ops/stack.h>
#include <ATen/ops/leaky_relu.h>
#include <ATen/ops/cat.h>
#include <ATen/ops/randn.h>
#include <ATen/ops/rand.h>
#include <ATen/ops/tensor.h>
#include <torch/types.h>

#include <algorithm>
#include <cmath>
#include <set>
#include <string>
#include <vector>

#include "rafare/nn/conv_block.h"
#include "rafare/nn/equal_conv.h"
#include "rafare/nn/hourglass.h"
#include "rafare/nn/init_weights.h"
#include "rafare/nn/sdf_mlp.h"
#include "tests/expect_error.h"

namespace rn = rafare::nn;
using rafare::testing::error_of;
using rafare::testing::expect_mentions;

namespace {

std::vector<std::string> keys_of(const torch::nn::Module& m) {
  std::vector<std::string> k;
  for (const auto& p : m.named_parameters()) k.push_back(p.key());
  return k;
}

bool has_key(const torch::nn::Module& m, const std::string& key) {
  for (const auto& p : m.named_parameters())
    if (p.key() == key) return true;
  return false;
}

// A reduced HGFilter: widths / 4, group norm with 8 groups, 2 stacks.
rn::HGFilterOptions small_hg() {
  return rn::HGFilterOptions().num_stacks(2).stem_channels(16).mid_channels(32).features(64).hourglass_dim(32).norm_groups(8);
}

}  // namespace

TEST(ConvBlock, ShapesAndReleasedNames) {
  rn::ConvBlock proj(rn::ConvBlockOptions(32, 64).norm_groups(8));
  EXPECT_TRUE(proj->has_downsample());
  EXPECT_EQ(proj->forward(at::randn({2, 32, 8, 8})).sizes(), (std::vector<int64_t>{2, 64, 8, 8}));
  EXPECT_EQ(keys_of(*proj), (std::vector<std::string>{"conv1.weight", "conv2.weight", "conv3.weight", "bn1.weight",
                                                       "bn1.bias", "bn2.weight", "bn2.bias", "bn3.weight", "bn3.bias",
                                                       "downsample.0.weight", "downsample.0.bias",
                                                       "downsample.2.weight"}));
  EXPECT_EQ(proj->conv1->weight.sizes(), (std::vector<int64_t>{32, 32, 3, 3}));
  EXPECT_EQ(proj->conv2->weight.sizes(), (std::vector<int64_t>{16, 32, 3, 3}));
  EXPECT_EQ(proj->conv3->weight.sizes(), (std::vector<int64_t>{16, 16, 3, 3}));
  EXPECT_FALSE(proj->conv1->options.bias());

  rn::ConvBlock same(rn::ConvBlockOptions(64, 64).norm_groups(8));
  EXPECT_FALSE(same->has_downsample());
  rn::ConvBlock plain(rn::ConvBlockOptions(32, 64).norm_groups(8).residual(false));
  EXPECT_FALSE(plain->has_downsample());
}

void copy_params(const torch::nn::Module& from, torch::nn::Module& to) {
  torch::NoGradGuard g;
  auto dst = to.named_parameters();
  for (const auto& p : from.named_parameters()) dst[p.key()].copy_(p.value());
}

TEST(ConvBlock, ResidualIsIdentityWhenWidthsMatch) {
  rn::ConvBlock block(rn::ConvBlockOptions(64, 64).norm_groups(8));
  rn::ConvBlock plain(rn::ConvBlockOptions(64, 64).norm_groups(8).residual(false));
  rn::init_weights(*block, 3);
  copy_params(*block, *plain);
  const at::Tensor x = at::randn({1, 64, 8, 8});
  EXPECT_TRUE(at::allclose(block->forward(x) - plain->forward(x), x, 1e-5, 1e-5));
}

TEST(ConvBlock, ErrorsNameTheArgument) {
  expect_mentions(error_of([] { rn::ConvBlock(rn::ConvBlockOptions(32, 64).norm_groups(7)); }),
                  {"bn1", "32", "7 groups"});
  rn::ConvBlock b(rn::ConvBlockOptions(32, 64).norm_groups(8));
  expect_mentions(error_of([&] { b->forward(at::randn({1, 16, 8, 8})); }), {"ConvBlock input", "[B, 32, H, W]", "[1, 16, 8, 8]"});
  EXPECT_EQ(rn::parse_norm("batch"), rn::NormType::kBatch);
  expect_mentions(error_of([] { rn::parse_norm("layer", "model.norm"); }), {"model.norm", "layer", "group, batch"});
}

TEST(HourGlass, ShapeAndReleasedNames) {
  rn::HourGlass hg(rn::HourGlassOptions(64).depth(2).norm_groups(8));
  EXPECT_EQ(hg->forward(at::randn({2, 64, 16, 16})).sizes(), (std::vector<int64_t>{2, 64, 16, 16}));
  std::vector<std::string> top;
  for (const auto& c : hg->named_children()) top.push_back(c.key());
  // The released recursion's order.
  EXPECT_EQ(top, (std::vector<std::string>{"b1_2", "b2_2", "b1_1", "b2_1", "b2_plus_1", "b3_1", "b3_2"}));
  expect_mentions(error_of([&] { hg->forward(at::randn({1, 64, 6, 6})); }), {"divisible by 2^depth = 4", "[1, 64, 6, 6]"});
}

TEST(HGFilter, PerStackOutputsAndNames) {
  rn::HGFilter f(small_hg());
  const auto outs = f->forward(at::randn({2, 4, 64, 64}));
  ASSERT_EQ(outs.size(), 2u);
  for (const auto& o : outs) EXPECT_EQ(o.sizes(), (std::vector<int64_t>{2, 32, 16, 16}));
  EXPECT_FALSE(at::equal(outs[0], outs[1]));
  for (const char* k : {"conv1.weight", "conv1.bias", "bn1.weight", "conv2.downsample.2.weight", "conv3.conv1.weight",
                        "conv4.downsample.0.weight", "m0.b2_plus_1.conv1.weight", "m1.b3_2.bn3.bias",
                        "top_m_1.conv3.weight", "conv_last0.weight", "bn_end1.weight", "l0.weight", "l1.bias",
                        "bl0.weight", "al0.weight"})
    EXPECT_TRUE(has_key(*f, k)) << k;
  // The last stack feeds nothing on: no bl1 / al1, as released.
  EXPECT_FALSE(has_key(*f, "bl1.weight"));
  EXPECT_FALSE(has_key(*f, "al1.weight"));
}

TEST(HGFilter, PaperWidthsAtASmallInput) {
  // Paper defaults (4 stacks, 64-128-256 widths, GroupNorm 32) on a 64 px
  // image: stride 4, 256 channels (a 512 image gives [B, 256, 128, 128]).
  torch::NoGradGuard g;
  rn::HGFilter f;
  const auto outs = f->forward(at::randn({1, 4, 64, 64}));
  ASSERT_EQ(outs.size(), 4u);
  EXPECT_EQ(outs.back().sizes(), (std::vector<int64_t>{1, 256, 16, 16}));
  expect_mentions(error_of([&] { f->forward(at::randn({1, 3, 64, 64})); }), {"HGFilter images", "[B, 4, H, W]", "[1, 3, 64, 64]"});
  expect_mentions(error_of([&] { f->forward(at::randn({1, 4, 40, 40})); }), {"divisible by stride * 2^hg_depth = 16"});
}

TEST(EqualConv, HalfResolutionNoPooling) {
  rn::EqualConv e(rn::EqualConvOptions().stem_channels(16).mid_channels(32).features(64).norm_groups(8));
  EXPECT_EQ(e->forward(at::randn({2, 4, 32, 48})).sizes(), (std::vector<int64_t>{2, 64, 16, 24}));
  // Residual-free blocks: no downsample anywhere.
  for (const auto& p : e->named_parameters()) EXPECT_EQ(p.key().find("downsample"), std::string::npos) << p.key();
  torch::NoGradGuard g;
  rn::EqualConv paper;  // defaults: 256 channels at H/2
  EXPECT_EQ(paper->forward(at::randn({1, 4, 16, 16})).sizes(), (std::vector<int64_t>{1, 256, 8, 8}));
}

TEST(SdfMlp, ReleasedLayerShapesAndConv1dEquivalence) {
  rn::SdfMlp mlp;
  rn::init_weights(*mlp, 1);
  const std::vector<std::vector<int64_t>> shapes{{1024, 257, 1}, {512, 1024, 1}, {256, 769, 1}, {128, 513, 1}, {1, 385, 1}};
  ASSERT_EQ(mlp->layers.size(), shapes.size());
  for (size_t i = 0; i < shapes.size(); ++i) {
    EXPECT_EQ(mlp->layers[i]->weight.sizes(), shapes[i]);
    EXPECT_TRUE(has_key(*mlp, "filters." + std::to_string(i) + ".weight"));
    EXPECT_TRUE(has_key(*mlp, "filters." + std::to_string(i) + ".bias"));
  }
  // Randomise biases too, then compare rows-addmm with the Conv1d definition.
  {
    torch::NoGradGuard g;
    for (auto& l : mlp->layers) l->bias.normal_(0, 0.1);
  }
  const at::Tensor rows = at::randn({300, 257});
  const at::Tensor out = mlp->forward(rows);
  EXPECT_EQ(out.sizes(), (std::vector<int64_t>{300, 1}));
  const at::Tensor x = rows.t().unsqueeze(0);  // [1, C, M]
  at::Tensor y = x;
  const std::set<size_t> res{2, 3, 4};
  for (size_t i = 0; i < mlp->layers.size(); ++i) {
    y = at::conv1d(res.count(i) ? at::cat({y, x}, 1) : y, mlp->layers[i]->weight, mlp->layers[i]->bias);
    if (i + 1 < mlp->layers.size()) y = at::leaky_relu(y, 0.01);
  }
  const at::Tensor ref = y[0].t();
  EXPECT_LT(((out - ref).abs().max() / ref.abs().max()).item<double>(), 1e-5);
}

TEST(SdfMlp, PifuOccupancyHead) {
  rn::SdfMlp mlp(rn::SdfMlpOptions::pifu_occupancy());
  const std::vector<int64_t> ins{257, 1024 + 257, 512 + 257, 256 + 257, 128 + 257};
  for (size_t i = 0; i < ins.size(); ++i) {
    EXPECT_EQ(mlp->layers[i]->weight.size(1), ins[i]);
    EXPECT_TRUE(has_key(*mlp, "conv" + std::to_string(i) + ".weight"));
  }
  // Seeded weights and inputs: an unseeded draw can push a float sigmoid to exactly 1.
  rn::init_weights(*mlp, 7);
  torch::manual_seed(7);
  const at::Tensor out = mlp->forward(at::randn({50, 257}) * 10);
  EXPECT_TRUE((out > 0).all().item<bool>() && (out < 1).all().item<bool>());
  expect_mentions(error_of([&] { mlp->forward(at::randn({5, 256})); }), {"SdfMlp input", "[M, 257]", "[5, 256]"});
  expect_mentions(error_of([] { rn::SdfMlp(rn::SdfMlpOptions().res_layers({0})); }), {"res_layers", "0"});
}

TEST(PixelQuery, ProjectionSamplingAndDepthChannel) {
  // Plain orthographic camera: u = x, v = -y.
  at::Tensor calib = at::eye(4).unsqueeze(0).repeat({1, 1, 1});
  calib[0][1][1] = -1.0;
  const at::Tensor pts = at::tensor({-1.0f, 1.0f, 0.5f, 1.0f, -1.0f, -0.25f, 0.0f, 0.0f, 0.0f}).view({1, 3, 3});
  const at::Tensor uvz = rn::project_points(pts, calib);
  EXPECT_TRUE(at::allclose(uvz, at::tensor({-1.0f, -1.0f, 0.5f, 1.0f, 1.0f, -0.25f, 0.0f, 0.0f, 0.0f}).view({1, 3, 3})));
  // Feature channel 0 = column index, channel 1 = row index, on a 5 x 7 map.
  const int64_t h = 5, w = 7;
  const at::Tensor cols = at::arange(w, at::kFloat).view({1, w}).expand({h, w});
  const at::Tensor rows_i = at::arange(h, at::kFloat).view({h, 1}).expand({h, w});
  const at::Tensor feat = at::stack({cols, rows_i}).unsqueeze(0);  // [1, 2, 5, 7]
  const at::Tensor r = rn::pixel_aligned_rows(feat, uvz, 1.28);
  ASSERT_EQ(r.sizes(), (std::vector<int64_t>{3, 3}));
  // align_corners=True: (u, v) = (-1, -1) is pixel (0, 0), (1, 1) is (W-1, H-1), (0, 0) the centre.
  EXPECT_TRUE(at::allclose(r.select(1, 0), at::tensor({0.0f, 6.0f, 3.0f}), 1e-5, 1e-5));
  EXPECT_TRUE(at::allclose(r.select(1, 1), at::tensor({0.0f, 4.0f, 2.0f}), 1e-5, 1e-5));
  EXPECT_TRUE(at::allclose(r.select(1, 2), at::tensor({0.64f, -0.32f, 0.0f}), 1e-6, 1e-6));
  EXPECT_DOUBLE_EQ(rn::PixelQueryOptions().depth_scale(), 1.28);
}

// Along a line across feature cells, bilinear sampling has a slope that jumps
// at every cell edge (the steps f_base's surfaces showed); bicubic's is
// continuous. Both return the map's values at the pixel centres.
TEST(PixelQuery, BicubicFeaturesAreSmoothAcrossCells) {
  at::manual_seed(3);
  const int64_t w = 8;
  const at::Tensor feat = at::randn({1, 1, w, w}, at::kDouble);
  const int64_t n = 7001;
  const at::Tensor u = at::linspace(-0.8, 0.8, n, at::kDouble);
  const at::Tensor uv = at::stack({u, at::full({n}, 0.1, at::kDouble)}, 1).view({1, 1, n, 2});
  auto largest_slope_jump = [&](rn::FeatureInterpolation mode) {
    const at::Tensor f = rn::sample_features(feat, uv, mode).view({n});
    const at::Tensor slope = (f.narrow(0, 1, n - 1) - f.narrow(0, 0, n - 1)) / (1.6 / (n - 1));
    return (slope.narrow(0, 1, n - 2) - slope.narrow(0, 0, n - 2)).abs().max().item<double>();
  };
  const double bilinear = largest_slope_jump(rn::FeatureInterpolation::kBilinear);
  const double bicubic = largest_slope_jump(rn::FeatureInterpolation::kBicubic);
  EXPECT_GT(bilinear, 0.3);           // a kink: the slope jumps by O(feature differences / cell)
  EXPECT_LT(bicubic, 0.02 * bilinear); // C1: only the sampling step's change of slope
  // At pixel centres both give the map's value (u = -1 + 2c/(W-1), v = -1 + 2r/(W-1)).
  const at::Tensor centre = at::tensor({-1 + 2.0 * 3 / 7, -1 + 2.0 * 5 / 7}, at::kDouble).view({1, 1, 1, 2});
  for (auto mode : {rn::FeatureInterpolation::kBilinear, rn::FeatureInterpolation::kBicubic})
    EXPECT_NEAR(rn::sample_features(feat, centre, mode).item<double>(), feat[0][0][5][3].item<double>(), 1e-12);
}

// The four cells' weights are grid_sample's bilinear ones (align_corners),
// at every (u, v) of the image, its border included.
TEST(PixelQuery, CellCornersAreBilinearSampling) {
  at::manual_seed(4);
  const int64_t h = 5, w = 7, n = 500;
  const at::Tensor feat = at::randn({1, 3, h, w}, at::kDouble);
  at::Tensor uv = at::rand({n, 2}, at::kDouble) * 2 - 1;
  uv = at::cat({uv, at::tensor({-1.0, -1.0, 1.0, 1.0, 1.0, -1.0}, at::kDouble).view({3, 2})}, 0);
  const rn::CellCorners k = rn::cell_corners(uv, h, w);
  ASSERT_EQ(k.index.sizes(), (std::vector<int64_t>{n + 3, 4}));
  EXPECT_TRUE((k.weight >= 0).all().item<bool>());
  EXPECT_LT((k.weight.sum(1) - 1).abs().max().item<double>(), 1e-12);
  EXPECT_TRUE(((k.index >= 0) & (k.index < h * w)).all().item<bool>());
  const at::Tensor flat = feat.view({3, h * w});
  const at::Tensor blended = (flat.index_select(1, k.index.view({-1})).view({3, n + 3, 4}) * k.weight).sum(2);
  const at::Tensor want = rn::sample_features(feat, uv.view({1, 1, n + 3, 2}), rn::FeatureInterpolation::kBilinear)
                              .view({3, n + 3});
  EXPECT_LT((blended - want).abs().max().item<double>(), 1e-12);
  expect_mentions(error_of([&] { rn::cell_corners(at::zeros({4, 3}), h, w); }), {"[..., 2]", "[4, 3]"});
}

// Blending the head's predictions of the four cells: equal to the feature
// blend at cell centres; inside a cell, at a fixed depth, bilinear in (u, v)
// (no ripple from the head's nonlinearity, which the feature blend shows);
// gradients reach the four cells' features only.
TEST(PixelQuery, PredictionBlendIsBilinearInsideACell) {
  at::manual_seed(5);
  rn::SdfMlp mlp(rn::SdfMlpOptions().filter_channels({9, 32, 16, 8, 1}).res_layers({2}));
  rn::init_weights(*mlp, 9, 1.0);
  mlp->to(at::kDouble);
  const int64_t h = 6, w = 6;
  const at::Tensor feat = at::randn({1, 8, h, w}, at::kDouble) * 3;
  const rn::PixelQueryOptions by_features, by_predictions = rn::PixelQueryOptions().blend(rn::QueryBlend::kPredictions);
  auto centre = [&](int64_t c) { return -1 + 2.0 * double(c) / double(w - 1); };
  // Cell centres, each at its own depth.
  const at::Tensor uvz = at::tensor({centre(2), centre(3), 0.2, centre(0), centre(5), -0.4, centre(5), centre(0), 0.7},
                                    at::kDouble)
                             .view({1, 3, 3});
  EXPECT_LT((rn::query_head(*mlp, feat, uvz, by_predictions) - rn::query_head(*mlp, feat, uvz, by_features))
                .abs()
                .max()
                .item<double>(),
            1e-12);
  // A line across cells 1..4 at v between rows 2 and 3, depth 0.3.
  const int64_t n = 4001;
  const at::Tensor u = at::linspace(centre(1), centre(4), n, at::kDouble);
  const at::Tensor line =
      at::stack({u, at::full({n}, 0.5 * (centre(2) + centre(3)), at::kDouble), at::full({n}, 0.3, at::kDouble)}, 1)
          .unsqueeze(0);
  // The largest second difference away from the two cell edges inside the line.
  auto curvature_inside_cells = [&](const rn::PixelQueryOptions& q) {
    const at::Tensor p = rn::query_head(*mlp, feat, line, q).view({n});
    const at::Tensor d2 = (p.narrow(0, 2, n - 2) - 2 * p.narrow(0, 1, n - 2) + p.narrow(0, 0, n - 2)).abs();
    double worst = 0;
    for (int64_t i = 0; i < n - 2; ++i) {
      const double cells = (u[i + 1].item<double>() - centre(1)) / (centre(2) - centre(1));  // 0 .. 3
      if (std::abs(cells - std::round(cells)) > 0.01) worst = std::max(worst, d2[i].item<double>());
    }
    return worst;
  };
  const double features = curvature_inside_cells(by_features), predictions = curvature_inside_cells(by_predictions);
  EXPECT_GT(features, 1e-3);      // the head bends the blend of features inside a cell (0.11 here)
  EXPECT_LT(predictions, 1e-11);  // linear along u inside a cell: rounding only (1e-13 here)
  // Gradients: one point, four cells.
  const at::Tensor f = feat.clone().requires_grad_(true);
  const at::Tensor one = at::tensor({0.5 * (centre(2) + centre(3)), 0.3 * centre(1) + 0.7 * centre(2), 0.1}, at::kDouble)
                             .view({1, 1, 3});
  rn::query_head(*mlp, f, one, by_predictions).sum().backward();
  const at::Tensor touched = (f.grad().abs().sum(1) > 0).view({h, w});
  EXPECT_EQ(touched.sum().item<int64_t>(), 4);
  EXPECT_TRUE(touched[1][2].item<bool>() && touched[1][3].item<bool>() && touched[2][2].item<bool>() &&
              touched[2][3].item<bool>());
  expect_mentions(error_of([&] {
                    rn::query_head(*mlp, feat, uvz,
                                   rn::PixelQueryOptions().blend(rn::QueryBlend::kPredictions).interpolation(
                                       rn::FeatureInterpolation::kBicubic));
                  }),
                  {"bilinear", "model.base.blend"});
}

TEST(PixelQuery, OutsideTheImagePredictsExactlyZero) {
  rn::SdfMlp mlp(rn::SdfMlpOptions().filter_channels({9, 16, 8, 4, 4, 1}));
  rn::init_weights(*mlp, 5, 0.5);
  {
    torch::NoGradGuard g;
    for (auto& l : mlp->layers) l->bias.fill_(0.3);  // a non-zero output everywhere
  }
  const at::Tensor feat = at::randn({2, 8, 6, 6});
  at::Tensor uvz = at::rand({2, 40, 3}) * 3 - 1.5;
  const at::Tensor pred = rn::query_head(*mlp, feat, uvz, 1.28);
  const at::Tensor in = rn::inside_image(uvz);
  ASSERT_GT(in.sum().item<int64_t>(), 0);
  ASSERT_LT(in.sum().item<int64_t>(), 80);
  EXPECT_TRUE((pred.masked_select(~in) == 0).all().item<bool>());
  EXPECT_TRUE((pred.masked_select(in) != 0).all().item<bool>());
  // The border itself is inside (inclusive bounds, as released).
  EXPECT_TRUE(rn::inside_image(at::tensor({1.0f, -1.0f, 0.0f}).view({1, 1, 3})).item<bool>());
  expect_mentions(error_of([&] { rn::project_points(at::randn({2, 5, 2}), at::randn({2, 4, 4})); }), {"points", "[B, N, 3]", "[2, 5, 2]"});
  expect_mentions(error_of([&] { rn::project_points(at::randn({2, 5, 3}), at::randn({1, 4, 4})); }), {"calib", "[2, 4, 4]", "[1, 4, 4]"});
}

TEST(InitWeights, NormalStd002ZeroBiasUnitNormsSeeded) {
  rn::HGFilter f(small_hg());
  rn::SdfMlp mlp;
  rn::init_weights(*f, 42);
  rn::init_weights(*mlp, 42);
  const at::Tensor w = mlp->layers[0]->weight;  // 263k samples
  EXPECT_NEAR(w.std().item<double>(), 0.02, 0.02 * 0.01);
  EXPECT_NEAR(w.mean().item<double>(), 0.0, 0.0002);
  for (const auto& p : f->named_parameters()) {
    const std::string& k = p.key();
    const bool norm = k.find("bn") != std::string::npos || k.find("downsample.0") != std::string::npos;
    if (k.size() > 5 && k.compare(k.size() - 5, 5, ".bias") == 0) {
      EXPECT_TRUE((p.value() == 0).all().item<bool>()) << k;
    } else if (norm) {
      EXPECT_TRUE((p.value() == 1).all().item<bool>()) << k;
    } else if (p.value().numel() > 2000) {
      EXPECT_NEAR(p.value().std().item<double>(), 0.02, 0.02 * 0.08) << k;
    }
  }
  // Same seed: bit-identical; another seed: different; global RNG untouched.
  // (Constructing a module draws LibTorch's default init from the global RNG;
  // init_weights itself must not.)
  rn::HGFilter g(small_hg());
  torch::manual_seed(7);
  const at::Tensor before = at::randn({4});
  torch::manual_seed(7);
  rn::init_weights(*g, 42);
  EXPECT_TRUE(at::equal(at::randn({4}), before));
  auto pg = g->named_parameters();
  for (const auto& p : f->named_parameters()) EXPECT_TRUE(at::equal(p.value(), pg[p.key()])) << p.key();
  rn::init_weights(*g, 43);
  EXPECT_FALSE(at::equal(f->conv1->weight, g->conv1->weight));
}

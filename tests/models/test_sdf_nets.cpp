// f_base, f_fine, the PIFu baseline, the hierarchical composition, the losses
// and the released key table.
#include <gtest/gtest.h>

#include <ATen/CPUGeneratorImpl.h>
#include <ATen/ops/cat.h>
#include <ATen/ops/diag.h>
#include <ATen/ops/eye.h>
#include <ATen/ops/stack.h>
#include <ATen/ops/rand.h>
#include <ATen/ops/randn.h>
#include <ATen/ops/tensor.h>
#include <ATen/ops/mse_loss.h>
#include <ATen/ops/full.h>
#include <ATen/ops/from_blob.h>
#include <torch/types.h>

#include <map>
#include <set>
#include <string>
#include <vector>

#include "rafare/geometry/box_filter.h"
#include "rafare/models/hierarchical_sdf.h"
#include "rafare/models/released_keys.h"
#include "rafare/models/sdf_nets.h"
#include "rafare/nn/feature_blur.h"
#include "rafare/nn/init_weights.h"
#include "rafare/nn/mixed_precision.h"
#include "tests/expect_error.h"

namespace rm = rafare::models;
namespace rn = rafare::nn;
using rafare::testing::error_of;
using rafare::testing::expect_mentions;

namespace {

const rn::SdfMlpOptions kSmallHead = rn::SdfMlpOptions().filter_channels({33, 64, 32, 16, 8, 1});

rn::HGFilterOptions small_hg(rn::NormType norm = rn::NormType::kGroup) {
  return rn::HGFilterOptions().num_stacks(2).stem_channels(16).mid_channels(32).features(64).hourglass_dim(32)
      .norm(norm).norm_groups(8);
}

rm::BaseSdfNet small_base(rn::NormType norm = rn::NormType::kGroup) {
  return rm::BaseSdfNet(rm::BaseSdfNetOptions().backbone(small_hg(norm)).head(kSmallHead));
}

rm::FineSdfNet small_fine(rn::NormType norm = rn::NormType::kGroup) {
  return rm::FineSdfNet(rm::FineSdfNetOptions()
                            .backbone(rn::EqualConvOptions().stem_channels(16).mid_channels(32).features(32)
                                          .norm(norm).norm_groups(8))
                            .head(kSmallHead));
}

rm::OccupancyNet small_occupancy() {
  return rm::OccupancyNet(rm::OccupancyNetOptions().backbone(small_hg()).head(
      rn::SdfMlpOptions::pifu_occupancy({33, 64, 32, 16, 8, 1})));
}

// diag(1, -1, 1, 1) per image: u = x, v = -y.
at::Tensor plain_calib(int64_t b) {
  at::Tensor c = at::eye(4).unsqueeze(0).repeat({b, 1, 1});
  c.select(1, 1).select(1, 1).fill_(-1.0);
  return c;
}

at::Tensor inside_points(int64_t b, int64_t n) { return at::rand({b, n, 3}) * 1.8 - 0.9; }

// Every parameter gets a defined gradient that is non-zero somewhere.
void expect_all_gradients(rm::PixelAlignedNetImpl& net, const std::vector<at::Tensor>& preds, const at::Tensor& target) {
  rm::sdf_loss(preds, target).backward();
  for (const auto& p : net.named_parameters()) {
    ASSERT_TRUE(p.value().grad().defined()) << p.key();
    EXPECT_GT(p.value().grad().abs().max().item<double>(), 0.0) << p.key();
  }
}

}  // namespace

TEST(BaseSdfNet, PerStackPredictionsInTrainingLastInEval) {
  rm::BaseSdfNet net = small_base();
  rn::init_weights(*net, 1);
  const at::Tensor images = at::randn({2, 4, 64, 64}), points = inside_points(2, 100), calib = plain_calib(2);
  net->train();
  const auto train = net->forward(images, points, calib);
  ASSERT_EQ(train.size(), 2u);
  for (const auto& p : train) EXPECT_EQ(p.sizes(), (std::vector<int64_t>{2, 100}));
  EXPECT_EQ(net->features().size(), 2u);
  net->eval();
  const auto eval = net->query(points, calib);
  ASSERT_EQ(eval.size(), 1u);
  EXPECT_TRUE(at::equal(eval[0], train[1]));  // group norm: train and eval agree
  // Keys: backbone.* and head.filters.*, the released PIFUNet's.
  for (const auto& p : net->named_parameters())
    EXPECT_TRUE(p.key().rfind("backbone.", 0) == 0 || p.key().rfind("head.filters.", 0) == 0) << p.key();
}

TEST(BaseSdfNet, QueryErrors) {
  rm::BaseSdfNet net = small_base();
  expect_mentions(error_of([&] { net->query(inside_points(1, 3), plain_calib(1)); }), {"filter(images) first"});
  net->filter(at::randn({2, 4, 64, 64}));
  expect_mentions(error_of([&] { net->query(inside_points(1, 3), plain_calib(1)); }), {"batch 1", "batch 2"});
  expect_mentions(error_of([&] { rm::BaseSdfNet(rm::BaseSdfNetOptions().backbone(small_hg())); }),
                  {"filter_channels[0]", "33", "257"});
}

// model.base.feature_blur: the kept maps are the backbone's, blurred; the
// parameters (and so the checkpoint keys) are the same.
TEST(BaseSdfNet, FeatureBlurBlursTheKeptMapsOnly) {
  torch::NoGradGuard no_grad;
  rm::BaseSdfNet plain = small_base();
  rm::BaseSdfNet blurred(rm::BaseSdfNetOptions().backbone(small_hg()).head(kSmallHead).feature_blur(1));
  rn::init_weights(*plain, 8);
  rn::init_weights(*blurred, 8);
  ASSERT_EQ(plain->named_parameters().keys(), blurred->named_parameters().keys());
  const at::Tensor img = at::randn({1, 4, 64, 64});
  plain->filter(img);
  blurred->filter(img);
  ASSERT_EQ(plain->features().size(), blurred->features().size());
  for (size_t i = 0; i < plain->features().size(); ++i)
    EXPECT_LT((blurred->features()[i] - rn::binomial_blur(plain->features()[i], 1)).abs().max().item<float>(), 1e-6f);
}

// model.base.global_code: the kept maps are the backbone's with the code's
// channels appended, constant over each map; the backbone and head keep
// their keys and the code adds global_code.<stack>.fc.*; the head must read
// the wider rows, and every parameter (the code's too) gets a gradient.
TEST(BaseSdfNet, GlobalCodeAppendsOnePerStackAndItsKeys) {
  const rn::SdfMlpOptions wide = rn::SdfMlpOptions().filter_channels({41, 64, 32, 16, 8, 1});
  rm::BaseSdfNet plain = small_base();
  rm::BaseSdfNet coded(rm::BaseSdfNetOptions().backbone(small_hg()).head(wide).global_code(8));
  rn::init_weights(*plain, 9);
  rn::init_weights(*coded, 9);
  std::set<std::string> extra;
  for (const auto& p : coded->named_parameters())
    if (p.key().rfind("global_code.", 0) == 0) extra.insert(p.key());
  EXPECT_EQ(extra, (std::set<std::string>{"global_code.0.fc.weight", "global_code.0.fc.bias",
                                          "global_code.1.fc.weight", "global_code.1.fc.bias"}));
  {
    torch::NoGradGuard no_grad;
    for (const auto& p : plain->named_parameters())
      if (p.key().rfind("backbone.", 0) == 0) coded->named_parameters()[p.key()].copy_(p.value());
    const at::Tensor img = at::randn({2, 4, 64, 64});
    plain->filter(img);
    coded->filter(img);
    ASSERT_EQ(coded->features().size(), 2u);
    for (size_t i = 0; i < 2; ++i) {
      const at::Tensor f = coded->features()[i];
      ASSERT_EQ(f.sizes(), (std::vector<int64_t>{2, 40, 16, 16}));
      EXPECT_TRUE(at::equal(f.narrow(1, 0, 32), plain->features()[i]));
      const at::Tensor code = f.narrow(1, 32, 8);
      EXPECT_TRUE(at::equal(code, code.narrow(2, 0, 1).narrow(3, 0, 1).expand_as(code)));
      EXPECT_TRUE(at::equal(code.select(3, 0).select(2, 0), coded->global_code[i]->code(plain->features()[i])));
    }
  }
  coded->train();
  const at::Tensor points = inside_points(2, 200);
  expect_all_gradients(*coded, coded->forward(at::randn({2, 4, 64, 64}), points, plain_calib(2)),
                       at::randn({2, 200}) * 0.1);
  expect_mentions(error_of([&] { rm::BaseSdfNet(rm::BaseSdfNetOptions().backbone(small_hg()).head(kSmallHead).global_code(8)); }),
                  {"filter_channels[0]", "41", "33"});
}

TEST(FineSdfNet, OnePredictionAndShallowFeatures) {
  rm::FineSdfNet net = small_fine();
  const auto preds = net->forward(at::randn({1, 4, 64, 64}), inside_points(1, 50), plain_calib(1));
  ASSERT_EQ(preds.size(), 1u);
  EXPECT_EQ(preds[0].sizes(), (std::vector<int64_t>{1, 50}));
  EXPECT_EQ(net->features()[0].sizes(), (std::vector<int64_t>{1, 32, 32, 32}));
}

TEST(OccupancyNet, SigmoidOutputAndLabels) {
  rm::OccupancyNet net = small_occupancy();
  rn::init_weights(*net, 2);
  const auto preds = net->forward(at::randn({1, 4, 64, 64}), inside_points(1, 50), plain_calib(1));
  ASSERT_EQ(preds.size(), 2u);
  EXPECT_TRUE((preds[1] > 0).all().item<bool>() && (preds[1] < 1).all().item<bool>());
  for (const auto& p : net->named_parameters())
    EXPECT_TRUE(p.key().rfind("backbone.", 0) == 0 || p.key().rfind("head.conv", 0) == 0) << p.key();
  const at::Tensor d = at::tensor({-0.1f, 0.0f, 0.2f, -1e-6f}).view({1, 4});
  EXPECT_TRUE(at::equal(rm::occupancy_labels(d), at::tensor({1.0f, 0.0f, 0.0f, 1.0f}).view({1, 4})));
  const std::vector<at::Tensor> p2{at::full({1, 4}, 0.5f)};
  EXPECT_NEAR(rm::occupancy_loss(p2, d).item<double>(), 0.25, 1e-7);
}

TEST(PixelAlignedNets, PointsOutsideTheImagePredictExactlyZero) {
  rm::BaseSdfNet base = small_base();
  rm::FineSdfNet fine = small_fine();
  rm::OccupancyNet occ = small_occupancy();
  rn::init_weights(*base, 3, 0.2);
  rn::init_weights(*fine, 3, 0.2);
  rn::init_weights(*occ, 3, 0.2);
  const at::Tensor images = at::randn({1, 4, 64, 64});
  // x or y beyond [-1, 1]; z anything.
  const at::Tensor pts = at::tensor({1.01f, 0.f, 0.f, 0.f, -1.5f, 0.3f, 3.f, 3.f, -0.9f, 0.2f, 0.1f, 0.f}).view({1, 4, 3});
  for (rm::PixelAlignedNetImpl* net : std::vector<rm::PixelAlignedNetImpl*>{base.get(), fine.get(), occ.get()}) {
    const auto preds = net->forward(images, pts, plain_calib(1));
    for (const auto& p : preds) {
      EXPECT_TRUE((p.narrow(1, 0, 3) == 0).all().item<bool>());
      EXPECT_NE(p[0][3].item<float>(), 0.0f);
    }
  }
}

TEST(PixelAlignedNets, ShallowEncoderIsLocalHourglassIsNot) {
  // Batch norm in eval mode (a fixed per-channel affine): with group norm the
  // statistics are image-wide, so no pixel is strictly outside any receptive
  // field; the locality tested here is the conv structure's.
  rm::BaseSdfNet base = small_base(rn::NormType::kBatch);
  rm::FineSdfNet fine = small_fine(rn::NormType::kBatch);
  rn::init_weights(*base, 4, 0.1);
  rn::init_weights(*fine, 4, 0.1);
  base->eval();
  fine->eval();
  torch::NoGradGuard g;
  const at::Tensor images = at::randn({1, 4, 64, 64});
  at::Tensor changed = images.clone();
  changed.narrow(3, 52, 12).normal_();  // columns 52..63 (u > 0.62)
  const at::Tensor pts = at::tensor({-0.5f, 0.1f, 0.2f, -0.6f, -0.4f, -0.1f}).view({1, 2, 3});  // columns ~16
  const auto calib = plain_calib(1);
  const at::Tensor f0 = fine->forward(images, pts, calib)[0], f1 = fine->forward(changed, pts, calib)[0];
  const at::Tensor b0 = base->forward(images, pts, calib)[0], b1 = base->forward(changed, pts, calib)[0];
  EXPECT_TRUE(at::equal(f0, f1));
  EXPECT_GT((b0 - b1).abs().max().item<double>(), 1e-3 * b0.abs().max().item<double>());
}

TEST(PixelAlignedNets, GradientsReachEveryParameter) {
  const at::Tensor images = at::randn({2, 4, 64, 64}), pts = inside_points(2, 64), calib = plain_calib(2);
  const at::Tensor d = at::randn({2, 64}) * 0.05;
  rm::BaseSdfNet base = small_base();
  rn::init_weights(*base, 5);
  expect_all_gradients(*base, base->forward(images, pts, calib), d);
  rm::FineSdfNet fine = small_fine();
  rn::init_weights(*fine, 5);
  expect_all_gradients(*fine, fine->forward(images, pts, calib), d);
  rm::OccupancyNet occ = small_occupancy();
  rn::init_weights(*occ, 5);
  const auto preds = occ->forward(images, pts, calib);
  rm::occupancy_loss(preds, d).backward();
  for (const auto& p : occ->named_parameters()) {
    ASSERT_TRUE(p.value().grad().defined()) << p.key();
    EXPECT_GT(p.value().grad().abs().max().item<double>(), 0.0) << p.key();
  }
}

TEST(PixelAlignedNets, InitIsNormal002AndSeeded) {
  rm::BaseSdfNet a = small_base(), b = small_base();
  rn::init_weights(*a, 11);
  rn::init_weights(*b, 11);
  for (const auto& p : b->named_parameters()) EXPECT_TRUE(at::equal(p.value(), a->named_parameters()[p.key()])) << p.key();
  const at::Tensor w = a->backbone->conv4->conv1->weight;  // [32, 32, 3, 3]: 9216 samples
  EXPECT_NEAR(w.std().item<double>(), 0.02, 0.02 * 0.05);
}

TEST(HierarchicalSdf, BoxFilterMatchesTheGeometryLayer) {
  const int r = 11;
  rafare::geometry::Grid g(r, 0.0f);
  for (auto& v : g.values) v = static_cast<float>(std::rand()) / RAND_MAX - 0.5f;
  const rafare::geometry::Grid ref = rafare::geometry::box_filter(g, 5);
  const at::Tensor t = at::from_blob(g.values.data(), {r, r, r}, at::kFloat).clone();
  const at::Tensor ours = rm::box_filter3d(t, 5);
  const at::Tensor expect = at::from_blob(const_cast<float*>(ref.values.data()), {r, r, r}, at::kFloat);
  EXPECT_LT((ours - expect).abs().max().item<double>(), 1e-6);
  // k = 3, and a batch filtered item by item.
  const rafare::geometry::Grid ref3 = rafare::geometry::box_filter(g, 3);
  const at::Tensor expect3 = at::from_blob(const_cast<float*>(ref3.values.data()), {r, r, r}, at::kFloat);
  EXPECT_LT((rm::box_filter3d(t, 3) - expect3).abs().max().item<double>(), 1e-6);
  const at::Tensor batch = at::stack({t, -2 * t});
  const at::Tensor filtered = rm::box_filter3d(batch, 5);
  EXPECT_LT((filtered[0] - expect).abs().max().item<double>(), 1e-6);
  EXPECT_LT((filtered[1] + 2 * expect).abs().max().item<double>(), 2e-6);
  // Batched, constant-preserving (clamp-to-edge), same shape.
  const at::Tensor c = at::full({2, 6, 6, 6}, 0.25f);
  EXPECT_TRUE(at::allclose(rm::box_filter3d(c, 5), c, 0, 1e-7));
  expect_mentions(error_of([] { rm::box_filter3d(at::zeros({4, 4, 4}), 4); }), {"odd", "4"});
  expect_mentions(error_of([] { rm::box_filter3d(at::zeros({4, 5, 4}), 5); }), {"[R, R, R]", "[4, 5, 4]"});
}

TEST(HierarchicalSdf, ComposeAndFineTargets) {
  const at::Tensor d = at::randn({8, 8, 8}) * 0.1;
  const at::Tensor box = rm::box_filter3d(d, 5);
  // Paper: base = d and fine = d - box5(d) compose back to d.
  rm::HierarchicalSdfOptions paper;
  EXPECT_TRUE(at::allclose(rm::compose(d, d - box, paper), d, 1e-6, 1e-6));
  EXPECT_TRUE(at::equal(rm::fine_target(d, box, at::Tensor(), paper), d - box));
  // Released, read consistently: f_fine learns (gt - base) / 0.001 and the
  // composition is base + 0.001 * fine. A fine net that outputs exactly its
  // training target, over any base (here a noisy one), gives back gt.
  rm::HierarchicalSdfOptions released = rm::HierarchicalSdfOptions().fine_target(rm::FineTarget::kReleasedResidual);
  const at::Tensor noisy_base = d + at::randn({8, 8, 8}) * 0.01;
  const at::Tensor exact_fine = rm::fine_target(d, at::Tensor(), noisy_base, released);
  EXPECT_TRUE(at::allclose(rm::compose(noisy_base, exact_fine, released), d, 1e-5, 1e-6));
  // Its targets are the residual in units of the factor: O(1), not O(0.001).
  EXPECT_TRUE(at::allclose(exact_fine, (d - noisy_base) * 1000, 1e-4, 1e-4));
  const at::Tensor fine = at::randn({8, 8, 8});
  EXPECT_TRUE(at::allclose(rm::compose(d, fine, released), d + 0.001 * fine, 1e-6, 1e-7));
  at::Tensor base_pred = (at::randn({2, 5}) * 0.1).requires_grad_();
  const at::Tensor gt = at::randn({2, 5});
  const at::Tensor t = rm::fine_target(gt, at::Tensor(), base_pred, released);
  EXPECT_TRUE(at::allclose(t, (gt - base_pred.detach()) / 0.001));
  EXPECT_FALSE(t.requires_grad());
  EXPECT_EQ(rm::parse_fine_target("released_residual"), rm::FineTarget::kReleasedResidual);
  expect_mentions(error_of([] { rm::parse_fine_target("x", "train.fine.target"); }),
                  {"train.fine.target", "'x'", "paper_high_pass, released_residual"});
  expect_mentions(error_of([&] { rm::compose(d, at::zeros({4, 4, 4})); }), {"base_grid vs fine_grid", "[4, 4, 4]"});
}

TEST(HierarchicalSdf, StackedMseAveragesStacks) {
  const at::Tensor target = at::randn({2, 7});
  const std::vector<at::Tensor> preds{at::randn({2, 7}), at::randn({2, 7}), at::randn({2, 7})};
  double expect = 0;
  for (const auto& p : preds) expect += at::mse_loss(p, target).item<double>() / 3;
  EXPECT_NEAR(rm::sdf_loss(preds, target).item<double>(), expect, 1e-6);
  expect_mentions(error_of([&] { rm::sdf_loss({at::randn({2, 6})}, target); }), {"prediction 0", "[2, 6]", "[2, 7]"});
}

// Within the truncation the loss is the MSE (or L1); beyond it a prediction
// only has to be at least the truncation away on the target's side.
TEST(HierarchicalSdf, TruncatedAndL1Losses) {
  const double t = 0.04;
  const at::Tensor target = at::tensor({0.01, -0.03, 0.5, -0.2, 0.04, 0.3}).view({1, 6});
  const at::Tensor pred = at::tensor({0.02, -0.01, 0.06, 0.01, 0.01, -0.1}).view({1, 6});
  // Residuals: 0.01, 0.02, 0 (0.06 >= 0.04), 0.04 + 0.01 (wrong side),
  // 0.04 - 0.01 (at the truncation: far), 0.04 + 0.1.
  const double r[6] = {0.01, 0.02, 0, 0.05, 0.03, 0.14};
  double mse = 0, l1 = 0;
  for (double v : r) mse += v * v / 6, l1 += v / 6;
  const rm::SdfLossOptions truncated = rm::SdfLossOptions().truncation(t);
  EXPECT_NEAR(rm::sdf_point_loss(pred, target, truncated).item<double>(), mse, 1e-9);
  EXPECT_NEAR(rm::sdf_loss({pred, pred}, target, truncated).item<double>(), mse, 1e-9);
  EXPECT_NEAR(rm::sdf_point_loss(pred, target, rm::SdfLossOptions(truncated).kind(rm::SdfLoss::kL1)).item<double>(), l1,
              1e-9);
  EXPECT_NEAR(rm::sdf_point_loss(pred, target).item<double>(), at::mse_loss(pred, target).item<double>(), 1e-12);
  EXPECT_NEAR(rm::sdf_point_loss(pred, target, rm::SdfLossOptions().kind(rm::SdfLoss::kL1)).item<double>(),
              (pred - target).abs().mean().item<double>(), 1e-12);
  // Far points predicted beyond the truncation on the right side have no gradient.
  const at::Tensor p = pred.clone().requires_grad_();
  rm::sdf_point_loss(p, target, truncated).backward();
  EXPECT_EQ(p.grad()[0][2].item<double>(), 0.0);
  EXPECT_NE(p.grad()[0][3].item<double>(), 0.0);
  expect_mentions(error_of([&] { rm::sdf_point_loss(pred, target, rm::SdfLossOptions().truncation(-1)); }),
                  {"truncation", ">= 0"});
  EXPECT_EQ(rm::parse_sdf_loss("l1"), rm::SdfLoss::kL1);
  expect_mentions(error_of([] { rm::parse_sdf_loss("huber", "train.base.loss"); }),
                  {"train.base.loss", "'huber'", "mse, l1"});
}

TEST(ReleasedKeys, TableCoversEveryKeyAndListsTheUnusedNorms) {
  rm::BaseSdfNet net = small_base();
  const auto table = rm::released_key_table(*net, rm::ReleasedCode::kRafare);
  std::map<std::string, int> plain;
  std::set<std::string> released;
  int aliases = 0, unused = 0;
  for (const auto& r : table) {
    EXPECT_TRUE(released.insert(r.released).second) << "duplicate released key " << r.released;
    if (r.ours.empty()) {
      ++unused;
      EXPECT_NE(r.released.find(".bn4."), std::string::npos) << r.released;
      EXPECT_NE(r.note.find("unused"), std::string::npos);
    } else if (!r.note.empty()) {
      ++aliases;
      EXPECT_NE(r.released.find(".bn4."), std::string::npos);
      EXPECT_NE(r.ours.find(".downsample.0."), std::string::npos);
    } else {
      EXPECT_EQ(r.ours, r.released);  // names equal to the released ones
      ++plain[r.ours];
    }
  }
  for (const auto& p : net->named_parameters()) EXPECT_EQ(plain[p.key()], 1) << p.key();
  EXPECT_EQ(plain.size(), net->named_parameters().size() + net->named_buffers().size());
  // Projected blocks: conv2 (16 -> 32), conv4 (32 -> 64); the rest are in == out.
  EXPECT_EQ(aliases, 2 * 2);
  EXPECT_GT(unused, 0);
  EXPECT_TRUE(released.count("backbone.conv2.bn4.weight") && released.count("backbone.m1.b2_plus_1.bn4.bias"));
  // PIFu: image_filter. / surface_classifier. prefixes.
  const auto pifu = rm::released_key_table(*small_occupancy(), rm::ReleasedCode::kPifu);
  std::set<std::string> pk;
  for (const auto& r : pifu) pk.insert(r.released);
  EXPECT_TRUE(pk.count("image_filter.conv1.weight") && pk.count("surface_classifier.conv4.bias") &&
              pk.count("image_filter.top_m_0.bn4.weight"));
  // EqualConv blocks have no residual: every bn4 is unused.
  int fine_unused = 0;
  for (const auto& r : rm::released_key_table(*small_fine(), rm::ReleasedCode::kRafare)) fine_unused += r.ours.empty();
  EXPECT_EQ(fine_unused, 3 * 2);
}

TEST(ReleasedKeys, ExportImportRoundTripAndErrors) {
  const at::Tensor images = at::randn({1, 4, 64, 64}), pts = inside_points(1, 30), calib = plain_calib(1);
  rm::BaseSdfNet a = small_base(), b = small_base();
  rn::init_weights(*a, 21);
  rn::init_weights(*b, 22);
  const auto dict = rm::to_released_state_dict(*a, rm::ReleasedCode::kRafare);
  const auto report = rm::load_released_state_dict(*b, dict, rm::ReleasedCode::kRafare);
  EXPECT_TRUE(report.missing.empty());
  EXPECT_TRUE(report.unexpected.empty());
  EXPECT_FALSE(report.ignored.empty());
  EXPECT_TRUE(at::equal(a->forward(images, pts, calib)[1], b->forward(images, pts, calib)[1]));

  auto extra = dict;
  extra.emplace_back("backbone.nonsense", at::zeros({1}));
  extra.erase(extra.begin());
  const auto r2 = rm::load_released_state_dict(*b, extra, rm::ReleasedCode::kRafare);
  EXPECT_EQ(r2.unexpected, std::vector<std::string>{"backbone.nonsense"});
  EXPECT_EQ(r2.missing, std::vector<std::string>{dict.front().first});

  auto bad = dict;
  for (auto& kv : bad)
    if (kv.first == "head.filters.0.weight") kv.second = at::zeros({64, 34, 1});
  expect_mentions(error_of([&] { rm::load_released_state_dict(*b, bad, rm::ReleasedCode::kRafare); }),
                  {"head.filters.0.weight", "[64, 34, 1]", "[64, 33, 1]"});
  auto split = dict;
  for (auto& kv : split)
    if (kv.first == "backbone.conv2.bn4.weight") kv.second = kv.second + 1;
  expect_mentions(error_of([&] { rm::load_released_state_dict(*b, split, rm::ReleasedCode::kRafare); }),
                  {"backbone.conv2.downsample.0.weight", "backbone.conv2.bn4.weight", "differ"});
}

TEST(FineSdfNet, PaperSizeFeatureMap) {
  // FACTS.md: a 512 input gives f_fine a 256-channel 256x256 map (~55 GFLOP: no grad).
  torch::NoGradGuard g;
  rm::FineSdfNet net;
  net->filter(at::randn({1, 4, 512, 512}));
  EXPECT_EQ(net->features()[0].sizes(), (std::vector<int64_t>{1, 256, 256, 256}));
}

namespace {

double rel_diff(const at::Tensor& a, const at::Tensor& b) { return ((a - b).norm() / b.norm()).item<double>(); }

// One L1 step's prediction and gradient under `precision`, as the trainer
// takes it (filter and query under the scope, the loss in float32).
at::Tensor l1_step(rm::PixelAlignedNetImpl& net, rn::Precision precision, at::Tensor* grad) {
  at::Generator gen = at::make_generator<at::CPUGeneratorImpl>(5);
  const at::Tensor images = at::rand({2, 4, 64, 64}, gen) * 2 - 1;
  const at::Tensor points = at::rand({2, 300, 3}, gen) * 2 - 1;
  const at::Tensor calib = at::diag(at::tensor({1.0f, -1.0f, 1.0f, 1.0f})).unsqueeze(0).repeat({2, 1, 1});
  const at::Tensor target = at::randn({2, 300}, gen) * 0.02;
  net.zero_grad();
  at::Tensor pred;
  {
    rn::AutocastScope amp(precision, c10::DeviceType::CPU);
    net.filter(images);
    for (const at::Tensor& f : net.features()) EXPECT_EQ(f.scalar_type(), at::kFloat);
    pred = rn::to_full_precision(net.query(points, calib).back());
  }
  (pred - target).abs().mean().backward();
  std::vector<at::Tensor> grads;
  for (const at::Tensor& p : net.parameters()) {
    EXPECT_EQ(p.scalar_type(), at::kFloat);
    EXPECT_EQ(p.grad().scalar_type(), at::kFloat);
    grads.push_back(p.grad().flatten());
  }
  *grad = at::cat(grads);
  return pred.detach();
}

void expect_bfloat16_rounding_only(rm::PixelAlignedNetImpl& net) {
  rn::init_weights(net, 3);
  net.train();
  at::Tensor g32, g16;
  const at::Tensor p32 = l1_step(net, rn::Precision::kFloat32, &g32);
  const at::Tensor p16 = l1_step(net, rn::Precision::kBFloat16, &g16);
  // bfloat16 keeps 8 bits of mantissa (relative rounding 2^-9): the outputs
  // move by about that per layer, not more, and not by nothing.
  const double dp = rel_diff(p16, p32), dg = rel_diff(g16, g32);
  EXPECT_GT(dp, 1e-5) << "bf16 changed nothing: autocast was not on";
  EXPECT_LT(dp, 0.03);
  EXPECT_GT(dg, 1e-5);
  EXPECT_LT(dg, 0.05);
}

}  // namespace

TEST(PixelAlignedNets, UnderBf16AutocastTheyAreFloat32ToBfloat16sRounding) {
  // f_base as demo.yaml builds it (reduced: one stack of depth 2, group norm,
  // a global code), and f_fine, whose shallow blocks have no residual.
  rm::BaseSdfNetOptions bo;
  bo.backbone(rn::HGFilterOptions().num_stacks(1).hg_depth(2).stem_channels(16).mid_channels(32).features(32)
                  .hourglass_dim(32).norm_groups(8));
  bo.global_code(8);
  bo.head(rn::SdfMlpOptions().filter_channels({32 + 8 + 1, 64, 48, 32, 16, 1}));
  rm::BaseSdfNet base(bo);
  {
    SCOPED_TRACE("f_base");
    expect_bfloat16_rounding_only(*base);
  }
  rm::FineSdfNetOptions fo;
  fo.backbone(rn::EqualConvOptions().stem_channels(16).mid_channels(16).features(16).norm_groups(4));
  fo.head(rn::SdfMlpOptions().filter_channels({16 + 1, 32, 24, 16, 8, 1}));
  rm::FineSdfNet fine(fo);
  SCOPED_TRACE("f_fine");
  expect_bfloat16_rounding_only(*fine);
}

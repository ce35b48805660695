// pix2pixHD's losses (LSGAN, feature matching, VGG19 perceptual) and the L1
// normal loss: analytic values, weighting, detaching, gradients, errors.
#include <gtest/gtest.h>

#include <ATen/ops/full.h>
#include <ATen/ops/ones.h>
#include <ATen/ops/rand.h>
#include <ATen/ops/randn.h>
#include <ATen/ops/zeros.h>

#include <map>
#include <set>

#include "rafare/nn/gan_losses.h"
#include "rafare/nn/pix2pixhd.h"
#include "rafare/nn/vgg19.h"
#include "tests/expect_error.h"

namespace rafare::nn {
namespace {

using rafare::testing::error_of;
using rafare::testing::expect_mentions;

ScaleFeatures constant_scales(double last, double inner, int n_scales = 2, int n_feats = 5) {
  ScaleFeatures s(n_scales);
  for (int i = 0; i < n_scales; ++i) {
    for (int j = 0; j < n_feats; ++j) {
      s[i].push_back(at::full({2, 3, 8 >> i, 8 >> i}, j + 1 == n_feats ? last : inner));
    }
  }
  return s;
}

TEST(LSGAN, AnalyticOnConstants) {
  // Scores c everywhere on 2 scales: real loss 2 (c - 1)^2, fake loss 2 c^2.
  for (double c : {0.0, 0.3, 1.0, -2.0}) {
    const auto s = constant_scales(c, 7.0);
    EXPECT_NEAR(lsgan_loss(s, true).item<double>(), 2 * (c - 1) * (c - 1), 1e-6) << c;
    EXPECT_NEAR(lsgan_loss(s, false).item<double>(), 2 * c * c, 1e-6) << c;
  }
  // Only the last feature counts.
  auto s = constant_scales(1.0, 0.0);
  s[0][0] = at::full({2, 3, 8, 8}, 100.0);
  EXPECT_EQ(lsgan_loss(s, true).item<double>(), 0.0);
}

TEST(LSGAN, GradientAndErrors) {
  at::Tensor p = at::zeros({1, 1, 4, 4}).requires_grad_(true);
  lsgan_loss({{p}}, true).backward();
  // d/dp mean((p - 1)^2) = 2 (p - 1) / n.
  EXPECT_NEAR(p.grad()[0][0][0][0].item<double>(), -2.0 / 16, 1e-7);
  expect_mentions(error_of([] { lsgan_loss({}, true); }), {"lsgan_loss", "none"});
  expect_mentions(error_of([] { lsgan_loss({{}}, true); }), {"predictions[0]", "empty"});
}

TEST(FeatureMatching, ZeroForIdenticalAndScalesWithLambda) {
  const auto real = constant_scales(0.5, 1.0);
  ScaleFeatures fake = real;
  EXPECT_EQ(feature_matching_loss(fake, real, 3).item<double>(), 0.0);
  // Every intermediate feature off by 1 (the last by 100, excluded):
  // lambda * 4/(n_layers+1) * 1/num_D * (num_D * 4 features * 1) = lambda * 4.
  fake = constant_scales(100.5, 2.0);
  EXPECT_NEAR(feature_matching_loss(fake, real, 3).item<double>(), 40.0, 1e-5);
  EXPECT_NEAR(feature_matching_loss(fake, real, 3, 1.0).item<double>(), 4.0, 1e-6);
  EXPECT_NEAR(feature_matching_loss(fake, real, 3, 20.0).item<double>(), 80.0, 1e-5);
}

TEST(FeatureMatching, OnDiscriminatorOutputsRealSideDetached) {
  MultiscaleDiscriminator d(MultiscaleDiscriminatorOptions().ndf(8));
  const at::Tensor real_in = at::randn({1, 6, 32, 32});
  const at::Tensor fake_in = at::randn({1, 6, 32, 32}).requires_grad_(true);
  const auto fr = d->forward(real_in), ff = d->forward(fake_in);
  const at::Tensor loss = feature_matching_loss(ff, fr, 3);
  EXPECT_GT(loss.item<double>(), 0.0);
  loss.backward();
  EXPECT_GT(fake_in.grad().abs().max().item<double>(), 0.0);
  // Mismatched structures name what differs.
  ScaleFeatures short_fake = ff;
  short_fake[1].pop_back();
  expect_mentions(error_of([&] { feature_matching_loss(short_fake, fr, 3); }), {"scale 1", "4 features", "real 5"});
  expect_mentions(error_of([&] { feature_matching_loss({ff[0]}, fr, 3); }), {"same number", "1 and 2"});
}

TEST(L1NormalLoss, PlainAndMasked) {
  const at::Tensor t = at::zeros({2, 3, 4, 4});
  at::Tensor p = at::full({2, 3, 4, 4}, 0.5);
  EXPECT_NEAR(l1_normal_loss(p, t).item<double>(), 0.5, 1e-7);
  // Error only where the mask is off: masked loss 0.
  at::Tensor m = at::zeros({2, 1, 4, 4});
  m.narrow(3, 0, 2).fill_(1.0);
  p = at::zeros({2, 3, 4, 4});
  p.narrow(3, 2, 2).fill_(9.0);
  EXPECT_EQ(l1_normal_loss(p, t, m).item<double>(), 0.0);
  EXPECT_NEAR(l1_normal_loss(p, t).item<double>(), 4.5, 1e-6);
  // [B, H, W] masks and an empty mask (0, not NaN).
  EXPECT_EQ(l1_normal_loss(p, t, m.squeeze(1)).item<double>(), 0.0);
  EXPECT_EQ(l1_normal_loss(p, t, at::zeros({2, 1, 4, 4})).item<double>(), 0.0);
  expect_mentions(error_of([&] { l1_normal_loss(p, t, at::ones({2, 1, 5, 4})); }), {"mask", "[2, 1, 5, 4]"});
  expect_mentions(error_of([&] { l1_normal_loss(p, at::zeros({2, 3, 4, 5})); }), {"same shape", "[2, 3, 4, 5]"});
}

// A torchvision-shaped vgg19 state dict with random values (features.* and the
// unused classifier / conv5_2+ keys a real file carries).
std::map<std::string, at::Tensor> fake_torchvision_vgg19() {
  std::map<std::string, at::Tensor> sd;
  VGGLoss shapes;
  for (const auto& p : shapes->named_parameters()) sd["" + p.key()] = at::randn(p.value().sizes()) * 0.05;
  sd["features.30.weight"] = at::randn({512, 512, 3, 3});
  sd["classifier.0.weight"] = at::randn({8, 8});
  return sd;
}

TEST(VGGLoss, OffByDefaultAndErrorWithoutWeights) {
  VGGLoss off;
  const at::Tensor x = at::rand({1, 3, 32, 32});
  EXPECT_EQ(off->forward(x, x * 0.0).item<double>(), 0.0);
  VGGLoss on(VGGLossOptions().enabled(true));
  expect_mentions(error_of([&] { on->forward(x, x); }), {"VGGLoss", "no VGG19 weights", "features.0.weight"});
  auto sd = fake_torchvision_vgg19();
  sd.erase("features.21.bias");
  expect_mentions(error_of([&] { on->load_torchvision_state_dict(sd); }), {"missing key 'features.21.bias'", "[512]"});
  EXPECT_FALSE(on->loaded());
  sd = fake_torchvision_vgg19();
  sd["features.5.weight"] = at::randn({128, 64, 3, 1});
  expect_mentions(error_of([&] { on->load_torchvision_state_dict(sd); }),
                  {"features.5.weight", "[128, 64, 3, 1]", "[128, 64, 3, 3]"});
}

TEST(VGGLoss, KeysSlicesWeightsAndGradient) {
  EXPECT_EQ(VGGLossImpl::required_keys().size(), 26u);  // 13 convs up to conv5_1
  EXPECT_EQ(VGGLossImpl::required_keys().back(), "features.28.bias");
  VGGLoss loss(VGGLossOptions().enabled(true));
  std::set<std::string> keys;
  for (const auto& p : loss->named_parameters()) keys.insert(p.key());
  const auto req = VGGLossImpl::required_keys();
  EXPECT_EQ(keys, std::set<std::string>(req.begin(), req.end()));  // a subset of torchvision's names
  loss->load_torchvision_state_dict(fake_torchvision_vgg19());
  ASSERT_TRUE(loss->loaded());
  const at::Tensor x = at::rand({1, 3, 32, 32}) * 2 - 1;
  const auto f = loss->extract(x);
  ASSERT_EQ(f.size(), 5u);
  EXPECT_EQ(f[0].sizes(), (at::IntArrayRef{1, 64, 32, 32}));
  EXPECT_EQ(f[1].sizes(), (at::IntArrayRef{1, 128, 16, 16}));
  EXPECT_EQ(f[2].sizes(), (at::IntArrayRef{1, 256, 8, 8}));
  EXPECT_EQ(f[3].sizes(), (at::IntArrayRef{1, 512, 4, 4}));
  EXPECT_EQ(f[4].sizes(), (at::IntArrayRef{1, 512, 2, 2}));
  for (const auto& t : f) EXPECT_GE(t.min().item<double>(), 0.0);  // post-ReLU
  const at::Tensor y = at::rand({1, 3, 32, 32}) * 2 - 1;
  EXPECT_EQ(loss->forward(x, x).item<double>(), 0.0);
  // The documented weighting: 10 * sum w_i L1_i.
  const auto g = loss->extract(y);
  double expect = 0;
  for (size_t i = 0; i < 5; ++i) expect += VGGLossImpl::kLayerWeights[i] * (f[i] - g[i]).abs().mean().item<double>();
  const at::Tensor xr = x.clone().requires_grad_(true);
  const at::Tensor l = loss->forward(xr, y);
  EXPECT_NEAR(l.item<double>(), 10 * expect, 1e-4 * (1 + 10 * expect));
  l.backward();
  EXPECT_GT(xr.grad().abs().max().item<double>(), 0.0);
  for (const auto& p : loss->parameters()) EXPECT_FALSE(p.grad().defined());  // frozen
}

}  // namespace
}  // namespace rafare::nn

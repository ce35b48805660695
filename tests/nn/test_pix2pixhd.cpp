// pix2pixHD generators and discriminators: shapes, ranges, checkpoint keys,
// seeded init, gradients, errors, and parity with an independent PyTorch
// reference (tools/reference/pix2pixhd_reference.py, run with /usr/bin/python3).
#include <gtest/gtest.h>

#include <ATen/Context.h>
#include <ATen/core/jit_type.h>
#include <ATen/ops/randn.h>

#include <cstdio>
#include <cstdlib>
#include <functional>
#include <iostream>
#include <set>
#include <string>

#include "rafare/nn/pix2pixhd.h"
#include "tests/expect_error.h"
#include "tests/python_reference.h"
#include "tests/subprocess.h"

namespace rafare::nn {
namespace {

using rafare::testing::python_has_torch;

using rafare::testing::error_of;
using rafare::testing::expect_mentions;

GlobalGeneratorOptions small_global() { return GlobalGeneratorOptions().ngf(8).n_downsampling(3).n_blocks(2); }
LocalEnhancerOptions small_local() {
  return LocalEnhancerOptions().ngf(8).n_downsample_global(2).n_blocks_global(2).n_blocks_local(1);
}
MultiscaleDiscriminatorOptions small_d() { return MultiscaleDiscriminatorOptions().ndf(8); }

std::set<std::string> keys_of(torch::nn::Module& m) {
  std::set<std::string> keys;
  for (const auto& p : m.named_parameters()) keys.insert(p.key());
  for (const auto& b : m.named_buffers()) keys.insert(b.key());
  return keys;
}

TEST(GlobalGenerator, ShapeAndTanhRange) {
  GlobalGenerator g(small_global());
  const at::Tensor x = at::randn({2, 3, 64, 64}) * 3.0;
  const at::Tensor y = g->forward(x);
  EXPECT_EQ(y.sizes(), (at::IntArrayRef{2, 3, 64, 64}));
  EXPECT_LE(y.abs().max().item<double>(), 1.0);
  EXPECT_GT(y.abs().max().item<double>(), 0.0);
}

TEST(GlobalGenerator, KeysArePix2PixHDs) {
  // Default config (ngf 64, 3 downsamplings, 9 blocks): pix2pixHD's --netG global.
  GlobalGenerator g;
  const auto keys = keys_of(*g);
  // 1 + 3 + 9*2 + 3 + 1 convs, weight and bias each; instance norm has no parameters.
  EXPECT_EQ(keys.size(), 2u * 26u);
  for (const char* k : {"model.1.weight", "model.1.bias", "model.4.weight", "model.10.weight",
                        "model.13.conv_block.1.weight", "model.13.conv_block.5.bias", "model.21.conv_block.5.weight",
                        "model.22.weight", "model.28.weight", "model.32.weight", "model.32.bias"}) {
    EXPECT_TRUE(keys.count(k)) << k;
  }
  EXPECT_EQ(g->model->size(), 34u);
  EXPECT_EQ(g->named_parameters()["model.22.weight"].sizes(), (at::IntArrayRef{512, 256, 3, 3}));  // ConvT: [in, out]
  EXPECT_EQ(g->named_parameters()["model.32.weight"].sizes(), (at::IntArrayRef{3, 64, 7, 7}));
}

TEST(GlobalGenerator, BatchNormKeysMatchPyTorchs) {
  GlobalGenerator g(small_global().norm(Pix2PixHDNorm::kBatch));
  const auto keys = keys_of(*g);
  for (const char* k : {"model.2.weight", "model.2.bias", "model.2.running_mean", "model.2.running_var",
                        "model.2.num_batches_tracked", "model.13.conv_block.2.running_var"}) {
    EXPECT_TRUE(keys.count(k)) << k;
  }
}

TEST(GlobalGenerator, SeededInit) {
  GlobalGenerator a(small_global().seed(3)), b(small_global().seed(3)), c(small_global().seed(4));
  const auto pa = a->named_parameters(), pb = b->named_parameters(), pc = c->named_parameters();
  bool any_diff = false;
  for (const auto& item : pa) {
    EXPECT_TRUE(item.value().equal(pb[item.key()])) << item.key();
    if (!item.value().equal(pc[item.key()])) any_diff = true;
    if (item.key().size() > 4 && item.key().substr(item.key().size() - 4) == "bias") {
      EXPECT_EQ(item.value().abs().max().item<double>(), 0.0) << item.key();
    }
  }
  EXPECT_TRUE(any_diff);
  const at::Tensor w = pa["model.4.weight"];  // 8*16*9 values
  EXPECT_NEAR(w.std().item<double>(), 0.02, 0.003);
  EXPECT_NEAR(w.mean().item<double>(), 0.0, 0.003);
  GlobalGenerator bn(small_global().norm(Pix2PixHDNorm::kBatch).seed(1));
  const at::Tensor nw = bn->named_parameters()["model.5.weight"];
  EXPECT_NEAR(nw.mean().item<double>(), 1.0, 0.02);
}

TEST(GlobalGenerator, GradientsReachEveryParameter) {
  GlobalGenerator g(small_global());
  const at::Tensor y = g->forward(at::randn({2, 3, 32, 32}));
  (y * at::randn(y.sizes())).sum().backward();
  const std::string last_bias = "model." + std::to_string(g->model->size() - 2) + ".bias";
  for (const auto& p : g->named_parameters()) {
    ASSERT_TRUE(p.value().grad().defined()) << p.key();
    EXPECT_TRUE(p.value().grad().isfinite().all().item<bool>()) << p.key();
    // A conv bias followed by instance norm is cancelled by its mean
    // subtraction (gradient 0 analytically), as in pix2pixHD; every weight
    // and the last conv's bias must receive a gradient.
    const bool bias_before_norm = p.key().find("bias") != std::string::npos && p.key() != last_bias;
    if (!bias_before_norm) EXPECT_GT(p.value().grad().abs().max().item<double>(), 0.0) << p.key();
  }
}

TEST(GlobalGenerator, Errors) {
  GlobalGenerator g(small_global());
  expect_mentions(error_of([&] { g->forward(at::randn({1, 4, 64, 64})); }), {"GlobalGenerator", "[1, 4, 64, 64]", "[B, 3, H, W]"});
  expect_mentions(error_of([&] { g->forward(at::randn({1, 3, 60, 64})); }), {"GlobalGenerator", "multiples of 8"});
  expect_mentions(error_of([] { GlobalGenerator(GlobalGeneratorOptions().ngf(0)); }), {"ngf", "found 0"});
}

TEST(LocalEnhancer, ShapeRangeAndKeys) {
  LocalEnhancer g(small_local());
  const at::Tensor y = g->forward(at::randn({2, 3, 64, 64}));
  EXPECT_EQ(y.sizes(), (at::IntArrayRef{2, 3, 64, 64}));
  EXPECT_LE(y.abs().max().item<double>(), 1.0);

  // RAFaRe's normal nets: ngf 32, 4 global downsamplings, 9 global blocks, 3 local.
  LocalEnhancer full;
  const auto keys = keys_of(*full);
  EXPECT_EQ(full->model->size(), 37u);  // the 40 layers of the global generator minus 3
  for (const char* k : {"model.1.weight", "model.13.weight", "model.16.conv_block.1.weight",
                        "model.24.conv_block.5.weight", "model.25.weight", "model.34.weight",
                        "model1_1.1.weight", "model1_1.4.weight", "model1_2.0.conv_block.1.weight",
                        "model1_2.2.conv_block.5.bias", "model1_2.3.weight", "model1_2.7.weight", "model1_2.7.bias"}) {
    EXPECT_TRUE(keys.count(k)) << k;
  }
  EXPECT_FALSE(keys.count("model.38.weight"));  // the global generator's final conv is dropped
  auto params = full->named_parameters();
  EXPECT_EQ(params["model.1.weight"].sizes(), (at::IntArrayRef{64, 3, 7, 7}));  // global width 2 ngf
  EXPECT_EQ(params["model.34.weight"].sizes(), (at::IntArrayRef{128, 64, 3, 3}));
  EXPECT_EQ(params["model1_1.4.weight"].sizes(), (at::IntArrayRef{64, 32, 3, 3}));
  EXPECT_EQ(params["model1_2.7.weight"].sizes(), (at::IntArrayRef{3, 32, 7, 7}));
  // 2 * (1 + 4 + 18 + 4) global + 2 * 2 model1_1 + 2 * (6 + 1 + 1) model1_2.
  EXPECT_EQ(params.size(), 2u * 27u + 4u + 16u);
}

TEST(LocalEnhancer, GradientsReachEveryParameter) {
  LocalEnhancer g(small_local());
  const at::Tensor y = g->forward(at::randn({1, 3, 32, 32}));
  (y * at::randn(y.sizes())).sum().backward();
  for (const auto& p : g->named_parameters()) {
    ASSERT_TRUE(p.value().grad().defined()) << p.key();
    if (p.key().find("weight") != std::string::npos || p.key() == "model1_2.7.bias") {
      EXPECT_GT(p.value().grad().abs().max().item<double>(), 0.0) << p.key();
    }
  }
  expect_mentions(error_of([&] { g->forward(at::randn({1, 3, 20, 20})); }), {"LocalEnhancer", "multiples of 8"});
}

TEST(MultiscaleDiscriminator, FeaturesPerScale) {
  MultiscaleDiscriminator d(small_d());
  const auto out = d->forward(at::randn({2, 6, 64, 64}));
  ASSERT_EQ(out.size(), 2u);
  for (const auto& scale : out) ASSERT_EQ(scale.size(), 5u);
  // Sizes: k4 s2 p2 -> floor(H/2) + 1; k4 s1 p2 -> H + 1.
  EXPECT_EQ(out[0][0].sizes(), (at::IntArrayRef{2, 8, 33, 33}));
  EXPECT_EQ(out[0][1].sizes(), (at::IntArrayRef{2, 16, 17, 17}));
  EXPECT_EQ(out[0][2].sizes(), (at::IntArrayRef{2, 32, 9, 9}));
  EXPECT_EQ(out[0][3].sizes(), (at::IntArrayRef{2, 64, 10, 10}));
  EXPECT_EQ(out[0][4].sizes(), (at::IntArrayRef{2, 1, 11, 11}));
  EXPECT_EQ(out[1][0].sizes(), (at::IntArrayRef{2, 8, 17, 17}));  // input pooled to 32x32
  EXPECT_EQ(out[1][4].sizes(), (at::IntArrayRef{2, 1, 7, 7}));
  // LeakyReLU 0.2 after every layer but the last.
  EXPECT_LT(out[0][0].min().item<double>(), 0.0);

  const auto keys = keys_of(*d);
  EXPECT_EQ(keys.size(), 2u * 2u * 5u);  // 2 scales x 5 convs x (weight, bias)
  for (const char* k : {"scale0_layer0.0.weight", "scale0_layer3.0.weight", "scale1_layer4.0.bias"}) {
    EXPECT_TRUE(keys.count(k)) << k;
  }
  EXPECT_EQ(d->named_parameters()["scale0_layer4.0.weight"].sizes(), (at::IntArrayRef{1, 64, 4, 4}));
}

TEST(MultiscaleDiscriminator, FullResolutionUsesTheLastScalesWeights) {
  MultiscaleDiscriminator d(small_d());
  const at::Tensor x = at::randn({1, 6, 32, 32});
  const auto before = d->forward(x);
  {
    torch::NoGradGuard ng;
    d->named_parameters()["scale0_layer4.0.bias"].add_(5.0);
  }
  const auto after = d->forward(x);
  EXPECT_TRUE(after[0][4].equal(before[0][4]));  // full resolution: scale1's weights
  EXPECT_NEAR((after[1][4] - before[1][4]).mean().item<double>(), 5.0, 1e-5);
}

TEST(MultiscaleDiscriminator, GradientsAndErrors) {
  MultiscaleDiscriminator d(small_d());
  const auto out = d->forward(at::randn({1, 6, 32, 32}));
  (out[0][4].sum() + out[1][4].sum()).backward();
  for (const auto& p : d->named_parameters()) ASSERT_TRUE(p.value().grad().defined()) << p.key();
  expect_mentions(error_of([&] { d->forward(at::randn({1, 3, 32, 32})); }), {"MultiscaleDiscriminator", "[B, 6, H, W]"});
}

// ---- Parity with the PyTorch reference -------------------------------------


// Randomises every parameter (biases too, which the init zeroes), writes the
// case file, runs the reference and returns its max relative difference.
double parity(torch::nn::Module& net, const std::string& kind, const c10::Dict<std::string, int64_t>& config,
              const at::Tensor& input,
              const std::function<std::vector<at::Tensor>(const at::Tensor&)>& run, double tamper = 0.0) {
  {
    torch::NoGradGuard ng;
    at::manual_seed(11);
    for (auto& p : net.parameters()) p.copy_(at::randn(p.sizes()) * 0.1);
  }
  std::vector<at::Tensor> outputs;
  {
    torch::NoGradGuard ng;
    outputs = run(input);
  }
  c10::Dict<std::string, at::Tensor> state;
  for (const auto& p : net.named_parameters()) state.insert(p.key(), p.value().detach());
  for (const auto& b : net.named_buffers()) state.insert(b.key(), b.value().detach());
  c10::List<at::Tensor> outs;
  for (const auto& o : outputs) outs.push_back(o * (1.0 + tamper));
  c10::impl::GenericDict cas(c10::StringType::get(), c10::AnyType::get());
  cas.insert(c10::IValue("kind"), c10::IValue(kind));
  cas.insert(c10::IValue("config"), c10::IValue(config));
  cas.insert(c10::IValue("state"), c10::IValue(state));
  cas.insert(c10::IValue("input"), c10::IValue(input));
  cas.insert(c10::IValue("outputs"), c10::IValue(outs));
  const auto ref = rafare::testing::run_python_reference("pix2pixhd_reference.py", c10::IValue(cas), "max_rel_diff");
  std::cout << kind << ": " << ref.output;
  EXPECT_EQ(ref.status, 0) << ref.output;
  if (!ref.value) {
    ADD_FAILURE() << "no max_rel_diff in: " << ref.output;
    return 1.0;
  }
  return *ref.value;
}

TEST(Pix2PixHDParity, GlobalGenerator) {
  if (!python_has_torch()) GTEST_SKIP() << "/usr/bin/python3 cannot import torch";
  GlobalGenerator g(small_global());
  c10::Dict<std::string, int64_t> cfg;
  cfg.insert("in_channels", 3);
  cfg.insert("out_channels", 3);
  cfg.insert("ngf", 8);
  cfg.insert("n_downsampling", 3);
  cfg.insert("n_blocks", 2);
  const double d = parity(*g, "global", cfg, at::randn({2, 3, 64, 64}),
                          [&](const at::Tensor& x) { return std::vector<at::Tensor>{g->forward(x)}; });
  EXPECT_LT(d, 1e-5);
}

TEST(Pix2PixHDParity, DetectsADifference) {
  // Negative control: outputs scaled by 1 + 1e-3 must be reported as such.
  if (!python_has_torch()) GTEST_SKIP() << "/usr/bin/python3 cannot import torch";
  GlobalGenerator g(small_global().n_blocks(1));
  c10::Dict<std::string, int64_t> cfg;
  cfg.insert("in_channels", 3);
  cfg.insert("out_channels", 3);
  cfg.insert("ngf", 8);
  cfg.insert("n_downsampling", 3);
  cfg.insert("n_blocks", 1);
  const double d = parity(
      *g, "global", cfg, at::randn({1, 3, 32, 32}),
      [&](const at::Tensor& x) { return std::vector<at::Tensor>{g->forward(x)}; }, 1e-3);
  EXPECT_GT(d, 5e-4);
  EXPECT_LT(d, 2e-3);
}

TEST(Pix2PixHDParity, LocalEnhancer) {
  if (!python_has_torch()) GTEST_SKIP() << "/usr/bin/python3 cannot import torch";
  LocalEnhancer g(small_local());
  c10::Dict<std::string, int64_t> cfg;
  cfg.insert("in_channels", 3);
  cfg.insert("out_channels", 3);
  cfg.insert("ngf", 8);
  cfg.insert("n_downsample_global", 2);
  cfg.insert("n_blocks_global", 2);
  cfg.insert("n_blocks_local", 1);
  const double d = parity(*g, "local", cfg, at::randn({1, 3, 64, 64}),
                          [&](const at::Tensor& x) { return std::vector<at::Tensor>{g->forward(x)}; });
  EXPECT_LT(d, 1e-5);
}

TEST(Pix2PixHDParity, MultiscaleDiscriminator) {
  if (!python_has_torch()) GTEST_SKIP() << "/usr/bin/python3 cannot import torch";
  MultiscaleDiscriminator d(small_d());
  c10::Dict<std::string, int64_t> cfg;
  cfg.insert("in_channels", 6);
  cfg.insert("ndf", 8);
  cfg.insert("n_layers", 3);
  cfg.insert("num_D", 2);
  const double diff = parity(*d, "multiscale_d", cfg, at::randn({2, 6, 64, 64}), [&](const at::Tensor& x) {
    std::vector<at::Tensor> flat;
    for (auto& scale : d->forward(x))
      for (auto& f : scale) flat.push_back(f);
    return flat;
  });
  EXPECT_LT(diff, 1e-5);
}

}  // namespace
}  // namespace rafare::nn

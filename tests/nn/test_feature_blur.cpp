// binomial_blur: the 3x3 binomial kernel with a replicated border. Constants
// stay, the cell-to-cell alternating pattern goes, the interior is the plain
// 3x3 convolution, and it is differentiable.
#include <gtest/gtest.h>

#include <ATen/ops/arange.h>
#include <ATen/ops/conv2d.h>
#include <ATen/ops/fmod.h>
#include <ATen/ops/full.h>
#include <ATen/ops/randn.h>
#include <ATen/ops/tensor.h>
#include <torch/types.h>

#include <vector>

#include "rafare/nn/feature_blur.h"
#include "tests/expect_error.h"

namespace rn = rafare::nn;
using rafare::testing::error_of;
using rafare::testing::expect_mentions;

TEST(BinomialBlur, KeepsConstantsAndRemovesTheAlternatingPattern) {
  const at::Tensor c = at::full({2, 3, 7, 9}, 1.5, at::kDouble);
  EXPECT_LT((rn::binomial_blur(c, 2) - c).abs().max().item<double>(), 1e-14);
  // (-1)^(r + c) and (-1)^c: the Nyquist patterns along both axes and along x alone.
  const at::Tensor r = at::arange(8, at::kDouble).view({8, 1}), col = at::arange(8, at::kDouble).view({1, 8});
  for (const at::Tensor& alt : {(1 - 2 * at::fmod(r + col, 2)), (1 - 2 * at::fmod(col + 0 * r, 2))}) {
    const at::Tensor out = rn::binomial_blur(alt.view({1, 1, 8, 8}), 1);
    EXPECT_LT(out.narrow(2, 1, 6).narrow(3, 1, 6).abs().max().item<double>(), 1e-14);
  }
  EXPECT_TRUE(rn::binomial_blur(c, 0).is_same(c));
}

TEST(BinomialBlur, InteriorIsTheBinomialConvolutionAndGradientsFlow) {
  at::manual_seed(2);
  const at::Tensor x = at::randn({2, 4, 10, 12}, at::kDouble).requires_grad_(true);
  const at::Tensor k1 = at::tensor({1.0, 2.0, 1.0}, at::kDouble) / 4;
  const at::Tensor k = (k1.view({3, 1}) * k1.view({1, 3})).view({1, 1, 3, 3}).expand({4, 1, 3, 3}).contiguous();
  const at::Tensor want = at::conv2d(x, k, c10::nullopt, std::vector<int64_t>{1, 1}, std::vector<int64_t>{0, 0},
                                     std::vector<int64_t>{1, 1}, 4);  // [2, 4, 8, 10]
  const at::Tensor got = rn::binomial_blur(x, 1);
  ASSERT_EQ(got.sizes(), x.sizes());
  EXPECT_LT((got.narrow(2, 1, 8).narrow(3, 1, 10) - want).abs().max().item<double>(), 1e-14);
  // Border: the replicated edge, so row 0 is the kernel over rows (0, 0, 1).
  const at::Tensor row0 = x.select(2, 0) * 0.75 + x.select(2, 1) * 0.25;  // [2, 4, 12]
  const at::Tensor row0_x = row0.narrow(2, 0, 10) * 0.25 + row0.narrow(2, 1, 10) * 0.5 + row0.narrow(2, 2, 10) * 0.25;
  EXPECT_LT((got.select(2, 0).narrow(2, 1, 10) - row0_x).abs().max().item<double>(), 1e-14);
  got.sum().backward();
  // The blur preserves sums of the replicated map, so every input gets a positive gradient.
  EXPECT_TRUE((x.grad() > 0).all().item<bool>());
  expect_mentions(error_of([] { rn::binomial_blur(at::randn({3, 4, 5}), 1); }), {"[B, C, H, W]", "[3, 4, 5]"});
  expect_mentions(error_of([] { rn::binomial_blur(at::randn({1, 1, 4, 4}), -1); }), {"passes", "-1"});
}

// GlobalCode: the map kept as it is, the code equal to the linear layer over
// the 4 x 4 block means (computed here by hand), constant over the map,
// sensitive to where things are (a mirrored map gives another code), and
// differentiable into both the map and the layer.
#include <gtest/gtest.h>

#include <ATen/ops/flip.h>
#include <ATen/ops/leaky_relu.h>
#include <ATen/ops/matmul.h>
#include <ATen/ops/randn.h>
#include <torch/types.h>

#include "rafare/nn/global_code.h"
#include "tests/expect_error.h"

namespace rn = rafare::nn;
using rafare::testing::error_of;
using rafare::testing::expect_mentions;

TEST(GlobalCode, AppendsTheLinearCodeOfTheBlockMeansToEveryCell) {
  at::manual_seed(3);
  rn::GlobalCode g(rn::GlobalCodeOptions(3, 5));
  g->to(at::kDouble);
  const at::Tensor map = at::randn({2, 3, 8, 12}, at::kDouble);
  const at::Tensor out = g->forward(map);
  ASSERT_EQ(out.sizes(), (std::vector<int64_t>{2, 8, 8, 12}));
  EXPECT_TRUE(at::equal(out.narrow(1, 0, 3), map));
  // 4 x 4 blocks of 2 x 3 cells: their means, flattened channel-major (C, row, column).
  const at::Tensor means = map.view({2, 3, 4, 2, 4, 3}).mean({3, 5}).reshape({2, 48});
  const at::Tensor want =
      at::leaky_relu(at::matmul(means, g->fc->weight.t()) + g->fc->bias, 0.01);  // [2, 5]
  const at::Tensor code = out.narrow(1, 3, 5);
  EXPECT_LT((code - want.view({2, 5, 1, 1})).abs().max().item<double>(), 1e-12);
  EXPECT_LT((g->code(map) - want).abs().max().item<double>(), 1e-12);
  // The layout matters: the mirrored map's code is another.
  EXPECT_GT((g->code(at::flip(map, {3})) - want).abs().max().item<double>(), 1e-3);
}

TEST(GlobalCode, GradientsReachTheMapAndTheLayerAndBadShapesAreNamed) {
  at::manual_seed(4);
  rn::GlobalCode g(rn::GlobalCodeOptions(2, 3).grid(2));
  const at::Tensor map = at::randn({1, 2, 4, 4}).requires_grad_(true);
  g->forward(map).narrow(1, 2, 3).pow(2).sum().backward();
  ASSERT_TRUE(map.grad().defined());
  EXPECT_GT(map.grad().abs().max().item<float>(), 0.0f);
  EXPECT_GT(g->fc->weight.grad().abs().max().item<float>(), 0.0f);
  expect_mentions(error_of([&] { g->forward(at::randn({1, 3, 4, 4})); }), {"[B, 2, H, W]", "[1, 3, 4, 4]"});
  expect_mentions(error_of([] { rn::GlobalCode(rn::GlobalCodeOptions(2, 0)); }), {"channels", ">= 1"});
}

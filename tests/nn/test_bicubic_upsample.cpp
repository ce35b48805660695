#include "rafare/nn/bicubic_upsample.h"

#include <gtest/gtest.h>

#include <ATen/ops/rand.h>
#include <ATen/ops/randn.h>
#include <ATen/ops/upsample_bicubic2d.h>
#include <ATen/ops/upsample_bicubic2d_backward.h>
#include <torch/autograd.h>
#include <torch/utils.h>
#include <array>

namespace rafare::nn {
namespace {

// The parallel backward equals ATen's to the last bit, planes and borders included.
TEST(BicubicUpsample, BackwardIsBitIdenticalToATen) {
  at::manual_seed(3);
  for (auto [n, c, h, w] : {std::array<int64_t, 4>{2, 3, 8, 8}, {1, 5, 7, 11}, {2, 256, 16, 16}, {1, 1, 1, 4}}) {
    const at::Tensor go = at::randn({n, c, 2 * h, 2 * w});
    const at::Tensor ours = bicubic_upsample2x_backward(go, h, w);
    const at::Tensor aten = at::upsample_bicubic2d_backward(go, {2 * h, 2 * w}, {n, c, h, w}, true);
    ASSERT_EQ(ours.sizes(), aten.sizes());
    EXPECT_TRUE(at::equal(ours, aten)) << n << "x" << c << "x" << h << "x" << w << ": max diff "
                                       << (ours - aten).abs().max().item<float>();
  }
}

TEST(BicubicUpsample, AutogradMatchesATensUpsample) {
  at::manual_seed(4);
  const at::Tensor x0 = at::randn({2, 4, 8, 8});
  at::Tensor a = x0.clone().set_requires_grad(true), b = x0.clone().set_requires_grad(true);
  const at::Tensor wgt = at::rand({2, 4, 16, 16});
  const at::Tensor ya = bicubic_upsample2x(a), yb = at::upsample_bicubic2d(b, {16, 16}, true);
  EXPECT_TRUE(at::equal(ya, yb));
  (ya * wgt).sum().backward();
  (yb * wgt).sum().backward();
  EXPECT_TRUE(at::equal(a.grad(), b.grad()));
  // Without grad (inference) it is the plain forward.
  torch::NoGradGuard no_grad;
  EXPECT_TRUE(at::equal(bicubic_upsample2x(x0), at::upsample_bicubic2d(x0, {16, 16}, true)));
}

}  // namespace
}  // namespace rafare::nn

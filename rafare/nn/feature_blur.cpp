#include "rafare/nn/feature_blur.h"

#include <ATen/ops/conv2d.h>
#include <ATen/ops/pad.h>
#include <ATen/ops/tensor.h>

#include <string>
#include <vector>

#include "rafare/core/error.h"
#include "rafare/nn/tensor_shape.h"

namespace rafare::nn {

at::Tensor binomial_blur(const at::Tensor& maps, int64_t passes) {
  if (passes < 0) throw Error("binomial_blur: passes must be >= 0, got " + std::to_string(passes));
  if (!maps.defined() || maps.dim() != 4)
    throw Error("binomial_blur: expected maps [B, C, H, W], got " +
                (maps.defined() ? shape_of(maps) : std::string("undefined")));
  if (passes == 0) return maps;
  const int64_t c = maps.size(1);
  // Separable: a 3x1 then a 1x3 depthwise pass.
  const at::Tensor k = at::tensor({0.25, 0.5, 0.25}, maps.options());
  const at::Tensor kx = k.view({1, 1, 1, 3}).expand({c, 1, 1, 3}).contiguous();
  const at::Tensor ky = k.view({1, 1, 3, 1}).expand({c, 1, 3, 1}).contiguous();
  const std::vector<int64_t> one{1, 1}, zero{0, 0};
  at::Tensor x = maps;
  for (int64_t p = 0; p < passes; ++p) {
    x = at::conv2d(at::pad(x, {1, 1, 0, 0}, "replicate"), kx, c10::nullopt, one, zero, one, c);
    x = at::conv2d(at::pad(x, {0, 0, 1, 1}, "replicate"), ky, c10::nullopt, one, zero, one, c);
  }
  return x;
}

}  // namespace rafare::nn

#include "rafare/nn/global_code.h"

#include <ATen/ops/adaptive_avg_pool2d.h>
#include <ATen/ops/cat.h>
#include <ATen/ops/leaky_relu.h>

#include <vector>

#include "rafare/core/error.h"
#include "rafare/nn/tensor_shape.h"

namespace rafare::nn {

GlobalCodeImpl::GlobalCodeImpl(const GlobalCodeOptions& o) : options(o) {
  if (o.in_channels() < 1 || o.channels() < 1 || o.grid() < 1)
    throw Error("GlobalCode: in_channels, channels and grid must be >= 1, got " + std::to_string(o.in_channels()) +
                ", " + std::to_string(o.channels()) + ", " + std::to_string(o.grid()));
  fc = register_module(
      "fc", torch::nn::Linear(torch::nn::LinearOptions(o.in_channels() * o.grid() * o.grid(), o.channels())));
}

at::Tensor GlobalCodeImpl::code(const at::Tensor& map) {
  if (!map.defined() || map.dim() != 4 || map.size(1) != options.in_channels())
    throw Error("GlobalCode: map must be [B, " + std::to_string(options.in_channels()) + ", H, W], got " +
                shape_of(map));
  const at::Tensor pooled = at::adaptive_avg_pool2d(map, {options.grid(), options.grid()});
  return at::leaky_relu(fc->forward(pooled.flatten(1)), options.negative_slope());
}

at::Tensor GlobalCodeImpl::forward(const at::Tensor& map) {
  const at::Tensor g = code(map);
  const at::Tensor planes = g.view({g.size(0), g.size(1), 1, 1}).expand({g.size(0), g.size(1), map.size(2), map.size(3)});
  return at::cat(std::vector<at::Tensor>{map, planes}, 1);
}

}  // namespace rafare::nn

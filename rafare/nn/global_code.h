#pragma once
// A global code beside the pixel-aligned features (not in the paper): the
// feature map area-averaged to a grid x grid layout, flattened, a linear
// layer and a leaky ReLU give `channels` numbers per image, which are
// appended to every cell of the map. A pixel's own features describe what
// its column shows; a point the image does not show (the far half of a
// profile view) needs what the whole image says as well: where the head is
// and which way it faces. The layout grid keeps that where (a plain mean
// would not), and the head reads the code like any feature channel, so every
// query path (bilinear, bicubic, the prediction blend, ColumnQuery) is
// unchanged.
#include <cstdint>

#include <ATen/core/Tensor.h>
#include <torch/arg.h>
#include <torch/nn/module.h>
#include <torch/nn/modules/linear.h>
#include <torch/nn/pimpl.h>

namespace rafare::nn {

struct GlobalCodeOptions {
  GlobalCodeOptions(int64_t in_channels, int64_t channels) : in_channels_(in_channels), channels_(channels) {}
  // Channels of the map it reads (C).
  TORCH_ARG(int64_t, in_channels);
  // Channels of the code appended (G >= 1).
  TORCH_ARG(int64_t, channels);
  // The pooled layout: grid x grid cells (adaptive average pooling).
  TORCH_ARG(int64_t, grid) = 4;
  TORCH_ARG(double, negative_slope) = 0.01;
};

// Registered names: fc (Linear, weight [G, C * grid^2], bias [G]).
class GlobalCodeImpl : public torch::nn::Module {
 public:
  explicit GlobalCodeImpl(const GlobalCodeOptions& options);
  // map [B, C, H, W] -> [B, G]: the code alone.
  at::Tensor code(const at::Tensor& map);
  // map [B, C, H, W] -> [B, C + G, H, W]: cat([map, code broadcast over H, W]).
  // The map's dtype and device. Throws rafare::Error on another shape.
  at::Tensor forward(const at::Tensor& map);

  GlobalCodeOptions options;
  torch::nn::Linear fc{nullptr};
};
TORCH_MODULE(GlobalCode);

}  // namespace rafare::nn

#pragma once
// The pre-activation residual block of PIFu's hourglass (FACTS.md 1, f_base):
// three times norm -> ReLU -> conv3x3 (no bias) of widths out/2, out/4, out/4,
// the three outputs concatenated to `out` channels, plus a residual.
//
// Registered names are the released code's (engineer/models/common/net_utils.py
// ConvBlock / EqualConvBlock): conv1, conv2, conv3, bn1, bn2, bn3, and, when
// the residual needs a projection (in != out), downsample.0 (norm),
// downsample.1 (ReLU, no parameters), downsample.2 (conv1x1, no bias).
// The released block also owns a `bn4` which is downsample.0 itself when
// in != out and an unused norm otherwise; ours has no bn4 (see
// rafare/models/released_keys.h for how it is mapped).
#include <cstdint>
#include <string>

#include <torch/arg.h>
#include <torch/nn/module.h>
#include <torch/nn/modules/batchnorm.h>
#include <torch/nn/modules/container/sequential.h>
#include <torch/nn/modules/conv.h>
#include <torch/nn/modules/normalization.h>
#include <torch/nn/pimpl.h>

namespace rafare::nn {

// The released code's `norm` option: 'group' (GroupNorm with norm_groups
// groups, the released configs' choice) or 'batch' (BatchNorm2d).
enum class NormType { kGroup, kBatch };

// "group" / "batch"; parse_norm throws rafare::Error naming `what` and the choices.
std::string to_string(NormType norm);
NormType parse_norm(const std::string& name, const std::string& what = "norm");

// One 2D normalisation layer of either type, registered under one name so its
// parameters are <name>.weight / <name>.bias (+ running stats for batch).
class Norm2d {
 public:
  Norm2d() = default;
  // Registers the layer in `owner` as `name`. channels % groups must be 0 for
  // group norm (rafare::Error naming `name` otherwise).
  Norm2d(torch::nn::Module& owner, const std::string& name, NormType type, int64_t channels,
         int64_t groups);
  // The layer alone, for a Sequential.
  static torch::nn::AnyModule make(NormType type, int64_t channels, int64_t groups, const std::string& what);
  at::Tensor operator()(const at::Tensor& x);

 private:
  torch::nn::GroupNorm group_{nullptr};
  torch::nn::BatchNorm2d batch_{nullptr};
};

struct ConvBlockOptions {
  ConvBlockOptions(int64_t in_channels, int64_t out_channels)
      : in_channels_(in_channels), out_channels_(out_channels) {}
  TORCH_ARG(int64_t, in_channels);
  // Divisible by 4 (widths out/2, out/4, out/4); with group norm out/4 and
  // in_channels divisible by norm_groups.
  TORCH_ARG(int64_t, out_channels);
  TORCH_ARG(NormType, norm) = NormType::kGroup;
  TORCH_ARG(int64_t, norm_groups) = 32;
  // true: ConvBlock (identity, or norm -> ReLU -> conv1x1 when in != out);
  // false: the released EqualConvBlock of f_fine (no residual at all).
  TORCH_ARG(bool, residual) = true;
};

class ConvBlockImpl : public torch::nn::Module {
 public:
  explicit ConvBlockImpl(const ConvBlockOptions& options);
  // x [B, in, H, W] -> [B, out, H, W], x's dtype and device.
  at::Tensor forward(const at::Tensor& x);
  // Whether the residual is projected (downsample.* exists).
  bool has_downsample() const { return !downsample.is_empty(); }

  ConvBlockOptions options;
  torch::nn::Conv2d conv1{nullptr}, conv2{nullptr}, conv3{nullptr};
  Norm2d bn1, bn2, bn3;
  torch::nn::Sequential downsample{nullptr};
};
TORCH_MODULE(ConvBlock);

// Throws rafare::Error naming `what`, the tensor's shape and the expected
// layout unless x is [B, channels, H, W] (channels < 0: any).
void check_image_tensor(const at::Tensor& x, int64_t channels, const std::string& what);

}  // namespace rafare::nn

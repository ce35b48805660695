#pragma once
// The shallow image filter of f_fine (FACTS.md 1, f_fine): the released
// code's `EqualConv` backbone (engineer/models/backbones/EqualConv.py) with
// hg_down 'no_down': relu(bn1(conv1 7x7 s2)) then three residual-free
// ConvBlocks (EqualConvBlock) conv2, conv3, conv4 at half resolution, no
// pooling. A small receptive field (about 21 input pixels of radius at the
// default widths), so f_fine sees local detail only. Names = released keys
// under `backbone.`.
#include <cstdint>

#include <torch/arg.h>
#include <torch/nn/module.h>
#include <torch/nn/modules/conv.h>
#include <torch/nn/pimpl.h>

#include "rafare/nn/conv_block.h"

namespace rafare::nn {

struct EqualConvOptions {
  TORCH_ARG(int64_t, in_channels) = 4;
  TORCH_ARG(int64_t, stem_channels) = 64;
  TORCH_ARG(int64_t, mid_channels) = 128;
  TORCH_ARG(int64_t, features) = 256;
  TORCH_ARG(NormType, norm) = NormType::kGroup;
  TORCH_ARG(int64_t, norm_groups) = 32;
};

class EqualConvImpl : public torch::nn::Module {
 public:
  explicit EqualConvImpl(const EqualConvOptions& options = {});
  // images [B, in_channels, H, W] (H, W even) -> [B, features, H/2, W/2]
  // (512 -> 256: FACTS' [B, 256, 256, 256]).
  at::Tensor forward(const at::Tensor& images);

  EqualConvOptions options;
  torch::nn::Conv2d conv1{nullptr};
  Norm2d bn1;
  ConvBlock conv2{nullptr}, conv3{nullptr}, conv4{nullptr};
};
TORCH_MODULE(EqualConv);

}  // namespace rafare::nn

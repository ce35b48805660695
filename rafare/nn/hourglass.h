#pragma once
// PIFu's stacked hourglass image filter, the backbone of f_base and of the PIFu
// occupancy baseline (FACTS.md 1 f_base, 3 PIFu). Registered names are the
// released code's (engineer/models/backbones/Hourglass.py, the same as PIFu's
// lib/model/HGFilters.py), so `backbone.<name>` is the released state-dict key.
#include <cstdint>
#include <vector>

#include <torch/arg.h>
#include <torch/nn/module.h>
#include <torch/nn/modules/conv.h>
#include <torch/nn/pimpl.h>

#include "rafare/nn/conv_block.h"

namespace rafare::nn {

struct HourGlassOptions {
  explicit HourGlassOptions(int64_t features) : features_(features) {}
  // Channels in = out; a valid ConvBlock width (divisible by 4 * norm_groups for group norm).
  TORCH_ARG(int64_t, features);
  // Recursion depth: the input is avg-pooled `depth` times (H, W divisible by 2^depth).
  TORCH_ARG(int64_t, depth) = 2;
  TORCH_ARG(NormType, norm) = NormType::kGroup;
  TORCH_ARG(int64_t, norm_groups) = 32;
};

// Level L (depth .. 1): out = b1_L(x) + up(b3_L(inner(b2_L(avgpool2(x))))),
// inner = level L-1, or b2_plus_1 at the bottom; up = bicubic x2 with
// align_corners=True (the released code's choice).
class HourGlassImpl : public torch::nn::Module {
 public:
  explicit HourGlassImpl(const HourGlassOptions& options);
  // x [B, features, H, W], H and W divisible by 2^depth -> same shape.
  at::Tensor forward(const at::Tensor& x);

  HourGlassOptions options;

 private:
  at::Tensor level(int64_t level, const at::Tensor& x);
  std::vector<ConvBlock> b1_, b2_, b3_;  // index level-1
  ConvBlock b2_plus_{nullptr};
};
TORCH_MODULE(HourGlass);

// How the stem halves the resolution a second time (the released hg_down):
// kAvgPool ('ave_pool', the released configs' choice) or kNone ('no_down').
enum class HGDown { kAvgPool, kNone };

struct HGFilterOptions {
  // 4 = RGB + the semantic channel (FACTS.md 1, Input).
  TORCH_ARG(int64_t, in_channels) = 4;
  TORCH_ARG(int64_t, num_stacks) = 4;
  // Hourglass recursion depth (the released num_hourglass).
  TORCH_ARG(int64_t, hg_depth) = 2;
  // Stem widths: conv1 (7x7 s2) -> stem_channels, conv2 -> mid_channels,
  // conv3 -> mid_channels, conv4 -> features (the hourglass width).
  TORCH_ARG(int64_t, stem_channels) = 64;
  TORCH_ARG(int64_t, mid_channels) = 128;
  TORCH_ARG(int64_t, features) = 256;
  // Channels of each stack output l<i> (the released hourglass_dim).
  TORCH_ARG(int64_t, hourglass_dim) = 256;
  TORCH_ARG(NormType, norm) = NormType::kGroup;
  TORCH_ARG(int64_t, norm_groups) = 32;
  TORCH_ARG(HGDown, down) = HGDown::kAvgPool;

  // (TORCH_ARG leaves the access private.)
 public:
  // Output stride: 4 with kAvgPool, 2 with kNone.
  int64_t stride() const { return down_ == HGDown::kAvgPool ? 4 : 2; }
};

// Stem: relu(bn1(conv1(x))) -> conv2 -> avgpool2 -> conv3 -> conv4; then per
// stack i: ll = relu(bn_end<i>(conv_last<i>(top_m_<i>(m<i>(prev))))),
// out_i = l<i>(ll), and for i < S-1 prev = prev + bl<i>(ll) + al<i>(out_i).
class HGFilterImpl : public torch::nn::Module {
 public:
  explicit HGFilterImpl(const HGFilterOptions& options = {});
  // images [B, in_channels, H, W] (H, W divisible by stride() * 2^hg_depth)
  // -> num_stacks maps [B, hourglass_dim, H/stride, W/stride], stack order
  // (the last is the inference output; all are supervised in training).
  std::vector<at::Tensor> forward(const at::Tensor& images);

  HGFilterOptions options;
  torch::nn::Conv2d conv1{nullptr};
  Norm2d bn1;
  ConvBlock conv2{nullptr}, conv3{nullptr}, conv4{nullptr};

 private:
  std::vector<HourGlass> m_;
  std::vector<ConvBlock> top_m_;
  std::vector<torch::nn::Conv2d> conv_last_, l_, bl_, al_;
  std::vector<Norm2d> bn_end_;
};
TORCH_MODULE(HGFilter);

}  // namespace rafare::nn

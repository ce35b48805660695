// ConvBlock, HourGlass, HGFilter and EqualConv: one translation unit, as each
// torch unit costs ~20 s to compile.
#include <ATen/ops/avg_pool2d.h>
#include <ATen/ops/cat.h>
#include <ATen/ops/relu.h>
#include <torch/nn/modules/activation.h>

#include <functional>
#include <sstream>

#include "rafare/core/error.h"
#include "rafare/nn/bicubic_upsample.h"
#include "rafare/nn/conv_block.h"
#include "rafare/nn/equal_conv.h"
#include "rafare/nn/hourglass.h"
#include "rafare/nn/mixed_precision.h"
#include "rafare/nn/tensor_shape.h"

namespace rafare::nn {

namespace {


void check_groups(NormType type, int64_t channels, int64_t groups, const std::string& what) {
  if (channels <= 0) throw Error(what + ": channel count must be positive, got " + std::to_string(channels));
  if (type == NormType::kGroup && (groups <= 0 || channels % groups != 0))
    throw Error(what + ": group norm needs channels divisible by norm_groups, got " + std::to_string(channels) +
                " channels and " + std::to_string(groups) + " groups");
}

torch::nn::Conv2d conv2d(int64_t in, int64_t out, int64_t k, int64_t stride, int64_t pad, bool bias) {
  return torch::nn::Conv2d(torch::nn::Conv2dOptions(in, out, k).stride(stride).padding(pad).bias(bias));
}

}  // namespace

std::string to_string(NormType norm) { return norm == NormType::kGroup ? "group" : "batch"; }

NormType parse_norm(const std::string& name, const std::string& what) {
  if (name == "group") return NormType::kGroup;
  if (name == "batch") return NormType::kBatch;
  throw Error(what + ": unknown norm '" + name + "', expected one of: group, batch");
}

Norm2d::Norm2d(torch::nn::Module& owner, const std::string& name, NormType type, int64_t channels,
               int64_t groups) {
  check_groups(type, channels, groups, name);
  if (type == NormType::kGroup)
    group_ = owner.register_module(name, torch::nn::GroupNorm(torch::nn::GroupNormOptions(groups, channels)));
  else
    batch_ = owner.register_module(name, torch::nn::BatchNorm2d(channels));
}

torch::nn::AnyModule Norm2d::make(NormType type, int64_t channels, int64_t groups, const std::string& what) {
  check_groups(type, channels, groups, what);
  if (type == NormType::kGroup)
    return torch::nn::AnyModule(torch::nn::GroupNorm(torch::nn::GroupNormOptions(groups, channels)));
  return torch::nn::AnyModule(torch::nn::BatchNorm2d(channels));
}

at::Tensor Norm2d::operator()(const at::Tensor& x) {
  // Under autocast a convolution's output is bfloat16; the norms stay float32.
  if (group_) return group_->forward(to_full_precision(x));
  return batch_->forward(to_full_precision(x));
}

void check_image_tensor(const at::Tensor& x, int64_t channels, const std::string& what) {
  if (!x.defined()) throw Error(what + ": undefined tensor, expected [B, C, H, W]");
  if (x.dim() != 4 || (channels >= 0 && x.size(1) != channels))
    throw Error(what + ": expected [B, " + (channels >= 0 ? std::to_string(channels) : std::string("C")) +
                ", H, W], got " + shape_of(x));
}

// ---------------------------------------------------------------- ConvBlock

ConvBlockImpl::ConvBlockImpl(const ConvBlockOptions& o) : options(o) {
  const int64_t in = o.in_channels(), out = o.out_channels();
  if (in <= 0 || out <= 0 || out % 4 != 0)
    throw Error("ConvBlock: out_channels must be a positive multiple of 4 and in_channels positive, got in " +
                std::to_string(in) + ", out " + std::to_string(out));
  // Registration order = the released module's attribute order (conv1..3, bn1..3, downsample).
  conv1 = register_module("conv1", conv2d(in, out / 2, 3, 1, 1, false));
  conv2 = register_module("conv2", conv2d(out / 2, out / 4, 3, 1, 1, false));
  conv3 = register_module("conv3", conv2d(out / 4, out / 4, 3, 1, 1, false));
  bn1 = Norm2d(*this, "bn1", o.norm(), in, o.norm_groups());
  bn2 = Norm2d(*this, "bn2", o.norm(), out / 2, o.norm_groups());
  bn3 = Norm2d(*this, "bn3", o.norm(), out / 4, o.norm_groups());
  if (o.residual() && in != out) {
    torch::nn::Sequential seq;
    seq->push_back(Norm2d::make(o.norm(), in, o.norm_groups(), "downsample.0"));
    seq->push_back(torch::nn::ReLU());
    seq->push_back(conv2d(in, out, 1, 1, 0, false));
    downsample = register_module("downsample", seq);
  }
}

at::Tensor ConvBlockImpl::forward(const at::Tensor& x) {
  check_image_tensor(x, options.in_channels(), "ConvBlock input");
  at::Tensor out1 = conv1->forward(at::relu(bn1(x)));
  at::Tensor out2 = conv2->forward(at::relu(bn2(out1)));
  at::Tensor out3 = conv3->forward(at::relu(bn3(out2)));
  at::Tensor out = at::cat({out1, out2, out3}, 1);
  if (!options.residual()) return out;
  if (has_downsample()) return out + downsample->forward(to_full_precision(x));
  return out + x;
}

// ---------------------------------------------------------------- HourGlass

HourGlassImpl::HourGlassImpl(const HourGlassOptions& o) : options(o) {
  if (o.depth() < 1) throw Error("HourGlass: depth must be >= 1, got " + std::to_string(o.depth()));
  const auto block = [&] {
    return ConvBlock(ConvBlockOptions(o.features(), o.features()).norm(o.norm()).norm_groups(o.norm_groups()));
  };
  b1_.resize(o.depth(), nullptr);
  b2_.resize(o.depth(), nullptr);
  b3_.resize(o.depth(), nullptr);
  // The released recursion registers b1_L, b2_L, (level L-1 ... or b2_plus_1), b3_L.
  std::function<void(int64_t)> generate = [&](int64_t level) {
    const std::string l = std::to_string(level);
    b1_[level - 1] = register_module("b1_" + l, block());
    b2_[level - 1] = register_module("b2_" + l, block());
    if (level > 1)
      generate(level - 1);
    else
      b2_plus_ = register_module("b2_plus_" + l, block());
    b3_[level - 1] = register_module("b3_" + l, block());
  };
  generate(o.depth());
}

at::Tensor HourGlassImpl::level(int64_t level, const at::Tensor& x) {
  at::Tensor up1 = b1_[level - 1]->forward(x);
  at::Tensor low = b2_[level - 1]->forward(at::avg_pool2d(x, {2, 2}, {2, 2}));
  low = level > 1 ? this->level(level - 1, low) : b2_plus_->forward(low);
  low = b3_[level - 1]->forward(low);
  // F.interpolate(scale_factor=2, bicubic, align_corners=True): with
  // align_corners the scale factor does not enter the sampling positions, so
  // the explicit output size gives identical values; the backward runs in
  // parallel (bicubic_upsample.h), bit-identical to ATen's.
  at::Tensor up2 = bicubic_upsample2x(low);
  return up1 + up2;
}

at::Tensor HourGlassImpl::forward(const at::Tensor& x) {
  check_image_tensor(x, options.features(), "HourGlass input");
  const int64_t div = int64_t{1} << options.depth();
  if (x.size(2) % div != 0 || x.size(3) % div != 0)
    throw Error("HourGlass input: H and W must be divisible by 2^depth = " + std::to_string(div) + ", got " +
                shape_of(x));
  return level(options.depth(), x);
}

// ---------------------------------------------------------------- HGFilter

HGFilterImpl::HGFilterImpl(const HGFilterOptions& o) : options(o) {
  if (o.num_stacks() < 1) throw Error("HGFilter: num_stacks must be >= 1, got " + std::to_string(o.num_stacks()));
  const auto block = [&](int64_t in, int64_t out) {
    return ConvBlock(ConvBlockOptions(in, out).norm(o.norm()).norm_groups(o.norm_groups()));
  };
  conv1 = register_module("conv1", conv2d(o.in_channels(), o.stem_channels(), 7, 2, 3, true));
  bn1 = Norm2d(*this, "bn1", o.norm(), o.stem_channels(), o.norm_groups());
  conv2 = register_module("conv2", block(o.stem_channels(), o.mid_channels()));
  conv3 = register_module("conv3", block(o.mid_channels(), o.mid_channels()));
  conv4 = register_module("conv4", block(o.mid_channels(), o.features()));
  const int64_t f = o.features(), d = o.hourglass_dim();
  for (int64_t i = 0; i < o.num_stacks(); ++i) {
    const std::string s = std::to_string(i);
    m_.push_back(register_module(
        "m" + s, HourGlass(HourGlassOptions(f).depth(o.hg_depth()).norm(o.norm()).norm_groups(o.norm_groups()))));
    top_m_.push_back(register_module("top_m_" + s, block(f, f)));
    conv_last_.push_back(register_module("conv_last" + s, conv2d(f, f, 1, 1, 0, true)));
    bn_end_.emplace_back(*this, "bn_end" + s, o.norm(), f, o.norm_groups());
    l_.push_back(register_module("l" + s, conv2d(f, d, 1, 1, 0, true)));
    if (i < o.num_stacks() - 1) {
      bl_.push_back(register_module("bl" + s, conv2d(f, f, 1, 1, 0, true)));
      al_.push_back(register_module("al" + s, conv2d(d, f, 1, 1, 0, true)));
    }
  }
}

std::vector<at::Tensor> HGFilterImpl::forward(const at::Tensor& images) {
  check_image_tensor(images, options.in_channels(), "HGFilter images");
  const int64_t div = options.stride() << options.hg_depth();
  if (images.size(2) % div != 0 || images.size(3) % div != 0)
    throw Error("HGFilter images: H and W must be divisible by stride * 2^hg_depth = " + std::to_string(div) +
                ", got " + shape_of(images));
  at::Tensor x = at::relu(bn1(conv1->forward(images)));
  x = conv2->forward(x);
  if (options.down() == HGDown::kAvgPool) x = at::avg_pool2d(x, {2, 2}, {2, 2});
  x = conv4->forward(conv3->forward(x));
  at::Tensor previous = x;
  std::vector<at::Tensor> outputs;
  outputs.reserve(options.num_stacks());
  for (int64_t i = 0; i < options.num_stacks(); ++i) {
    at::Tensor ll = top_m_[i]->forward(m_[i]->forward(previous));
    ll = at::relu(bn_end_[i](conv_last_[i]->forward(ll)));
    at::Tensor out = l_[i]->forward(ll);
    outputs.push_back(out);
    if (i < options.num_stacks() - 1) previous = previous + bl_[i]->forward(ll) + al_[i]->forward(out);
  }
  return outputs;
}

// ---------------------------------------------------------------- EqualConv

EqualConvImpl::EqualConvImpl(const EqualConvOptions& o) : options(o) {
  const auto block = [&](int64_t in, int64_t out) {
    return ConvBlock(ConvBlockOptions(in, out).norm(o.norm()).norm_groups(o.norm_groups()).residual(false));
  };
  conv1 = register_module("conv1", conv2d(o.in_channels(), o.stem_channels(), 7, 2, 3, true));
  bn1 = Norm2d(*this, "bn1", o.norm(), o.stem_channels(), o.norm_groups());
  conv2 = register_module("conv2", block(o.stem_channels(), o.mid_channels()));
  conv3 = register_module("conv3", block(o.mid_channels(), o.mid_channels()));
  conv4 = register_module("conv4", block(o.mid_channels(), o.features()));
}

at::Tensor EqualConvImpl::forward(const at::Tensor& images) {
  check_image_tensor(images, options.in_channels(), "EqualConv images");
  if (images.size(2) % 2 != 0 || images.size(3) % 2 != 0)
    throw Error("EqualConv images: H and W must be even, got " + shape_of(images));
  at::Tensor x = at::relu(bn1(conv1->forward(images)));
  return conv4->forward(conv3->forward(conv2->forward(x)));
}

}  // namespace rafare::nn

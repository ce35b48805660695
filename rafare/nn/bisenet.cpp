#include "rafare/nn/bisenet.h"

#include <ATen/ATen.h>
#include <ATen/CPUGeneratorImpl.h>
#include <cmath>
#include <torch/nn/init.h>
#include <torch/nn/modules/container/sequential.h>

#include "rafare/core/error.h"

namespace rafare::nn {

namespace {

torch::nn::Conv2d conv(int64_t in, int64_t out, int64_t k, int64_t stride, int64_t pad) {
  return torch::nn::Conv2d(torch::nn::Conv2dOptions(in, out, k).stride(stride).padding(pad).bias(false));
}

at::Tensor upsample_nearest(const at::Tensor& x, at::IntArrayRef size) {
  return at::upsample_nearest2d(x, {size[0], size[1]});
}

at::Tensor upsample_bilinear(const at::Tensor& x, int64_t h, int64_t w) {
  return at::upsample_bilinear2d(x, {h, w}, /*align_corners=*/true);
}

}  // namespace

ConvBnReluImpl::ConvBnReluImpl(const ConvBnReluOptions& o) {
  conv = register_module("conv", nn::conv(o.in_channels(), o.out_channels(), o.kernel(), o.stride(), o.kernel() / 2));
  bn = register_module("bn", torch::nn::BatchNorm2d(o.out_channels()));
}

at::Tensor ConvBnReluImpl::forward(const at::Tensor& x) { return at::relu(bn->forward(conv->forward(x))); }

BasicBlockImpl::BasicBlockImpl(int64_t in, int64_t out, int64_t stride) {
  conv1 = register_module("conv1", conv(in, out, 3, stride, 1));
  bn1 = register_module("bn1", torch::nn::BatchNorm2d(out));
  conv2 = register_module("conv2", conv(out, out, 3, 1, 1));
  bn2 = register_module("bn2", torch::nn::BatchNorm2d(out));
  if (in != out || stride != 1)
    downsample = register_module("downsample", torch::nn::Sequential(conv(in, out, 1, stride, 0), torch::nn::BatchNorm2d(out)));
}

at::Tensor BasicBlockImpl::forward(const at::Tensor& x) {
  at::Tensor y = at::relu(bn1->forward(conv1->forward(x)));
  y = bn2->forward(conv2->forward(y));
  return at::relu(y + (downsample ? downsample->forward(x) : x));
}

ResNet18Impl::ResNet18Impl() {
  conv1 = register_module("conv1", conv(3, 64, 7, 2, 3));
  bn1 = register_module("bn1", torch::nn::BatchNorm2d(64));
  auto layer = [](int64_t in, int64_t out, int64_t stride) {
    return torch::nn::Sequential(BasicBlock(in, out, stride), BasicBlock(out, out, 1));
  };
  layer1 = register_module("layer1", layer(64, 64, 1));
  layer2 = register_module("layer2", layer(64, 128, 2));
  layer3 = register_module("layer3", layer(128, 256, 2));
  layer4 = register_module("layer4", layer(256, 512, 2));
}

std::vector<at::Tensor> ResNet18Impl::forward(const at::Tensor& x) {
  at::Tensor y = at::relu(bn1->forward(conv1->forward(x)));
  y = at::max_pool2d(y, {3, 3}, {2, 2}, {1, 1});
  y = layer1->forward(y);
  const at::Tensor f8 = layer2->forward(y);
  const at::Tensor f16 = layer3->forward(f8);
  const at::Tensor f32 = layer4->forward(f16);
  return {f8, f16, f32};
}

AttentionRefinementImpl::AttentionRefinementImpl(int64_t in, int64_t out) {
  conv = register_module("conv", ConvBnRelu(ConvBnReluOptions(in, out, 3)));
  conv_atten = register_module("conv_atten", nn::conv(out, out, 1, 1, 0));
  bn_atten = register_module("bn_atten", torch::nn::BatchNorm2d(out));
}

at::Tensor AttentionRefinementImpl::forward(const at::Tensor& x) {
  const at::Tensor f = conv->forward(x);
  const at::Tensor a = at::sigmoid(bn_atten->forward(conv_atten->forward(at::adaptive_avg_pool2d(f, {1, 1}))));
  return f * a;
}

ContextPathImpl::ContextPathImpl() {
  resnet = register_module("resnet", ResNet18());
  arm16 = register_module("arm16", AttentionRefinement(256, 128));
  arm32 = register_module("arm32", AttentionRefinement(512, 128));
  conv_head32 = register_module("conv_head32", ConvBnRelu(ConvBnReluOptions(128, 128, 3)));
  conv_head16 = register_module("conv_head16", ConvBnRelu(ConvBnReluOptions(128, 128, 3)));
  conv_avg = register_module("conv_avg", ConvBnRelu(ConvBnReluOptions(512, 128, 1)));
}

std::vector<at::Tensor> ContextPathImpl::forward(const at::Tensor& x) {
  const std::vector<at::Tensor> f = resnet->forward(x);
  const at::Tensor &f8 = f[0], &f16 = f[1], &f32 = f[2];
  const at::Tensor avg = upsample_nearest(conv_avg->forward(at::adaptive_avg_pool2d(f32, {1, 1})), f32.sizes().slice(2));
  const at::Tensor sum32 = arm32->forward(f32) + avg;
  const at::Tensor up32 = conv_head32->forward(upsample_nearest(sum32, f16.sizes().slice(2)));
  const at::Tensor sum16 = arm16->forward(f16) + up32;
  const at::Tensor up16 = conv_head16->forward(upsample_nearest(sum16, f8.sizes().slice(2)));
  return {f8, up16, up32};
}

FeatureFusionImpl::FeatureFusionImpl(int64_t in, int64_t out) {
  convblk = register_module("convblk", ConvBnRelu(ConvBnReluOptions(in, out, 1)));
  conv1 = register_module("conv1", conv(out, out / 4, 1, 1, 0));
  conv2 = register_module("conv2", conv(out / 4, out, 1, 1, 0));
}

at::Tensor FeatureFusionImpl::forward(const at::Tensor& spatial, const at::Tensor& context) {
  const at::Tensor f = convblk->forward(at::cat({spatial, context}, 1));
  const at::Tensor a = at::sigmoid(conv2->forward(at::relu(conv1->forward(at::adaptive_avg_pool2d(f, {1, 1})))));
  return f * a + f;
}

BiSeNetOutputImpl::BiSeNetOutputImpl(int64_t in, int64_t mid, int64_t classes) {
  conv = register_module("conv", ConvBnRelu(ConvBnReluOptions(in, mid, 3)));
  conv_out = register_module("conv_out", nn::conv(mid, classes, 1, 1, 0));
}

at::Tensor BiSeNetOutputImpl::forward(const at::Tensor& x) { return conv_out->forward(conv->forward(x)); }

BiSeNetImpl::BiSeNetImpl(const BiSeNetOptions& o) : options(o) {
  if (o.num_classes() < 2) throw Error("BiSeNet: num_classes is " + std::to_string(o.num_classes()) + ", expected >= 2");
  cp = register_module("cp", ContextPath());
  ffm = register_module("ffm", FeatureFusion(256, 256));
  conv_out = register_module("conv_out", BiSeNetOutput(256, 256, o.num_classes()));
  conv_out16 = register_module("conv_out16", BiSeNetOutput(128, 64, o.num_classes()));
  conv_out32 = register_module("conv_out32", BiSeNetOutput(128, 64, o.num_classes()));
  // Deterministic init from the seed: the reference's init_weight,
  // kaiming_normal(a = 1) convs (std 1 / sqrt(fan_in)); BN at weight 1, bias 0.
  // (The reference starts its ResNet from ImageNet weights, which a fresh
  // machine does not have: importing 79999_iter.pth replaces all of it.)
  auto gen = at::detail::createCPUGenerator(o.seed());
  at::NoGradGuard no_grad;
  for (auto& p : named_parameters()) {
    if (p.value().dim() == 4) {
      const int64_t fan_in = p.value().size(1) * p.value().size(2) * p.value().size(3);
      p.value().copy_(at::empty(p.value().sizes()).normal_(0.0, 1.0 / std::sqrt(static_cast<double>(fan_in)), gen));
    }
  }
}

std::vector<at::Tensor> BiSeNetImpl::forward(const at::Tensor& x) {
  if (x.dim() != 4 || x.size(1) != 3 || x.size(2) % 32 || x.size(3) % 32)
    throw Error("BiSeNet: input is " + std::string(c10::str(x.sizes())) + ", expected [B, 3, H, W] with H, W multiples of 32");
  const int64_t h = x.size(2), w = x.size(3);
  const std::vector<at::Tensor> c = cp->forward(x);
  const at::Tensor fused = ffm->forward(c[0], c[1]);
  return {upsample_bilinear(conv_out->forward(fused), h, w), upsample_bilinear(conv_out16->forward(c[1]), h, w),
          upsample_bilinear(conv_out32->forward(c[2]), h, w)};
}

at::Tensor bisenet_input_from_bgr(const at::Tensor& bgr) {
  if (bgr.dim() != 4 || bgr.size(3) != 3 || bgr.scalar_type() != at::kByte)
    throw Error("bisenet_input_from_bgr: expected uint8 [B, H, W, 3]");
  const at::Tensor rgb = bgr.flip({3}).permute({0, 3, 1, 2}).to(at::kFloat).div(255.0);
  const at::Tensor mean = at::tensor({0.485f, 0.456f, 0.406f}).view({1, 3, 1, 1});
  const at::Tensor std = at::tensor({0.229f, 0.224f, 0.225f}).view({1, 3, 1, 1});
  return ((rgb - mean) / std).contiguous();
}

}  // namespace rafare::nn

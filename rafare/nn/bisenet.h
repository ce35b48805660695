#pragma once
// BiSeNet face parsing (Yu et al. 2018), as face-parsing.PyTorch trains it on
// CelebAMask-HQ's 19 classes (FACTS.md: 512 input, ImageNet mean and std),
// with that repository's module names, so its state dict (79999_iter.pth)
// loads key for key (`rafare import --map bisenet`):
//
//   cp.resnet        ResNet-18 (conv1, bn1, layer1..layer4 of BasicBlocks,
//                    downsample.0/.1 where the shape changes); features at
//                    1/8 (128 ch), 1/16 (256 ch), 1/32 (512 ch)
//   cp.arm16/arm32   attention refinement: ConvBNReLU 3x3, then a global-pool
//                    1x1 conv_atten + bn_atten + sigmoid that scales it
//   cp.conv_avg      ConvBNReLU 1x1 of the 1/32 features' global average
//   cp.conv_head32/16  ConvBNReLU 3x3 after each nearest x2 upsampling
//   ffm              feature fusion of the spatial path and the context path:
//                    convblk (ConvBNReLU 1x1 of their concatenation), a
//                    channel attention conv1 -> ReLU -> conv2 -> sigmoid, out = f + f * a
//   conv_out, conv_out16, conv_out32  ConvBNReLU 3x3 + conv_out 1x1 to the classes
// The spatial path is ResNet's 1/8 feature map, as in face-parsing.PyTorch
// (the paper's three-conv spatial path is not used there, so not here).
// ConvBNReLU = conv (no bias) + bn + ReLU, keys <name>.conv / <name>.bn.
#include <cstdint>
#include <vector>

#include <torch/arg.h>
#include <torch/nn/module.h>
#include <torch/nn/modules/batchnorm.h>
#include <torch/nn/modules/container/sequential.h>
#include <torch/nn/modules/conv.h>
#include <torch/nn/pimpl.h>

namespace rafare::nn {

struct ConvBnReluOptions {
  ConvBnReluOptions(int64_t in, int64_t out, int64_t kernel = 3, int64_t stride = 1)
      : in_channels_(in), out_channels_(out), kernel_(kernel), stride_(stride) {}
  TORCH_ARG(int64_t, in_channels);
  TORCH_ARG(int64_t, out_channels);
  TORCH_ARG(int64_t, kernel);
  TORCH_ARG(int64_t, stride);
};

class ConvBnReluImpl : public torch::nn::Module {
 public:
  explicit ConvBnReluImpl(const ConvBnReluOptions& options);
  at::Tensor forward(const at::Tensor& x);
  torch::nn::Conv2d conv{nullptr};
  torch::nn::BatchNorm2d bn{nullptr};
};
TORCH_MODULE(ConvBnRelu);

// ResNet's BasicBlock: relu(bn2(conv2(relu(bn1(conv1(x))))) + shortcut(x)).
class BasicBlockImpl : public torch::nn::Module {
 public:
  BasicBlockImpl(int64_t in, int64_t out, int64_t stride);
  at::Tensor forward(const at::Tensor& x);
  torch::nn::Conv2d conv1{nullptr}, conv2{nullptr};
  torch::nn::BatchNorm2d bn1{nullptr}, bn2{nullptr};
  torch::nn::Sequential downsample{nullptr};  // conv1x1 + BN, or none
};
TORCH_MODULE(BasicBlock);

// ResNet-18's trunk without the classifier.
class ResNet18Impl : public torch::nn::Module {
 public:
  ResNet18Impl();
  // x [B, 3, H, W] -> {1/8 [B,128], 1/16 [B,256], 1/32 [B,512]} (H, W multiples of 32).
  std::vector<at::Tensor> forward(const at::Tensor& x);
  torch::nn::Conv2d conv1{nullptr};
  torch::nn::BatchNorm2d bn1{nullptr};
  torch::nn::Sequential layer1{nullptr}, layer2{nullptr}, layer3{nullptr}, layer4{nullptr};
};
TORCH_MODULE(ResNet18);

class AttentionRefinementImpl : public torch::nn::Module {
 public:
  AttentionRefinementImpl(int64_t in, int64_t out);
  at::Tensor forward(const at::Tensor& x);
  ConvBnRelu conv{nullptr};
  torch::nn::Conv2d conv_atten{nullptr};
  torch::nn::BatchNorm2d bn_atten{nullptr};
};
TORCH_MODULE(AttentionRefinement);

class ContextPathImpl : public torch::nn::Module {
 public:
  ContextPathImpl();
  // -> {resnet 1/8 (the spatial path), context 1/8 [B,128], context 1/16 [B,128]}
  std::vector<at::Tensor> forward(const at::Tensor& x);
  ResNet18 resnet{nullptr};
  AttentionRefinement arm16{nullptr}, arm32{nullptr};
  ConvBnRelu conv_head32{nullptr}, conv_head16{nullptr}, conv_avg{nullptr};
};
TORCH_MODULE(ContextPath);

class FeatureFusionImpl : public torch::nn::Module {
 public:
  FeatureFusionImpl(int64_t in, int64_t out);
  at::Tensor forward(const at::Tensor& spatial, const at::Tensor& context);
  ConvBnRelu convblk{nullptr};
  torch::nn::Conv2d conv1{nullptr}, conv2{nullptr};
};
TORCH_MODULE(FeatureFusion);

class BiSeNetOutputImpl : public torch::nn::Module {
 public:
  BiSeNetOutputImpl(int64_t in, int64_t mid, int64_t classes);
  at::Tensor forward(const at::Tensor& x);
  ConvBnRelu conv{nullptr};
  torch::nn::Conv2d conv_out{nullptr};
};
TORCH_MODULE(BiSeNetOutput);

struct BiSeNetOptions {
  TORCH_ARG(int64_t, num_classes) = 19;
  TORCH_ARG(uint64_t, seed) = 0;  // weight init (the reference's kaiming-normal convs, from this seed)
};

class BiSeNetImpl : public torch::nn::Module {
 public:
  explicit BiSeNetImpl(const BiSeNetOptions& options = {});
  // x [B, 3, H, W], RGB normalised by ImageNet's mean / std, H and W multiples
  // of 32 -> logits {main, aux16, aux32}, each [B, classes, H, W] (bilinear,
  // align_corners=True, as the reference). Inference uses the first.
  std::vector<at::Tensor> forward(const at::Tensor& x);
  BiSeNetOptions options;
  ContextPath cp{nullptr};
  FeatureFusion ffm{nullptr};
  BiSeNetOutput conv_out{nullptr}, conv_out16{nullptr}, conv_out32{nullptr};
};
TORCH_MODULE(BiSeNet);

// BGR 8-bit pixels [B, H, W, 3] (uint8) -> the network's input [B, 3, H, W]
// (RGB, /255, minus ImageNet's mean (0.485, 0.456, 0.406), over its std
// (0.229, 0.224, 0.225)).
at::Tensor bisenet_input_from_bgr(const at::Tensor& bgr_u8);

}  // namespace rafare::nn

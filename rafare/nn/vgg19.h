#pragma once
// pix2pixHD's optional VGG19 perceptual loss (models/networks.py VGGLoss / Vgg19,
// FACTS.md 3): L1 between the VGG19 features of the prediction and the target at
// relu1_1, relu2_1, relu3_1, relu4_1, relu5_1 (torchvision vgg19().features
// indices 1, 6, 11, 20, 29), weighted 1/32, 1/16, 1/8, 1/4, 1, times
// lambda (pix2pixHD's lambda_feat, 10).
//
// Weights: none can be downloaded, so the module is built empty and must be given
// an already-loaded torchvision state dict (the engine reads the file). Keys are
// torchvision's: features.{0,2,5,7,10,12,14,16,19,21,23,25,28}.{weight,bias}, the
// convs up to conv5_1; the rest of a vgg19 state dict (features.30..34,
// classifier.*) is unused and ignored. The module registers only `features`
// (indices 0..29), so its own state dict is a subset of torchvision's with the
// same names. Its parameters are frozen (requires_grad false): gradients flow to
// the input only.
//
// Off by default: a disabled loss returns 0 without touching the network; an
// enabled one without weights is a rafare::Error naming the first missing key.
//
// Input: images [B, 3, H, W] (H, W >= 16: four 2x max-pools), any floating
// dtype, on any device (the features follow the parameters: move the module).
// pix2pixHD feeds its tanh outputs in [-1, 1] unnormalised; imagenet_normalize
// maps [-1, 1] to ImageNet's mean/std first (torchvision's training input).
#include <array>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include <torch/arg.h>
#include <torch/nn/module.h>
#include <torch/nn/modules/container/sequential.h>
#include <torch/nn/pimpl.h>
#include <torch/ordered_dict.h>

namespace rafare::nn {

struct VGGLossOptions {
  TORCH_ARG(bool, enabled) = false;
  TORCH_ARG(double, lambda) = 10.0;
  TORCH_ARG(bool, imagenet_normalize) = false;
};

class VGGLossImpl : public torch::nn::Module {
 public:
  // Indices of the slice ends in torchvision's vgg19().features (relu*_1).
  static constexpr std::array<int, 5> kSliceEnds = {1, 6, 11, 20, 29};
  static constexpr std::array<double, 5> kLayerWeights = {1.0 / 32, 1.0 / 16, 1.0 / 8, 1.0 / 4, 1.0};

  explicit VGGLossImpl(const VGGLossOptions& options = {});

  // Copies torchvision's weights (keys as above; values any float dtype, any
  // device) into `features`, converting to the parameters' dtype and device.
  // rafare::Error naming the key and both shapes on a missing key or a shape
  // mismatch; nothing is changed unless every key is present and right.
  void load_torchvision_state_dict(const std::map<std::string, at::Tensor>& state);
  void load_torchvision_state_dict(const torch::OrderedDict<std::string, at::Tensor>& state);
  bool loaded() const { return loaded_; }
  // The keys load_torchvision_state_dict requires, in order.
  static std::vector<std::string> required_keys();

  // The five relu*_1 feature maps of x [B, 3, H, W].
  std::vector<at::Tensor> extract(const at::Tensor& x);

  // lambda * sum_i w_i * mean |vgg_i(pred) - vgg_i(target)|, the target side
  // detached; 0 (on pred's device) when disabled. pred and target [B, 3, H, W].
  at::Tensor forward(const at::Tensor& pred, const at::Tensor& target);

  VGGLossOptions options;
  torch::nn::Sequential features{nullptr};

 private:
  bool loaded_ = false;
};
TORCH_MODULE(VGGLoss);

}  // namespace rafare::nn

#include "rafare/nn/init_weights.h"

#include <ATen/CPUGeneratorImpl.h>
#include <ATen/ops/empty.h>
#include <torch/nn/modules/batchnorm.h>
#include <torch/nn/modules/conv.h>
#include <torch/nn/functional/instancenorm.h>  // instancenorm.h needs it first
#include <torch/nn/modules/instancenorm.h>
#include <torch/nn/modules/linear.h>
#include <torch/nn/modules/normalization.h>
#include <torch/types.h>

namespace rafare::nn {

namespace {

template <typename... Ts>
bool is_any(torch::nn::Module& m) {
  return ((m.as<Ts>() != nullptr) || ...);
}

}  // namespace

void init_weights(torch::nn::Module& module, uint64_t seed, double std) {
  torch::NoGradGuard no_grad;
  at::Generator gen = at::make_generator<at::CPUGeneratorImpl>(seed);
  // apply(): self, then descendants in registration (pre-)order.
  module.apply([&](torch::nn::Module& m) {
    const bool linear = is_any<torch::nn::Conv1d, torch::nn::Conv2d, torch::nn::Conv3d, torch::nn::ConvTranspose1d,
                               torch::nn::ConvTranspose2d, torch::nn::ConvTranspose3d, torch::nn::Linear>(m);
    const bool norm = is_any<torch::nn::GroupNorm, torch::nn::BatchNorm1d, torch::nn::BatchNorm2d,
                             torch::nn::BatchNorm3d, torch::nn::InstanceNorm1d, torch::nn::InstanceNorm2d,
                             torch::nn::InstanceNorm3d, torch::nn::LayerNorm>(m);
    if (!linear && !norm) return;
    for (auto& p : m.named_parameters(/*recurse=*/false)) {
      at::Tensor& t = p.value();
      if (linear && p.key() == "weight") {
        at::Tensor w = at::empty(t.sizes(), at::kFloat).normal_(0.0, std, gen);
        t.copy_(w);
      } else if (norm && p.key() == "weight") {
        t.fill_(1.0);
      } else {
        t.zero_();
      }
    }
    if (norm) {
      for (auto& b : m.named_buffers(/*recurse=*/false)) {
        if (b.key() == "running_var")
          b.value().fill_(1.0);
        else
          b.value().zero_();
      }
    }
  });
}

}  // namespace rafare::nn

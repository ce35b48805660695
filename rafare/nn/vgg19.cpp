#include "rafare/nn/vgg19.h"

#include <torch/nn/modules/activation.h>
#include <torch/nn/modules/conv.h>
#include <torch/nn/modules/pooling.h>

#include <ATen/ops/tensor.h>
#include <ATen/ops/zeros.h>

#include <sstream>

#include "rafare/core/error.h"
#include "rafare/nn/tensor_shape.h"

namespace rafare::nn {
namespace {

namespace tnn = torch::nn;

// vgg19 ('E') up to relu5_1: widths of the convs, 0 = 2x2 max-pool.
constexpr std::array<int, 17> kLayout = {64, 64, 0, 128, 128, 0, 256, 256, 256, 256, 0, 512, 512, 512, 512, 0, 512};


template <class Lookup>
void load_impl(VGGLossImpl& self, bool& loaded, Lookup&& lookup) {
  // Validate everything first, then copy: a bad dict leaves the module as it was.
  std::vector<std::pair<at::Tensor, at::Tensor>> copies;
  auto params = self.features->named_parameters(/*recurse=*/true);
  for (const std::string& key : VGGLossImpl::required_keys()) {
    const std::string local = key.substr(std::string("features.").size());
    at::Tensor* dst = params.find(local);
    if (dst == nullptr) throw Error("VGGLoss: internal: no parameter " + key);
    const at::Tensor* src = lookup(key);
    if (src == nullptr || !src->defined()) {
      throw Error("VGGLoss: torchvision state dict: missing key '" + key + "' (expected shape " + shape_of(*dst) +
                  "; keys are torchvision vgg19().state_dict()'s, e.g. features.0.weight)");
    }
    if (src->sizes() != dst->sizes()) {
      throw Error("VGGLoss: torchvision state dict: key '" + key + "' has shape " + shape_of(*src) + ", expected " +
                  shape_of(*dst));
    }
    copies.emplace_back(*dst, *src);
  }
  torch::NoGradGuard no_grad;
  for (auto& [dst, src] : copies) dst.copy_(src);
  loaded = true;
}

}  // namespace

std::vector<std::string> VGGLossImpl::required_keys() {
  std::vector<std::string> keys;
  int index = 0;
  for (int w : kLayout) {
    if (w == 0) {
      index += 1;  // max-pool
    } else {
      keys.push_back("features." + std::to_string(index) + ".weight");
      keys.push_back("features." + std::to_string(index) + ".bias");
      index += 2;  // conv, relu
    }
  }
  return keys;
}

VGGLossImpl::VGGLossImpl(const VGGLossOptions& o) : options(o) {
  tnn::Sequential s;
  int64_t in = 3;
  for (int w : kLayout) {
    if (w == 0) {
      s->push_back(tnn::MaxPool2d(tnn::MaxPool2dOptions(2).stride(2)));
    } else {
      s->push_back(tnn::Conv2d(tnn::Conv2dOptions(in, w, 3).padding(1)));
      s->push_back(tnn::ReLU());
      in = w;
    }
  }
  features = register_module("features", s);
  for (auto& p : features->parameters()) p.set_requires_grad(false);
}

void VGGLossImpl::load_torchvision_state_dict(const std::map<std::string, at::Tensor>& state) {
  load_impl(*this, loaded_, [&](const std::string& k) -> const at::Tensor* {
    auto it = state.find(k);
    return it == state.end() ? nullptr : &it->second;
  });
}

void VGGLossImpl::load_torchvision_state_dict(const torch::OrderedDict<std::string, at::Tensor>& state) {
  load_impl(*this, loaded_, [&](const std::string& k) -> const at::Tensor* { return state.find(k); });
}

std::vector<at::Tensor> VGGLossImpl::extract(const at::Tensor& x) {
  if (!loaded_) {
    throw Error("VGGLoss: enabled but no VGG19 weights were loaded: missing key '" + required_keys().front() +
                "' (give a torchvision vgg19 state dict to load_torchvision_state_dict)");
  }
  if (!x.defined() || x.dim() != 4 || x.size(1) != 3 || x.size(2) < 16 || x.size(3) < 16) {
    throw Error("VGGLoss: input must be [B, 3, H, W] with H, W >= 16, found " + shape_of(x));
  }
  at::Tensor h = x;
  if (options.imagenet_normalize()) {
    const auto opt = x.options();
    const at::Tensor mean = at::tensor({0.485, 0.456, 0.406}, opt).view({1, 3, 1, 1});
    const at::Tensor std = at::tensor({0.229, 0.224, 0.225}, opt).view({1, 3, 1, 1});
    h = ((h + 1.0) * 0.5 - mean) / std;
  }
  std::vector<at::Tensor> out;
  size_t next = 0;
  int index = 0;
  for (auto& m : *features) {
    h = m.forward(h);
    if (next < kSliceEnds.size() && index == kSliceEnds[next]) {
      out.push_back(h);
      ++next;
    }
    ++index;
  }
  return out;
}

at::Tensor VGGLossImpl::forward(const at::Tensor& pred, const at::Tensor& target) {
  if (!options.enabled()) {
    return pred.defined() ? at::zeros({}, pred.options()) : at::zeros({});
  }
  if (!pred.defined() || !target.defined() || pred.sizes() != target.sizes()) {
    throw Error("VGGLoss: pred and target must have the same shape, found " + shape_of(pred) + " and " +
                shape_of(target));
  }
  const auto fp = extract(pred);
  std::vector<at::Tensor> ft;
  {
    torch::NoGradGuard no_grad;  // the target side is detached, as pix2pixHD's
    ft = extract(target);
  }
  at::Tensor loss;
  for (size_t i = 0; i < fp.size(); ++i) {
    const at::Tensor l = (fp[i] - ft[i]).abs().mean() * kLayerWeights[i];
    loss = loss.defined() ? loss + l : l;
  }
  return loss * options.lambda();
}

}  // namespace rafare::nn

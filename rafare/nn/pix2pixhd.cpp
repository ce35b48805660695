#include "rafare/nn/pix2pixhd.h"

#include <ATen/CPUGeneratorImpl.h>
#include <torch/nn/modules/activation.h>
#include <torch/nn/modules/batchnorm.h>
#include <torch/nn/modules/conv.h>
#include <torch/nn/functional/instancenorm.h>  // instancenorm.h needs it first
#include <torch/nn/modules/instancenorm.h>
#include <torch/nn/modules/padding.h>

#include <algorithm>
#include <sstream>

#include "rafare/core/error.h"
#include "rafare/nn/tensor_shape.h"

namespace rafare::nn {
namespace {

namespace tnn = torch::nn;


// x must be a floating [B, channels, H, W] with H, W multiples of `multiple`
// and at least `min_size`.
void check_input(const at::Tensor& x, int64_t channels, int64_t multiple, int64_t min_size,
                 const std::string& what) {
  if (!x.defined() || x.dim() != 4 || x.size(1) != channels || !x.is_floating_point()) {
    throw Error(what + ": input must be a floating tensor [B, " + std::to_string(channels) +
                ", H, W], found " + (x.defined() ? shape_of(x) + " " + std::string(x.dtype().name()) : "undefined"));
  }
  for (int d = 2; d < 4; ++d) {
    if (x.size(d) % multiple != 0 || x.size(d) < min_size) {
      throw Error(what + ": input " + shape_of(x) + ": H and W must be multiples of " + std::to_string(multiple) +
                  " and at least " + std::to_string(min_size));
    }
  }
}

tnn::AnyModule make_norm(Pix2PixHDNorm norm, int64_t channels) {
  if (norm == Pix2PixHDNorm::kBatch) return tnn::AnyModule(tnn::BatchNorm2d(tnn::BatchNorm2dOptions(channels)));
  // affine=False, no running stats: pix2pixHD's get_norm_layer('instance').
  return tnn::AnyModule(
      tnn::InstanceNorm2d(tnn::InstanceNorm2dOptions(channels).affine(false).track_running_stats(false)));
}

tnn::Conv2d conv(int64_t in, int64_t out, int64_t k, int64_t stride, int64_t pad) {
  return tnn::Conv2d(tnn::Conv2dOptions(in, out, k).stride(stride).padding(pad));
}

tnn::ConvTranspose2d up_conv(int64_t in, int64_t out) {
  return tnn::ConvTranspose2d(tnn::ConvTranspose2dOptions(in, out, 3).stride(2).padding(1).output_padding(1));
}

tnn::ReflectionPad2d reflect(int64_t p) { return tnn::ReflectionPad2d(tnn::ReflectionPad2dOptions(p)); }

tnn::AvgPool2d pyramid_pool() {
  return tnn::AvgPool2d(tnn::AvgPool2dOptions(3).stride(2).padding(1).count_include_pad(false));
}

void check_positive(int64_t v, const std::string& what, int64_t min = 1) {
  if (v < min) throw Error(what + " must be >= " + std::to_string(min) + ", found " + std::to_string(v));
}

}  // namespace

void init_pix2pixhd_weights(torch::nn::Module& module, uint64_t seed) {
  torch::NoGradGuard no_grad;
  auto gen = at::detail::createCPUGenerator(seed);
  for (auto& item : module.named_parameters(/*recurse=*/true)) {
    at::Tensor& p = item.value();
    const std::string& name = item.key();
    const bool is_bias = name.size() >= 4 && name.compare(name.size() - 4, 4, "bias") == 0;
    at::Tensor v;
    if (is_bias) {
      v = torch::zeros(p.sizes(), torch::kFloat);
    } else if (p.dim() == 1) {
      v = torch::empty(p.sizes(), torch::kFloat).normal_(1.0, 0.02, gen);
    } else {
      v = torch::empty(p.sizes(), torch::kFloat).normal_(0.0, 0.02, gen);
    }
    p.copy_(v);
  }
}

// --- ResnetBlock ----------------------------------------------------------
ResnetBlockImpl::ResnetBlockImpl(const ResnetBlockOptions& o) : options(o) {
  check_positive(o.channels(), "ResnetBlock: channels");
  const int64_t c = o.channels();
  conv_block = register_module(
      "conv_block", tnn::Sequential(reflect(1), conv(c, c, 3, 1, 0), make_norm(o.norm(), c), tnn::ReLU(),
                                    reflect(1), conv(c, c, 3, 1, 0), make_norm(o.norm(), c)));
}

at::Tensor ResnetBlockImpl::forward(const at::Tensor& x) { return x + conv_block->forward(x); }

// --- GlobalGenerator ------------------------------------------------------
torch::nn::Sequential make_global_generator_layers(const GlobalGeneratorOptions& o) {
  check_positive(o.in_channels(), "GlobalGenerator: in_channels");
  check_positive(o.out_channels(), "GlobalGenerator: out_channels");
  check_positive(o.ngf(), "GlobalGenerator: ngf");
  check_positive(o.n_downsampling(), "GlobalGenerator: n_downsampling", 0);
  check_positive(o.n_blocks(), "GlobalGenerator: n_blocks", 0);
  const int64_t ngf = o.ngf();
  tnn::Sequential s;
  s->push_back(reflect(3));
  s->push_back(conv(o.in_channels(), ngf, 7, 1, 0));
  s->push_back(make_norm(o.norm(), ngf));
  s->push_back(tnn::ReLU());
  for (int64_t i = 0; i < o.n_downsampling(); ++i) {
    const int64_t c = ngf << i;
    s->push_back(conv(c, 2 * c, 3, 2, 1));
    s->push_back(make_norm(o.norm(), 2 * c));
    s->push_back(tnn::ReLU());
  }
  const int64_t cb = ngf << o.n_downsampling();
  for (int64_t b = 0; b < o.n_blocks(); ++b) s->push_back(ResnetBlock(ResnetBlockOptions(cb).norm(o.norm())));
  for (int64_t i = 0; i < o.n_downsampling(); ++i) {
    const int64_t c = ngf << (o.n_downsampling() - i);
    s->push_back(up_conv(c, c / 2));
    s->push_back(make_norm(o.norm(), c / 2));
    s->push_back(tnn::ReLU());
  }
  s->push_back(reflect(3));
  s->push_back(conv(ngf, o.out_channels(), 7, 1, 0));
  s->push_back(tnn::Tanh());
  return s;
}

GlobalGeneratorImpl::GlobalGeneratorImpl(const GlobalGeneratorOptions& o) : options(o) {
  model = register_module("model", make_global_generator_layers(o));
  init_pix2pixhd_weights(*this, o.seed());
}

at::Tensor GlobalGeneratorImpl::forward(const at::Tensor& x) {
  const int64_t m = int64_t{1} << options.n_downsampling();
  check_input(x, options.in_channels(), m, 2 * m, "GlobalGenerator");
  return model->forward(x);
}

// --- LocalEnhancer --------------------------------------------------------
LocalEnhancerImpl::LocalEnhancerImpl(const LocalEnhancerOptions& o) : options(o) {
  check_positive(o.ngf(), "LocalEnhancer: ngf");
  check_positive(o.n_blocks_local(), "LocalEnhancer: n_blocks_local", 0);
  const int64_t ngf = o.ngf();
  // The global generator of width 2 ngf minus its last pad, conv and tanh.
  auto full = make_global_generator_layers(GlobalGeneratorOptions()
                                               .in_channels(o.in_channels())
                                               .out_channels(o.out_channels())
                                               .ngf(2 * ngf)
                                               .n_downsampling(o.n_downsample_global())
                                               .n_blocks(o.n_blocks_global())
                                               .norm(o.norm()));
  tnn::Sequential global;
  const size_t keep = full->size() - 3;
  size_t k = 0;
  for (const auto& m : *full) {
    if (k++ == keep) break;
    global->push_back(m);
  }
  model = register_module("model", global);

  model1_1 = register_module(
      "model1_1", tnn::Sequential(reflect(3), conv(o.in_channels(), ngf, 7, 1, 0), make_norm(o.norm(), ngf),
                                  tnn::ReLU(), conv(ngf, 2 * ngf, 3, 2, 1), make_norm(o.norm(), 2 * ngf),
                                  tnn::ReLU()));
  tnn::Sequential up;
  for (int64_t b = 0; b < o.n_blocks_local(); ++b) up->push_back(ResnetBlock(ResnetBlockOptions(2 * ngf).norm(o.norm())));
  up->push_back(up_conv(2 * ngf, ngf));
  up->push_back(make_norm(o.norm(), ngf));
  up->push_back(tnn::ReLU());
  up->push_back(reflect(3));
  up->push_back(conv(ngf, o.out_channels(), 7, 1, 0));
  up->push_back(tnn::Tanh());
  model1_2 = register_module("model1_2", up);
  downsample = register_module("downsample", pyramid_pool());
  init_pix2pixhd_weights(*this, o.seed());
}

at::Tensor LocalEnhancerImpl::forward(const at::Tensor& x) {
  const int64_t m = int64_t{1} << (options.n_downsample_global() + 1);
  check_input(x, options.in_channels(), m, 2 * m, "LocalEnhancer");
  const at::Tensor global = model->forward(downsample->forward(x));
  return model1_2->forward(model1_1->forward(x) + global);
}

// --- Discriminators -------------------------------------------------------
NLayerDiscriminatorImpl::NLayerDiscriminatorImpl(const NLayerDiscriminatorOptions& o) : options(o) {
  check_positive(o.in_channels(), "NLayerDiscriminator: in_channels");
  check_positive(o.ndf(), "NLayerDiscriminator: ndf");
  check_positive(o.n_layers(), "NLayerDiscriminator: n_layers");
  constexpr int64_t kw = 4, pad = 2;  // padw = ceil((kw - 1) / 2)
  auto lrelu = [] { return tnn::LeakyReLU(tnn::LeakyReLUOptions().negative_slope(0.2)); };
  layers.push_back(tnn::Sequential(conv(o.in_channels(), o.ndf(), kw, 2, pad), lrelu()));
  int64_t nf = o.ndf();
  for (int64_t n = 1; n < o.n_layers(); ++n) {
    const int64_t prev = nf;
    nf = std::min<int64_t>(nf * 2, 512);
    layers.push_back(tnn::Sequential(conv(prev, nf, kw, 2, pad), make_norm(o.norm(), nf), lrelu()));
  }
  const int64_t prev = nf;
  nf = std::min<int64_t>(nf * 2, 512);
  layers.push_back(tnn::Sequential(conv(prev, nf, kw, 1, pad), make_norm(o.norm(), nf), lrelu()));
  layers.push_back(tnn::Sequential(conv(nf, 1, kw, 1, pad)));
  for (size_t j = 0; j < layers.size(); ++j) register_module("model" + std::to_string(j), layers[j]);
  init_pix2pixhd_weights(*this, o.seed());
}

std::vector<at::Tensor> NLayerDiscriminatorImpl::forward(const at::Tensor& x) {
  check_input(x, options.in_channels(), 1, 1, "NLayerDiscriminator");
  std::vector<at::Tensor> out;
  at::Tensor h = x;
  for (auto& layer : layers) {
    h = layer->forward(h);
    out.push_back(h);
  }
  return out;
}

MultiscaleDiscriminatorImpl::MultiscaleDiscriminatorImpl(const MultiscaleDiscriminatorOptions& o) : options(o) {
  check_positive(o.num_D(), "MultiscaleDiscriminator: num_D");
  for (int64_t i = 0; i < o.num_D(); ++i) {
    // Built as a PatchGAN, registered under pix2pixHD's flat names.
    NLayerDiscriminator d(NLayerDiscriminatorOptions()
                              .in_channels(o.in_channels())
                              .ndf(o.ndf())
                              .n_layers(o.n_layers())
                              .norm(o.norm()));
    scales.push_back(d->layers);
    for (size_t j = 0; j < d->layers.size(); ++j) {
      register_module("scale" + std::to_string(i) + "_layer" + std::to_string(j), d->layers[j]);
    }
  }
  downsample = register_module("downsample", pyramid_pool());
  init_pix2pixhd_weights(*this, o.seed());
}

std::vector<std::vector<at::Tensor>> MultiscaleDiscriminatorImpl::forward(const at::Tensor& x) {
  check_input(x, options.in_channels(), 1, 1, "MultiscaleDiscriminator");
  std::vector<std::vector<at::Tensor>> result;
  at::Tensor h = x;
  const int64_t n = options.num_D();
  for (int64_t i = 0; i < n; ++i) {
    std::vector<at::Tensor> feats;
    at::Tensor f = h;
    for (auto& layer : scales[static_cast<size_t>(n - 1 - i)]) {
      f = layer->forward(f);
      feats.push_back(f);
    }
    result.push_back(std::move(feats));
    if (i + 1 < n) h = downsample->forward(h);
  }
  return result;
}

}  // namespace rafare::nn

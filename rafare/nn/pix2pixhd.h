#pragma once
// pix2pixHD's generators and discriminators (NVIDIA/pix2pixHD models/networks.py,
// FACTS.md 3), the normal nets of f_norm (FACTS.md 1): an RGB image in [-1, 1]
// -> a normal map in [-1, 1] through tanh.
//
// Tensors: float (any floating dtype), NCHW, on any device (the modules follow
// their parameters' device; move them with ->to(device)).
//
// Checkpoint keys. Registered names are pix2pixHD's, so a latest_net_G.pth /
// latest_net_D.pth state dict maps onto ours by the identity:
//
//   GlobalGenerator (n_down downsamplings, n_blocks blocks), one Sequential `model`:
//     model.0 ReflectionPad2d(3)          model.1 Conv2d 7x7 in->ngf   (.weight, .bias)
//     model.2 norm                         model.3 ReLU
//     for i < n_down: model.{4+3i} Conv2d 3x3 s2, model.{5+3i} norm, model.{6+3i} ReLU
//     for b < n_blocks: model.{4+3n_down+b} ResnetBlock:
//         .conv_block.0 ReflectionPad2d(1), .conv_block.1 Conv2d 3x3, .conv_block.2 norm,
//         .conv_block.3 ReLU, .conv_block.4 ReflectionPad2d(1), .conv_block.5 Conv2d 3x3,
//         .conv_block.6 norm
//     then for i < n_down (u = 4+3n_down+n_blocks+3i): model.u ConvTranspose2d 3x3 s2 p1 op1,
//         model.{u+1} norm, model.{u+2} ReLU
//     last three: ReflectionPad2d(3), Conv2d 7x7 ngf->out, Tanh
//     (defaults n_down 3, n_blocks 9: convs at model.1,4,7,10; blocks model.13..21;
//      transposed convs model.22,25,28; final conv model.32)
//   LocalEnhancer (one enhancer, as RAFaRe): `model` = the GlobalGenerator of width
//     2 ngf without its last three modules (same indices as above), `model1_1` =
//     [ReflectionPad2d(3), Conv2d 7x7 in->ngf (model1_1.1), norm, ReLU, Conv2d 3x3 s2
//     ngf->2ngf (model1_1.4), norm, ReLU], `model1_2` = [n_blocks_local ResnetBlocks
//     (model1_2.0 .. ), ConvTranspose2d 2ngf->ngf, norm, ReLU, ReflectionPad2d(3),
//     Conv2d 7x7 ngf->out, Tanh]. pix2pixHD's `downsample` (AvgPool2d) has no parameters.
//   MultiscaleDiscriminator (getIntermFeat=True): scale{i}_layer{j}, i < num_D,
//     j < n_layers + 2, each a Sequential; the conv is scale{i}_layer{j}.0, the norm
//     (layers 1..n_layers) scale{i}_layer{j}.1.
//
// Parameter-only differences from pix2pixHD: none in the keys. With instance norm
// (pix2pixHD's and RAFaRe's choice, affine=False, no running stats) the norm layers
// have no parameters or buffers, in both codes. With batch norm both hold weight,
// bias, running_mean, running_var, num_batches_tracked under the same names.
// Initialisation differs: pix2pixHD draws conv weights N(0, 0.02) (and BatchNorm
// weights N(1, 0.02)) but leaves conv biases at PyTorch's default uniform; ours
// zeroes every bias (the project's rule), seeded by Options::seed.
#include <cstdint>
#include <string>
#include <vector>

#include <torch/arg.h>
#include <torch/nn/module.h>
#include <torch/nn/modules/container/sequential.h>
#include <torch/nn/modules/pooling.h>
#include <torch/nn/pimpl.h>

namespace rafare::nn {

// pix2pixHD's --norm: 'instance' (InstanceNorm2d, affine=False, its default and
// RAFaRe's) or 'batch' (BatchNorm2d, affine=True).
enum class Pix2PixHDNorm { kInstance, kBatch };

// pix2pixHD's weights_init with zero biases: every parameter named *.weight of a
// conv (4-D) ~ N(0, 0.02), of a norm (1-D) ~ N(1, 0.02), every *.bias = 0. Drawn
// on the CPU from a generator seeded by `seed` in registration order, then copied
// to each parameter's device and dtype, so the same seed gives the same weights
// everywhere.
void init_pix2pixhd_weights(torch::nn::Module& module, uint64_t seed);

// --- ResnetBlock ----------------------------------------------------------
struct ResnetBlockOptions {
  explicit ResnetBlockOptions(int64_t channels) : channels_(channels) {}
  TORCH_ARG(int64_t, channels);
  TORCH_ARG(Pix2PixHDNorm, norm) = Pix2PixHDNorm::kInstance;
};

// x + [reflect-pad 1, conv3, norm, ReLU, reflect-pad 1, conv3, norm](x);
// x [B, C, H, W] -> [B, C, H, W] (H, W >= 2 for the reflection).
class ResnetBlockImpl : public torch::nn::Module {
 public:
  explicit ResnetBlockImpl(const ResnetBlockOptions& options);
  at::Tensor forward(const at::Tensor& x);

  ResnetBlockOptions options;
  torch::nn::Sequential conv_block{nullptr};
};
TORCH_MODULE(ResnetBlock);

// --- GlobalGenerator ------------------------------------------------------
struct GlobalGeneratorOptions {
  TORCH_ARG(int64_t, in_channels) = 3;
  TORCH_ARG(int64_t, out_channels) = 3;
  TORCH_ARG(int64_t, ngf) = 64;
  TORCH_ARG(int64_t, n_downsampling) = 3;
  TORCH_ARG(int64_t, n_blocks) = 9;
  TORCH_ARG(Pix2PixHDNorm, norm) = Pix2PixHDNorm::kInstance;
  TORCH_ARG(uint64_t, seed) = 0;
};

// x [B, in, H, W] -> tanh output [B, out, H, W] in [-1, 1]. H and W must be
// multiples of 2^n_downsampling (the transposed convs double exactly) and the
// coarsest map at least 2 pixels (reflection padding); rafare::Error otherwise.
class GlobalGeneratorImpl : public torch::nn::Module {
 public:
  explicit GlobalGeneratorImpl(const GlobalGeneratorOptions& options = {});
  at::Tensor forward(const at::Tensor& x);

  GlobalGeneratorOptions options;
  torch::nn::Sequential model{nullptr};
};
TORCH_MODULE(GlobalGenerator);

// The layers of a GlobalGenerator as a Sequential, registered nowhere (the
// LocalEnhancer keeps all but the last three). Not initialised.
torch::nn::Sequential make_global_generator_layers(const GlobalGeneratorOptions& options);

// --- LocalEnhancer --------------------------------------------------------
struct LocalEnhancerOptions {
  TORCH_ARG(int64_t, in_channels) = 3;
  TORCH_ARG(int64_t, out_channels) = 3;
  // Width of the local (full-resolution) branch; the global branch has 2 ngf.
  TORCH_ARG(int64_t, ngf) = 32;
  // The global branch (RAFaRe: 4 downsamplings, 9 blocks).
  TORCH_ARG(int64_t, n_downsample_global) = 4;
  TORCH_ARG(int64_t, n_blocks_global) = 9;
  TORCH_ARG(int64_t, n_blocks_local) = 3;
  TORCH_ARG(Pix2PixHDNorm, norm) = Pix2PixHDNorm::kInstance;
  TORCH_ARG(uint64_t, seed) = 0;
};

// One local enhancer (pix2pixHD --netG local --n_local_enhancers 1):
//   g = model(avgpool3_s2_p1(x))              (global features, 2 ngf, H/2 x W/2)
//   y = model1_2(model1_1(x) + g)             (tanh, [B, out, H, W])
// H, W multiples of 2^(n_downsample_global + 1).
class LocalEnhancerImpl : public torch::nn::Module {
 public:
  explicit LocalEnhancerImpl(const LocalEnhancerOptions& options = {});
  at::Tensor forward(const at::Tensor& x);

  LocalEnhancerOptions options;
  torch::nn::Sequential model{nullptr}, model1_1{nullptr}, model1_2{nullptr};
  // AvgPool2d(3, stride 2, padding 1, count_include_pad=False).
  torch::nn::AvgPool2d downsample{nullptr};
};
TORCH_MODULE(LocalEnhancer);

// --- Discriminators -------------------------------------------------------
struct NLayerDiscriminatorOptions {
  // pix2pixHD's D sees cat(input, output): RGB image + normal map = 6 channels.
  TORCH_ARG(int64_t, in_channels) = 6;
  TORCH_ARG(int64_t, ndf) = 64;
  TORCH_ARG(int64_t, n_layers) = 3;
  TORCH_ARG(Pix2PixHDNorm, norm) = Pix2PixHDNorm::kInstance;
  TORCH_ARG(uint64_t, seed) = 0;
};

// PatchGAN with intermediate features: model0 = [conv4 s2 p2 in->ndf, LeakyReLU 0.2]
// (no norm); model1..model{n_layers-1} = [conv4 s2 p2 nf->min(2nf, 512), norm,
// LeakyReLU 0.2]; model{n_layers} = the same with stride 1; model{n_layers+1} =
// [conv4 s1 p2 -> 1] (no sigmoid: LSGAN). forward returns all n_layers + 2 outputs,
// the last being the patch scores.
class NLayerDiscriminatorImpl : public torch::nn::Module {
 public:
  explicit NLayerDiscriminatorImpl(const NLayerDiscriminatorOptions& options = {});
  std::vector<at::Tensor> forward(const at::Tensor& x);

  NLayerDiscriminatorOptions options;
  std::vector<torch::nn::Sequential> layers;  // registered as model0 .. model{n_layers+1}
};
TORCH_MODULE(NLayerDiscriminator);

struct MultiscaleDiscriminatorOptions {
  TORCH_ARG(int64_t, in_channels) = 6;
  TORCH_ARG(int64_t, ndf) = 64;
  TORCH_ARG(int64_t, n_layers) = 3;
  TORCH_ARG(int64_t, num_D) = 2;
  TORCH_ARG(Pix2PixHDNorm, norm) = Pix2PixHDNorm::kInstance;
  TORCH_ARG(uint64_t, seed) = 0;
};

// num_D PatchGANs on an image pyramid (AvgPool2d(3, 2, 1, count_include_pad=False)
// between scales). forward(x) returns num_D lists of n_layers + 2 features; list
// 0 is the full resolution. As in pix2pixHD, list i comes from the parameters
// scale{num_D-1-i}_layer* (scale{num_D-1} sees the full-resolution input), so a
// pix2pixHD D checkpoint scores the same pyramid level with the same weights.
class MultiscaleDiscriminatorImpl : public torch::nn::Module {
 public:
  explicit MultiscaleDiscriminatorImpl(const MultiscaleDiscriminatorOptions& options = {});
  std::vector<std::vector<at::Tensor>> forward(const at::Tensor& x);

  MultiscaleDiscriminatorOptions options;
  // scales[i][j] is registered as scale{i}_layer{j}.
  std::vector<std::vector<torch::nn::Sequential>> scales;
  torch::nn::AvgPool2d downsample{nullptr};
};
TORCH_MODULE(MultiscaleDiscriminator);

}  // namespace rafare::nn

#pragma once
// The released code's initialisation (FACTS.md 1: init_net 'normal', gain 0.02).
#include <cstdint>

#include <torch/nn/module.h>

namespace rafare::nn {

// Every Conv1d/2d/3d, ConvTranspose1d/2d/3d and Linear weight of `module` (and
// of all its descendants) ~ N(0, std), their biases = 0; every GroupNorm,
// BatchNorm, InstanceNorm and LayerNorm weight = 1, bias = 0, running stats
// reset. (The released code draws BatchNorm2d weights from N(1, 0.02) and
// leaves GroupNorm at 1/0; here all norms start at 1/0.)
//
// What the seed fixes: all values are drawn from one CPU generator seeded
// with `seed`, as float32, tensor by tensor in named_modules() order (i.e. the
// registration order of the state dict), then copied to each parameter's
// device and dtype. So the same seed and architecture give bit-identical
// weights on any device and thread count, independent of the global torch RNG
// (which is left untouched).
void init_weights(torch::nn::Module& module, uint64_t seed, double std = 0.02);

}  // namespace rafare::nn

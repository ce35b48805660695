#pragma once
// pix2pixHD's losses (models/networks.py GANLoss, models/pix2pixHD_model.py; FACTS.md 3)
// and the L1 normal loss of f_norm. Inputs are the MultiscaleDiscriminator's
// outputs: num_D lists (scales) of n_layers + 2 features each, the last being
// the patch scores. Every loss returns a 0-dim tensor on its inputs' device,
// differentiable in its first (prediction / fake) argument.
#include <cstdint>
#include <optional>
#include <vector>

#include <ATen/core/Tensor.h>

namespace rafare::nn {

using ScaleFeatures = std::vector<std::vector<at::Tensor>>;

// LSGAN: sum over scales of mean((last feature - target)^2), target 1 for real,
// 0 for fake (pix2pixHD sums, not averages, over scales). rafare::Error if
// `predictions` is empty or a scale has no features.
at::Tensor lsgan_loss(const ScaleFeatures& predictions, bool target_is_real);

// pix2pixHD's feature matching: lambda_feat * (4 / (n_layers + 1)) * (1 / num_D) *
// sum over scales i and intermediate features j (every feature but the last) of
// mean |fake[i][j] - real[i][j]|, the real features detached. n_layers is the
// discriminator's (each scale holds n_layers + 2 features); num_D = fake.size().
// rafare::Error naming the scale and feature when the structures or shapes differ.
at::Tensor feature_matching_loss(const ScaleFeatures& fake, const ScaleFeatures& real, int64_t n_layers,
                                 double lambda_feat = 10.0);

// Mean absolute error between normal maps pred and target [B, C, H, W]; with a
// mask [B, 1, H, W] (or [B, H, W]; 1 = counted, values in [0, 1] weight), the
// mean over the masked pixels and the C channels: sum(m |p - t|) / (C sum(m)),
// 0 when the mask is empty. `denominator`, when given, replaces C sum(m): a
// distributed run passes the mean over ranks of C sum(m), so that the mean
// over ranks of this loss is the loss of the whole global batch.
// rafare::Error on shape mismatches.
at::Tensor l1_normal_loss(const at::Tensor& pred, const at::Tensor& target,
                          const std::optional<at::Tensor>& mask = std::nullopt,
                          std::optional<double> denominator = std::nullopt);

}  // namespace rafare::nn

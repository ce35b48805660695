#include "rafare/nn/gan_losses.h"

#include <ATen/ops/abs.h>
#include <ATen/ops/full_like.h>
#include <ATen/ops/mse_loss.h>
#include <ATen/ops/zeros.h>

#include <algorithm>
#include <sstream>
#include <string>

#include "rafare/core/error.h"
#include "rafare/nn/tensor_shape.h"

namespace rafare::nn {

at::Tensor lsgan_loss(const ScaleFeatures& predictions, bool target_is_real) {
  if (predictions.empty()) throw Error("lsgan_loss: predictions: expected at least one scale, found none");
  at::Tensor loss;
  for (size_t i = 0; i < predictions.size(); ++i) {
    if (predictions[i].empty() || !predictions[i].back().defined()) {
      throw Error("lsgan_loss: predictions[" + std::to_string(i) + "]: expected a list ending in the patch scores, found " +
                  (predictions[i].empty() ? "an empty list" : "an undefined tensor"));
    }
    const at::Tensor& pred = predictions[i].back();
    const at::Tensor l = at::mse_loss(pred, at::full_like(pred, target_is_real ? 1.0 : 0.0));
    loss = loss.defined() ? loss + l : l;
  }
  return loss;
}

at::Tensor feature_matching_loss(const ScaleFeatures& fake, const ScaleFeatures& real, int64_t n_layers,
                                 double lambda_feat) {
  if (fake.empty() || fake.size() != real.size()) {
    throw Error("feature_matching_loss: fake and real must hold the same number (>= 1) of scales, found " +
                std::to_string(fake.size()) + " and " + std::to_string(real.size()));
  }
  if (n_layers < 1) throw Error("feature_matching_loss: n_layers must be >= 1, found " + std::to_string(n_layers));
  const double feat_weight = 4.0 / static_cast<double>(n_layers + 1);
  const double d_weight = 1.0 / static_cast<double>(fake.size());
  at::Tensor loss;
  for (size_t i = 0; i < fake.size(); ++i) {
    if (fake[i].size() != real[i].size() || fake[i].empty()) {
      throw Error("feature_matching_loss: scale " + std::to_string(i) + ": fake has " + std::to_string(fake[i].size()) +
                  " features, real " + std::to_string(real[i].size()) + " (expected the same, >= 1)");
    }
    for (size_t j = 0; j + 1 < fake[i].size(); ++j) {
      const at::Tensor& f = fake[i][j];
      const at::Tensor& r = real[i][j];
      if (!f.defined() || !r.defined() || f.sizes() != r.sizes()) {
        throw Error("feature_matching_loss: scale " + std::to_string(i) + " feature " + std::to_string(j) +
                    ": fake " + shape_of(f) + " and real " + shape_of(r) + " must have the same shape");
      }
      const at::Tensor l = (f - r.detach()).abs().mean() * (d_weight * feat_weight * lambda_feat);
      loss = loss.defined() ? loss + l : l;
    }
  }
  // Scales of one feature each (no intermediate features) match trivially.
  if (!loss.defined()) loss = fake[0].back().sum() * 0.0;
  return loss;
}

at::Tensor l1_normal_loss(const at::Tensor& pred, const at::Tensor& target, const std::optional<at::Tensor>& mask,
                          std::optional<double> denominator) {
  if (!pred.defined() || !target.defined() || pred.dim() != 4 || pred.sizes() != target.sizes()) {
    throw Error("l1_normal_loss: pred and target must be [B, C, H, W] of the same shape, found " + shape_of(pred) +
                " and " + shape_of(target));
  }
  const at::Tensor diff = (pred - target).abs();
  if (!mask.has_value() || !mask->defined()) return diff.mean();
  at::Tensor m = *mask;
  if (m.dim() == 3) m = m.unsqueeze(1);
  if (m.dim() != 4 || m.size(0) != pred.size(0) || m.size(1) != 1 || m.size(2) != pred.size(2) ||
      m.size(3) != pred.size(3)) {
    std::ostringstream e;
    e << "l1_normal_loss: mask must be [B, 1, H, W] or [B, H, W] matching pred " << pred.sizes() << ", found "
      << m.sizes();
    throw Error(e.str());
  }
  m = m.to(diff.options());
  if (denominator) return (diff * m).sum() / std::max(*denominator, 1e-12);
  const at::Tensor denom = m.sum() * static_cast<double>(pred.size(1));
  // clamp_min keeps an empty mask at 0 instead of 0/0.
  return (diff * m).sum() / denom.clamp_min(1e-12);
}

}  // namespace rafare::nn

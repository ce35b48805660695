#include "rafare/models/column_query.h"

#include <ATen/ops/arange.h>
#include <ATen/ops/empty.h>
#include <ATen/ops/ones.h>
#include <ATen/ops/from_blob.h>
#include <ATen/ops/zeros.h>

#include <string>

#include "rafare/core/error.h"
#include "rafare/nn/tensor_shape.h"

namespace rafare::models {

ColumnQuery::ColumnQuery(PixelAlignedNetImpl& net, const at::Tensor& column_uv, const at::Tensor& feature_map)
    : net_(net) {
  if (net.features().empty()) throw Error("ColumnQuery: the network holds no feature map; call filter(image) first");
  const at::Tensor& own = net.features().back();
  if (own.size(0) != 1)
    throw Error("ColumnQuery: the network was filtered with a batch of " + std::to_string(own.size(0)) +
                " images; expected one");
  if (feature_map.defined() &&
      (feature_map.dim() != 4 || feature_map.size(0) != 1 || feature_map.size(1) != own.size(1) ||
       feature_map.scalar_type() != own.scalar_type() || feature_map.device() != own.device()))
    throw Error("ColumnQuery: the given feature map is " + nn::shape_of(feature_map) + ", expected [1, " +
                std::to_string(own.size(1)) + ", H, W] of the net's dtype and device (its own map is " +
                nn::shape_of(own) + ")");
  map_ = feature_map.defined() ? feature_map : own;
  const at::Tensor& f = map_;
  if (!column_uv.defined() || column_uv.dim() != 2 || column_uv.size(1) != 2)
    throw Error("ColumnQuery: column_uv must be [P, 2] (u, v per column), got " +
                (column_uv.defined() ? nn::shape_of(column_uv) : std::string("undefined")));
  if (net.mlp()->out_channels() != 1)
    throw Error("ColumnQuery: the head must have 1 output channel, has " + std::to_string(net.mlp()->out_channels()));
  uv_ = column_uv.to(at::kCPU).to(at::kFloat).contiguous();
  const int64_t p = uv_.size(0);
  blend_predictions_ = net.query_options().blend() == nn::QueryBlend::kPredictions;
  if (blend_predictions_ && net.query_options().interpolation() != nn::FeatureInterpolation::kBilinear)
    throw Error("ColumnQuery: blending the predictions of the four nearest cells needs bilinear interpolation");
  int64_t keys = p;
  if (blend_predictions_) {
    const nn::CellCorners corners = nn::cell_corners(uv_, f.size(2), f.size(3));
    keys_ = corners.index.contiguous();
    weights_ = corners.weight.to(f.device(), f.scalar_type());
    keys = f.size(2) * f.size(3);
  } else {
    keys_ = at::arange(p, at::TensorOptions().dtype(at::kLong)).view({p, 1});
    weights_ = at::ones({p, 1}, f.options());
  }
  computed_.assign(size_t(keys), 0);
  // The widths of the head's input-reading layers, from a projection of no rows.
  const at::Tensor none = at::zeros({0, net.mlp()->in_channels() - 1}, f.options());
  for (const at::Tensor& t : net.mlp()->project_shared(none))
    projected_.push_back(at::empty({keys, t.size(1)}, f.options()));
  at::Tensor inside = at::empty({p}, at::TensorOptions().dtype(at::kFloat));
  const float* puv = uv_.data_ptr<float>();
  float* pin = inside.data_ptr<float>();
  for (int64_t c = 0; c < p; ++c) {
    const float u = puv[2 * c], v = puv[2 * c + 1];
    pin[c] = (u >= -1.f && u <= 1.f && v >= -1.f && v <= 1.f) ? 1.f : 0.f;
  }
  inside_ = inside.to(f.device());
}

at::Tensor ColumnQuery::query(const at::Tensor& column, const at::Tensor& depth) {
  if (!column.defined() || column.dim() != 1 || column.scalar_type() != at::kLong || !depth.defined() ||
      depth.dim() != 1 || depth.size(0) != column.size(0))
    throw Error("ColumnQuery::query: expected column int64 [M] and depth [M], got " +
                (column.defined() ? nn::shape_of(column) : std::string("undefined")) + " and " +
                (depth.defined() ? nn::shape_of(depth) : std::string("undefined")));
  const at::Tensor col = column.to(at::kCPU).contiguous();
  const int64_t m = col.size(0), p = uv_.size(0), k = keys_.size(1);
  const int64_t* pc = col.data_ptr<int64_t>();
  for (int64_t t = 0; t < m; ++t)
    if (pc[t] < 0 || pc[t] >= p)
      throw Error("ColumnQuery::query: column " + std::to_string(pc[t]) + " out of range [0, " + std::to_string(p) +
                  ")");
  const at::Tensor key = keys_.index_select(0, col).view({-1});  // [M * K], point-major
  const int64_t* pk = key.data_ptr<int64_t>();
  std::vector<int64_t> fresh;
  for (int64_t t = 0; t < m * k; ++t)
    if (!computed_[size_t(pk[t])]) {
      computed_[size_t(pk[t])] = 1;
      fresh.push_back(pk[t]);
    }
  const at::Tensor& f = map_;
  if (!fresh.empty()) {
    const at::Tensor rows = at::from_blob(fresh.data(), {int64_t(fresh.size())}, at::TensorOptions().dtype(at::kLong))
                                .clone();
    at::Tensor shared;  // [fresh, C], as nn::pixel_aligned_rows / nn::query_head
    if (blend_predictions_) {
      shared = f.reshape({f.size(1), -1}).index_select(1, rows.to(f.device())).t().contiguous();
    } else {
      const at::Tensor uv = uv_.index_select(0, rows).to(f.device(), f.scalar_type()).view({1, 1, -1, 2});
      shared = nn::sample_features(f, uv, net_.query_options().interpolation()).view({f.size(1), -1}).t().contiguous();
    }
    const std::vector<at::Tensor> parts = net_.mlp()->project_shared(shared);
    const at::Tensor dst = rows.to(f.device());
    for (size_t l = 0; l < parts.size(); ++l) projected_[l].index_copy_(0, dst, parts[l]);
    computed_count_ += int64_t(fresh.size());
  }
  const at::Tensor idx = col.to(f.device());
  at::Tensor z = depth.to(f.device(), f.scalar_type()) * net_.query_options().depth_scale();
  if (k > 1) z = z.view({m, 1}).expand({m, k}).reshape({m * k});
  const at::Tensor pred = (net_.mlp()->forward_projected(projected_, key.to(f.device()), z).view({m, k}) *
                           weights_.index_select(0, idx))
                              .sum(1);
  return (pred * inside_.index_select(0, idx).to(pred.scalar_type())).to(at::kCPU);
}

}  // namespace rafare::models

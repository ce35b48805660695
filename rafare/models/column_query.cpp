#include "rafare/models/column_query.h"

#include <ATen/ops/empty.h>
#include <ATen/ops/from_blob.h>
#include <ATen/ops/zeros.h>

#include <string>

#include "rafare/core/error.h"
#include "rafare/nn/tensor_shape.h"

namespace rafare::models {

ColumnQuery::ColumnQuery(PixelAlignedNetImpl& net, const at::Tensor& column_uv) : net_(net) {
  if (net.features().empty()) throw Error("ColumnQuery: the network holds no feature map; call filter(image) first");
  const at::Tensor& f = net.features().back();
  if (f.size(0) != 1)
    throw Error("ColumnQuery: the network was filtered with a batch of " + std::to_string(f.size(0)) +
                " images; expected one");
  if (!column_uv.defined() || column_uv.dim() != 2 || column_uv.size(1) != 2)
    throw Error("ColumnQuery: column_uv must be [P, 2] (u, v per column), got " +
                (column_uv.defined() ? nn::shape_of(column_uv) : std::string("undefined")));
  if (net.mlp()->out_channels() != 1)
    throw Error("ColumnQuery: the head must have 1 output channel, has " + std::to_string(net.mlp()->out_channels()));
  uv_ = column_uv.to(at::kCPU).to(at::kFloat).contiguous();
  const int64_t p = uv_.size(0);
  computed_.assign(size_t(p), 0);
  // The widths of the head's input-reading layers, from a projection of no rows.
  const at::Tensor none = at::zeros({0, net.mlp()->in_channels() - 1}, f.options());
  for (const at::Tensor& t : net.mlp()->project_shared(none)) projected_.push_back(at::empty({p, t.size(1)}, f.options()));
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
  const int64_t m = col.size(0), p = uv_.size(0);
  const int64_t* pc = col.data_ptr<int64_t>();
  std::vector<int64_t> fresh;
  for (int64_t t = 0; t < m; ++t) {
    const int64_t c = pc[t];
    if (c < 0 || c >= p)
      throw Error("ColumnQuery::query: column " + std::to_string(c) + " out of range [0, " + std::to_string(p) + ")");
    if (!computed_[size_t(c)]) {
      computed_[size_t(c)] = 1;
      fresh.push_back(c);
    }
  }
  const at::Tensor& f = net_.features().back();
  if (!fresh.empty()) {
    const at::Tensor rows = at::from_blob(fresh.data(), {int64_t(fresh.size())}, at::TensorOptions().dtype(at::kLong))
                                .clone();
    const at::Tensor uv = uv_.index_select(0, rows).to(f.device(), f.scalar_type()).view({1, 1, -1, 2});
    // As nn::pixel_aligned_rows.
    const at::Tensor shared =
        nn::sample_features(f, uv, net_.query_options().interpolation()).view({f.size(1), -1}).t().contiguous();
    const std::vector<at::Tensor> parts = net_.mlp()->project_shared(shared);
    const at::Tensor dst = rows.to(f.device());
    for (size_t l = 0; l < parts.size(); ++l) projected_[l].index_copy_(0, dst, parts[l]);
    computed_count_ += int64_t(fresh.size());
  }
  const at::Tensor idx = col.to(f.device());
  const at::Tensor z = depth.to(f.device(), f.scalar_type()) * net_.query_options().depth_scale();
  const at::Tensor pred = net_.mlp()->forward_projected(projected_, idx, z).view({-1});
  return (pred * inside_.index_select(0, idx).to(pred.scalar_type())).to(at::kCPU);
}

}  // namespace rafare::models

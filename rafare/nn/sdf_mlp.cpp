// SdfMlp and the pixel-aligned query.
#include <ATen/ops/addmm.h>
#include <ATen/ops/addr.h>
#include <ATen/ops/index_select.h>
#include <ATen/ops/baddbmm.h>
#include <ATen/ops/cat.h>
#include <ATen/ops/floor.h>
#include <ATen/ops/stack.h>
#include <ATen/ops/grid_sampler.h>
#include <ATen/ops/leaky_relu.h>
#include <ATen/ops/sigmoid.h>

#include <algorithm>
#include <sstream>

#include "rafare/core/error.h"
#include "rafare/nn/sdf_mlp.h"
#include "rafare/nn/tensor_shape.h"

namespace rafare::nn {

namespace {


void check_same_device(const at::Tensor& a, const at::Tensor& b, const std::string& what) {
  if (a.device() != b.device())
    throw Error(what + ": tensors on different devices (" + a.device().str() + " and " + b.device().str() + ")");
}

}  // namespace

SdfMlpOptions SdfMlpOptions::pifu_occupancy(std::vector<int64_t> filter_channels) {
  std::vector<int64_t> res;
  for (int64_t i = 1; i + 1 < static_cast<int64_t>(filter_channels.size()); ++i) res.push_back(i);
  return SdfMlpOptions()
      .filter_channels(std::move(filter_channels))
      .res_layers(res)
      .last_op(MlpLastOp::kSigmoid)
      .names(MlpNames::kConv);
}

SdfMlpImpl::SdfMlpImpl(const SdfMlpOptions& o) : options(o) {
  const auto& ch = o.filter_channels();
  if (ch.size() < 2) throw Error("SdfMlp: filter_channels needs at least 2 entries, got " + std::to_string(ch.size()));
  for (int64_t c : ch)
    if (c <= 0) throw Error("SdfMlp: filter_channels must be positive, got " + std::to_string(c));
  const int64_t num_layers = static_cast<int64_t>(ch.size()) - 1;
  concat_.assign(num_layers, false);
  for (int64_t r : o.res_layers()) {
    if (r < 1 || r >= num_layers)
      throw Error("SdfMlp: res_layers entry " + std::to_string(r) + " out of range [1, " +
                  std::to_string(num_layers - 1) + "]");
    concat_[r] = true;
  }
  torch::nn::ModuleList list{nullptr};
  if (o.names() == MlpNames::kFilters) list = register_module("filters", torch::nn::ModuleList());
  for (int64_t i = 0; i < num_layers; ++i) {
    const int64_t in = ch[i] + (concat_[i] ? ch[0] : 0);
    torch::nn::Conv1d conv(torch::nn::Conv1dOptions(in, ch[i + 1], 1));
    if (list)
      list->push_back(conv);
    else
      register_module("conv" + std::to_string(i), conv);
    layers.push_back(conv);
  }
}

at::Tensor SdfMlpImpl::forward(const at::Tensor& rows) {
  if (!rows.defined() || rows.dim() != 2 || rows.size(1) != in_channels())
    throw Error("SdfMlp input: expected rows [M, " + std::to_string(in_channels()) + "], got " +
                (rows.defined() ? shape_of(rows) : std::string("undefined")));
  at::Tensor y = rows;
  const size_t n = layers.size();
  for (size_t i = 0; i < n; ++i) {
    const at::Tensor& w = layers[i]->weight;
    at::Tensor in = concat_[i] ? at::cat({y, rows}, 1) : y;
    // Conv1d(k=1) on [1, C, M] == rows @ W[:, :, 0]^T + b.
    y = at::addmm(layers[i]->bias, in, w.view({w.size(0), w.size(1)}).t());
    if (i + 1 < n) y = at::leaky_relu(y, options.negative_slope());
  }
  if (options.last_op() == MlpLastOp::kSigmoid) y = at::sigmoid(y);
  return y;
}

std::vector<at::Tensor> SdfMlpImpl::project_shared(const at::Tensor& shared) {
  const int64_t c0 = in_channels();
  if (!shared.defined() || shared.dim() != 2 || shared.size(1) != c0 - 1)
    throw Error("SdfMlp shared rows: expected [P, " + std::to_string(c0 - 1) + "] (the input without its last channel), got " +
                (shared.defined() ? shape_of(shared) : std::string("undefined")));
  std::vector<at::Tensor> out;
  for (size_t i = 0; i < layers.size(); ++i) {
    if (i != 0 && !concat_[i]) continue;
    const at::Tensor& w = layers[i]->weight;
    const at::Tensor w2 = w.view({w.size(0), w.size(1)});
    // Layer input columns: [running features (res layers) | shared | last].
    const at::Tensor w_shared = w2.narrow(1, w2.size(1) - c0, c0 - 1);
    out.push_back(at::addmm(layers[i]->bias, shared, w_shared.t()));
  }
  return out;
}

at::Tensor SdfMlpImpl::forward_projected(const std::vector<at::Tensor>& projected, const at::Tensor& index,
                                         const at::Tensor& last) {
  size_t expected = 0;
  for (size_t i = 0; i < layers.size(); ++i) expected += (i == 0 || concat_[i]) ? 1 : 0;
  if (projected.size() != expected)
    throw Error("SdfMlp forward_projected: " + std::to_string(projected.size()) +
                " projections, expected " + std::to_string(expected) + " (from project_shared)");
  if (!index.defined() || index.dim() != 1 || !last.defined() || last.dim() != 1 || last.size(0) != index.size(0))
    throw Error("SdfMlp forward_projected: expected index [M] and last [M], got " +
                (index.defined() ? shape_of(index) : std::string("undefined")) + " and " +
                (last.defined() ? shape_of(last) : std::string("undefined")));
  const int64_t c0 = in_channels();
  const size_t n = layers.size();
  at::Tensor y;
  size_t p = 0;
  for (size_t i = 0; i < n; ++i) {
    const at::Tensor& w = layers[i]->weight;
    const at::Tensor w2 = w.view({w.size(0), w.size(1)});
    if (i == 0 || concat_[i]) {
      // projected rows (shared part + bias) + last * w_last (+ y W_running^T).
      at::Tensor acc = projected[p++].index_select(0, index);
      acc.addr_(last, w2.select(1, w2.size(1) - 1));
      if (i != 0) acc.addmm_(y, w2.narrow(1, 0, w2.size(1) - c0).t());
      y = acc;
    } else {
      y = at::addmm(layers[i]->bias, y, w2.t());
    }
    if (i + 1 < n) at::leaky_relu_(y, options.negative_slope());
  }
  if (options.last_op() == MlpLastOp::kSigmoid) y = at::sigmoid(y);
  return y;
}

at::Tensor project_points(const at::Tensor& points, const at::Tensor& calib) {
  if (!points.defined() || points.dim() != 3 || points.size(2) != 3)
    throw Error("points: expected [B, N, 3] cube-frame points, got " +
                (points.defined() ? shape_of(points) : std::string("undefined")));
  if (!calib.defined() || calib.dim() != 3 || calib.size(0) != points.size(0) || calib.size(1) != 4 ||
      calib.size(2) != 4)
    throw Error("calib: expected [" + std::to_string(points.size(0)) + ", 4, 4] (one per image of points), got " +
                (calib.defined() ? shape_of(calib) : std::string("undefined")));
  check_same_device(points, calib, "project_points");
  const at::Tensor c = calib.to(points.scalar_type());
  const at::Tensor rot = c.narrow(1, 0, 3).narrow(2, 0, 3);             // [B, 3, 3]
  const at::Tensor trans = c.narrow(1, 0, 3).narrow(2, 3, 1).transpose(1, 2);  // [B, 1, 3]
  return at::baddbmm(trans, points, rot.transpose(1, 2));
}

at::Tensor inside_image(const at::Tensor& uvz) {
  if (!uvz.defined() || uvz.dim() != 3 || uvz.size(2) < 2)
    throw Error("inside_image: expected uv [B, N, 2 or 3], got " +
                (uvz.defined() ? shape_of(uvz) : std::string("undefined")));
  const at::Tensor u = uvz.select(2, 0), v = uvz.select(2, 1);
  return (u >= -1.0) & (u <= 1.0) & (v >= -1.0) & (v <= 1.0);
}

at::Tensor sample_features(const at::Tensor& features, const at::Tensor& uv, FeatureInterpolation mode) {
  // grid_sampler modes: 0 bilinear, 2 bicubic; padding 0 = zeros; align_corners.
  return at::grid_sampler(features, uv, mode == FeatureInterpolation::kBicubic ? 2 : 0, 0, true);
}

namespace {

void check_query_inputs(const at::Tensor& features, const at::Tensor& uvz, const std::string& what) {
  if (!features.defined() || features.dim() != 4)
    throw Error("features: expected [B, C, H, W], got " +
                (features.defined() ? shape_of(features) : std::string("undefined")));
  if (!uvz.defined() || uvz.dim() != 3 || uvz.size(0) != features.size(0) || uvz.size(2) != 3)
    throw Error("uvz: expected [" + std::to_string(features.size(0)) + ", N, 3] projected points, got " +
                (uvz.defined() ? shape_of(uvz) : std::string("undefined")));
  check_same_device(features, uvz, what);
}

}  // namespace

at::Tensor pixel_aligned_rows(const at::Tensor& features, const at::Tensor& uvz, double depth_scale,
                              FeatureInterpolation mode) {
  check_query_inputs(features, uvz, "pixel_aligned_rows");
  const int64_t b = features.size(0), c = features.size(1), n = uvz.size(1);
  const at::Tensor uv = uvz.narrow(2, 0, 2).unsqueeze(1).to(features.scalar_type());  // [B, 1, N, 2]
  // Bilinear with zeros: F.grid_sample's defaults in the released index().
  at::Tensor sampled = sample_features(features, uv, mode);  // [B, C, 1, N]
  sampled = sampled.squeeze(2).transpose(1, 2);                      // [B, N, C]
  const at::Tensor z = uvz.narrow(2, 2, 1).to(features.scalar_type()) * depth_scale;  // [B, N, 1]
  return at::cat({sampled, z}, 2).reshape({b * n, c + 1});
}

at::Tensor query_head(SdfMlpImpl& head, const at::Tensor& features, const at::Tensor& uvz, double depth_scale,
                      FeatureInterpolation mode) {
  if (head.out_channels() != 1)
    throw Error("query_head: the head must have 1 output channel, has " + std::to_string(head.out_channels()));
  at::Tensor rows = pixel_aligned_rows(features, uvz, depth_scale, mode);
  if (rows.size(1) != head.in_channels())
    throw Error("query_head: features have " + std::to_string(rows.size(1) - 1) + " channels + depth = " +
                std::to_string(rows.size(1)) + ", the head expects " + std::to_string(head.in_channels()));
  at::Tensor pred = head.forward(rows).view({uvz.size(0), uvz.size(1)});
  return pred * inside_image(uvz).to(pred.scalar_type());
}

CellCorners cell_corners(const at::Tensor& uv, int64_t height, int64_t width) {
  if (!uv.defined() || uv.dim() < 1 || uv.size(-1) != 2)
    throw Error("cell_corners: uv must be [..., 2], got " + (uv.defined() ? shape_of(uv) : std::string("undefined")));
  if (height < 1 || width < 1)
    throw Error("cell_corners: the map must be at least 1 x 1, got " + std::to_string(height) + " x " +
                std::to_string(width));
  // align_corners=True: pixel = (u + 1) / 2 * (W - 1).
  const at::Tensor px = ((uv.select(-1, 0).clamp(-1, 1) + 1) * (0.5 * double(width - 1)));
  const at::Tensor py = ((uv.select(-1, 1).clamp(-1, 1) + 1) * (0.5 * double(height - 1)));
  const at::Tensor c0 = at::floor(px).clamp(0, double(width - 1)), r0 = at::floor(py).clamp(0, double(height - 1));
  const at::Tensor fx = px - c0, fy = py - r0;
  const at::Tensor c0i = c0.to(at::kLong), r0i = r0.to(at::kLong);
  const at::Tensor c1i = (c0i + 1).clamp_max(width - 1), r1i = (r0i + 1).clamp_max(height - 1);
  CellCorners out;
  out.index = at::stack({r0i * width + c0i, r0i * width + c1i, r1i * width + c0i, r1i * width + c1i}, -1);
  out.weight = at::stack({(1 - fx) * (1 - fy), fx * (1 - fy), (1 - fx) * fy, fx * fy}, -1);
  return out;
}

at::Tensor query_head(SdfMlpImpl& head, const at::Tensor& features, const at::Tensor& uvz,
                      const PixelQueryOptions& options) {
  if (options.blend() == QueryBlend::kFeatures)
    return query_head(head, features, uvz, options.depth_scale(), options.interpolation());
  if (options.interpolation() != FeatureInterpolation::kBilinear)
    throw Error("query_head: blending the predictions of the four nearest cells needs bilinear interpolation "
                "(model.base.blend: predictions with model.interpolation: bilinear)");
  if (head.out_channels() != 1)
    throw Error("query_head: the head must have 1 output channel, has " + std::to_string(head.out_channels()));
  check_query_inputs(features, uvz, "query_head");
  const int64_t b = features.size(0), c = features.size(1), h = features.size(2), w = features.size(3), n = uvz.size(1);
  if (c + 1 != head.in_channels())
    throw Error("query_head: features have " + std::to_string(c) + " channels + depth = " + std::to_string(c + 1) +
                ", the head expects " + std::to_string(head.in_channels()));
  const CellCorners corners = cell_corners(uvz.narrow(2, 0, 2).to(features.scalar_type()), h, w);  // [B, N, 4]
  const at::Tensor index = corners.index.view({b, 1, n * 4}).expand({b, c, n * 4});
  const at::Tensor sampled = features.reshape({b, c, h * w}).gather(2, index).transpose(1, 2);  // [B, 4N, C]
  const at::Tensor z = (uvz.narrow(2, 2, 1).to(features.scalar_type()) * options.depth_scale())
                           .unsqueeze(2)
                           .expand({b, n, 4, 1})
                           .reshape({b, n * 4, 1});
  const at::Tensor rows = at::cat({sampled, z}, 2).reshape({b * n * 4, c + 1});
  const at::Tensor pred = (head.forward(rows).view({b, n, 4}) * corners.weight).sum(2);
  return pred * inside_image(uvz).to(pred.scalar_type());
}

}  // namespace rafare::nn

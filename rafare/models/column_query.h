#pragma once
// Inference queries of a filtered PixelAlignedNet for points that lie on a
// fixed set of image columns, many points per column (an SDF grid under the
// orthographic camera: every node of column (i, j) has the same (u, v) and
// differs in depth only).
//
// The head's input is [pixel-aligned feature(u, v), depth], so every layer
// that reads that input splits into a per-column part, computed once per
// column on first use, and a per-point depth term (nn::SdfMlpImpl::
// project_shared / forward_projected). With the released 257-1024-512-256-
// 128-1 head that takes a point from 1.05M to 0.69M multiply-adds. Values
// equal net.query()'s (eval mode: the last feature map) up to float
// summation order. With QueryBlend::kPredictions the per-column part is
// kept per feature cell instead (each column reads four cells, and the
// columns of a grid share them), and a point's prediction is the bilinear
// blend of its column's four cells' predictions.
#include <cstdint>
#include <vector>

#include <ATen/core/Tensor.h>

#include "rafare/models/sdf_nets.h"

namespace rafare::models {

class ColumnQuery {
 public:
  // net: filtered with a batch of one image, kept alive for as long as this
  // object is used. column_uv float [P, 2] CPU: (u, v) of every column that
  // may be asked for, grid_sample coordinates (columns outside [-1, 1]
  // predict exactly 0, as net.query). feature_map: the map the head reads,
  // [1, C, H, W] on the net's device with C and the dtype of the net's last
  // map (e.g. another image's map, mirrored); undefined (default): the net's
  // last map as it is now (later filter() calls do not change what this
  // object reads). Throws rafare::Error when the net holds no feature map,
  // more than one image, or uv's or the map's shape differs.
  ColumnQuery(PixelAlignedNetImpl& net, const at::Tensor& column_uv, const at::Tensor& feature_map = {});

  // column int64 [M] CPU (rows of column_uv), depth float [M] CPU (the
  // projected z, before the query's depth_scale) -> float [M] CPU, the last
  // feature map's prediction. Throws rafare::Error on an index out of range.
  at::Tensor query(const at::Tensor& column, const at::Tensor& depth);

  // Columns (kFeatures) or feature cells (kPredictions) whose per-column
  // part has been computed.
  int64_t columns_computed() const { return computed_count_; }

 private:
  // A key is what the per-column part is kept for: a column (kFeatures) or a
  // feature cell (kPredictions).
  PixelAlignedNetImpl& net_;
  at::Tensor map_;                       // [1, C, H, W]: the feature map read
  bool blend_predictions_ = false;
  at::Tensor uv_;                        // [P, 2] CPU
  at::Tensor keys_;                      // [P, K] int64 CPU: the keys each column reads (K = 1 or 4)
  at::Tensor weights_;                   // [P, K] on the net's device: their weights
  std::vector<uint8_t> computed_;        // per key
  std::vector<at::Tensor> projected_;    // per input-reading head layer, [keys, width] on the net's device
  at::Tensor inside_;                    // [P] float on the net's device: 1 inside [-1, 1]^2
  int64_t computed_count_ = 0;
};

}  // namespace rafare::models

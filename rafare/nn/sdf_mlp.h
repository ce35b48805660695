#pragma once
// The implicit-function head and the pixel-aligned query of PIFu-style nets
// (FACTS.md 1, f_base "MLP head", "Pixel-aligned feature").
//
// SdfMlp: 1x1-conv layers filter_channels[0] -> ... -> filter_channels.back(),
// the raw input re-concatenated (after the running features: cat([y, x])) in
// front of the layers listed in res_layers, leaky ReLU after every layer but
// the last, no norm. The released RAFaRe head (PIFuhd_Surface_Head with
// norm=None: 257 -> 1024 -> 512 -> 256 -> 128 -> 1, res_layers 2, 3, 4, no
// final op) is the default; PIFu's SurfaceClassifier (re-concatenation before
// every layer after the first, sigmoid) is pifu_occupancy().
//
// Parameters are Conv1d modules (weight [out, in, 1], bias [out]) so released
// state dicts load without reshaping, but forward runs as matrix products over
// rows [M, C] (addmm), which is the same arithmetic without Conv1d's overhead.
#include <cstdint>
#include <vector>

#include <torch/arg.h>
#include <torch/nn/module.h>
#include <torch/nn/modules/container/modulelist.h>
#include <torch/nn/modules/conv.h>
#include <torch/nn/pimpl.h>

namespace rafare::nn {

enum class MlpLastOp { kNone, kSigmoid };
// Layer names: kFilters -> filters.<i> (RAFaRe's PIFuhd_Surface_Head, a
// ModuleList), kConv -> conv<i> (PIFu's SurfaceClassifier and RAFaRe's
// SurfaceHead).
enum class MlpNames { kFilters, kConv };

struct SdfMlpOptions {
  TORCH_ARG(std::vector<int64_t>, filter_channels) = std::vector<int64_t>{257, 1024, 512, 256, 128, 1};
  // 0-based layer indices whose input is cat([y, raw input]); 0 not allowed.
  TORCH_ARG(std::vector<int64_t>, res_layers) = std::vector<int64_t>{2, 3, 4};
  TORCH_ARG(double, negative_slope) = 0.01;
  TORCH_ARG(MlpLastOp, last_op) = MlpLastOp::kNone;
  TORCH_ARG(MlpNames, names) = MlpNames::kFilters;


 public:  // (TORCH_ARG leaves the access private.)
  // PIFu's occupancy head: res_layers 1..L-1, sigmoid, conv<i> names.
  static SdfMlpOptions pifu_occupancy(std::vector<int64_t> filter_channels = {257, 1024, 512, 256, 128, 1});
};

class SdfMlpImpl : public torch::nn::Module {
 public:
  explicit SdfMlpImpl(const SdfMlpOptions& options = {});
  // rows [M, filter_channels[0]] -> [M, filter_channels.back()], rows' dtype/device.
  at::Tensor forward(const at::Tensor& rows);
  int64_t in_channels() const { return options.filter_channels().front(); }

  // Factored inference for rows that share everything but their last input
  // channel (the depth), as all the points of one image column do. Every
  // layer that reads the raw input (layer 0 and res_layers) splits its
  // weight into [running | shared | depth] columns, so the shared part is
  // computed once per distinct shared row instead of once per point:
  //   shared [P, in_channels() - 1] -> one tensor per input-reading layer,
  //   [P, width of that layer] = shared W_shared^T + bias (layer order).
  // The same device and dtype as shared; no autograd use intended.
  std::vector<at::Tensor> project_shared(const at::Tensor& shared);
  // projected: project_shared's output; index [M] int64 (row of `projected`
  // per point); last [M] (the last input channel per point) -> [M,
  // out_channels()], equal to forward(cat([shared[index], last], 1)) up to
  // float summation order.
  at::Tensor forward_projected(const std::vector<at::Tensor>& projected, const at::Tensor& index,
                               const at::Tensor& last);
  int64_t out_channels() const { return options.filter_channels().back(); }

  SdfMlpOptions options;
  // The layers in order (also registered, under filters.<i> or conv<i>).
  std::vector<torch::nn::Conv1d> layers;

 private:
  std::vector<bool> concat_;
};
TORCH_MODULE(SdfMlp);

// How the feature map is read at a point's (u, v): bilinear (the released
// index(), C0: the surface it yields kinks along every feature-cell edge) or
// bicubic (Keys a = -0.75, grid_sample's, C1 across cells).
enum class FeatureInterpolation { kBilinear, kBicubic };

// What a point's bilinear read blends. kFeatures: the features of the four
// nearest feature cells, then the head decodes the blend (the released
// index()); since the head is nonlinear, the surface varies inside every cell
// in a way that repeats from cell to cell. kPredictions: the head decodes each
// of the four cells' features with the point's depth, and its four
// predictions are blended with the same weights (as a local ensemble): the
// prediction is then bilinear in (u, v) inside each cell, continuous across
// cells, and equal to kFeatures' at the cell centres; the head runs 4x.
enum class QueryBlend { kFeatures, kPredictions };

// The depth channel of the query (the released DepthNormalizer):
// z * (input_size / 2) / z_size, integer halving as there; 512, 200 -> 1.28 z.
struct PixelQueryOptions {
  TORCH_ARG(int64_t, input_size) = 512;
  TORCH_ARG(double, z_size) = 200.0;
  TORCH_ARG(FeatureInterpolation, interpolation) = FeatureInterpolation::kBilinear;
  // kPredictions needs kBilinear (query_head throws otherwise).
  TORCH_ARG(QueryBlend, blend) = QueryBlend::kFeatures;

 public:  // (TORCH_ARG leaves the access private.)
  double depth_scale() const { return static_cast<double>(input_size_ / 2) / z_size_; }
};

// points [B, N, 3] cube frame, calib [B, 4, 4] -> [B, N, 3] (u, v, z) with
// (u, v, z) = calib[:3, :3] p + calib[:3, 3]: the orthographic camera, the
// bottom row is not used (no perspective divide). For the plain camera
// calib = diag(1, -1, 1, 1): u = x, v = -y.
at::Tensor project_points(const at::Tensor& points, const at::Tensor& calib);

// uvz [B, N, >=2] -> [B, N] bool: u and v in [-1, 1] (inclusive, as released).
at::Tensor inside_image(const at::Tensor& uvz);

// grid_sample of features [B, C, H, W] at (u, v) = uvz[..., :2] (bilinear or
// bicubic; align_corners=True: u = -1 is column 0's centre, u = 1 column
// W-1's; zeros outside), then the depth channel uvz[..., 2] * depth_scale
// appended: rows [B*N, C+1], batch-major (row b*N + n).
at::Tensor pixel_aligned_rows(const at::Tensor& features, const at::Tensor& uvz, double depth_scale,
                              FeatureInterpolation mode = FeatureInterpolation::kBilinear);

// Just the sampling: features [B, C, H, W] at uv [B, 1, N, 2] -> [B, C, 1, N].
at::Tensor sample_features(const at::Tensor& features, const at::Tensor& uv, FeatureInterpolation mode);

// The whole query: head(pixel_aligned_rows(...)) reshaped to [B, N], times the
// inside_image mask (outside points predict exactly 0). head's out_channels must be 1.
at::Tensor query_head(SdfMlpImpl& head, const at::Tensor& features, const at::Tensor& uvz, double depth_scale,
                      FeatureInterpolation mode = FeatureInterpolation::kBilinear);

// The four feature cells around each (u, v) of uv [..., 2] on an H x W map
// (align_corners=True, as sample_features: u = -1 is column 0's centre), in
// the order (c0, r0), (c0+1, r0), (c0, r0+1), (c0+1, r0+1): index int64
// [..., 4] = row * W + column, weight [..., 4] (uv's dtype) the bilinear
// weights, summing to 1. (u, v) outside [-1, 1] is clamped to the border.
struct CellCorners {
  at::Tensor index;
  at::Tensor weight;
};
CellCorners cell_corners(const at::Tensor& uv, int64_t height, int64_t width);

// The query as `options` say: with QueryBlend::kFeatures the query_head
// above; with kPredictions sum_k weight_k head([feature of cell k, depth])
// over cell_corners. [B, N], outside points exactly 0. Throws rafare::Error
// for kPredictions with bicubic interpolation.
at::Tensor query_head(SdfMlpImpl& head, const at::Tensor& features, const at::Tensor& uvz,
                      const PixelQueryOptions& options);

}  // namespace rafare::nn

#pragma once
// The pixel-aligned implicit networks of RAFaRe (FACTS.md 1) and the PIFu
// baseline (FACTS.md 3): an image filter (`backbone`) and an MLP head
// (`head`), the released PIFUNet's attribute names, so our state-dict keys
// are the released model_state_dict keys (rafare/models/released_keys.h).
//
// Use: filter(images) once per batch, then query(points, calib) any number of
// times (the feature maps are kept, with their autograd graph, until the next
// filter() or clear_features()). Frames: points in the cube frame (x right,
// y up, z toward the camera), calib [B, 4, 4] maps a homogeneous cube point to
// (u, v, z, 1) with (u, v) grid_sample coordinates in [-1, 1]
// (diag(1, -1, 1, 1) for the plain orthographic camera). Everything follows the
// device and dtype of the module's parameters and the inputs given.
#include <cstdint>
#include <vector>

#include <torch/arg.h>
#include <torch/nn/module.h>
#include <torch/nn/pimpl.h>

#include "rafare/nn/equal_conv.h"
#include "rafare/nn/global_code.h"
#include "rafare/nn/hourglass.h"
#include "rafare/nn/sdf_mlp.h"

namespace rafare::models {

// What BaseSdfNet, FineSdfNet and OccupancyNet share: feature maps, query.
class PixelAlignedNetImpl : public torch::nn::Module {
 public:
  // images [B, C, H, W] (C = the backbone's in_channels): runs the backbone and
  // keeps its feature maps (one per stack, or one).
  void filter(const at::Tensor& images);
  // points [B, N, 3], calib [B, 4, 4] -> predictions [B, N], one per kept
  // feature map in training mode (all stacks, each to be supervised), only
  // the last in eval mode (the released inference). Points whose (u, v) fall
  // outside [-1, 1] predict exactly 0. Throws rafare::Error before filter().
  std::vector<at::Tensor> query(const at::Tensor& points, const at::Tensor& calib);
  // filter(images) then query(points, calib).
  std::vector<at::Tensor> forward(const at::Tensor& images, const at::Tensor& points, const at::Tensor& calib);

  const std::vector<at::Tensor>& features() const { return features_; }
  void clear_features() { features_.clear(); }
  nn::SdfMlp& mlp() { return head_; }
  const nn::PixelQueryOptions& query_options() const { return query_options_; }

 protected:
  PixelAlignedNetImpl(const nn::SdfMlpOptions& head, const nn::PixelQueryOptions& query);
  virtual std::vector<at::Tensor> encode(const at::Tensor& images) = 0;

 private:
  nn::SdfMlp head_{nullptr};
  nn::PixelQueryOptions query_options_;
  std::vector<at::Tensor> features_;
};

// f_base: HGFilter + the RAFaRe SDF head (FACTS.md 1, f_base). Predicts d.
// input_downsample k > 1: the images are area-averaged by k before the
// backbone (f_base recovers the large-scale shape, which a k-times smaller
// image still shows; the feature maps keep their [-1, 1] frame, so queries are
// unchanged). H and W must then be divisible by k * stride * 2^hg_depth.
struct BaseSdfNetOptions {
  TORCH_ARG(nn::HGFilterOptions, backbone) = nn::HGFilterOptions();
  TORCH_ARG(int64_t, input_downsample) = 1;
  // Passes of nn::binomial_blur over every feature map before it is kept
  // (0: none, the paper).
  TORCH_ARG(int64_t, feature_blur) = 0;
  // Channels of an nn::GlobalCode appended to every kept map, after the blur
  // (one per stack, registered global_code.<i>; 0: none, the paper).
  TORCH_ARG(int64_t, global_code) = 0;
  // filter_channels[0] must be backbone.hourglass_dim + global_code + 1 (the
  // depth channel).
  TORCH_ARG(nn::SdfMlpOptions, head) = nn::SdfMlpOptions();
  TORCH_ARG(nn::PixelQueryOptions, query) = nn::PixelQueryOptions();
};

class BaseSdfNetImpl : public PixelAlignedNetImpl {
 public:
  explicit BaseSdfNetImpl(const BaseSdfNetOptions& options = {});
  BaseSdfNetOptions options;
  nn::HGFilter backbone{nullptr};
  std::vector<nn::GlobalCode> global_code;  // empty when options.global_code() == 0

 protected:
  std::vector<at::Tensor> encode(const at::Tensor& images) override;
};
TORCH_MODULE(BaseSdfNet);

// f_fine: the shallow EqualConv encoder + the same head (FACTS.md 1, f_fine).
// One feature map [B, features, H/2, W/2], so query() returns one prediction.
struct FineSdfNetOptions {
  TORCH_ARG(nn::EqualConvOptions, backbone) = nn::EqualConvOptions();
  // filter_channels[0] must be backbone.features + 1.
  TORCH_ARG(nn::SdfMlpOptions, head) = nn::SdfMlpOptions();
  TORCH_ARG(nn::PixelQueryOptions, query) = nn::PixelQueryOptions();
};

class FineSdfNetImpl : public PixelAlignedNetImpl {
 public:
  explicit FineSdfNetImpl(const FineSdfNetOptions& options = {});
  FineSdfNetOptions options;
  nn::EqualConv backbone{nullptr};

 protected:
  std::vector<at::Tensor> encode(const at::Tensor& images) override;
};
TORCH_MODULE(FineSdfNet);

// PIFu's occupancy baseline (FACTS.md 3; the paper's ablation): HGFilter +
// PIFu's head (re-concatenation before every layer after the first, sigmoid,
// layers conv<i>). Predicts P(inside) in (0, 1); trained on
// occupancy_labels(d) = (d < 0) with MSE (rafare/models/hierarchical_sdf.h).
struct OccupancyNetOptions {
  TORCH_ARG(nn::HGFilterOptions, backbone) = nn::HGFilterOptions();
  TORCH_ARG(int64_t, input_downsample) = 1;  // as BaseSdfNetOptions'
  TORCH_ARG(int64_t, feature_blur) = 0;      // as BaseSdfNetOptions'
  TORCH_ARG(int64_t, global_code) = 0;       // as BaseSdfNetOptions'
  TORCH_ARG(nn::SdfMlpOptions, head) = nn::SdfMlpOptions::pifu_occupancy();
  TORCH_ARG(nn::PixelQueryOptions, query) = nn::PixelQueryOptions();
};

class OccupancyNetImpl : public PixelAlignedNetImpl {
 public:
  explicit OccupancyNetImpl(const OccupancyNetOptions& options = {});
  OccupancyNetOptions options;
  nn::HGFilter backbone{nullptr};
  std::vector<nn::GlobalCode> global_code;

 protected:
  std::vector<at::Tensor> encode(const at::Tensor& images) override;
};
TORCH_MODULE(OccupancyNet);

}  // namespace rafare::models

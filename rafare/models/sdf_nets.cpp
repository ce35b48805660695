#include "rafare/models/sdf_nets.h"

#include <ATen/ops/avg_pool2d.h>

#include <algorithm>
#include <sstream>

#include "rafare/core/error.h"
#include "rafare/nn/feature_blur.h"
#include "rafare/nn/mixed_precision.h"
#include "rafare/nn/tensor_shape.h"

namespace rafare::models {
using nn::shape_of;

namespace {


void check_head_width(const nn::SdfMlpOptions& head, int64_t feature_channels, const std::string& what) {
  if (head.filter_channels().empty() || head.filter_channels().front() != feature_channels + 1)
    throw Error(what + ": head.filter_channels[0] must be the feature channels (with the global code's) + 1 (depth) = " +
                std::to_string(feature_channels + 1) + ", got " +
                (head.filter_channels().empty() ? std::string("none") : std::to_string(head.filter_channels().front())));
  if (head.filter_channels().back() != 1)
    throw Error(what + ": head.filter_channels must end in 1 output, got " +
                std::to_string(head.filter_channels().back()));
}

}  // namespace

PixelAlignedNetImpl::PixelAlignedNetImpl(const nn::SdfMlpOptions& head, const nn::PixelQueryOptions& query)
    : head_(head), query_options_(query) {}

void PixelAlignedNetImpl::filter(const at::Tensor& images) {
  features_ = encode(images);
  // Feature maps computed under bfloat16 autocast are read in float32.
  for (at::Tensor& f : features_) f = nn::to_full_precision(f);
}

std::vector<at::Tensor> PixelAlignedNetImpl::query(const at::Tensor& points, const at::Tensor& calib) {
  if (features_.empty()) throw Error("query: no feature maps; call filter(images) first");
  if (points.defined() && points.dim() == 3 && points.size(0) != features_.front().size(0))
    throw Error("query points: batch " + std::to_string(points.size(0)) + " but the filtered images have batch " +
                std::to_string(features_.front().size(0)) + " (points " + shape_of(points) + ")");
  const at::Tensor uvz = nn::project_points(points, calib);
  std::vector<at::Tensor> out;
  const size_t first = is_training() ? 0 : features_.size() - 1;
  for (size_t i = first; i < features_.size(); ++i)
    out.push_back(nn::query_head(*head_, features_[i], uvz, query_options_));
  return out;
}

std::vector<at::Tensor> PixelAlignedNetImpl::forward(const at::Tensor& images, const at::Tensor& points,
                                                     const at::Tensor& calib) {
  filter(images);
  return query(points, calib);
}

namespace {

// One nn::GlobalCode per stack, registered after the head (a net without one
// keeps the released keys and parameter order).
std::vector<nn::GlobalCode> make_global_codes(torch::nn::Module& net, const nn::HGFilterOptions& backbone,
                                              int64_t channels, const std::string& what) {
  if (channels < 0) throw Error(what + ": global_code must be >= 0, got " + std::to_string(channels));
  std::vector<nn::GlobalCode> codes;
  if (channels == 0) return codes;
  auto list = net.register_module("global_code", torch::nn::ModuleList());
  for (int64_t i = 0; i < backbone.num_stacks(); ++i) {
    codes.emplace_back(nn::GlobalCodeOptions(backbone.hourglass_dim(), channels));
    list->push_back(codes.back());
  }
  return codes;
}

std::vector<at::Tensor> with_global_codes(std::vector<at::Tensor> maps, std::vector<nn::GlobalCode>& codes) {
  for (size_t i = 0; i < codes.size() && i < maps.size(); ++i) maps[i] = codes[i]->forward(maps[i]);
  return maps;
}

}  // namespace

BaseSdfNetImpl::BaseSdfNetImpl(const BaseSdfNetOptions& o) : PixelAlignedNetImpl(o.head(), o.query()), options(o) {
  check_head_width(o.head(), o.backbone().hourglass_dim() + std::max<int64_t>(o.global_code(), 0), "BaseSdfNet");
  // Registration order backbone, head: the released PIFUNet's.
  backbone = register_module("backbone", nn::HGFilter(o.backbone()));
  register_module("head", mlp());
  global_code = make_global_codes(*this, o.backbone(), o.global_code(), "BaseSdfNet");
}

namespace {

at::Tensor downsampled(const at::Tensor& images, int64_t k, const std::string& what) {
  if (k <= 1) return images;
  if (images.dim() != 4 || images.size(2) % k != 0 || images.size(3) % k != 0)
    throw Error(what + ": images " + shape_of(images) + " must have H and W divisible by input_downsample " +
                std::to_string(k));
  return at::avg_pool2d(images, {k, k}, {k, k});
}

std::vector<at::Tensor> blurred(std::vector<at::Tensor> maps, int64_t passes) {
  for (at::Tensor& m : maps) m = nn::binomial_blur(m, passes);
  return maps;
}

}  // namespace

std::vector<at::Tensor> BaseSdfNetImpl::encode(const at::Tensor& images) {
  return with_global_codes(
      blurred(backbone->forward(downsampled(images, options.input_downsample(), "BaseSdfNet")), options.feature_blur()),
      global_code);
}

FineSdfNetImpl::FineSdfNetImpl(const FineSdfNetOptions& o) : PixelAlignedNetImpl(o.head(), o.query()), options(o) {
  check_head_width(o.head(), o.backbone().features(), "FineSdfNet");
  backbone = register_module("backbone", nn::EqualConv(o.backbone()));
  register_module("head", mlp());
}

std::vector<at::Tensor> FineSdfNetImpl::encode(const at::Tensor& images) { return {backbone->forward(images)}; }

OccupancyNetImpl::OccupancyNetImpl(const OccupancyNetOptions& o)
    : PixelAlignedNetImpl(o.head(), o.query()), options(o) {
  check_head_width(o.head(), o.backbone().hourglass_dim() + std::max<int64_t>(o.global_code(), 0), "OccupancyNet");
  backbone = register_module("backbone", nn::HGFilter(o.backbone()));
  register_module("head", mlp());
  global_code = make_global_codes(*this, o.backbone(), o.global_code(), "OccupancyNet");
}

std::vector<at::Tensor> OccupancyNetImpl::encode(const at::Tensor& images) {
  return with_global_codes(blurred(backbone->forward(downsampled(images, options.input_downsample(), "OccupancyNet")),
                                   options.feature_blur()),
                           global_code);
}

}  // namespace rafare::models

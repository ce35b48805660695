#include "rafare/models/hierarchical_sdf.h"

#include <ATen/ops/arange.h>
#include <ATen/ops/clamp.h>
#include <ATen/ops/mse_loss.h>
#include <ATen/ops/relu.h>
#include <ATen/ops/sign.h>
#include <ATen/ops/where.h>
#include <ATen/ops/zeros.h>

#include <sstream>

#include "rafare/core/error.h"
#include "rafare/nn/tensor_shape.h"

namespace rafare::models {
using nn::shape_of;

namespace {


void check_grid(const at::Tensor& g, const std::string& what) {
  if (!g.defined() || (g.dim() != 3 && g.dim() != 4) || g.size(-1) != g.size(-2) || g.size(-2) != g.size(-3))
    throw Error(what + ": expected a grid [R, R, R] or [B, R, R, R], got " +
                (g.defined() ? shape_of(g) : std::string("undefined")));
}

void check_same_shape(const at::Tensor& a, const at::Tensor& b, const std::string& what) {
  if (!a.defined() || !b.defined() || a.sizes() != b.sizes())
    throw Error(what + ": shapes differ, " + (a.defined() ? shape_of(a) : std::string("undefined")) + " and " +
                (b.defined() ? shape_of(b) : std::string("undefined")));
}

}  // namespace

const char* to_string(FineTarget target) {
  return target == FineTarget::kPaperHighPass ? "paper_high_pass" : "released_residual";
}

FineTarget parse_fine_target(const std::string& name, const std::string& what) {
  if (name == "paper_high_pass") return FineTarget::kPaperHighPass;
  if (name == "released_residual") return FineTarget::kReleasedResidual;
  throw Error(what + ": unknown fine target '" + name + "', expected one of: paper_high_pass, released_residual");
}

at::Tensor box_filter3d(const at::Tensor& grid, int64_t k) {
  check_grid(grid, "box_filter3d grid");
  if (k < 1 || k % 2 == 0) throw Error("box_filter3d: k must be odd and >= 1, got " + std::to_string(k));
  if (k == 1) return grid.clone();
  const int64_t p = k / 2, r = grid.size(-1);
  // Three separable 1D means (3k adds per node instead of a k^3 pool): along
  // each axis the clamp-to-edge neighbours are gathered (so every window has
  // k real, repeated values and the weights sum to one), then k shifted
  // slices are summed.
  const at::Tensor idx =
      at::clamp(at::arange(-p, r + p, at::TensorOptions().dtype(at::kLong).device(grid.device())), 0, r - 1);
  at::Tensor x = grid;
  for (int64_t axis = grid.dim() - 3; axis < grid.dim(); ++axis) {
    const at::Tensor padded = x.index_select(axis, idx);
    at::Tensor sum = padded.narrow(axis, 0, r).clone();
    for (int64_t t = 1; t < k; ++t) sum.add_(padded.narrow(axis, t, r));
    x = sum.div_(static_cast<double>(k));
  }
  return x;
}

at::Tensor compose(const at::Tensor& base_grid, const at::Tensor& fine_grid, const HierarchicalSdfOptions& o) {
  check_grid(base_grid, "compose base_grid");
  check_same_shape(base_grid, fine_grid, "compose base_grid vs fine_grid");
  return (o.filters_base() ? box_filter3d(base_grid, o.box_size()) : base_grid) + fine_grid * o.fine_scale();
}

at::Tensor fine_target(const at::Tensor& d, const at::Tensor& d_box, const at::Tensor& base_pred,
                       const HierarchicalSdfOptions& o) {
  if (o.fine_target() == FineTarget::kPaperHighPass) {
    check_same_shape(d, d_box, "fine_target d vs d_box");
    return d - d_box;
  }
  check_same_shape(d, base_pred, "fine_target d vs base_pred");
  return (d - base_pred.detach()) / o.fine_scale();
}

at::Tensor stacked_mse(const std::vector<at::Tensor>& predictions, const at::Tensor& target) {
  if (predictions.empty()) throw Error("stacked_mse: no predictions");
  at::Tensor total;
  for (size_t i = 0; i < predictions.size(); ++i) {
    check_same_shape(predictions[i], target, "stacked_mse prediction " + std::to_string(i) + " vs target");
    at::Tensor l = at::mse_loss(predictions[i], target);
    total = total.defined() ? total + l : l;
  }
  return total / static_cast<double>(predictions.size());
}

SdfLoss parse_sdf_loss(const std::string& name, const std::string& what) {
  if (name == "mse") return SdfLoss::kMse;
  if (name == "l1") return SdfLoss::kL1;
  throw Error(what + ": unknown loss '" + name + "', expected one of: mse, l1");
}

at::Tensor sdf_point_loss(const at::Tensor& pred, const at::Tensor& target, const SdfLossOptions& o) {
  check_same_shape(pred, target, "sdf loss prediction vs target");
  const double t = o.truncation();
  if (!(t >= 0)) throw Error("sdf loss: truncation must be >= 0, got " + std::to_string(t));
  at::Tensor r = pred - target;
  if (t > 0) r = at::where(target.abs() >= t, at::relu(t - at::sign(target) * pred), r);
  return o.kind() == SdfLoss::kMse ? r.square().mean() : r.abs().mean();
}

at::Tensor sdf_loss(const std::vector<at::Tensor>& predictions, const at::Tensor& target, const SdfLossOptions& o) {
  if (o.kind() == SdfLoss::kMse && o.truncation() == 0) return stacked_mse(predictions, target);
  if (predictions.empty()) throw Error("sdf_loss: no predictions");
  at::Tensor total;
  for (size_t i = 0; i < predictions.size(); ++i) {
    check_same_shape(predictions[i], target, "sdf_loss prediction " + std::to_string(i) + " vs target");
    const at::Tensor l = sdf_point_loss(predictions[i], target, o);
    total = total.defined() ? total + l : l;
  }
  return total / static_cast<double>(predictions.size());
}

at::Tensor occupancy_labels(const at::Tensor& d) {
  if (!d.defined()) throw Error("occupancy_labels: undefined d");
  return (d < 0).to(d.scalar_type());
}

}  // namespace rafare::models

#pragma once
// The hierarchical SDF (paper eq. 2; FACTS.md 1 "The fine target"): f_base
// learns d, f_fine a detail band, and the reconstruction composes
// sdf = box_k(base) + scale * fine on a dense grid. And the training losses.
//
// Two readings, both offered:
//  kPaperHighPass (default): fine target = d - box_k(d) (the sample's d and
//    its precomputed d_box5), composed with scale 1, which gives back d when
//    both networks are exact.
//  kReleasedResidual: the released code trains f_fine on gt - f_base's
//    prediction at the same points and composes box5(base) + 0.001 * fine
//    (engineer/core/test.py merge_norm; the 0.001 is unexplained there, and
//    returns d only if f_fine learnt 1000x its target). Read consistently:
//    f_fine learns (d - base) / 0.001 (the residual in units of the factor,
//    which keeps its targets near 1) and the composition is base + 0.001 *
//    fine, which gives back d when f_fine is exact. No box filter: the
//    residual is taken against the raw base prediction.
#include <cstdint>
#include <string>
#include <vector>

#include <ATen/core/Tensor.h>
#include <torch/arg.h>

namespace rafare::models {

enum class FineTarget { kPaperHighPass, kReleasedResidual };

// "paper_high_pass" / "released_residual"; parse throws rafare::Error naming `what`.
const char* to_string(FineTarget target);
FineTarget parse_fine_target(const std::string& name, const std::string& what = "fine_target");

struct HierarchicalSdfOptions {
  // Box filter size k (odd, >= 1), 5 in the paper and the released code.
  TORCH_ARG(int64_t, box_size) = 5;
  TORCH_ARG(FineTarget, fine_target) = FineTarget::kPaperHighPass;
  // The released composition's factor on the fine grid (kReleasedResidual only).
  TORCH_ARG(double, released_fine_scale) = 0.001;

 public:  // (TORCH_ARG leaves the access private.)
  // The factor compose() puts on the fine grid: 1 or released_fine_scale.
  double fine_scale() const {
    return fine_target_ == FineTarget::kPaperHighPass ? 1.0 : released_fine_scale_;
  }
  // Whether compose() box-filters the base grid (the paper's reading only).
  bool filters_base() const { return fine_target_ == FineTarget::kPaperHighPass; }
};

// Box mean over k^3 nodes of grid [R, R, R] or [B, R, R, R] (any float dtype,
// any device), with clamp-to-edge borders (replicate padding): the border rule
// of rafare/geometry/box_filter.h and of scipy convolve(mode='nearest') in the
// released code. Same shape out.
at::Tensor box_filter3d(const at::Tensor& grid, int64_t k);

// kPaperHighPass: sdf = box_k(base) + fine; kReleasedResidual: base +
// released_fine_scale * fine. base and fine the same [R,R,R] or [B,R,R,R]
// (node [i,j,k] at (-1 + 2i/R, -1 + 2j/R, -1 + 2k/R)). For either, a fine grid
// equal to fine_target() gives back d.
at::Tensor compose(const at::Tensor& base_grid, const at::Tensor& fine_grid, const HierarchicalSdfOptions& options = {});

// The label f_fine is trained on at sample points, [B, N] each:
// kPaperHighPass: d - d_box (base_pred unused, may be undefined);
// kReleasedResidual: (d - base_pred) / released_fine_scale, base_pred detached
// (f_base is frozen).
at::Tensor fine_target(const at::Tensor& d, const at::Tensor& d_box, const at::Tensor& base_pred,
                       const HierarchicalSdfOptions& options = {});

// Mean over stacks of the MSE of each prediction [B, N] against target [B, N]
// (the released get_error: all stacks supervised, averaged). No clamping.
at::Tensor stacked_mse(const std::vector<at::Tensor>& predictions, const at::Tensor& target);

// The SDF regression loss of f_base / f_fine, per point then averaged:
// kMse (the released code's) or kL1 (DeepSDF's; the median rather than the
// mean, so that regions no image shows, such as the far side of the head,
// do not dominate the gradient). Truncated (DeepSDF's clamp, one-sided so
// that no point loses its gradient) when truncation > 0: a point whose target
// lies within (-truncation, truncation) has residual pred - target; one at
// |target| >= truncation only has to be at least `truncation` away on the
// target's side, residual max(0, truncation - sign(target) pred), so far
// points teach inside and outside without their distances dominating.
enum class SdfLoss { kMse, kL1 };
// "mse" / "l1"; throws rafare::Error naming `what` and the valid choices.
SdfLoss parse_sdf_loss(const std::string& name, const std::string& what = "loss");

struct SdfLossOptions {
  TORCH_ARG(SdfLoss, kind) = SdfLoss::kMse;
  TORCH_ARG(double, truncation) = 0;  // cube units; 0 = none
};

// pred, target [B, N] -> the mean over points of r^2 (kMse) or |r| (kL1).
at::Tensor sdf_point_loss(const at::Tensor& pred, const at::Tensor& target, const SdfLossOptions& options = {});

// The stack mean of sdf_point_loss against the SDF label (d, or
// fine_target()); with the defaults, stacked_mse (the released loss).
at::Tensor sdf_loss(const std::vector<at::Tensor>& predictions, const at::Tensor& target,
                    const SdfLossOptions& options = {});

// PIFu baseline: inside = 1 where d < 0 (SDF negative inside), else 0; d's dtype.
at::Tensor occupancy_labels(const at::Tensor& d);
inline at::Tensor occupancy_loss(const std::vector<at::Tensor>& predictions, const at::Tensor& d) {
  return stacked_mse(predictions, occupancy_labels(d));
}

}  // namespace rafare::models

#pragma once
// Training-time augmentation of a pair as one similarity transform of the whole
// scene (image, parsing, normal maps, query points and their SDF), so that 2D and
// 3D stay consistent: the pixel under a projected surface point shows the same
// surface before and after.
//
// In the cube frame (x right, y up, z toward the camera; datasets/README.md):
//   x' = f*s*x + tx,   y' = s*y + ty,   z' = s*z,   d' = s*d
// with f = -1 on a horizontal flip (else 1), s the scale about the cube origin
// (the image centre), (tx, ty) the translation in cube units. Distances scale
// with the scene, so SDF values (d and d_box5) are multiplied by s; the flip is an
// isometry and leaves them unchanged. This is the released code's recipe (10%
// zero pad, flip p=0.5, scale U(0.9,1.1), translation within the pad, back to the
// input size; FACTS.md 1) written as the single transform it amounts to: the
// padding only provides the room the translation moves in, |tx|, |ty| <= 2*pad
// cube units (= pad * (W-1) pixels), and the output keeps the input's size, with
// zeros where the transformed image does not reach.
//
// On a flip the subject's left and right swap: labels l_eye/r_eye (4/5),
// l_brow/r_brow (6/7) and l_ear/r_ear (8/9) are exchanged and normal maps have
// their x component negated.
#include <array>
#include <cstdint>
#include <random>

#include <torch/arg.h>

namespace rafare {

struct AugmentOptions {
  // Off unless asked for; the config seam (pair_dataset_config.h) turns it on
  // for the training split only.
  TORCH_ARG(bool, enabled) = false;
  // Room for the translation as a fraction of the image size; [0, 1].
  TORCH_ARG(double, pad) = 0.1;
  // Probability of a horizontal flip; [0, 1].
  TORCH_ARG(double, flip_prob) = 0.5;
  // s ~ U(scale_min, scale_max); 0 < scale_min <= scale_max.
  TORCH_ARG(double, scale_min) = 0.9;
  TORCH_ARG(double, scale_max) = 1.1;
  // tx, ty ~ U(-2*pad, 2*pad) cube units when true, else 0.
  TORCH_ARG(bool, translate) = true;
};

// Throws rafare::Error naming the option and its valid range.
void validate(const AugmentOptions& options);

struct Similarity {
  bool flip = false;
  double scale = 1.0;
  double tx = 0.0, ty = 0.0;  // cube units

  double flip_sign() const { return flip ? -1.0 : 1.0; }
  bool is_identity() const { return !flip && scale == 1.0 && tx == 0.0 && ty == 0.0; }

  // Row-major 4x4 acting on homogeneous cube-frame points (x, y, z, 1).
  std::array<double, 16> cube_matrix() const;

  // Row-major 2x3 forward map of pixel (col, row) -> (col', row') for an image of
  // width x height whose pixel centres follow datasets/README.md
  // (col = (x+1)/2*(W-1), row = (1-y)/2*(H-1)): dst(M p) = src(p), as
  // cv::warpAffine takes it without WARP_INVERSE_MAP.
  std::array<double, 6> pixel_matrix(int width, int height) const;

  // The same transform applied to one cube-frame point.
  std::array<double, 3> apply(double x, double y, double z) const {
    return {flip_sign() * scale * x + tx, scale * y + ty, scale * z};
  }
};

// Draws flip, scale, tx, ty in that order, always all four (so turning one
// option off leaves the other draws unchanged). Returns the identity when
// options.enabled() is false, without drawing.
Similarity draw_similarity(const AugmentOptions& options, std::mt19937_64& rng);

}  // namespace rafare

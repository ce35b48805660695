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
//
// Photometric jitter (ColorJitter) changes the image's colours only, after the
// warp: the parsing, the normal maps, the points and their SDF are the same
// with and without it. Not in the released code (PIFu has the same four
// options, off by default); off unless asked for.
#include <array>
#include <cstddef>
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
  // Colour jitter, torchvision's ColorJitter ranges: the brightness, contrast
  // and saturation factors ~ U(max(0, 1 - v), 1 + v) for v in [0, 1], the hue
  // shift ~ U(-hue, hue) of a full turn for hue in [0, 0.5]; 0 leaves that
  // property alone.
  TORCH_ARG(double, brightness) = 0.0;
  TORCH_ARG(double, contrast) = 0.0;
  TORCH_ARG(double, saturation) = 0.0;
  TORCH_ARG(double, hue) = 0.0;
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

// One draw of the colour jitter, applied as torchvision.transforms.functional
// defines adjust_brightness, adjust_contrast, adjust_saturation and adjust_hue
// (in that fixed order; ColorJitter permutes them at random), each clamping
// to [0, 1]:
//   brightness  x' = b x
//   contrast    x' = c x + (1 - c) m, m the mean over the image of its grey
//   saturation  x' = s x + (1 - s) g, g the pixel's grey
//   hue         the HSV hue turned by h (a fraction of a full turn)
// with grey = 0.2989 R + 0.587 G + 0.114 B.
struct ColorJitter {
  double brightness = 1.0, contrast = 1.0, saturation = 1.0, hue = 0.0;

  bool is_identity() const { return brightness == 1.0 && contrast == 1.0 && saturation == 1.0 && hue == 0.0; }
  // rgb: n pixels, interleaved R G B in [0, 1], changed in place (the
  // contrast's mean is over these n pixels).
  void apply(float* rgb, size_t n) const;
};

// Draws the brightness, contrast, saturation and hue in that order, always all
// four (turning one option off leaves the others' draws unchanged). Returns
// the identity when options.enabled() is false, without drawing.
ColorJitter draw_color_jitter(const AugmentOptions& options, std::mt19937_64& rng);

}  // namespace rafare

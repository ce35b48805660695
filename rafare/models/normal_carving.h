#pragma once
// f_norm's normal carving (paper eq. 3; FACTS.md 1 "f_norm"): a displacement
// from the predicted front and back normal maps, weighted by an eroded and
// blurred face mask, added to the front and back halves of an SDF volume.
// No parameters: the module only holds options (its state dict is empty).
//
// ---- Inputs -------------------------------------------------------------
// normal_front, normal_back: float [B, 3, H, W] (H == W), values in [-1, 1],
//   channel 0 = n_x, 1 = n_y, 2 = n_z: rafare's renderer / loader order
//   (PairSample::normal_front; PNG R, G, B), the view frame x right, y UP, z
//   toward the camera. n_z is not used by either kernel.
// face_mask: [B, 1, H, W] or [B, H, W], 1 on face pixels (face_mask_from_labels).
// sdf: float [R, R, R] or [B, R, R, R], R = options.resolution, node [i, j, k] at
//   (x, y, z) = (-1 + 2i/R, -1 + 2j/R, -1 + 2k/R): i along x, j along y (up), k
//   along z (toward the camera). Positive outside.
// Everything runs on the inputs' device and dtype.
//
// ---- Displacement (image frame: row r goes DOWN, column c goes right) ----
//   disp(r, c) = sum_{a, b = 0..6} Kx[a][b] n_x(r + a - 3, c + b - 3)
//              + sum_{a, b = 0..6} Ky[a][b] n_y'(r + a - 3, c + b - 3)
// a cross-correlation (torch conv2d), pixels outside the image replicated
// (scipy mode 'nearest', as released); n_y' = n_y, or -n_y with flip_ny.
//   kSignRamp7 (the released code): Kx[a][b] = sign(b - 3), Ky[a][b] = sign(a - 3).
//     The released code applies scipy.ndimage.convolve (a true convolution,
//     which flips the kernel) with sign(3 - col) to its channel 2 and
//     sign(3 - row) to its channel 1, and zero to channel 0. Its maps are
//     loaded as cv2 BGR, so channel 2 is n_x and channel 1 is n_y; flipping
//     sign(3 - col) gives our Kx, sign(3 - row) our Ky.
//   kSobel7 (the paper's "7x7 Sobel", the default): OpenCV's 7-tap Sobel
//     (cv::getDerivKernels(1, 0, 7)): smoothing s = [1, 6, 15, 20, 15, 6, 1],
//     derivative d = [-1, -4, -5, 0, 5, 4, 1];
//     Kx[a][b] = g s[a] d[b], Ky[a][b] = g d[a] s[b], g = 84 / 2048, so that both
//     kernels have the same gain and the same scale applies: a field
//     n_x = alpha c (alpha per pixel) gives disp = 84 alpha, n_y' = beta r gives
//     disp = 84 beta, in the interior, for either kernel.
// Sign: constant normals (a plane, any tilt) give disp = 0; disp > 0 where n_x
// grows to the right or n_y' grows downwards. On a bump facing the camera
// (convex), n_x grows to the right (x term > 0), while n_y (y up) grows
// UPWARDS, so its term is < 0 unless flip_ny: with flip_ny, disp ~ 84 x the
// divergence of the normals in the image frame, > 0 on convex bumps, so the
// carving raises bumps. flip_ny = true is the default because rafare's normal
// maps store n_y with y UP; the released code's literal n_y term is
// flip_ny = false (which sense its maps' G channel had is not published: with
// y-down maps the two agree).
//
// ---- Units: everything in cube units, whatever the map's resolution ----
// A W-pixel map spans the cube's [-1, 1] with pixel centres 2/(W - 1) apart
// (h, cube units per pixel). On a linear field the kernel response is 84 x the
// change of n per pixel, so
//   div(r, c) = disp(r, c) / (84 h)
// is the divergence of (n_x, n_y') per cube unit (~ the surface's mean
// curvature x 2 for small slopes), the same at any W. The surface is moved
// along its outward normal by
//   shift = gain * div                      (cube units; gain in cube units^2)
// The released 0.0005 per kernel unit at 512 px is gain = 0.0005 * 84 * 2/511
// (kReleasedGain); its 7 px radii are 7 * 2/511 cube units (kReleasedRadius).
// A sphere of radius r has div = 2/r: its surface moves by 2 gain / r (0.084
// voxels of a 256 grid at r = 0.5 with the released gain).
//
// Maps of another size than map_resolution (512) are first resampled to it
// (bilinear, align_corners), mask included (kept where > 0.5), so that the
// 7x7 kernel's smoothing covers the same patch of face at any input size.
//
// ---- Mask, registration, application ----
// weight = blur(erode(face_mask, disk(erosion_radius)), disk(blur_radius) / |disk|),
//   disk(rho) = {(dy, dx) : dy^2 + dx^2 <= rho^2} with rho = radius / h pixels
//   (skimage's disk for integer rho); erosion treats outside pixels as
//   replicated, the blur replicates too ('nearest'). Radius 0 skips the step.
//   shift is multiplied by weight, so it is 0 off the face and on its border band.
// Grid node (i, j) (x = -1 + 2i/R, y = -1 + 2j/R) reads the map where the
// camera sees it, bilinearly at (u, v) = (x, -y) with align_corners (column
// (x + 1)/2 (W - 1), row (1 - y)/2 (H - 1)), the frame of the queries
// (nn::pixel_aligned_rows), so map and SDF are registered exactly at any R and W.
// Both halves move outward along their own normals (the back map holds the
// far surface's outward normals, for which a convex back also has div > 0):
//   sdf[i, j, k] -= shift_front(i, j)  for z_k >= 0 (k >= R/2),
//   sdf[i, j, k] -= shift_back(i, j)   for z_k <  0,
// over the whole half volume, as released. (The released code adds the back
// term, which moves a convex back toward the camera: a sphere would drift
// forward instead of keeping its place.)
#include <cstdint>

#include <ATen/core/Tensor.h>
#include <torch/arg.h>
#include <torch/nn/module.h>
#include <torch/nn/pimpl.h>

namespace rafare::models {

enum class CarvingKernel { kSobel7, kSignRamp7 };

// The released 0.0005 per kernel unit at 512 px, in cube units^2, and its 7 px
// mask radii in cube units (see Units above).
constexpr double kReleasedGain = 0.0005 * 84.0 * 2.0 / 511.0;
constexpr double kReleasedRadius = 7.0 * 2.0 / 511.0;

struct NormalCarvingOptions {
  TORCH_ARG(CarvingKernel, kernel) = CarvingKernel::kSobel7;
  // Surface shift per unit of normal divergence (cube units^2).
  TORCH_ARG(double, gain) = kReleasedGain;
  // Mask erosion and blur radii (cube units).
  TORCH_ARG(double, erosion_radius) = kReleasedRadius;
  TORCH_ARG(double, blur_radius) = kReleasedRadius;
  // R of the SDF grid the displacement is applied to.
  TORCH_ARG(int64_t, resolution) = 256;
  // The map size the kernel and the mask work at (0: the maps' own): maps of
  // another size are resampled to it first (bilinear, align_corners), so the
  // 7x7 kernel's footprint is the same patch of the face at any input size
  // (the released 512 px).
  TORCH_ARG(int64_t, map_resolution) = 512;
  TORCH_ARG(bool, flip_ny) = true;
  // Residual carving (not in the paper): the caller carves with the
  // predicted maps minus the uncarved surface's own maps, so that detail the
  // surface already has is not added twice (div is linear in the normals).
  // The module does not read it: the surface's maps are the caller's
  // (eval::Reconstructor renders them from the pre-carving mesh).
  TORCH_ARG(bool, residual) = false;
};

class NormalCarvingImpl : public torch::nn::Module {
 public:
  explicit NormalCarvingImpl(const NormalCarvingOptions& options = {});

  // The kernels [2, 7, 7] (Kx, Ky) of `kernel`, float64 CPU, cross-correlation form.
  static at::Tensor kernels(CarvingKernel kernel);
  // The binary disk(rho) [2 floor(rho) + 1, same], float64 CPU (rho in pixels).
  static at::Tensor disk(double rho);
  // Cube units per pixel of a W-pixel map: 2 / (W - 1).
  static double pixel_size(int64_t width);

  // disp [B, 1, H, W] of normals [B, 3, H, W], the kernel response, unmasked.
  at::Tensor raw_displacement(const at::Tensor& normals) const;
  // map [B, C, H, W] resampled to map_resolution (the same tensor when it has that size).
  at::Tensor working_map(const at::Tensor& map) const;
  // div [B, 1, M, M] (M = map_resolution, or H): the divergence of the normal
  // field per cube unit, unmasked.
  at::Tensor divergence(const at::Tensor& normals) const;
  // weight [B, 1, H, W] in [0, 1] of face_mask ([B, 1, H, W] or [B, H, W]).
  at::Tensor mask_weight(const at::Tensor& face_mask) const;
  // The masked shift (cube units, gain * div * weight) at the grid columns:
  // [B, R, R] indexed [b, i, j] (x, y).
  at::Tensor grid_displacement(const at::Tensor& normals, const at::Tensor& face_mask) const;
  // Carves sdf ([R, R, R] or [B, R, R, R]) out of place; same shape returned.
  at::Tensor forward(const at::Tensor& sdf, const at::Tensor& normal_front, const at::Tensor& normal_back,
                     const at::Tensor& face_mask);

  NormalCarvingOptions options;
};
TORCH_MODULE(NormalCarving);

// labels int64/uint8 [B, H, W] or [B, 1, H, W] (CelebAMask-HQ ids) -> float
// [B, 1, H, W], 1 where is_face_label (rafare/core/labels.h).
at::Tensor face_mask_from_labels(const at::Tensor& labels);

}  // namespace rafare::models

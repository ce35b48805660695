#include "rafare/models/normal_carving.h"

#include <ATen/ops/arange.h>
#include <ATen/ops/cat.h>
#include <ATen/ops/conv2d.h>
#include <ATen/ops/grid_sampler.h>
#include <ATen/ops/stack.h>
#include <ATen/ops/upsample_bilinear2d.h>
#include <ATen/ops/replication_pad2d.h>
#include <ATen/ops/zeros.h>

#include <algorithm>
#include <cmath>
#include <sstream>
#include <string>

#include "rafare/core/error.h"
#include "rafare/core/labels.h"
#include "rafare/nn/tensor_shape.h"

namespace rafare::models {
using nn::shape_of;
namespace {


void check_normals(const at::Tensor& n, const std::string& what) {
  if (!n.defined() || n.dim() != 4 || n.size(1) != 3 || n.size(2) != n.size(3) || !n.is_floating_point()) {
    throw Error("NormalCarving: " + what + " must be a floating [B, 3, H, W] with H == W, found " + shape_of(n));
  }
}

at::Tensor as_mask4(const at::Tensor& m, const at::Tensor& like, const std::string& what) {
  if (!m.defined()) throw Error("NormalCarving: " + what + " is undefined; expected [B, 1, H, W] or [B, H, W]");
  at::Tensor m4 = m.dim() == 3 ? m.unsqueeze(1) : m;
  if (m4.dim() != 4 || m4.size(1) != 1 ||
      (like.defined() && (m4.size(0) != like.size(0) || m4.size(2) != like.size(2) || m4.size(3) != like.size(3)))) {
    throw Error("NormalCarving: " + what + " must be [B, 1, H, W] or [B, H, W] matching the normal maps " +
                shape_of(like) + ", found " + shape_of(m));
  }
  return m4;
}

// Cross-correlation of x [B, C, H, W] with w [1, C, k, k], replicated border.
at::Tensor correlate_replicate(const at::Tensor& x, const at::Tensor& w) {
  const int64_t r = w.size(-1) / 2;
  return at::conv2d(at::replication_pad2d(x, {r, r, r, r}), w);
}

}  // namespace

NormalCarvingImpl::NormalCarvingImpl(const NormalCarvingOptions& o) : options(o) {
  if (!(o.erosion_radius() >= 0) || !(o.blur_radius() >= 0)) {
    throw Error("NormalCarving: erosion_radius and blur_radius must be >= 0 (cube units), found " +
                std::to_string(o.erosion_radius()) + " and " + std::to_string(o.blur_radius()));
  }
  if (!(o.gain() >= 0)) throw Error("NormalCarving: gain must be >= 0 (cube units^2), found " + std::to_string(o.gain()));
  if (o.resolution() < 2) throw Error("NormalCarving: resolution must be >= 2, found " + std::to_string(o.resolution()));
}

double NormalCarvingImpl::pixel_size(int64_t width) { return 2.0 / static_cast<double>(std::max<int64_t>(2, width) - 1); }

at::Tensor NormalCarvingImpl::kernels(CarvingKernel kernel) {
  at::Tensor k = at::zeros({2, 7, 7}, at::kDouble);
  auto a = k.accessor<double, 3>();
  constexpr double s[7] = {1, 6, 15, 20, 15, 6, 1};
  constexpr double d[7] = {-1, -4, -5, 0, 5, 4, 1};
  constexpr double g = 84.0 / 2048.0;  // the sign ramp's gain on a linear field over the Sobel's
  auto sign = [](int v) { return static_cast<double>((v > 0) - (v < 0)); };
  for (int r = 0; r < 7; ++r) {
    for (int c = 0; c < 7; ++c) {
      if (kernel == CarvingKernel::kSignRamp7) {
        a[0][r][c] = sign(c - 3);
        a[1][r][c] = sign(r - 3);
      } else {
        a[0][r][c] = g * s[r] * d[c];
        a[1][r][c] = g * d[r] * s[c];
      }
    }
  }
  return k;
}

at::Tensor NormalCarvingImpl::disk(double rho) {
  const int64_t radius = static_cast<int64_t>(std::floor(rho + 1e-9)), n = 2 * radius + 1;
  at::Tensor k = at::zeros({n, n}, at::kDouble);
  auto a = k.accessor<double, 2>();
  const double r2 = rho * rho + 1e-9;
  for (int64_t y = -radius; y <= radius; ++y) {
    for (int64_t x = -radius; x <= radius; ++x) a[y + radius][x + radius] = (double(x * x + y * y) <= r2) ? 1.0 : 0.0;
  }
  return k;
}

at::Tensor NormalCarvingImpl::raw_displacement(const at::Tensor& normals) const {
  check_normals(normals, "normals");
  at::Tensor ny = normals.narrow(1, 1, 1);
  if (options.flip_ny()) ny = -ny;
  const at::Tensor xy = at::cat({normals.narrow(1, 0, 1), ny}, 1);
  const at::Tensor w = kernels(options.kernel()).to(normals.options()).unsqueeze(0);  // [1, 2, 7, 7]
  return correlate_replicate(xy, w);
}

at::Tensor NormalCarvingImpl::working_map(const at::Tensor& map) const {
  const int64_t w = options.map_resolution();
  if (w <= 0 || (map.size(-1) == w && map.size(-2) == w)) return map;
  // align_corners: pixel centres at the cube's +-1 at any size (the maps' frame).
  return at::upsample_bilinear2d(map, {w, w}, true);
}

at::Tensor NormalCarvingImpl::divergence(const at::Tensor& normals) const {
  check_normals(normals, "normals");
  const at::Tensor n = working_map(normals);
  return raw_displacement(n) / (84.0 * pixel_size(n.size(-1)));
}

at::Tensor NormalCarvingImpl::mask_weight(const at::Tensor& face_mask) const {
  const at::Tensor m = as_mask4(face_mask, at::Tensor(), "face_mask");
  const auto opt = m.is_floating_point() ? m.options() : m.options().dtype(at::kFloat);
  at::Tensor w = (m.to(opt) > 0.5).to(opt);
  const double h = pixel_size(m.size(-1));
  const double erosion = options.erosion_radius() / h, blur = options.blur_radius() / h;
  if (erosion >= 1) {
    // A pixel survives when no non-face pixel lies within the disk.
    const at::Tensor d = disk(erosion);
    const at::Tensor dk = d.to(opt).view({1, 1, d.size(0), d.size(1)});
    w = (correlate_replicate(1.0 - w, dk) < 0.5).to(opt);
  }
  if (blur >= 1) {
    const at::Tensor d = disk(blur);
    const at::Tensor dk = (d / d.sum()).to(opt).view({1, 1, d.size(0), d.size(1)});
    w = correlate_replicate(w, dk).clamp(0.0, 1.0);  // rounding of the normalised disk
  }
  return w;
}

at::Tensor NormalCarvingImpl::grid_displacement(const at::Tensor& normals, const at::Tensor& face_mask) const {
  const at::Tensor mask = as_mask4(face_mask, normals, "face_mask");
  const auto opt = normals.options();
  const at::Tensor m = working_map(mask.to(opt));  // a resampled binary mask: kept where mostly face
  const at::Tensor shift = options.gain() * divergence(normals) * mask_weight((m > 0.5).to(opt));
  // Node (i, j) reads the map at (u, v) = (x_i, -y_j), grid[b, i, j] = (u, v).
  const int64_t R = options.resolution(), B = normals.size(0);
  const at::Tensor t = at::arange(R, normals.options()) * (2.0 / R) - 1.0;  // x_i = y_i
  const at::Tensor grid = at::stack({t.view({R, 1}).expand({R, R}), -t.view({1, R}).expand({R, R})}, 2)
                              .unsqueeze(0)
                              .expand({B, R, R, 2});
  return at::grid_sampler(shift, grid, 0, 1, true).squeeze(1);  // bilinear, border, align_corners
}

at::Tensor NormalCarvingImpl::forward(const at::Tensor& sdf, const at::Tensor& normal_front,
                                      const at::Tensor& normal_back, const at::Tensor& face_mask) {
  check_normals(normal_front, "normal_front");
  check_normals(normal_back, "normal_back");
  if (normal_front.sizes() != normal_back.sizes()) {
    throw Error("NormalCarving: normal_front " + shape_of(normal_front) + " and normal_back " + shape_of(normal_back) +
                " must have the same shape");
  }
  const int64_t R = options.resolution();
  const bool batched = sdf.defined() && sdf.dim() == 4;
  if (!sdf.defined() || (sdf.dim() != 3 && sdf.dim() != 4) || sdf.size(-1) != R || sdf.size(-2) != R ||
      sdf.size(-3) != R || (batched && sdf.size(0) != normal_front.size(0)) ||
      (!batched && normal_front.size(0) != 1) || !sdf.is_floating_point()) {
    throw Error("NormalCarving: sdf must be a floating [R, R, R] (batch 1) or [B, R, R, R] with R = resolution " +
                std::to_string(R) + " and B = the normal maps' batch " + std::to_string(normal_front.size(0)) +
                ", found " + shape_of(sdf));
  }
  const at::Tensor s4 = batched ? sdf : sdf.unsqueeze(0);
  const at::Tensor df = grid_displacement(normal_front, face_mask).to(s4.options()).unsqueeze(-1);  // [B, R, R, 1]
  const at::Tensor db = grid_displacement(normal_back, face_mask).to(s4.options()).unsqueeze(-1);
  // z_k = -1 + 2k/R >= 0  <=>  2k >= R.
  const at::Tensor front = (at::arange(R, s4.options().dtype(at::kLong)) * 2 >= R).to(s4.options());  // [R] over k
  const at::Tensor out = s4 - df * front - db * (1.0 - front);
  return batched ? out : out.squeeze(0);
}

at::Tensor face_mask_from_labels(const at::Tensor& labels) {
  if (!labels.defined() || (labels.dim() != 3 && !(labels.dim() == 4 && labels.size(1) == 1)) ||
      labels.is_floating_point()) {
    throw Error("face_mask_from_labels: labels must be an integer [B, H, W] or [B, 1, H, W], found " +
                shape_of(labels) + (labels.defined() ? " " + std::string(labels.dtype().name()) : std::string()));
  }
  const at::Tensor l = labels.dim() == 3 ? labels.unsqueeze(1) : labels;
  const at::Tensor idx = l.to(at::kLong);
  if (idx.numel() > 0) {
    const int64_t lo = idx.min().item<int64_t>(), hi = idx.max().item<int64_t>();
    if (lo < 0 || hi >= kNumLabels) {
      throw Error("face_mask_from_labels: labels must be CelebAMask-HQ ids 0.." + std::to_string(kNumLabels - 1) +
                  ", found values in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
    }
  }
  at::Tensor table = at::zeros({kNumLabels}, at::kFloat);
  auto t = table.accessor<float, 1>();
  for (int i = 0; i < kNumLabels; ++i) t[i] = is_face_label(i) ? 1.0f : 0.0f;
  return table.to(l.device()).index_select(0, idx.flatten()).view(idx.sizes());
}

}  // namespace rafare::models

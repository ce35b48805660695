#include "rafare/nn/bicubic_upsample.h"

#include <ATen/Parallel.h>
#include <ATen/ops/upsample_bicubic2d.h>
#include <ATen/ops/upsample_bicubic2d_backward.h>
#include <ATen/ops/zeros.h>
#include <torch/csrc/autograd/custom_function.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#include "rafare/core/error.h"
#include "rafare/nn/mixed_precision.h"

namespace rafare::nn {

namespace {

// ATen's cubic convolution weights (A = -0.75), in the same float arithmetic.
inline float cubic1(float x, float A) { return ((A + 2) * x - (A + 3)) * x * x + 1; }
inline float cubic2(float x, float A) { return ((A * x - 5 * A) * x + 8 * A) * x - 4 * A; }
inline void cubic_coefficients(float coeffs[4], float t) {
  const float A = -0.75f;
  const float x1 = t;
  coeffs[0] = cubic2(x1 + 1.0f, A);
  coeffs[1] = cubic1(x1, A);
  const float x2 = 1.0f - t;
  coeffs[2] = cubic1(x2, A);
  coeffs[3] = cubic2(x2 + 1.0f, A);
}

// One plane, in ATen's loop order: output rows, output columns, then the
// 4 x 4 taps, border taps clamped. Every tap of one output pixel lands on a
// different input pixel, so the taps' order within a pixel does not change
// any sum: away from the border they are added a row of 4 at a time (what
// ATen does, in the same float operations, so the result is bit-identical).
void backward_plane(const float* go, float* gi, int64_t ih, int64_t iw, int64_t oh, int64_t ow) {
  const float hs = oh > 1 ? static_cast<float>(ih - 1) / static_cast<float>(oh - 1) : 0.f;
  const float ws = ow > 1 ? static_cast<float>(iw - 1) / static_cast<float>(ow - 1) : 0.f;
  // The columns' taps, the same for every row.
  std::vector<int64_t> col_x(ow);
  std::vector<std::array<float, 4>> col_c(ow);
  for (int64_t ox = 0; ox < ow; ++ox) {
    const float real_x = ws * static_cast<float>(ox);
    col_x[ox] = static_cast<int64_t>(std::floor(real_x));
    cubic_coefficients(col_c[ox].data(), real_x - static_cast<float>(col_x[ox]));
  }
  for (int64_t oy = 0; oy < oh; ++oy) {
    const float real_y = hs * static_cast<float>(oy);
    const int64_t in_y = static_cast<int64_t>(std::floor(real_y));
    float yc[4];
    cubic_coefficients(yc, real_y - static_cast<float>(in_y));
    const bool rows_inside = in_y >= 1 && in_y + 2 <= ih - 1;
    for (int64_t ox = 0; ox < ow; ++ox) {
      const int64_t in_x = col_x[ox];
      const float* xc = col_c[ox].data();
      const float v = go[oy * ow + ox];
      if (rows_inside && in_x >= 1 && in_x + 2 <= iw - 1) {
        float* g = gi + (in_y - 1) * iw + (in_x - 1);
        for (int j = 0; j < 4; ++j, g += iw) {
          const float vy = v * yc[j];
          for (int i = 0; i < 4; ++i) g[i] += vy * xc[i];
        }
        continue;
      }
      for (int i = 0; i < 4; ++i) {
        const int64_t x = std::max<int64_t>(std::min<int64_t>(in_x - 1 + i, iw - 1), 0);
        for (int j = 0; j < 4; ++j) {
          const int64_t y = std::max<int64_t>(std::min<int64_t>(in_y - 1 + j, ih - 1), 0);
          gi[y * iw + x] += v * yc[j] * xc[i];
        }
      }
    }
  }
}

struct BicubicUp2 : public torch::autograd::Function<BicubicUp2> {
  static at::Tensor forward(torch::autograd::AutogradContext* ctx, const at::Tensor& x) {
    ctx->saved_data["h"] = x.size(2);
    ctx->saved_data["w"] = x.size(3);
    return at::upsample_bicubic2d(x, {x.size(2) * 2, x.size(3) * 2}, true);
  }
  static torch::autograd::variable_list backward(torch::autograd::AutogradContext* ctx,
                                                 torch::autograd::variable_list grads) {
    const int64_t h = ctx->saved_data["h"].toInt(), w = ctx->saved_data["w"].toInt();
    return {bicubic_upsample2x_backward(grads[0], h, w)};
  }
};

}  // namespace

at::Tensor bicubic_upsample2x_backward(const at::Tensor& grad_output, int64_t ih, int64_t iw) {
  if (grad_output.dim() != 4) throw Error("bicubic_upsample2x_backward: expected a 4-d gradient");
  const int64_t n = grad_output.size(0), c = grad_output.size(1), oh = grad_output.size(2), ow = grad_output.size(3);
  if (grad_output.scalar_type() != at::kFloat || !grad_output.device().is_cpu())
    return at::upsample_bicubic2d_backward(grad_output, {oh, ow}, {n, c, ih, iw}, true);
  const at::Tensor go = grad_output.contiguous();
  at::Tensor gi = at::zeros({n, c, ih, iw}, go.options());
  const float* src = go.data_ptr<float>();
  float* dst = gi.data_ptr<float>();
  at::parallel_for(0, n * c, 1, [&](int64_t begin, int64_t end) {
    for (int64_t p = begin; p < end; ++p) backward_plane(src + p * oh * ow, dst + p * ih * iw, ih, iw, oh, ow);
  });
  return gi;
}

at::Tensor bicubic_upsample2x(const at::Tensor& input) {
  if (input.dim() != 4) throw Error("bicubic_upsample2x: expected [N, C, H, W]");
  // A bfloat16 map (autocast) is upsampled in float32, on the parallel path.
  const at::Tensor x = to_full_precision(input);
  if (!x.requires_grad() || x.scalar_type() != at::kFloat || !x.device().is_cpu())
    return at::upsample_bicubic2d(x, {x.size(2) * 2, x.size(3) * 2}, true);
  return BicubicUp2::apply(x);
}

}  // namespace rafare::nn

#pragma once
// A fixed low-pass of feature maps before they are read: `passes` times the
// 3x3 binomial kernel [1, 2, 1]^T [1, 2, 1] / 16 per channel, the border
// replicated (a constant map stays constant). One pass removes the map's
// Nyquist component (a pattern alternating from cell to cell) entirely,
// which bilinear reading would otherwise turn into a ridge per feature cell
// (experiments/ablation/diagnostics.md).
#include <cstdint>

#include <ATen/core/Tensor.h>

namespace rafare::nn {

// maps [B, C, H, W] (any float dtype, any device) -> the same shape; passes
// >= 0 (0 returns maps itself). Differentiable. Throws rafare::Error on
// another shape or a negative passes.
at::Tensor binomial_blur(const at::Tensor& maps, int64_t passes);

}  // namespace rafare::nn

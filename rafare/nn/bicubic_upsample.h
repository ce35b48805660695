#pragma once
// The hourglass's x2 bicubic upsampling (F.interpolate(scale_factor=2,
// mode="bicubic", align_corners=True)) with a parallel backward.
//
// The forward is ATen's upsample_bicubic2d. LibTorch's CPU backward of it
// walks every (N, C) plane on one thread (17% of an f_base training step on 2
// cores); this backward splits the planes across threads and, within a
// plane, accumulates in ATen's order with ATen's arithmetic, so the gradient
// is the same to the last bit (tested against at::upsample_bicubic2d_backward).
// Float CPU tensors take this path (a bfloat16 map, from autocast, is widened
// to float first); any other dtype or device uses ATen's own backward.
#include <ATen/core/Tensor.h>

namespace rafare::nn {

// x: [N, C, H, W] -> [N, C, 2H, 2W].
at::Tensor bicubic_upsample2x(const at::Tensor& x);

// The backward alone: grad_output [N, C, 2H, 2W] float CPU -> grad_input [N, C, H, W].
at::Tensor bicubic_upsample2x_backward(const at::Tensor& grad_output, int64_t input_height, int64_t input_width);

}  // namespace rafare::nn

#pragma once
// Mixed-precision compute (PyTorch's automatic mixed precision, bfloat16):
// inside an AutocastScope, LibTorch's autocast runs the convolutions and
// matrix products of the forward pass (and so their backward) in bfloat16 on
// the scope's device type, while parameters, optimizer state, norms, feature
// sampling and the loss stay float32. bfloat16 keeps float32's exponent, so no
// loss scaling is needed. On CPUs with AVX512-BF16 (AMD Zen 4, Intel Cooper
// Lake / Sapphire Rapids) oneDNN's bfloat16 convolutions run 2-3x faster than
// float32 (docs/benchmarks.md); elsewhere they are emulated and slower, which
// is why `auto` asks the CPU first.
#include <string>

#include <ATen/core/Tensor.h>
#include <c10/core/DeviceType.h>
#include <c10/core/ScalarType.h>

namespace rafare::nn {

enum class Precision { kFloat32, kBFloat16 };

// "fp32" / "bf16".
std::string to_string(Precision precision);

// True when this CPU has AVX512-BF16 instructions (bfloat16 dot products in
// hardware), read from cpuid.
bool cpu_has_bf16();

// x as float32 when it is a reduced-precision float (bfloat16 or half), else
// x itself (float32, float64, integers, undefined). Norms and the parallel
// bicubic backward call it: under autocast a convolution's output is
// bfloat16, and GroupNorm in LibTorch 1.13 refuses a bfloat16 input with
// float32 parameters; a float64 run stays float64.
at::Tensor to_full_precision(const at::Tensor& x);

// RAII: autocast to `precision` on `device` (CPU or CUDA) for the scope's
// lifetime, the previous state restored on exit (scopes nest). kFloat32 leaves
// autocast as it was. On the outermost exit the autocast weight cache is
// cleared, so that a step after an optimizer update casts the new weights.
// Throws rafare::Error for another device type.
class AutocastScope {
 public:
  AutocastScope(Precision precision, c10::DeviceType device);
  ~AutocastScope();
  AutocastScope(const AutocastScope&) = delete;
  AutocastScope& operator=(const AutocastScope&) = delete;

 private:
  bool active_ = false;
  c10::DeviceType device_ = c10::DeviceType::CPU;
  bool was_enabled_ = false;
  c10::ScalarType was_dtype_ = c10::ScalarType::BFloat16;
};

}  // namespace rafare::nn

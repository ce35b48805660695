#include "rafare/engine/memory_estimate.h"

#include <algorithm>

#include "rafare/core/error.h"
#include "rafare/core/process_memory.h"

namespace rafare {
namespace {

std::string bytes(int64_t n) {
  char buf[32];
  return format_bytes(n, buf);
}

// "batches 20 MiB + the larger of the backward pass (4 image(s) x 23 MiB +
// 12 MiB) and the optimizer step (40 MiB)".
std::string parts(const StageMemoryEstimate& e, int64_t k) {
  const int64_t micro = e.rank_batch / k;
  return "batches " + bytes(e.loader_batches * e.rank_batch * e.loader_bytes_per_image) +
         " + the larger of the backward pass (" + std::to_string(micro) + " image(s) x " + bytes(e.per_image_bytes) +
         " + " + bytes(e.fixed_bytes) + ") and the optimizer step (" +
         bytes(e.gradient_bytes + e.optimizer_bytes + e.step_temporary_bytes) + ")";
}

}  // namespace

int64_t StageMemoryEstimate::extra_bytes(int64_t k) const {
  return static_cast<int64_t>(kResidentPerTensorByte * static_cast<double>(tensor_bytes(k))) + kResidentOverheadBytes;
}

int64_t StageMemoryEstimate::tensor_bytes(int64_t k) const {
  const int64_t micro = rank_batch / std::max<int64_t>(1, k);
  return loader_batches * rank_batch * loader_bytes_per_image +
         std::max(fixed_bytes + micro * per_image_bytes, gradient_bytes + optimizer_bytes + step_temporary_bytes);
}

std::string describe(const StageMemoryEstimate& e) {
  return e.stage + ": about " + bytes(e.extra_bytes()) + " more resident at its peak, for " + bytes(e.tensor_bytes()) +
         " of tensors (" + parts(e, e.accumulate) + ")";
}

void check_memory_fits(const std::vector<StageMemoryEstimate>& estimates, int64_t available,
                       const std::string& available_what) {
  if (available < 0) return;  // unknown: nothing to compare with
  for (const StageMemoryEstimate& e : estimates) {
    if (e.extra_bytes() <= available) continue;
    const std::string p = "train." + e.stage + ".";
    std::string advice;
    for (int64_t k = e.accumulate + 1; k <= e.rank_batch; ++k) {
      if (e.rank_batch % k != 0 || e.extra_bytes(k) > available) continue;
      advice = "set " + p + "accumulate: " + std::to_string(k) + " (" + std::to_string(e.rank_batch / k) +
               " image(s) per micro-batch, about " + bytes(e.extra_bytes(k)) + "; the same update), or ";
      break;
    }
    if (advice.empty() && e.accumulate < e.rank_batch)
      advice = "even " + p + "accumulate: " + std::to_string(e.rank_batch) + " (one image per micro-batch) needs " +
               bytes(e.extra_bytes(e.rank_batch)) + "; ";
    std::string keys = p + "batch_size";
    if (e.has_points) keys += ", " + p + "points";
    keys += " or " + e.resolution_key;
    throw Error("stage '" + e.stage + "' needs about " + bytes(e.extra_bytes()) +
                " more memory at its peak than this process holds now (for " + bytes(e.tensor_bytes()) + " of tensors: " +
                parts(e, e.accumulate) + "), but " +
                bytes(available) + " is available (" + available_what + "): " + advice + "lower " + keys +
                " (train.memory_check: false skips this check)");
  }
}

}  // namespace rafare

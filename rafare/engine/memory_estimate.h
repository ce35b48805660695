#pragma once
// A training stage's memory, estimated before its first step, and the check
// that refuses a run which cannot fit (train.memory_check). The trainer
// measures (RafareTrainer::estimate_memory: a forward and backward pass of one
// and of two images, counted by TensorMemoryMeter); this file turns the
// measurement into the stage's peak and the refusal into keys to change.
#include <cstdint>
#include <string>
#include <vector>

namespace rafare {

// Resident memory per tensor byte, and on top of it, measured on
// configs/base.yaml's stage base (512 px, jemalloc; docs/reliability.md):
// the allocator rounds large blocks up to its size classes and keeps freed
// pages, oneDNN and OpenCV have memory of their own.
constexpr double kResidentPerTensorByte = 1.15;
constexpr int64_t kResidentOverheadBytes = int64_t{1} << 30;

struct StageMemoryEstimate {
  std::string stage;                // base | fine | normals
  int64_t rank_batch = 1;           // images per step on this rank (train.<stage>.batch_size / world)
  int64_t accumulate = 1;           // train.<stage>.accumulate: micro-batches per step
  int64_t per_image_bytes = 0;      // activation memory of one more image in a micro-batch
  int64_t fixed_bytes = 0;          // of a forward/backward whatever its size (gradients of the weights, ...)
  int64_t optimizer_bytes = 0;      // optimizer state the first step will allocate
  int64_t gradient_bytes = 0;       // the trained weights' gradients (held during the optimizer step)
  int64_t step_temporary_bytes = 0; // the optimizer step's temporaries (2x the largest weight)
  int64_t loader_bytes_per_image = 0;  // an image's tensors (input, normals, points, SDF) in a batch
  int64_t loader_batches = 1;       // batches alive at once: the step's and the loader's in flight
  std::string resolution_key;       // the key that sets the stage's image size
  bool has_points = true;           // train.<stage>.points matters (base, fine)

  int64_t micro_batch() const { return rank_batch / accumulate; }
  // Tensor bytes beyond what the process holds now, at the stage's peak, when
  // each step runs in `accumulate` micro-batches (a divisor of rank_batch):
  // the batches, plus the larger of the backward pass (fixed + micro-batch x
  // per image; its activations are freed before the optimizer step) and the
  // optimizer step (gradients, state, temporaries).
  int64_t tensor_bytes(int64_t accumulate) const;
  int64_t tensor_bytes() const { return tensor_bytes(accumulate); }
  // The resident memory those tensors cost: kResidentPerTensorByte x
  // tensor_bytes + kResidentOverheadBytes.
  int64_t extra_bytes(int64_t accumulate) const;
  int64_t extra_bytes() const { return extra_bytes(accumulate); }
};

// One line per stage: "base: about 3.2 GiB more at its peak (12 images per
// micro-batch x 190 MiB, + 1.1 GiB of gradients, optimizer state and batches)".
std::string describe(const StageMemoryEstimate& e);

// Throws rafare::Error when a stage's extra_bytes() is more than `available`
// bytes (`available_what` says where that figure came from). The message names
// the stage, both figures, the smallest train.<stage>.accumulate that fits (a
// divisor of the rank's batch) when one does, and the other keys that lower
// the peak: train.<stage>.batch_size, train.<stage>.points, the resolution
// key; and train.memory_check: false to skip the check.
void check_memory_fits(const std::vector<StageMemoryEstimate>& estimates, int64_t available,
                       const std::string& available_what);

}  // namespace rafare

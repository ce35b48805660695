#pragma once
// Bytes held by CPU tensors, counted by a thin c10 allocator in front of
// LibTorch's default one: exact and the same under any malloc (resident
// memory is neither: jemalloc keeps freed pages). The trainer's memory
// estimate measures its probes with it.
//
//   TensorMemoryMeter::install();              // once; later tensors count
//   const int64_t before = TensorMemoryMeter::current_bytes();
//   TensorMemoryMeter::reset_peak();
//   ... forward, backward ...
//   const int64_t used = TensorMemoryMeter::peak_bytes() - before;
#include <cstdint>

namespace rafare {

class TensorMemoryMeter {
 public:
  // Puts the counting allocator in front of c10's CPU allocator (idempotent,
  // thread-safe). Tensors allocated before are never counted, their frees
  // neither.
  static void install();
  static bool installed();
  // Bytes of the CPU tensor storage allocated since install() and still alive.
  static int64_t current_bytes();
  // The most current_bytes() reached since the last reset_peak() (or install).
  static int64_t peak_bytes();
  // Sets the peak to current_bytes().
  static void reset_peak();
};

}  // namespace rafare

// The memory check's arithmetic and its refusal: the peak is the batches plus
// the larger of the backward pass and the optimizer step; a stage that cannot
// fit names the smallest train.<stage>.accumulate that does and the keys that
// lower the peak.
#include "rafare/engine/memory_estimate.h"

#include <gtest/gtest.h>

#include "rafare/core/error.h"

using namespace rafare;

namespace {

constexpr int64_t kMiB = 1 << 20;

StageMemoryEstimate base_stage() {
  StageMemoryEstimate e;
  e.stage = "base";
  e.rank_batch = 12;
  e.accumulate = 1;
  e.per_image_bytes = 100 * kMiB;
  e.fixed_bytes = 20 * kMiB;
  e.gradient_bytes = 10 * kMiB;
  e.optimizer_bytes = 10 * kMiB;
  e.step_temporary_bytes = 2 * kMiB;
  e.loader_bytes_per_image = kMiB;
  e.loader_batches = 3;
  e.resolution_key = "data.resolution";
  return e;
}

std::string refusal(const std::vector<StageMemoryEstimate>& e, int64_t available) {
  try {
    check_memory_fits(e, available, "a test budget");
  } catch (const Error& err) {
    return err.what();
  }
  return "";
}

}  // namespace

TEST(MemoryEstimate, ThePeakIsTheBatchesPlusTheLargerOfBackwardAndOptimizerStep) {
  StageMemoryEstimate e = base_stage();
  EXPECT_EQ(e.micro_batch(), 12);
  EXPECT_EQ(e.tensor_bytes(), 3 * 12 * kMiB + 20 * kMiB + 12 * 100 * kMiB);
  EXPECT_EQ(e.tensor_bytes(4), 3 * 12 * kMiB + 20 * kMiB + 3 * 100 * kMiB);
  // Resident memory: the allocator's rounding and kept pages on top.
  EXPECT_EQ(e.extra_bytes(4),
            static_cast<int64_t>(kResidentPerTensorByte * static_cast<double>(e.tensor_bytes(4))) +
                kResidentOverheadBytes);
  // A small net with a large optimizer state peaks in the step.
  e.per_image_bytes = kMiB;
  e.optimizer_bytes = 500 * kMiB;
  EXPECT_EQ(e.tensor_bytes(), 3 * 12 * kMiB + 10 * kMiB + 500 * kMiB + 2 * kMiB);
}

TEST(MemoryEstimate, AStageThatFitsIsAccepted) {
  const StageMemoryEstimate e = base_stage();
  EXPECT_EQ(refusal({e}, e.extra_bytes()), "");
  EXPECT_EQ(refusal({e}, -1), "");  // an unknown budget is not a reason to refuse
}

TEST(MemoryEstimate, ARefusalNamesTheSmallestAccumulationThatFitsAndTheKeys) {
  StageMemoryEstimate fine = base_stage();
  fine.stage = "fine";
  const StageMemoryEstimate base = base_stage();
  // 1500 MiB: 4 micro-batches of 3 images (356 MiB of tensors, x 1.15 + 1 GiB
  // = 1433 MiB) fit, 3 of 4 (1548 MiB) do not.
  const std::string m = refusal({base, fine}, 1500 * kMiB);
  EXPECT_NE(m.find("stage 'base' needs about 2.41 GiB more memory at its peak"), std::string::npos) << m;
  EXPECT_NE(m.find("but 1.46 GiB is available (a test budget)"), std::string::npos) << m;
  EXPECT_NE(m.find("set train.base.accumulate: 4 (3 image(s) per micro-batch, about 1.4 GiB; the same update)"),
            std::string::npos)
      << m;
  EXPECT_NE(m.find("lower train.base.batch_size, train.base.points or data.resolution"), std::string::npos) << m;
  EXPECT_NE(m.find("train.memory_check: false"), std::string::npos) << m;
}

TEST(MemoryEstimate, WhenNoAccumulationFitsItSaysWhatOneImageNeeds) {
  StageMemoryEstimate e = base_stage();
  e.stage = "normals";
  e.has_points = false;
  e.resolution_key = "model.normals.resolution";
  const std::string m = refusal({e}, 1100 * kMiB);
  EXPECT_NE(m.find("even train.normals.accumulate: 12 (one image per micro-batch) needs 1.18 GiB"), std::string::npos)
      << m;
  EXPECT_NE(m.find("lower train.normals.batch_size or model.normals.resolution"), std::string::npos) << m;
  EXPECT_EQ(m.find("points"), std::string::npos) << m;
}

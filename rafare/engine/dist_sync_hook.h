#pragma once
// Keeps the ranks of a distributed run together where rank 0 alone works:
// after a step at which rank 0 checkpoints or validates (the same periods as
// CheckpointHook and ValidationHook) and at every stage end, the other ranks
// wait until rank 0 is done, however long that takes, instead of timing out in
// the next step's gradient allreduce. Runs after validation by priority.
#include <cstdint>
#include <memory>

#include "rafare/engine/train_loop.h"

namespace rafare {

namespace dist {
class DistGroup;
}

class DistSyncHook : public Hook {
 public:
  DistSyncHook(std::shared_ptr<dist::DistGroup> group, int64_t checkpoint_period, int64_t val_period);
  int priority() const override { return hook_priority::kValidation + 5; }
  void after_step(TrainerBase& t) override;
  void after_stage(TrainerBase& t) override;

 private:
  std::shared_ptr<dist::DistGroup> group_;
  int64_t checkpoint_period_, val_period_;
};

}  // namespace rafare

#include "rafare/engine/dist_sync_hook.h"

#include <string>

#include "rafare/dist/dist_group.h"

namespace rafare {

DistSyncHook::DistSyncHook(std::shared_ptr<dist::DistGroup> group, int64_t checkpoint_period, int64_t val_period)
    : group_(std::move(group)), checkpoint_period_(checkpoint_period), val_period_(val_period) {}

void DistSyncHook::after_step(TrainerBase& t) {
  const int64_t done = t.completed_iters();
  const bool due = (checkpoint_period_ > 0 && done % checkpoint_period_ == 0) ||
                   (val_period_ > 0 && done % val_period_ == 0);
  // The stage's last step is covered by after_stage.
  if (!due || t.completed_stage_iters() == t.stage().max_iters) return;
  group_->wait_for_rank0("iter" + std::to_string(done),
                         "rank 0's checkpoint and validation after iteration " + std::to_string(done));
}

void DistSyncHook::after_stage(TrainerBase& t) {
  group_->wait_for_rank0("stage_" + t.stage().name,
                         "rank 0's checkpoint and validation at the end of stage '" + t.stage().name + "'");
}

}  // namespace rafare

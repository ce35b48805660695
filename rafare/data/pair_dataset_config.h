#pragma once
// The one place where configuration keys become PairDatasetOptions, so the
// trainer, evaluator and tools agree on what data.* means.
#include <string>

#include "rafare/core/config.h"
#include "rafare/data/pair_dataset.h"

namespace rafare {

// Options for `split` (a split name under data.root, usually data.train_split or
// data.val_split) from data.root, data.resolution, data.points_per_item,
// data.skip_bad_samples, data.augment.* and runtime.seed. Augmentation is
// enabled only when data.augment.enabled is true and split == data.train_split:
// validation and test items are never augmented.
PairDatasetOptions pair_dataset_options_from_config(const Config& config, const std::string& split);

}  // namespace rafare

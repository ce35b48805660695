#pragma once
// The schema of every rafare program: each component declares its keys in a
// declare_*_keys function and rafare_schema() composes them, so a config file
// is checked against all of them at once.
#include "rafare/core/config_schema.h"

namespace rafare {

// runtime.*: threads, seed, device ("cpu", "cuda", "cuda:N"), determinism.
void declare_runtime_keys(Schema& schema);

// data.*: dataset root, splits, image resolution, points per item, loader
// workers, bad-sample policy and augmentation (data.augment.*).
void declare_data_keys(Schema& schema);

// train.*: work dir, checkpoint/log/validation periods, checkpoints kept, and
// per stage (train.base.*, train.fine.*, train.normals.*): enabled, epochs or
// max_iters, batch size, points, optimizer, LR and its schedule (paper
// defaults: FACTS.md).
void declare_train_keys(Schema& schema);

// model.*: the networks' sizes and the method's variants.
void declare_model_keys(Schema& schema);

// The composed project schema (built once, thread-safe).
const Schema& rafare_schema();

}  // namespace rafare

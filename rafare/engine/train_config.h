#pragma once
// The seam between the config (train.*, runtime.*) and the engine: options
// structs built from a resolved Config, so the engine never reads YAML.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <ATen/core/Tensor.h>

#include "rafare/engine/lr_schedule.h"
#include "rafare/nn/mixed_precision.h"

namespace torch::optim {
class Optimizer;
}

namespace rafare {

class Config;
struct PairDatasetOptions;

// train.<name>.* of one stage.
struct StageConfig {
  std::string name;  // "base", "fine", "normals"
  bool enabled = true;
  int64_t epochs = 1, max_iters = 0, batch_size = 1, points = 0;
  int64_t accumulate = 1;       // micro-batches per optimizer step
  double uniform_fraction = 0;  // of the points: uniform in the cube, SDF from mesh.obj
  double uniform_clamp = 0;     // > 0: their SDF clamped to +-this
  double surface_fraction = 0;  // of the points: on mesh.obj's surface + N(0, surface_sigma) (PIFu)
  double surface_sigma = 0.04;
  double truncation = 0;        // > 0: the SDF loss truncated at +-this (models::sdf_point_loss)
  std::string loss = "mse";     // the SDF loss: mse (released) | l1
  bool face_columns = false;    // points only in the columns the reconstruction keeps
  std::string optimizer = "rmsprop";  // "rmsprop" | "adam" | "adamw"
  std::vector<double> betas{0.9, 0.999};
  // rmsprop, adam: L2 added to the gradient; adamw: decoupled (w -= lr * wd * w)
  double weight_decay = 0.0;
  std::string precision = "fp32";  // "fp32" | "bf16" | "auto" (base and fine; resolve_precision)
  LrScheduleOptions schedule;

  // max_iters if set, else epochs * iters_per_epoch.
  int64_t iterations(int64_t iters_per_epoch) const {
    return max_iters > 0 ? max_iters : epochs * iters_per_epoch;
  }
};

struct TrainConfig {
  std::string work_dir;  // resolved: train.work_dir or experiments/<config name>
  int64_t checkpoint_period = 1000, keep_checkpoints = 3, log_period = 20, val_period = 1000;
  int64_t dist_timeout = 60;          // seconds (distributed runs)
  std::string dist_backend = "auto";  // auto | gloo | nccl
  std::vector<StageConfig> stages;  // base, fine, normals, enabled ones only, in that order
  // runtime.*
  uint64_t seed = 0;
  std::string device = "cpu";
  bool deterministic = false;
  int64_t threads = 0;
};

// The stage names train.* declares, in training order.
const std::vector<std::string>& stage_names();
StageConfig stage_config_from(const Config& config, const std::string& stage);
// Throws rafare::Error if no stage is enabled.
TrainConfig train_config_from(const Config& config);
// train.work_dir, or, when it is "", experiments/<the config's path below a
// configs/ folder, without .yaml> (configs/ablations/base.yaml ->
// experiments/ablations/base), else experiments/<config.name()>.
std::string resolve_work_dir(const Config& config);

// The compute precision a stage trains in on `device` ("cpu", "cuda",
// "cuda:N"): fp32 -> kFloat32; bf16 -> kBFloat16, refused (rafare::Error naming
// the key) on a CPU without AVX512-BF16, where oneDNN emulates bfloat16 slower
// than float32; auto -> kBFloat16 on a CPU with AVX512-BF16, else kFloat32.
// `cpu_has_bf16` is the CPU's answer (nn::cpu_has_bf16(), a parameter so that
// tests can ask for either).
nn::Precision resolve_precision(const StageConfig& stage, const std::string& device, bool cpu_has_bf16);

// A stage's training data: data.* for data.train_split
// (pair_dataset_options_from_config) with the stage's points per item, point
// sources (uniform and surface fractions, clamp, sigma) and face columns, and
// only the fields its step reads: kPairInput | kPairPoints for base and fine
// (the image, parsing and normal maps never reach f_base or f_fine),
// kPairImage | kPairMask | kPairNormals for normals.
PairDatasetOptions stage_dataset_options(const Config& config, const StageConfig& stage);

// An RMSprop (alpha 0.99, eps 1e-8, no momentum or weight decay, PyTorch's
// defaults as the released code uses) or Adam (betas from the config) over
// `params` with the stage's base LR.
std::unique_ptr<torch::optim::Optimizer> make_optimizer(const StageConfig& stage, std::vector<at::Tensor> params);

}  // namespace rafare

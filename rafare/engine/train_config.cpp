#include "rafare/engine/train_config.h"

#include <torch/optim/adam.h>
#include <torch/optim/adamw.h>
#include <torch/optim/rmsprop.h>

#include <filesystem>

#include "rafare/core/config.h"
#include "rafare/core/error.h"
#include "rafare/data/pair_dataset.h"
#include "rafare/data/pair_dataset_config.h"

namespace rafare {

const std::vector<std::string>& stage_names() {
  static const std::vector<std::string> names{"base", "fine", "normals"};
  return names;
}

StageConfig stage_config_from(const Config& c, const std::string& stage) {
  const std::string p = "train." + stage + ".";
  StageConfig s;
  s.name = stage;
  s.enabled = c.get_bool(p + "enabled");
  s.epochs = c.get_int(p + "epochs");
  s.max_iters = c.get_int(p + "max_iters");
  s.batch_size = c.get_int(p + "batch_size");
  s.accumulate = c.get_int(p + "accumulate");
  s.points = c.get_int(p + "points");
  if (s.points == 0 && c.has("data.points_per_item")) s.points = c.get_int("data.points_per_item");
  s.uniform_fraction = c.get_float(p + "uniform_fraction");
  s.uniform_clamp = c.get_float(p + "uniform_clamp");
  s.truncation = c.get_float(p + "truncation");
  s.surface_fraction = c.get_float(p + "surface_fraction");
  s.surface_sigma = c.get_float(p + "surface_sigma");
  s.face_columns = c.get_bool(p + "face_columns");
  s.loss = c.get_string(p + "loss");
  s.optimizer = c.get_string(p + "optimizer");
  s.betas = c.get_float_list(p + "betas");
  s.weight_decay = c.get_float(p + "weight_decay");
  if (c.has(p + "precision")) s.precision = c.get_string(p + "precision");
  LrScheduleOptions& o = s.schedule;
  o.kind = parse_lr_schedule_kind(c.get_string(p + "schedule"));
  o.lr = c.get_float(p + "lr");
  o.warmup_lr = c.get_float(p + "warmup_lr");
  o.warmup_epochs = c.get_float(p + "warmup_epochs");
  o.lr_steps = c.get_int_list(p + "lr_steps");
  o.gamma = c.get_float(p + "gamma");
  o.niter = c.get_int(p + "niter");
  o.niter_decay = c.get_int(p + "niter_decay");
  LrSchedule check(o);  // validates the combination
  return s;
}

std::string resolve_work_dir(const Config& c) {
  const std::string& dir = c.get_string("train.work_dir");
  if (!dir.empty()) return dir;
  // configs/ablations/base.yaml -> experiments/ablations/base, so configs of the
  // same name in different folders never share a run folder.
  const std::string src = std::filesystem::path(c.source_path()).lexically_normal().generic_string();
  const auto at = src.rfind("configs/");
  if (at != std::string::npos && (at == 0 || src[at - 1] == '/')) {
    std::filesystem::path rel = src.substr(at + 8);
    return (std::filesystem::path("experiments") / rel.replace_extension()).string();
  }
  return (std::filesystem::path("experiments") / c.name()).string();
}

TrainConfig train_config_from(const Config& c) {
  TrainConfig t;
  t.work_dir = resolve_work_dir(c);
  t.checkpoint_period = c.get_int("train.checkpoint_period");
  t.keep_checkpoints = c.get_int("train.keep_checkpoints");
  t.log_period = c.get_int("train.log_period");
  t.val_period = c.get_int("train.val_period");
  t.dist_timeout = c.get_int("train.dist_timeout");
  t.dist_backend = c.get_string("train.dist_backend");
  for (const auto& name : stage_names()) {
    StageConfig s = stage_config_from(c, name);
    if (s.enabled) t.stages.push_back(std::move(s));
  }
  if (t.stages.empty())
    throw Error("no stage to train: train.base.enabled, train.fine.enabled and train.normals.enabled are all false");
  t.seed = static_cast<uint64_t>(c.get_int("runtime.seed"));
  t.device = c.get_string("runtime.device");
  t.deterministic = c.get_bool("runtime.deterministic");
  t.threads = c.get_int("runtime.threads");
  return t;
}

PairDatasetOptions stage_dataset_options(const Config& config, const StageConfig& sc) {
  PairDatasetOptions o = pair_dataset_options_from_config(config, config.get_string("data.train_split"));
  if (sc.points > 0) o.points_per_item(sc.points);
  return o.uniform_fraction(sc.uniform_fraction)
      .uniform_clamp(sc.uniform_clamp)
      .surface_fraction(sc.surface_fraction)
      .surface_sigma(sc.surface_sigma)
      .face_columns(sc.face_columns)
      .fields(sc.name == "normals" ? kPairImage | kPairMask | kPairNormals : kPairInput | kPairPoints);
}

nn::Precision resolve_precision(const StageConfig& s, const std::string& device, bool cpu_has_bf16) {
  const bool cpu = device == "cpu";
  if (s.precision == "fp32") return nn::Precision::kFloat32;
  if (s.precision == "auto") return cpu && cpu_has_bf16 ? nn::Precision::kBFloat16 : nn::Precision::kFloat32;
  if (s.precision == "bf16") {
    if (cpu && !cpu_has_bf16)
      throw Error("train." + s.name +
                  ".precision = 'bf16' needs a CPU with AVX512-BF16 (bfloat16 in hardware); this CPU has none, so "
                  "oneDNN would emulate it, slower than float32: use fp32, or auto (bf16 where the CPU has it)");
    return nn::Precision::kBFloat16;
  }
  throw Error("train." + s.name + ".precision = '" + s.precision + "'; expected one of: fp32, bf16, auto");
}

std::unique_ptr<torch::optim::Optimizer> make_optimizer(const StageConfig& s, std::vector<at::Tensor> params) {
  if (!(s.weight_decay >= 0))
    throw Error("train." + s.name + ".weight_decay = " + std::to_string(s.weight_decay) + "; expected >= 0");
  if (s.optimizer == "rmsprop")
    return std::make_unique<torch::optim::RMSprop>(
        std::move(params), torch::optim::RMSpropOptions(s.schedule.lr).weight_decay(s.weight_decay));
  if (s.optimizer == "adam" || s.optimizer == "adamw") {
    if (s.betas.size() != 2) throw Error("train." + s.name + ".betas: expected 2 values");
    if (s.optimizer == "adam")
      return std::make_unique<torch::optim::Adam>(
          std::move(params),
          torch::optim::AdamOptions(s.schedule.lr).betas({s.betas[0], s.betas[1]}).weight_decay(s.weight_decay));
    // LibTorch's AdamW defaults to 0.01; the config's value is always set.
    return std::make_unique<torch::optim::AdamW>(
        std::move(params),
        torch::optim::AdamWOptions(s.schedule.lr).betas({s.betas[0], s.betas[1]}).weight_decay(s.weight_decay));
  }
  throw Error("train." + s.name + ".optimizer = '" + s.optimizer + "'; expected one of: rmsprop, adam, adamw");
}

}  // namespace rafare

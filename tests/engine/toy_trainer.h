#pragma once
// A toy model and trainer for the engine tests: an MLP regressing
// y = sin(x) + noise on batches drawn from torch's default generator (x) and
// a trainer-owned std::mt19937_64 (noise), in two stages with different
// optimizers and schedules, so that checkpoints must carry both RNGs, both
// optimizer kinds and the stage position.
#include <torch/nn/module.h>
#include <torch/nn/modules/linear.h>
#include <torch/optim/adam.h>
#include <torch/optim/rmsprop.h>

#include <cmath>
#include <limits>
#include <map>
#include <memory>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "rafare/core/random.h"
#include "rafare/engine/hooks.h"
#include "rafare/engine/train_loop.h"

namespace rafare::testing {

struct ToyMlpImpl : torch::nn::Module {
  explicit ToyMlpImpl(int64_t hidden = 16)
      : fc1(register_module("fc1", torch::nn::Linear(1, hidden))),
        fc2(register_module("fc2", torch::nn::Linear(hidden, hidden))),
        out(register_module("out", torch::nn::Linear(hidden, 1))) {}
  torch::Tensor forward(const torch::Tensor& x) { return out(torch::tanh(fc2(torch::tanh(fc1(x))))); }
  torch::nn::Linear fc1, fc2, out;
};
TORCH_MODULE(ToyMlp);

// Batch: x ~ U(-pi, pi) from the torch CPU generator, noise from `rng`.
inline std::pair<torch::Tensor, torch::Tensor> toy_batch(std::mt19937_64& rng, int64_t n = 8) {
  torch::Tensor x = torch::rand({n, 1}) * (2 * M_PI) - M_PI;
  std::vector<float> noise(static_cast<size_t>(n));
  for (auto& v : noise) v = static_cast<float>(0.01 * (uniform01(rng) - 0.5));
  torch::Tensor y = torch::sin(x) + torch::tensor(noise).view({n, 1});
  return {x, y};
}

struct ToyRun {
  std::map<int64_t, std::map<std::string, double>> losses;  // by 1-based global iteration
  std::vector<std::string> events;                          // "checkpoint@N", "validate@N", ...
  DataOrderState restored_data{-1, -1};
};

// Records every step's losses (after the built-in hooks) and optionally
// "kills" the run by throwing once `kill_at` iterations are complete.
class RecordHook : public Hook {
 public:
  RecordHook(ToyRun* run, int64_t kill_at) : run_(run), kill_at_(kill_at) {}
  int priority() const override { return 100; }
  void after_step(TrainerBase& t) override {
    run_->losses[t.completed_iters()] = t.last_losses();
    if (kill_at_ > 0 && t.completed_iters() == kill_at_) throw std::runtime_error("killed");
  }

 private:
  ToyRun* run_;
  int64_t kill_at_;
};

struct ToyOptions {
  std::string work_dir;
  int64_t checkpoint_period = 10;
  int64_t keep = 3;
  int64_t log_period = 1;
  int64_t val_period = 0;
  int64_t kill_at = 0;        // throw after this many iterations (0 = never)
  int64_t nan_at = 0;         // the loss of this 1-based iteration is NaN (0 = never)
  int64_t stage_iters = 15;   // per stage; 5 iterations per epoch
  bool tensorboard = false;
  std::ostream* progress = nullptr;  // a ProgressBarHook writing here (plain lines)
};

class ToyTrainer : public TrainerBase {
 public:
  ToyTrainer(const ToyOptions& o, ToyRun* run)
      : TrainerBase(TrainerOptions{o.work_dir, 7, "toy: {}\n", o.keep, true}), o_(o), run_(run), rng_(make_rng({7})) {
    torch::manual_seed(7);
    model_ = ToyMlp(16);
    Stage warm;
    warm.name = "warm";
    warm.iters_per_epoch = 5;
    warm.max_iters = o.stage_iters;
    LrScheduleOptions ws;
    ws.kind = LrScheduleKind::kWarmupStep;
    ws.lr = 1e-2;
    ws.warmup_lr = 1e-3;
    ws.warmup_epochs = 1;
    ws.lr_steps = {2};
    ws.gamma = 0.5;
    warm.optimizers.push_back(
        {"opt", std::make_unique<torch::optim::RMSprop>(model_->parameters(), torch::optim::RMSpropOptions(1e-2)),
         LrSchedule(ws)});
    add_stage(std::move(warm));
    Stage tune;
    tune.name = "tune";
    tune.iters_per_epoch = 5;
    tune.max_iters = o.stage_iters;
    LrScheduleOptions ts;
    ts.kind = LrScheduleKind::kLinearDecay;
    ts.lr = 5e-3;
    ts.niter = 1;
    ts.niter_decay = 3;
    tune.optimizers.push_back(
        {"opt",
         std::make_unique<torch::optim::Adam>(model_->parameters(), torch::optim::AdamOptions(5e-3).betas({0.5, 0.999})),
         LrSchedule(ts)});
    add_stage(std::move(tune));
    register_hook(std::make_shared<LRHook>());
    register_hook(std::make_shared<LoggingHook>(o.log_period));
    register_hook(std::make_shared<CheckpointHook>(o.checkpoint_period));
    register_hook(std::make_shared<ValidationHook>(o.val_period, o.val_period > 0));
    if (o.tensorboard) register_hook(std::make_shared<TensorBoardHook>(o.log_period));
    if (o.progress) register_hook(std::make_shared<ProgressBarHook>(o.log_period, o.progress, false));
    register_hook(std::make_shared<RecordHook>(run, o.kill_at));
  }

  std::map<std::string, double> run_step() override {
    auto [x, y] = toy_batch(rng_);
    if (o_.nan_at > 0 && iter() + 1 == o_.nan_at) x = x * std::numeric_limits<float>::quiet_NaN();
    torch::optim::Optimizer& opt = *stage().optimizers[0].optimizer;
    opt.zero_grad();
    torch::Tensor pred = model_->forward(x);
    torch::Tensor mse = (pred - y).pow(2).mean();
    mse.backward();
    opt.step();
    return {{"mse", mse.item<double>()}, {"l1", (pred - y).abs().mean().item<double>()}};
  }

  std::map<std::string, double> validate() override {
    // Draws from the torch generator on purpose: ValidationHook must undo it.
    torch::Tensor x = torch::rand({64, 1}) * (2 * M_PI) - M_PI;
    const double l1 = (model_->forward(x) - torch::sin(x)).abs().mean().item<double>();
    auto last = checkpoints().last();
    const bool saved_first = last && read_checkpoint_state(*last).iteration == completed_iters();
    run_->events.push_back("validate@" + std::to_string(completed_iters()) + (saved_first ? " after checkpoint" : ""));
    return {{"l1", l1}};
  }

  std::map<std::string, torch::nn::Module*> checkpoint_modules() override { return {{"model", model_.get()}}; }

  void save_extra_state(CheckpointState& s) override {
    std::ostringstream os;
    os << rng_;
    s.rng.mt19937_64 = os.str();
    s.metadata["toy"] = std::string("yes");
  }
  void load_extra_state(const CheckpointState& s) override {
    std::istringstream is(s.rng.mt19937_64);
    is >> rng_;
    run_->restored_data = s.data;
  }

  ToyMlp& model() { return model_; }

 private:
  ToyOptions o_;
  ToyRun* run_;
  std::mt19937_64 rng_;
  ToyMlp model_{nullptr};
};

}  // namespace rafare::testing

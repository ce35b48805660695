#include "rafare/engine/lr_schedule.h"

#include <torch/optim/adagrad.h>
#include <torch/optim/adam.h>
#include <torch/optim/adamw.h>
#include <torch/optim/optimizer.h>
#include <torch/optim/rmsprop.h>
#include <torch/optim/sgd.h>

#include <algorithm>
#include <cmath>

#include "rafare/core/config_schema.h"
#include "rafare/core/error.h"

namespace rafare {

std::string to_string(LrScheduleKind kind) {
  switch (kind) {
    case LrScheduleKind::kConstant: return "constant";
    case LrScheduleKind::kWarmupStep: return "warmup_step";
    case LrScheduleKind::kLinearDecay: return "linear_decay";
  }
  return "?";
}

LrScheduleKind parse_lr_schedule_kind(const std::string& text) {
  for (auto k : {LrScheduleKind::kConstant, LrScheduleKind::kWarmupStep, LrScheduleKind::kLinearDecay})
    if (to_string(k) == text) return k;
  throw Error("unknown LR schedule '" + text + "'; expected one of: constant, warmup_step, linear_decay");
}

LrSchedule::LrSchedule(LrScheduleOptions o) : options_(std::move(o)) {
  const auto& p = options_;
  if (!(p.lr > 0)) throw Error("LR schedule: lr = " + value_to_string(p.lr) + ", expected > 0");
  if (p.kind == LrScheduleKind::kWarmupStep) {
    if (!(p.warmup_epochs >= 0))
      throw Error("LR schedule: warmup_epochs = " + value_to_string(p.warmup_epochs) + ", expected >= 0");
    if (!(p.warmup_lr >= 0))
      throw Error("LR schedule: warmup_lr = " + value_to_string(p.warmup_lr) + ", expected >= 0");
    if (!(p.gamma > 0)) throw Error("LR schedule: gamma = " + value_to_string(p.gamma) + ", expected > 0");
    for (size_t i = 0; i < p.lr_steps.size(); ++i)
      if (p.lr_steps[i] < 0 || (i > 0 && p.lr_steps[i] <= p.lr_steps[i - 1]))
        throw Error("LR schedule: lr_steps = " + value_to_string(p.lr_steps) +
                    ", expected increasing epochs >= 0");
  }
  if (p.kind == LrScheduleKind::kLinearDecay) {
    if (p.niter < 0) throw Error("LR schedule: niter = " + std::to_string(p.niter) + ", expected >= 0");
    if (p.niter_decay < 1)
      throw Error("LR schedule: niter_decay = " + std::to_string(p.niter_decay) + ", expected >= 1");
  }
}

double LrSchedule::lr_at(int64_t iteration, int64_t iters_per_epoch) const {
  const auto& p = options_;
  if (iters_per_epoch < 1) throw Error("LR schedule: iters_per_epoch = " + std::to_string(iters_per_epoch) + ", expected >= 1");
  iteration = std::max<int64_t>(iteration, 0);
  const int64_t epoch = iteration / iters_per_epoch;
  switch (p.kind) {
    case LrScheduleKind::kConstant: return p.lr;
    case LrScheduleKind::kWarmupStep: {
      const double warmup_iters = p.warmup_epochs * static_cast<double>(iters_per_epoch);
      if (static_cast<double>(iteration) < warmup_iters)
        return p.warmup_lr + (p.lr - p.warmup_lr) * static_cast<double>(iteration) / warmup_iters;
      const auto steps = std::upper_bound(p.lr_steps.begin(), p.lr_steps.end(), epoch) - p.lr_steps.begin();
      return p.lr * std::pow(p.gamma, static_cast<double>(steps));
    }
    case LrScheduleKind::kLinearDecay: {
      const double past = static_cast<double>(std::max<int64_t>(0, epoch - p.niter));
      return std::max(0.0, p.lr * (1.0 - past / static_cast<double>(p.niter_decay)));
    }
  }
  return p.lr;
}

int64_t LrSchedule::epochs_with_lr() const {
  const auto& p = options_;
  return p.kind == LrScheduleKind::kLinearDecay ? p.niter + p.niter_decay : -1;
}

void LrSchedule::check_covers(int64_t iterations, int64_t iters_per_epoch, const std::string& prefix) const {
  const int64_t limit = epochs_with_lr();
  if (limit < 0 || iterations < 1 || iters_per_epoch < 1) return;
  const int64_t epochs = (iterations + iters_per_epoch - 1) / iters_per_epoch;
  if (epochs <= limit) return;
  const auto& p = options_;
  const int64_t dead = iterations - limit * iters_per_epoch;
  throw Error(prefix + "*: the stage runs " + std::to_string(epochs) + " epochs (" + std::to_string(iterations) +
              " iterations of " + std::to_string(iters_per_epoch) + " per epoch), but its linear_decay LR is 0 after " +
              prefix + "niter + " + prefix + "niter_decay = " + std::to_string(p.niter) + " + " +
              std::to_string(p.niter_decay) + " = " + std::to_string(limit) + " epochs, so its last " +
              std::to_string(dead) + " iterations would change no weight; raise " + prefix + "niter (epochs at the "
              "full LR) or " + prefix + "niter_decay, or train at most " + std::to_string(limit) + " epochs (" +
              std::to_string(limit * iters_per_epoch) + " iterations)");
}

std::map<std::string, double> LrSchedule::state() const {
  const auto& p = options_;
  std::map<std::string, double> s{{"kind", static_cast<double>(p.kind)}, {"lr", p.lr}};
  if (p.kind == LrScheduleKind::kWarmupStep) {
    s["warmup_lr"] = p.warmup_lr;
    s["warmup_epochs"] = p.warmup_epochs;
    s["gamma"] = p.gamma;
    s["lr_steps.count"] = static_cast<double>(p.lr_steps.size());
    for (size_t i = 0; i < p.lr_steps.size(); ++i) s["lr_steps." + std::to_string(i)] = static_cast<double>(p.lr_steps[i]);
  }
  if (p.kind == LrScheduleKind::kLinearDecay) {
    s["niter"] = static_cast<double>(p.niter);
    s["niter_decay"] = static_cast<double>(p.niter_decay);
  }
  return s;
}

void LrSchedule::check_state(const std::map<std::string, double>& saved, const std::string& where) const {
  const auto mine = state();
  for (const auto& [key, value] : mine) {
    auto it = saved.find(key);
    if (it == saved.end() || it->second != value)
      throw Error(where + ": the LR schedule differs from the checkpoint's at '" + key + "': checkpoint " +
                  (it == saved.end() ? std::string("has none") : value_to_string(it->second)) + ", config " +
                  value_to_string(value) + " (resume needs the schedule it was saved with)");
  }
  for (const auto& [key, value] : saved)
    if (!mine.count(key))
      throw Error(where + ": the checkpoint's LR schedule has '" + key + "' = " + value_to_string(value) +
                  ", which the config's schedule (" + to_string(options_.kind) + ") does not");
}

namespace {
template <class Options>
bool try_set(torch::optim::OptimizerOptions& o, double lr) {
  if (auto* p = dynamic_cast<Options*>(&o)) {
    p->lr(lr);
    return true;
  }
  return false;
}
}  // namespace

void set_learning_rate(torch::optim::Optimizer& optimizer, double lr) {
  for (auto& group : optimizer.param_groups()) {
    auto& o = group.options();
    if (try_set<torch::optim::RMSpropOptions>(o, lr) || try_set<torch::optim::AdamOptions>(o, lr) ||
        try_set<torch::optim::AdamWOptions>(o, lr) || try_set<torch::optim::SGDOptions>(o, lr) ||
        try_set<torch::optim::AdagradOptions>(o, lr))
      continue;
    o.set_lr(lr);  // other optimizers: their own override (the base class throws)
  }
}

double get_learning_rate(const torch::optim::Optimizer& optimizer) {
  if (optimizer.param_groups().empty()) throw Error("optimizer has no parameter groups");
  return optimizer.param_groups().front().options().get_lr();
}

}  // namespace rafare

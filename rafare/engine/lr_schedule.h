#pragma once
// Learning-rate schedules as pure functions of (iteration, iterations per
// epoch): the LR of any iteration is computed, never accumulated, so a resumed
// run gets exactly the LR the uninterrupted run had, and the "state" to save
// is only the parameters (checked on resume so that a changed config does not
// silently continue with a different schedule).
//
// Kinds (iteration i counts from 0 within a stage; epoch e = i / iters_per_epoch):
//   constant     lr
//   warmup_step  the released RAFaRe/PIFu schedule: during the first
//                warmup_epochs, linear from warmup_lr to lr by iteration
//                (lr_w(i) = warmup_lr + (lr - warmup_lr) * i / warmup_iters);
//                afterwards lr * gamma^(number of lr_steps <= e).
//                warmup_epochs 0 gives plain step decay, empty lr_steps plain warm-up.
//   linear_decay pix2pixHD: lr for epochs [0, niter), then lowered by
//                lr / niter_decay after every further epoch, reaching 0 at
//                epoch niter + niter_decay: lr * (1 - max(0, e - niter) / niter_decay),
//                clamped at 0. Piecewise constant per epoch, as pix2pixHD updates it.
#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace torch::optim {
class Optimizer;
}

namespace rafare {

enum class LrScheduleKind { kConstant, kWarmupStep, kLinearDecay };

// "constant", "warmup_step", "linear_decay"; parse throws rafare::Error naming
// the text and the choices.
std::string to_string(LrScheduleKind kind);
LrScheduleKind parse_lr_schedule_kind(const std::string& text);

struct LrScheduleOptions {
  LrScheduleKind kind = LrScheduleKind::kConstant;
  double lr = 1e-3;
  // warmup_step
  double warmup_lr = 1e-4;
  double warmup_epochs = 0;          // may be fractional
  std::vector<int64_t> lr_steps;     // epochs at which lr is multiplied by gamma
  double gamma = 0.1;
  // linear_decay
  int64_t niter = 0;
  int64_t niter_decay = 0;
};

class LrSchedule {
 public:
  LrSchedule() = default;
  // Throws rafare::Error on lr <= 0, a negative warm-up, gamma <= 0,
  // lr_steps not increasing or negative, niter_decay < 1 for linear_decay.
  explicit LrSchedule(LrScheduleOptions options);

  // The LR of iteration `iteration` (>= 0) of a stage with `iters_per_epoch`
  // (>= 1) iterations per epoch.
  double lr_at(int64_t iteration, int64_t iters_per_epoch) const;

  const LrScheduleOptions& options() const { return options_; }

  // The number of epochs this schedule trains at a non-zero LR: niter +
  // niter_decay for linear_decay (from then on lr_at is 0), -1 (no end) for
  // the others.
  int64_t epochs_with_lr() const;
  // Throws rafare::Error when a stage of `iterations` iterations of
  // `iters_per_epoch` each runs into epochs at LR 0 (linear_decay past niter +
  // niter_decay), where it would only repeat forward and backward passes
  // without changing a weight. `prefix` is the stage's config prefix
  // ("train.normals."), named in the message with the keys to change.
  void check_covers(int64_t iterations, int64_t iters_per_epoch, const std::string& prefix) const;

  // The parameters as key/value pairs ("kind" as its index, "lr_steps.N" per
  // step), for checkpoints.
  std::map<std::string, double> state() const;
  // Throws rafare::Error naming the first key whose saved value differs from
  // this schedule's (a resume with an edited schedule), `where` prefixing it.
  void check_state(const std::map<std::string, double>& saved, const std::string& where) const;

 private:
  LrScheduleOptions options_;
};

// Sets the LR of every param group of `optimizer` (RMSprop, Adam, AdamW, SGD,
// Adagrad options are recognised; others through OptimizerOptions::set_lr).
void set_learning_rate(torch::optim::Optimizer& optimizer, double lr);
// The LR of the first param group.
double get_learning_rate(const torch::optim::Optimizer& optimizer);

}  // namespace rafare

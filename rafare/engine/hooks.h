#pragma once
// The built-in hooks of TrainerBase (train_loop.h). Periods count global
// iterations: a hook with period N acts after iterations N, 2N, ... (1-based).
#include <chrono>
#include <cstdio>
#include <fstream>
#include <iosfwd>
#include <map>
#include <memory>
#include <optional>
#include <string>

#include "rafare/engine/tensorboard_writer.h"
#include "rafare/engine/train_loop.h"

namespace rafare {

// Sets the LR of every optimizer of the stage from its schedule before each
// step: lr = schedule.lr_at(stage_iter, iters_per_epoch).
class LRHook : public Hook {
 public:
  int priority() const override { return hook_priority::kLr; }
  void before_step(TrainerBase& t) override;
};

// <work_dir>/logs/train.log (human-readable) and <work_dir>/logs/metrics.jsonl,
// one JSON object per line:
//   {"kind":"train","stage":"base","stage_index":0,"iter":20,"stage_iter":20,
//    "epoch":1,"lr":0.001,"lrs":{"opt":0.001},"losses":{"sdf":0.01},
//    "time":0.05,"wall":1.7e9}
// (iter and stage_iter 1-based; time = mean seconds per iteration since the
// previous line), every `period` iterations and at each stage's last
// iteration; {"kind":"val",...,"metrics":{...}} for published metrics. On a
// resumed run, lines beyond the resumed iteration (written by the interrupted
// run after its last checkpoint) are dropped first, so the file reads as one
// uninterrupted run.
class LoggingHook : public Hook {
 public:
  explicit LoggingHook(int64_t period = 20);
  int priority() const override { return hook_priority::kLogging; }
  void before_train(TrainerBase& t) override;
  void before_stage(TrainerBase& t) override;
  void after_step(TrainerBase& t) override;
  void after_stage(TrainerBase& t) override;
  void after_train(TrainerBase& t) override;
  void on_metrics(TrainerBase& t, const std::string& kind, const std::map<std::string, double>& metrics) override;
  void on_error(TrainerBase& t, const std::string& message) noexcept override;

  // Appends a line to train.log (with a timestamp).
  void log(const std::string& line);

 private:
  int64_t period_;
  std::ofstream text_, jsonl_;
  std::chrono::steady_clock::time_point last_time_;
  int64_t last_iter_ = 0;
  bool first_logged_ = false;  // the stage's first iteration in this process (time, memory) is logged
};

// Scalars to <work_dir>/tb/events.out.tfevents.*: "<stage>/<loss>",
// "<stage>/lr[/<optimizer>]" every `period` iterations (step = 1-based global
// iteration), "<kind>/<metric>" for published metrics. One event file per
// process start; a resumed run's file opens with a SessionLog START at its
// first new step, so TensorBoard shows each step once.
class TensorBoardHook : public Hook {
 public:
  explicit TensorBoardHook(int64_t period = 20);
  int priority() const override { return hook_priority::kTensorBoard; }
  void before_train(TrainerBase& t) override;
  void after_step(TrainerBase& t) override;
  void after_stage(TrainerBase& t) override;
  void after_train(TrainerBase& t) override;
  void on_metrics(TrainerBase& t, const std::string& kind, const std::map<std::string, double>& metrics) override;
  void on_error(TrainerBase& t, const std::string& message) noexcept override;
  const TensorBoardWriter* writer() const { return writer_.get(); }

 private:
  int64_t period_;
  std::unique_ptr<TensorBoardWriter> writer_;
};

// Saves a checkpoint every `period` iterations (0 = only at stage ends) and
// at the end of every stage (unless that iteration was just saved). Runs
// before ValidationHook by priority.
class CheckpointHook : public Hook {
 public:
  explicit CheckpointHook(int64_t period = 1000);
  int priority() const override { return hook_priority::kCheckpoint; }
  void after_step(TrainerBase& t) override;
  void after_stage(TrainerBase& t) override;
  const std::string& last_path() const { return last_path_; }

 private:
  int64_t period_;
  int64_t last_saved_ = -1;  // completed iterations at the last save
  std::string last_path_;
};

// Calls trainer.validate() every `period` iterations (0 = never mid-stage)
// and, with at_stage_end, at the end of each stage; publishes the metrics as
// kind "val". Gradients are off and the torch RNG state is restored
// afterwards, so validation never changes the training run.
class ValidationHook : public Hook {
 public:
  // report: also write <work_dir>/report.html after each validation.
  explicit ValidationHook(int64_t period = 1000, bool at_stage_end = true, bool report = true);
  int priority() const override { return hook_priority::kValidation; }
  void after_step(TrainerBase& t) override;
  void after_stage(TrainerBase& t) override;
  int64_t runs() const { return runs_; }

 private:
  void run(TrainerBase& t);
  int64_t period_;
  bool at_stage_end_, report_;
  int64_t last_run_ = -1, runs_ = 0;
};

// A console progress bar per stage on `out` (stderr by default): bar,
// iteration, it/s, the losses and ETA, redrawn in place at most 10 times a
// second on a terminal; without a terminal, a plain line every `period`
// iterations and at the stage end. The first iteration of each stage in this
// process prints a line of its own with its time, the process's peak memory,
// the memory still available and the stage's ETA at that rate (LoggingHook
// writes the same line to train.log).
class ProgressBarHook : public Hook {
 public:
  // `tty`: nullopt detects it (isatty on stderr when out is std::cerr).
  explicit ProgressBarHook(int64_t period = 20, std::ostream* out = nullptr, std::optional<bool> tty = std::nullopt);
  int priority() const override { return hook_priority::kProgress; }
  void before_stage(TrainerBase& t) override;
  void after_step(TrainerBase& t) override;
  void after_stage(TrainerBase& t) override;
  void on_error(TrainerBase& t, const std::string& message) noexcept override;

 private:
  std::string line(TrainerBase& t, bool bar) const;
  int64_t period_;
  std::ostream* out_;
  bool tty_;
  bool drawn_ = false;
  std::chrono::steady_clock::time_point start_, last_draw_;
  int64_t start_iter_ = 0;
};

}  // namespace rafare

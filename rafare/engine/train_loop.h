#pragma once
// A model-agnostic training engine in the detectron2/mmengine style: a fixed
// loop over stages and iterations, with every optional behaviour (LR, logging,
// TensorBoard, checkpoints, validation, progress) in hooks.
//
//   for each stage s (from the resumed one):
//     begin_stage(s); hooks.before_stage
//     for it in [start, s.max_iters):
//       hooks.before_step      (LRHook sets every optimizer's LR here)
//       losses = run_step()    (the subclass: data, forward, backward, step)
//       NaN/Inf guard          (stops the run before any hook sees the step)
//       hooks.after_step       (logging, then checkpoint, then validation)
//     hooks.after_stage
//   hooks.after_train
//
// Hooks run in ascending priority (ties in registration order); the built-in
// priorities put checkpointing before validation, so a checkpoint is written
// before a validation that may fail or be slow.
//
// Iteration counters follow detectron2: during before_step, run_step and
// after_step, iter() is the 0-based global index of the current step and
// stage_iter() its index within the stage; both advance after after_step.
// Checkpoints record completed iterations (iter() + 1 inside after_step).
//
// Resume: construct the trainer exactly as for the original run (same stages,
// optimizers, hooks), call resume(path or "last"), then train(): modules,
// the current stage's optimizers, counters, every RNG and the data position
// come back, and the continued run repeats the uninterrupted run's losses bit
// for bit when the model's kernels are deterministic (runtime.deterministic,
// and one thread where a kernel's reduction order depends on threads).
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "rafare/core/error.h"
#include "rafare/engine/checkpoint.h"
#include "rafare/engine/lr_schedule.h"

namespace torch::optim {
class Optimizer;
}

namespace rafare {

class TrainerBase;

// Hook priorities (lower runs first).
namespace hook_priority {
constexpr int kLr = 10;
constexpr int kNormal = 50;       // default of user hooks
constexpr int kLogging = 40;
constexpr int kTensorBoard = 42;
constexpr int kProgress = 45;
constexpr int kCheckpoint = 60;   // before validation, by design
constexpr int kValidation = 70;
}  // namespace hook_priority

class Hook {
 public:
  virtual ~Hook() = default;
  virtual int priority() const { return hook_priority::kNormal; }
  virtual void before_train(TrainerBase&) {}
  virtual void before_stage(TrainerBase&) {}
  virtual void before_step(TrainerBase&) {}
  virtual void after_step(TrainerBase&) {}
  virtual void after_stage(TrainerBase&) {}
  virtual void after_train(TrainerBase&) {}
  // Metrics published by another hook (ValidationHook: kind "val").
  virtual void on_metrics(TrainerBase&, const std::string& kind, const std::map<std::string, double>& metrics) {}
  // The run is stopping on an error (a non-finite loss or an exception); the
  // hook may log it. Must not throw.
  virtual void on_error(TrainerBase&, const std::string& message) noexcept {}
};

// One optimizer of a stage with its LR schedule; `name` keys its state in
// checkpoints ("<stage>.<name>").
struct StageOptimizer {
  std::string name;
  std::unique_ptr<torch::optim::Optimizer> optimizer;
  LrSchedule schedule;
};

struct Stage {
  std::string name;               // [A-Za-z0-9_]+, unique among stages
  int64_t max_iters = 0;          // iterations of the stage, >= 1
  int64_t iters_per_epoch = 1;    // batches per epoch: epoch counters and epoch-based LR
  std::vector<StageOptimizer> optimizers;
  std::vector<std::shared_ptr<Hook>> hooks;  // active during this stage only
  std::vector<std::string> notes;            // how the stage is set up; LoggingHook logs them at its start

  // max_iters = epochs * iters_per_epoch.
  static Stage from_epochs(std::string name, int64_t epochs, int64_t iters_per_epoch);
};

struct TrainerOptions {
  std::string work_dir;          // checkpoints/ go under it (hooks add logs/, tb/)
  uint64_t seed = 0;             // recorded in checkpoints
  std::string config_yaml;       // the resolved config, recorded in checkpoints
  int64_t keep_checkpoints = 3;  // newest K checkpoint files kept; 0 = all
  bool deterministic = false;    // at::globalContext().setDeterministicAlgorithms in train()
};

// Thrown by train() on a NaN or Inf loss.
class NonFiniteLossError : public Error {
 public:
  using Error::Error;
};

class TrainerBase {
 public:
  explicit TrainerBase(TrainerOptions options);
  virtual ~TrainerBase();
  TrainerBase(const TrainerBase&) = delete;
  TrainerBase& operator=(const TrainerBase&) = delete;

  // Appends a stage (before train()). Throws rafare::Error on an empty or
  // duplicate name, max_iters < 1, iters_per_epoch < 1 or an optimizer
  // without a name or object.
  void add_stage(Stage stage);
  void register_hook(std::shared_ptr<Hook> hook);

  // Runs every stage from the current position (the start, or where resume()
  // put it); once all stages are done it throws. Throws NonFiniteLossError on a NaN/Inf loss, naming the stage,
  // iteration and loss; no hook sees that step, so no checkpoint is written
  // after it. Other exceptions propagate after the hooks' on_error.
  void train();

  // Restores the state of a checkpoint ("last" or "" for the newest in
  // work_dir/checkpoints) for train() to continue from; returns the file.
  // Throws rafare::Error naming the file if its stage does not match this
  // trainer's stage of that index or its LR schedule differs.
  std::string resume(const std::string& path_or_last = "last");

  // Ends train() after the current step's after_step hooks, without the
  // after_stage / after_train hooks (an interruption, like a kill).
  void request_stop() { stop_requested_ = true; }
  bool stopped() const { return stopped_; }

  // --- state, for hooks and subclasses ---
  const TrainerOptions& options() const { return options_; }
  std::vector<Stage>& stages() { return stages_; }
  Stage& stage() { return stages_.at(static_cast<size_t>(stage_index_)); }
  int64_t stage_index() const { return stage_index_; }
  int64_t iter() const { return iter_; }              // see the file comment
  int64_t stage_iter() const { return stage_iter_; }
  int64_t epoch() const;                               // of the current step, within the stage
  int64_t batch_in_epoch() const;                      // index of the current batch in its epoch
  // Iterations completed: inside after_step it includes the current step.
  int64_t completed_iters() const { return iter_ + (step_done_ ? 1 : 0); }
  int64_t completed_stage_iters() const { return stage_iter_ + (step_done_ ? 1 : 0); }
  int64_t total_iters() const;                         // all stages together
  // True after resume(); stage_resumed() while train() runs the stage it
  // resumed into, part-way (begin_stage can then skip one-off initialisation).
  bool resumed() const { return resumed_; }
  bool stage_resumed() const { return stage_resumed_; }
  // The global iteration train() started from (0, or the resumed one).
  int64_t start_iter() const { return start_iter_; }
  const std::map<std::string, double>& last_losses() const { return last_losses_; }
  // The LR of each optimizer of the current stage (first param group).
  std::map<std::string, double> learning_rates();

  CheckpointManager& checkpoints() { return checkpoints_; }
  // A checkpoint of the current state (modules, current stage's optimizers,
  // schedules, counters, RNGs, data position, extra state).
  Checkpoint make_checkpoint();
  // Saves make_checkpoint(); returns the path.
  std::string save_checkpoint();

  // Passes metrics to every hook's on_metrics (used by ValidationHook).
  void publish_metrics(const std::string& kind, const std::map<std::string, double>& metrics);

  // --- the subclass ---
  // One training iteration of the current stage: fetch data, forward,
  // backward, optimizer step(s). Returns the named losses (finite).
  virtual std::map<std::string, double> run_step() = 0;
  // Validation metrics; called by ValidationHook with gradients off and the
  // torch RNG saved and restored around it (so validating does not change
  // training). Default: none.
  virtual std::map<std::string, double> validate() { return {}; }
  // The modules whose weights checkpoints hold, by name.
  virtual std::map<std::string, torch::nn::Module*> checkpoint_modules() = 0;
  // Called at the start of every stage before the hooks' before_stage (for
  // example to copy weights from an earlier stage or freeze them; see
  // stage_resumed()).
  virtual void begin_stage() {}
  // Called by resume() with the checkpoint, open, before its modules are
  // read, so that a subclass can build the modules the checkpoint holds that
  // its stages do not train (RafareTrainer::carry_modules). The file is read
  // once for the whole resume: read what is needed from `checkpoint`, do not
  // open its path again.
  virtual void prepare_resume(const CheckpointFile& checkpoint) {}
  // Extra state: a subclass's own generator (state.rng.mt19937_64), metadata,
  // and the data loader's position (state.data is prefilled from the
  // counters: epoch = completed stage iterations / iters_per_epoch,
  // position = their remainder).
  virtual void save_extra_state(CheckpointState& state) {}
  virtual void load_extra_state(const CheckpointState& state) {}

 private:
  std::vector<Hook*> active_hooks();
  void call_on_error(const std::string& message) noexcept;

  TrainerOptions options_;
  CheckpointManager checkpoints_;
  std::vector<Stage> stages_;
  std::vector<std::shared_ptr<Hook>> hooks_;
  int64_t stage_index_ = 0, iter_ = 0, stage_iter_ = 0, start_iter_ = 0;
  bool step_done_ = false, resumed_ = false, stage_resumed_ = false;
  bool stop_requested_ = false, stopped_ = false, finished_ = false;
  std::map<std::string, double> last_losses_;
};

}  // namespace rafare

#pragma once
// Self-describing training checkpoints (detectron2/mmengine style): one file
// holds the weights of every named module, the state of every named
// optimizer, the LR schedules' parameters, where the run stood (stage, epoch,
// iteration), the seed, every RNG state, the data order and the resolved
// config, so a run can be resumed from it alone.
//
// Format: one file written by torch::pickle_save, a zip archive in
// torch.save's format, so `torch.load(path)` in Python opens it too. Its top
// level is a dict:
//   format "rafare.checkpoint", version 1,
//   stage, stage_index, epoch, iteration, stage_iteration, seed, config_yaml,
//   rng: {torch_cpu: uint8 tensor, cuda: [uint8 tensor per device], mt19937_64: str},
//   data: {epoch, position},
//   modules: {name: {state-dict key: tensor (CPU)}},
//   optimizers: {name: uint8 tensor = the optimizer's torch::serialize archive},
//   schedules: {name: {key: float}},
//   metadata: {key: bool | int | float | str}
//
// Files are checkpoints/ckpt_<global iteration, 10 digits>_<stage>.pt, written
// to a temporary file, flushed and fsync'ed, then renamed; the text file
// `last` (the newest file name) is replaced the same way only after that, so
// a crash at any point leaves `last` naming a complete checkpoint.
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <variant>
#include <vector>

#include <ATen/core/Tensor.h>

namespace torch::nn {
class Module;
}
namespace torch::optim {
class Optimizer;
}

namespace rafare {

using MetadataValue = std::variant<bool, int64_t, double, std::string>;

// Every RNG a run draws from.
struct RngState {
  at::Tensor torch_cpu;              // the default CPU generator's state (uint8)
  std::vector<at::Tensor> cuda;      // each CUDA device's default generator (empty without CUDA)
  std::string mt19937_64;            // a caller's std::mt19937_64 (operator<< text); "" = none
};

// The torch default generators' current states (CPU, and each CUDA device
// when CUDA is available); mt19937_64 is left empty.
RngState capture_torch_rng();
// Restores what capture_torch_rng() captured. Throws rafare::Error if the
// state has CUDA generators for more devices than this machine has.
void restore_torch_rng(const RngState& state);

// Where the data loader stood: the loader's epoch and the batches of it
// already consumed (PairDataLoader's order is a pure function of seed and
// epoch, so these two restore it).
struct DataOrderState {
  int64_t epoch = 0;
  int64_t position = 0;
};

// The plain-data part of a checkpoint.
struct CheckpointState {
  std::string stage;             // stage name ("base", "fine", "normals")
  int64_t stage_index = 0;
  int64_t epoch = 0;             // epoch within the stage
  int64_t iteration = 0;         // completed iterations, all stages together
  int64_t stage_iteration = 0;   // completed iterations of this stage
  uint64_t seed = 0;
  std::string config_yaml;       // the resolved config
  RngState rng;
  DataOrderState data;
  std::map<std::string, std::map<std::string, double>> schedules;
  std::map<std::string, MetadataValue> metadata;
};

// What to save / where to restore to. The pointers are not owned; every named
// module and optimizer must outlive the call.
struct Checkpoint {
  CheckpointState state;
  std::map<std::string, torch::nn::Module*> modules;
  std::map<std::string, torch::optim::Optimizer*> optimizers;
};

// load_weights_only's findings, keys as "<module name>.<state-dict key>".
struct WeightsLoadReport {
  std::vector<std::string> missing;     // in the modules, not in the file (left as they were)
  std::vector<std::string> unexpected;  // in the file, not in the modules (ignored)
  std::vector<std::string> loaded;
};

// One checkpoint file, read once: its state, its modules' names and weights,
// and (CheckpointManager::load) everything a resume needs. Reading a 4.5 GB
// normals-stage checkpoint takes its size in memory and many seconds, so a
// command that needs several of these opens the file once. `path` is a file
// (resolve_checkpoint_path turns what a user names into one). Throws
// rafare::Error naming the file when it does not exist, is corrupt or
// truncated, is not a rafare checkpoint or has another format version.
class CheckpointFile {
 public:
  explicit CheckpointFile(const std::string& path);
  ~CheckpointFile();
  CheckpointFile(CheckpointFile&&) noexcept;
  CheckpointFile& operator=(CheckpointFile&&) noexcept;

  const std::string& path() const;
  // The plain-data part (an error naming the file and the key when malformed).
  CheckpointState state() const;
  // The modules' names, in the file's order.
  std::vector<std::string> module_names() const;
  // One module's state dict, keys and tensors in the file's order; an error
  // naming the file and the module when it is absent or not a dict of tensors.
  std::vector<std::pair<std::string, at::Tensor>> module_state(const std::string& name) const;
  // load_weights_only (below) from this file.
  WeightsLoadReport load_weights_only(const std::map<std::string, torch::nn::Module*>& modules) const;

  // Checkpoint files this process has read so far (each CheckpointFile
  // constructed reads its file once): tests check that a command reads its
  // checkpoint once.
  static int64_t files_read();

 private:
  friend class CheckpointManager;
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

class CheckpointManager {
 public:
  // `dir` is created on the first save. keep_last >= 1 newest checkpoint
  // files are kept (older ones are deleted after each save); 0 keeps all.
  explicit CheckpointManager(std::string dir, int64_t keep_last = 3);

  // Writes one checkpoint and updates `last`; returns the file's path.
  // Throws rafare::Error naming the file on failure, leaving `last` and the
  // previous checkpoints untouched and no temporary file behind.
  std::string save(const Checkpoint& checkpoint);

  // Restores a checkpoint into `target`: fills target.state and loads every
  // module and optimizer of the file into the same-named entries of target
  // (strict: a module or optimizer missing on either side, a missing or
  // unexpected key or a shape mismatch is an error naming it). `path` is a
  // file, or "last" / "" for the file `last` names. Returns the file read.
  std::string load(const std::string& path, Checkpoint& target) const;
  // The same from a file already open. Each module's and optimizer's tensors
  // are released from `file` once they are in place (the peak stays near one
  // copy of the checkpoint on top of the model), so `file` holds no weights
  // afterwards: read anything else from it before.
  void load(CheckpointFile& file, Checkpoint& target) const;

  // The file `last` names, or nullopt if there is no `last` yet. Throws if
  // `last` names a file that does not exist.
  std::optional<std::string> last() const;
  // "last"/"" -> last() (an error naming the folder if there is none), else `path`.
  std::string resolve(const std::string& path) const;
  // Checkpoint files of the folder, oldest first.
  std::vector<std::string> list() const;

  const std::string& dir() const { return dir_; }

  // Fault injection for tests of atomicity: called during save() at
  // "temp_written" (the temporary file is complete, not yet renamed) and
  // "renamed" (the checkpoint is in place, `last` not yet updated); throwing
  // from it aborts the save at that point.
  void set_fault_injection(std::function<void(const std::string& point)> hook) { fault_ = std::move(hook); }

 private:
  std::string dir_;
  int64_t keep_last_;
  std::function<void(const std::string&)> fault_;
};

// The checkpoint file a user names, every option that takes one alike
// (`train --resume PATH`, `--load-from`, `rafare export`, the synthesis nets):
// a checkpoint file, a `last` pointer file, a checkpoints/ folder or a run
// folder (their newest checkpoint, as `last` names it). Throws rafare::Error
// naming the path when it does not exist or a folder has no `last`.
std::string resolve_checkpoint_path(const std::string& given);

// Reads a checkpoint's state only (no modules or optimizers are touched).
CheckpointState read_checkpoint_state(const std::string& path);

// The names of the modules a checkpoint holds ("base", "normal_front", ...),
// sorted; `path` as resolve_checkpoint_path takes it.
std::vector<std::string> checkpoint_module_names(const std::string& path);

// Loads the weights of the checkpoint's modules into `modules` (the
// --load-from of fine-tuning; `path` as resolve_checkpoint_path takes it):
// optimizer, schedules and counters are ignored.
// A module name absent from the file makes all its keys missing. A key of
// equal name and different shape is an error naming the file, the key and
// both shapes (a checkpoint of another architecture); a corrupt or truncated
// file is an error naming the file.
WeightsLoadReport load_weights_only(const std::string& path,
                                    const std::map<std::string, torch::nn::Module*>& modules);

}  // namespace rafare

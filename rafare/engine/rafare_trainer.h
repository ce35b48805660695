#pragma once
// The RAFaRe trainer: the engine's fixed loop (train_loop.h) with the method's
// three stages, each a subset a config may enable (train.<stage>.enabled):
//
//   base     f_base (or PIFu's occupancy net when model.type = occupancy) on
//            the raw SDF d at the sampled points; MSE averaged over stacks.
//   fine     f_fine on d - d_box5 (paper) or on d - f_base's prediction
//            (released code; f_base frozen); MSE averaged over stacks.
//   normals  two pix2pixHD LocalEnhancers regress the front and back normal
//            maps from the unmasked image, each with a multi-scale
//            discriminator: LSGAN + feature matching + L1 (+ VGG19 perceptual
//            loss when model.normals.lambda_vgg > 0, with the torchvision
//            weights of model.normals.vgg_weights; the stage's log says which).
//
// train.<stage>.accumulate = K splits each rank's batch into K equal
// micro-batches, each through forward and backward alone, before one
// optimizer step: the update of the whole batch (up to float summation order)
// at a K-th of its activation memory.
//
// Checkpoint module names (also the export bundle's file names): base, fine,
// normal_front, normal_back, disc_front, disc_back; only those of enabled
// stages exist (the discriminators only with model.normals.gan). Each stage has its own loader (batch size, points per item),
// optimizer(s) and LR schedule. Validation (every train.val_period and at
// each stage end) reports SDF L1 at held-out val points (or normal-map L1 and
// angle) and writes meshes of the first val samples to <work_dir>/meshes/.
#include <map>
#include <memory>
#include <optional>
#include <string>

#include "rafare/data/pair_loader.h"
#include "rafare/engine/memory_estimate.h"
#include "rafare/engine/model_config.h"
#include "rafare/engine/train_config.h"
#include "rafare/engine/train_loop.h"
#include "rafare/nn/vgg19.h"

namespace rafare {

class Config;

namespace dist {
class DistGroup;
}

struct RafareTrainerExtras {
  int64_t val_mesh_resolution = 64;  // dense grid of the validation meshes
  int64_t val_mesh_count = 2;        // val samples meshed per validation
  bool hooks = true;                 // register the standard hooks (tests may not want them)
  bool progress = true;              // the console progress bar
  // A distributed run (null: one process). train.<stage>.batch_size is then
  // the global batch and each rank loads its shard of it; weights start from
  // rank 0's; gradients and logged losses are means over ranks; only rank 0
  // has the writing hooks (logs, TensorBoard, checkpoints, validation and its
  // meshes) and the others wait for it there (DistSyncHook).
  std::shared_ptr<dist::DistGroup> dist;
  // Fault injection for tests: `value` (NaN or +-Inf) is added to the loss
  // tensor of stage `stage` at its 1-based iteration `iteration`, before the
  // backward pass, so the step runs the real path with a non-finite loss.
  struct NonFiniteInjection {
    std::string stage;
    int64_t iteration = 0;
    double value = 0;
  };
  std::optional<NonFiniteInjection> inject_nonfinite;
};

class RafareTrainer : public TrainerBase {
 public:
  // Builds networks, loaders, stages and hooks from a resolved config
  // (the only place this layer reads one). Throws rafare::Error naming the key
  // or file at fault.
  explicit RafareTrainer(const Config& config, RafareTrainerExtras extras = {});
  ~RafareTrainer() override;

  std::map<std::string, double> run_step() override;
  std::map<std::string, double> validate() override;
  std::map<std::string, torch::nn::Module*> checkpoint_modules() override;
  void begin_stage() override;
  // Builds, frozen and in eval mode, the modules among `names` ("base",
  // "fine", "normal_front", "normal_back"; others are ignored) that no enabled
  // stage trains, so that weights loaded into them (`train --load-from`) are
  // carried into every checkpoint and export of a run that trains other
  // stages. "fine" is carried only with a base, the normal nets as a pair.
  // Returns the names built (none for modules already there).
  std::vector<std::string> carry_modules(const std::vector<std::string>& names);
  // A resumed run carries what its checkpoint holds (carry_modules).
  void prepare_resume(const CheckpointFile& checkpoint) override;

  // The memory of each stage from the current one on, beyond what the process
  // holds now: per stage a forward and backward pass of one and of two of its
  // training images (no optimizer step, no collective), counted by
  // TensorMemoryMeter and extrapolated to its micro-batch, plus the optimizer
  // state and loader batches still to come. Leaves weights, buffers,
  // gradients, RNGs and the data position as they were. Empty on a device
  // other than the CPU (the meter counts CPU tensors).
  std::vector<StageMemoryEstimate> estimate_memory();

  const ModelConfig& model_config() const { return model_; }
  torch::Device device() const { return device_; }
  // The networks (null when their stage is disabled).
  models::PixelAlignedNetImpl* base_net();
  models::FineSdfNet fine_net() { return fine_; }

 private:
  struct StageData;
  PairBatch next_batch(StageData& data);
  // One optimizer step over the micro-batches of train.<stage>.accumulate
  // (one part when it is 1): each part's loss / K backward, then the step.
  // `st` is the stage stepped (the current one, or the one estimate_memory
  // probes: then no optimizer step and no collective).
  std::map<std::string, double> step_base(Stage& st, const std::vector<PairBatch>& parts);
  std::map<std::string, double> step_fine(Stage& st, const std::vector<PairBatch>& parts);
  std::map<std::string, double> step_normals(Stage& st, const std::vector<PairBatch>& parts);
  bool collective() const { return extras_.dist && !probing_; }
  // The networks, freshly initialised from the config and the seed.
  void build_base();
  void build_fine();
  void build_normal_nets();
  void write_val_meshes(const std::string& stage);
  at::Tensor with_injection(at::Tensor loss);  // extras.inject_nonfinite, where due
  // Distributed runs: the mean over ranks of each gradient of `opt`'s
  // parameters, and of the step's losses (no-ops in one process).
  void sync_gradients(torch::optim::Optimizer& opt, const std::string& what);
  std::map<std::string, double> mean_losses(std::map<std::string, double> losses);
  void check_ranks_agree(const Config& config);

  ModelConfig model_;
  TrainConfig train_;
  RafareTrainerExtras extras_;
  torch::Device device_;
  at::ScalarType dtype_ = at::kFloat;  // runtime.dtype: of the networks and the batches' float fields
  models::BaseSdfNet base_{nullptr};
  models::OccupancyNet occupancy_{nullptr};
  models::FineSdfNet fine_{nullptr};
  nn::LocalEnhancer normal_front_{nullptr}, normal_back_{nullptr};
  nn::MultiscaleDiscriminator disc_front_{nullptr}, disc_back_{nullptr};
  nn::VGGLoss vgg_{nullptr};  // the normals stage's perceptual loss, when model.normals.lambda_vgg > 0
  std::map<std::string, std::unique_ptr<StageData>> data_;  // by stage name
  std::unique_ptr<PairDataset> val_set_;
  std::string work_dir_;
  bool probing_ = false;  // inside estimate_memory()
  size_t workers_ = 0;    // data.num_workers
};

}  // namespace rafare

#include "rafare/core/rafare_schema.h"

#include "rafare/core/config.h"
#include "rafare/core/error.h"

namespace rafare {
namespace {
// models/normal_carving.h's kReleasedGain and kReleasedRadius (core does not include models).
double models_carving_released_gain() { return 0.0005 * 84.0 * 2.0 / 511.0; }
double models_carving_released_radius() { return 7.0 * 2.0 / 511.0; }
}  // namespace

void declare_runtime_keys(Schema& s) {
  s.add_int("runtime.threads", 0, "CPU threads (OpenMP and torch intra-op); 0 = all cores", Range::at_least(0))
      .add_int("runtime.seed", 0, "seed of every random generator (torch, augmentation, sampling)", Range::at_least(0))
      .add_string_matching("runtime.device", "cpu", "device to train/run on: cpu, cuda (device 0) or cuda:N",
                           "cpu|cuda(:[0-9]+)?", "cpu, cuda or cuda:N (N a device index)")
      .add_bool("runtime.deterministic", false,
                "use deterministic kernels only (reproducible, slower)")
      .add_string("runtime.dtype", "float32",
                  "training precision: float32, or float64 for numerical checks (parity across world sizes)",
                  {"float32", "float64"});
}

void declare_data_keys(Schema& s) {
  s.add_string("data.root", "datasets/embedded", "dataset root directory (relative to the working directory)")
      .add_string("data.train_split", "train", "split used for training (a split file/folder under data.root)")
      .add_string("data.val_split", "val", "split used for validation")
      .add_int("data.resolution", 512, "input image size in pixels (square) the loader resizes/validates to",
               Range::at_least(16))
      .add_int("data.points_per_item", 5000, "3D query points sampled per training item", Range::at_least(1))
      .add_int("data.num_workers", 2, "data loader worker threads; 0 = load on the training thread",
               Range::at_least(0))
      .add_int("data.cache_mb", 0,
               "keep decoded training samples in memory up to this many MiB (about 1.7 MiB each at 256 px): "
               "later epochs skip the PNG decoding; 0 = off",
               Range::at_least(0))
      .add_int("data.mesh_cache_mb", -1,
               "with train.*.uniform_fraction or surface_fraction > 0: keep the training samples' meshes and exact "
               "distance structures (about 10 MiB each for the embedded faces) up to this many MiB; the rest are "
               "built again at every use (slower, the same points); -1 = keep every one (memory grows with the "
               "dataset), 0 = none",
               Range::at_least(-1))
      .add_bool("data.skip_bad_samples", false,
                "skip (and log) unreadable or invalid samples instead of failing")
      .add_bool("data.augment.enabled", true, "apply training-time augmentation (never on validation)")
      .add_float("data.augment.pad", 0.1, "crop padding around the face, as a fraction of its box size",
                 Range::between(0, 1))
      .add_float("data.augment.flip_prob", 0.5, "probability of a horizontal flip (with mirrored geometry)",
                 Range::between(0, 1))
      .add_float("data.augment.scale_min", 0.9, "smallest random scale factor", Range::greater_than(0))
      .add_float("data.augment.scale_max", 1.1, "largest random scale factor", Range::greater_than(0))
      .add_bool("data.augment.translate", true, "random translation within the padding")
      .add_float("data.augment.brightness", 0.0,
                 "colour jitter: brightness factor ~ U(max(0, 1 - v), 1 + v) (torchvision's ColorJitter); 0 = off",
                 Range::between(0, 1))
      .add_float("data.augment.contrast", 0.0, "colour jitter: contrast factor ~ U(max(0, 1 - v), 1 + v); 0 = off",
                 Range::between(0, 1))
      .add_float("data.augment.saturation", 0.0,
                 "colour jitter: saturation factor ~ U(max(0, 1 - v), 1 + v); 0 = off", Range::between(0, 1))
      .add_float("data.augment.hue", 0.0, "colour jitter: hue turned by U(-v, v) of a full turn; 0 = off",
                 Range::between(0, 0.5))
      .add_check("data.augment.scale_min <= data.augment.scale_max", [](const Config& c) {
        const double lo = c.get_float("data.augment.scale_min"), hi = c.get_float("data.augment.scale_max");
        if (lo > hi)
          throw Error("data.augment.scale_min = " + value_to_string(lo) + " is greater than data.augment.scale_max = " +
                      value_to_string(hi));
      });
}

namespace {

struct StageDefaults {
  bool enabled;
  int64_t epochs, batch_size, points;
  std::string optimizer, schedule;
  double lr, warmup_lr, warmup_epochs;
  std::vector<int64_t> lr_steps;
  double gamma;
  std::vector<double> betas;
  int64_t niter, niter_decay;
};

void declare_stage_keys(Schema& s, const std::string& stage, const std::string& what, const StageDefaults& d) {
  const std::string p = "train." + stage + ".";
  s.add_bool(p + "enabled", d.enabled, "train the " + what + " stage")
      .add_int(p + "epochs", d.epochs, "epochs of the " + what + " stage (used when max_iters is 0)", Range::at_least(1))
      .add_int(p + "max_iters", 0, "iterations of the " + what + " stage; 0 = epochs x batches per epoch",
               Range::at_least(0))
      .add_int(p + "batch_size", d.batch_size, "images per batch", Range::at_least(1))
      .add_int(p + "accumulate", 1,
               "micro-batches per step (gradient accumulation, mmengine's accumulative_counts): each rank's "
               "batch is split into this many equal parts, each through forward and backward on its own, and "
               "one optimizer step follows; the same update up to float summation order, at the activation "
               "memory of one part",
               Range::at_least(1))
      .add_int(p + "points", d.points, "query points per image; 0 = data.points_per_item", Range::at_least(0))
      .add_float(p + "uniform_fraction", 0.0,
                 "fraction of the points drawn uniformly in the cube with their exact SDF from mesh.obj "
                 "(the far field); the rest from sdf_samples.npy",
                 Range{0.0, 1.0, false, true})
      .add_float(p + "uniform_clamp", 0.0,
                 "> 0: the uniform points' SDF clamped to +-this (cube units, DeepSDF's truncation); 0: exact",
                 Range::at_least(0))
      .add_float(p + "surface_fraction", 0.0,
                 "fraction of the points drawn on mesh.obj's surface and moved by N(0, surface_sigma^2) per axis, "
                 "with their exact SDF (PIFu's sampling: 16/17 with uniform_fraction 1/17)",
                 Range::between(0, 1))
      .add_float(p + "surface_sigma", 0.04, "std of the surface points' offset (cube units)", Range::at_least(0))
      .add_string(p + "loss", "mse",
                  "the SDF stages' (base, fine) regression loss: mse (the released code) or l1 (DeepSDF's; the "
                  "median, so regions no image shows do not dominate)",
                  {"mse", "l1"})
      .add_bool(p + "face_columns", false,
                "draw the points only in the columns the reconstruction keeps (the face mask dilated by the "
                "released 13 px at 512): the other columns are set outside at reconstruction")
      .add_float(p + "truncation", 0.0,
                 "> 0: a truncated SDF loss (cube units): points whose target is at least this far from the "
                 "surface only have to be predicted at least this far on the right side; 0: the plain MSE "
                 "(released). The base stage of an SDF model",
                 Range::at_least(0))
      .add_string(p + "optimizer", d.optimizer,
                  "optimizer (RMSprop as released, Adam as pix2pixHD, AdamW: Adam with decoupled weight decay)",
                  {"rmsprop", "adam", "adamw"})
      .add_float(p + "weight_decay", 0.0,
                 "weight decay: for rmsprop and adam an L2 term added to the gradient (torch.optim's weight_decay), "
                 "for adamw the weights shrunk by lr x weight_decay each step (decoupled); 0 = none",
                 Range::at_least(0))
      .add_float(p + "lr", d.lr, "base learning rate", Range::greater_than(0))
      .add_string(p + "schedule", d.schedule,
                  "LR schedule: constant; warmup_step (linear warm-up from warmup_lr over warmup_epochs, then x gamma "
                  "at each lr_steps epoch); linear_decay (pix2pixHD: constant for niter epochs, then linearly to 0 "
                  "over niter_decay)",
                  {"constant", "warmup_step", "linear_decay"})
      .add_float(p + "warmup_lr", d.warmup_lr, "LR at the first iteration of the warm-up", Range::at_least(0))
      .add_float(p + "warmup_epochs", d.warmup_epochs, "warm-up length in epochs (may be fractional); 0 = none",
                 Range::at_least(0))
      .add_int_list(p + "lr_steps", d.lr_steps, "epochs at which the LR is multiplied by gamma", Range::at_least(0))
      .add_float(p + "gamma", d.gamma, "LR factor at each of lr_steps", Range::greater_than(0))
      .add_float_list(p + "betas", d.betas, "Adam's (beta1, beta2)", Range::between(0, 0.999999), Length::exactly(2))
      .add_int(p + "niter", d.niter, "linear_decay: epochs at the base LR", Range::at_least(0))
      .add_int(p + "niter_decay", d.niter_decay, "linear_decay: epochs of linear decay to 0", Range::at_least(1))
      .add_check(p + "surface_fraction + uniform_fraction <= 1", [p](const Config& c) {
        const double sf = c.get_float(p + "surface_fraction"), uf = c.get_float(p + "uniform_fraction");
        if (sf + uf > 1 + 1e-9)
          throw Error("keys '" + p + "surface_fraction' = " + value_to_string(sf) + " and '" + p +
                      "uniform_fraction' = " + value_to_string(uf) + " sum to more than 1");
      })
      .add_check(p + "lr_steps increasing", [p](const Config& c) {
        const auto& steps = c.get_int_list(p + "lr_steps");
        for (size_t i = 1; i < steps.size(); ++i)
          if (steps[i] <= steps[i - 1])
            throw Error("key '" + p + "lr_steps' = " + value_to_string(steps) + ": expected increasing epochs");
      })
      .add_check(p + "epochs within niter + niter_decay", [p](const Config& c) {
        // pix2pixHD's decay reaches LR 0 after niter + niter_decay epochs: more
        // epochs would train without changing a weight. A max_iters stage is
        // checked by the trainer, which knows the batches per epoch.
        if (!c.get_bool(p + "enabled") || c.get_string(p + "schedule") != "linear_decay" ||
            c.get_int(p + "max_iters") > 0)
          return;
        const int64_t epochs = c.get_int(p + "epochs"), niter = c.get_int(p + "niter"),
                      decay = c.get_int(p + "niter_decay");
        if (epochs > niter + decay)
          throw Error("key '" + p + "epochs' = " + std::to_string(epochs) + " is more than '" + p + "niter' + '" + p +
                      "niter_decay' = " + std::to_string(niter) + " + " + std::to_string(decay) + " = " +
                      std::to_string(niter + decay) + ": the linear_decay LR is 0 from epoch " +
                      std::to_string(niter + decay + 1) + " on, so the last " + std::to_string(epochs - niter - decay) +
                      " epoch(s) would change no weight; raise niter (epochs at the full LR) or niter_decay, or "
                      "lower epochs");
      });
}

}  // namespace

void declare_train_keys(Schema& s) {
  s.add_string("train.work_dir", "", "run folder (config.yaml, checkpoints/, logs/, tb/, meshes/); "" = "
                                     "experiments/<config file name>")
      .add_int("train.checkpoint_period", 1000, "save a checkpoint every N iterations (and at each stage end); 0 = "
                                                 "stage ends only", Range::at_least(0))
      .add_int("train.keep_checkpoints", 3, "newest checkpoint files kept; 0 = all", Range::at_least(0))
      .add_int("train.log_period", 20, "log losses (text, metrics.jsonl, TensorBoard) every N iterations",
               Range::at_least(1))
      .add_int("train.val_period", 1000, "validate every N iterations (and at each stage end); 0 = stage ends only",
               Range::at_least(0))
      .add_bool("train.memory_check", true, "before the first step, estimate each stage's peak memory (a forward "
                                             "and backward pass of 1 and 2 images) and refuse a run that cannot fit")
      .add_float("train.memory_limit_gib", 0.0, "the most resident memory (GiB) a training process may reach; 0 = "
                                                "what the machine (or its memory cgroup) has available at start",
                 Range::at_least(0))
      .add_int("train.dist_timeout", 60, "distributed runs: seconds for the rendezvous, each collective and a "
                                         "lost rank to be noticed", Range::at_least(1))
      .add_string("train.dist_backend", "auto", "distributed runs: c10d backend (auto = nccl on cuda where built, "
                                                "else gloo)", {"auto", "gloo", "nccl"});
  // FACTS.md: RMSprop 1e-3, warm-up 1e-4 -> 1e-3 over the first epoch, x0.1 at
  // epoch 10, 30 epochs; batch 12 (base) and 24 (fine); pix2pixHD: Adam 2e-4,
  // betas (0.5, 0.999), constant then linear decay (its defaults: 100 + 100
  // epochs, batch 1).
  declare_stage_keys(s, "base", "f_base",
                     {true, 30, 12, 5000, "rmsprop", "warmup_step", 1e-3, 1e-4, 1.0, {10}, 0.1, {0.9, 0.999}, 100, 100});
  declare_stage_keys(s, "fine", "f_fine",
                     {true, 30, 24, 5000, "rmsprop", "warmup_step", 1e-3, 1e-4, 1.0, {10}, 0.1, {0.9, 0.999}, 100, 100});
  declare_stage_keys(s, "normals", "f_norm (pix2pixHD normal nets)",
                     {true, 200, 1, 0, "adam", "linear_decay", 2e-4, 2e-4, 0.0, {}, 0.1, {0.5, 0.999}, 100, 100});
  // The SDF stages only: the normal nets (8-64 channels, instance norm) ran
  // slower under bfloat16 autocast on the CPU than in float32.
  for (const std::string stage : {"base", "fine"})
    s.add_string("train." + stage + ".precision", "fp32",
                 "compute precision of the " + stage +
                     " stage's forward and backward: fp32; bf16 (bfloat16 autocast of the convolutions and "
                     "matrix products; weights, optimizer, norms and loss stay float32; needs AVX512-BF16 on "
                     "a CPU); auto (bf16 where the CPU has AVX512-BF16, else fp32; fp32 on CUDA)",
                 {"fp32", "bf16", "auto"});
}

void declare_model_keys(Schema& s) {
  // FACTS.md 1: f_base 4 stacks of depth-2 hourglasses, 64/128/256 channels,
  // GroupNorm(32), MLP 257-1024-512-256-128-1; f_fine the same head on a
  // shallow encoder; f_norm pix2pixHD LocalEnhancers (ngf 32, 4 global
  // downsamplings, 9 global and 3 local blocks).
  const std::vector<int64_t> mlp{1024, 512, 256, 128};
  s.add_string("model.type", "sdf", "sdf: the hierarchical SDF of the paper; occupancy: PIFu's occupancy baseline",
               {"sdf", "occupancy"})
      .add_string("model.fine_target", "paper",
                  "paper: f_fine learns d - box5(d), composed box5(base) + fine; released: it learns (gt - base "
                  "prediction) / 0.001, composed base + 0.001 fine (the released factor, read consistently)",
                  {"paper", "released"})
      .add_int("model.box_size", 5, "k of the k^3 mean filter of eq. 2", Range::at_least(1))
      .add_string("model.interpolation", "bilinear",
                  "how f_base, f_fine and the occupancy net read their feature maps at a point: bilinear (the "
                  "released code; the surface kinks along every feature cell) or bicubic (smooth across cells)",
                  {"bilinear", "bicubic"})
      .add_int("model.base.num_stacks", 4, "hourglass stacks of f_base", Range::between(1, 8))
      .add_int("model.base.hg_depth", 2, "recursion depth of each hourglass", Range::between(1, 6))
      .add_int("model.base.input_downsample", 1,
               "f_base (and the occupancy net) see the input area-averaged by this factor: 1 = data.resolution "
               "(the paper); 2 halves the image for the large-scale network",
               Range::between(1, 8))
      .add_string("model.base.blend", "features",
                  "what f_base's (and the occupancy net's) bilinear read blends: features (the released code: the "
                  "head decodes the blend of the four nearest cells' features) or predictions (the head decodes "
                  "each cell's features and the four predictions are blended: no ripple inside a cell, the head runs "
                  "4x; needs model.interpolation: bilinear)",
                  {"features", "predictions"})
      .add_int("model.base.feature_blur", 0,
               "passes of a 3x3 binomial blur over f_base's (and the occupancy net's) feature maps before they are "
               "read: 0 = none (the paper); 1 removes the pattern that alternates from cell to cell",
               Range::between(0, 4))
      .add_int("model.base.global_code", 0,
               "channels of a global code appended to every cell of f_base's (and the occupancy net's) feature "
               "maps: the map pooled to 4 x 4, a linear layer and a leaky ReLU (not in the paper; what the whole "
               "image says, for points it does not show); 0 = none (the paper)",
               Range::between(0, 1024))
      .add_string("model.base.down", "ave_pool",
                  "the stem's second halving: ave_pool (released; output stride 4) or none (stride 2)",
                  {"ave_pool", "none"})
      .add_int("model.base.stem_channels", 64, "channels of the stem conv7x7", Range::at_least(1))
      .add_int("model.base.mid_channels", 128, "channels of the stem's ConvBlocks", Range::at_least(1))
      .add_int("model.base.features", 256, "feature channels of every stack", Range::at_least(1))
      .add_int("model.base.norm_groups", 32, "GroupNorm groups (divides every channel count)", Range::at_least(1))
      .add_int_list("model.base.mlp", mlp, "hidden widths of the MLP head (input features+1, output 1)",
                    Range::at_least(1), Length::at_least(1))
      .add_int("model.fine.stem_channels", 64, "channels of f_fine's conv7x7", Range::at_least(1))
      .add_int("model.fine.mid_channels", 128, "channels of f_fine's middle blocks", Range::at_least(1))
      .add_int("model.fine.features", 256, "feature channels of f_fine", Range::at_least(1))
      .add_int("model.fine.norm_groups", 32, "GroupNorm groups of f_fine", Range::at_least(1))
      .add_int_list("model.fine.mlp", mlp, "hidden widths of f_fine's MLP head", Range::at_least(1),
                    Length::at_least(1))
      .add_int("model.normals.resolution", 512,
               "image size the normal nets see (inputs and targets are area-downsampled to it); 512 = the paper",
               Range::at_least(16))
      .add_int("model.normals.ngf", 32, "generator width of the pix2pixHD normal nets", Range::at_least(1))
      .add_int("model.normals.n_downsample_global", 4, "downsamplings of the global generator", Range::between(1, 8))
      .add_int("model.normals.n_blocks_global", 9, "residual blocks of the global generator", Range::at_least(0))
      .add_int("model.normals.n_blocks_local", 3, "residual blocks of the local enhancer", Range::at_least(0))
      .add_int("model.normals.ndf", 64, "discriminator width", Range::at_least(1))
      .add_int("model.normals.num_d", 2, "discriminator scales", Range::between(1, 4))
      .add_int("model.normals.n_layers_d", 3, "layers per discriminator", Range::between(1, 6))
      .add_bool("model.normals.gan", true,
                "train the normal nets as pix2pixHD does, with multi-scale discriminators (LSGAN + feature "
                "matching); false: L1 (+ VGG) regression only, about twice as fast")
      .add_float("model.normals.lambda_feat", 10.0, "weight of the feature-matching loss", Range::at_least(0))
      .add_float("model.normals.lambda_l1", 10.0, "weight of the L1 loss to the ground-truth normal map",
                 Range::at_least(0))
      .add_float("model.normals.lambda_vgg", 0.0,
                 "weight of the VGG19 perceptual loss (0 = off; needs model.normals.vgg_weights)", Range::at_least(0))
      .add_string("model.normals.vgg_weights", "",
                  "torchvision VGG19 state dict file (.pth) for the perceptual loss; nothing is downloaded")
      .add_string("model.carving.kernel", "sobel", "7x7 kernel of the normal carving: sobel (paper) or sign_ramp "
                  "(released code)", {"sobel", "sign_ramp"})
      .add_float("model.carving.gain", models_carving_released_gain(),
                 "surface shift per unit of normal divergence (cube units^2, any map resolution); the default is "
                 "the released 0.0005 per kernel unit at 512 px",
                 Range::at_least(0))
      .add_float("model.carving.erosion_radius", models_carving_released_radius(),
                 "erosion radius of the carving's face mask (cube units; the released 7 px at 512)", Range::at_least(0))
      .add_float("model.carving.blur_radius", models_carving_released_radius(),
                 "blur radius of the carving's face mask (cube units; the released 7 px at 512)", Range::at_least(0))
      .add_bool("model.carving.residual", false,
                "carve with the predicted normal maps minus the uncarved surface's own (rendered) maps, so the "
                "surface moves toward the predicted normals instead of taking their detail on top of its own "
                "(not in the paper; false = the paper's d + N * G)");
}

const Schema& rafare_schema() {
  static const Schema schema = [] {
    Schema s;
    declare_runtime_keys(s);
    declare_data_keys(s);
    declare_train_keys(s);
    declare_model_keys(s);
    return s;
  }();
  return schema;
}

}  // namespace rafare

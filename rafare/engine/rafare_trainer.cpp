#include "rafare/engine/rafare_trainer.h"

#include <torch/autograd.h>
#include <torch/cuda.h>
#include <torch/optim/optimizer.h>

#include <ATen/CPUGeneratorImpl.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>

#include "rafare/core/config.h"
#include "rafare/core/error.h"
#include "rafare/core/fingerprint.h"
#include "rafare/core/version.h"
#include "rafare/data/pair_dataset_config.h"
#include "rafare/dist/dist_group.h"
#include "rafare/engine/dist_sync_hook.h"
#include "rafare/engine/hooks.h"
#include "rafare/engine/model_bundle.h"
#include "rafare/engine/tensor_memory.h"
#include "rafare/geometry/grid.h"
#include "rafare/geometry/marching_cubes.h"
#include "rafare/geometry/mesh_io.h"
#include "rafare/nn/gan_losses.h"
#include "rafare/nn/init_weights.h"
#include "rafare/nn/mixed_precision.h"

namespace fs = std::filesystem;

namespace rafare {

struct RafareTrainer::StageData {
  StageConfig config;
  nn::Precision precision = nn::Precision::kFloat32;  // config.precision resolved for this device and CPU
  std::unique_ptr<PairDataset> dataset;
  std::unique_ptr<PairDataLoader> loader;
  int64_t loader_epoch = -1;  // the epoch the loader is in, -1 = not started
  int64_t loader_pos = 0;     // batches taken from it in that epoch
};

namespace {

std::vector<at::Tensor> parameters_of(std::initializer_list<torch::nn::Module*> modules) {
  std::vector<at::Tensor> p;
  for (auto* m : modules)
    for (auto& t : m->parameters()) p.push_back(t);
  return p;
}

PairBatch to_device(PairBatch b, const torch::Device& d, at::ScalarType dtype) {
  if (d.is_cpu() && dtype == at::kFloat) return b;
  for (at::Tensor* t : {&b.input, &b.image, &b.mask, &b.parsing, &b.points, &b.sdf, &b.sdf_box, &b.normal_front,
                        &b.normal_back, &b.calib})
    if (t->defined()) *t = t->is_floating_point() ? t->to(d, dtype) : t->to(d);
  return b;
}

torch::Device parse_device(const std::string& s) {
  try {
    return torch::Device(s);
  } catch (const std::exception& e) {
    throw Error("runtime.device = '" + s + "': " + e.what());
  }
}

}  // namespace

RafareTrainer::RafareTrainer(const Config& config, RafareTrainerExtras extras)
    : TrainerBase([&] {
        TrainerOptions o;
        o.work_dir = resolve_work_dir(config);
        o.seed = static_cast<uint64_t>(config.get_int("runtime.seed"));
        o.config_yaml = config.to_yaml();
        o.keep_checkpoints = config.get_int("train.keep_checkpoints");
        o.deterministic = config.get_bool("runtime.deterministic");
        return o;
      }()),
      model_(model_config_from(config)),
      train_(train_config_from(config)),
      extras_(extras),
      device_(parse_device(config.get_string("runtime.device"))),
      dtype_(config.get_string("runtime.dtype") == "float64" ? at::kDouble : at::kFloat),
      work_dir_(resolve_work_dir(config)) {
  if (device_.is_cuda() && !torch::cuda::is_available())
    throw Error("runtime.device = '" + config.get_string("runtime.device") +
                "' but this LibTorch has no CUDA device (valid here: cpu)");
  const uint64_t seed = options().seed;
  auto enabled = [&](const std::string& name) {
    for (auto& s : train_.stages)
      if (s.name == name) return true;
    return false;
  };
  if (enabled("base") || enabled("fine")) build_base();
  if (enabled("fine")) {
    if (model_.type == "occupancy") throw Error("train.fine.enabled: the fine stage needs model.type = sdf");
    build_fine();
  }
  if (enabled("normals")) {
    build_normal_nets();
    if (model_.normals_gan) {
      disc_front_ = nn::MultiscaleDiscriminator(nn::MultiscaleDiscriminatorOptions(model_.discriminator).seed(seed + 4));
      disc_back_ = nn::MultiscaleDiscriminator(nn::MultiscaleDiscriminatorOptions(model_.discriminator).seed(seed + 5));
      disc_front_->to(device_, dtype_);
      disc_back_->to(device_, dtype_);
    }
    if (model_.lambda_vgg > 0) {
      vgg_ = nn::VGGLoss(nn::VGGLossOptions().enabled(true).lambda(model_.lambda_vgg));
      std::map<std::string, at::Tensor> weights;
      for (auto& [k, v] : read_torch_state_dict(model_.vgg_weights)) weights.emplace(k, v);
      try {
        vgg_->load_torchvision_state_dict(weights);
      } catch (const Error& e) {
        throw Error("model.normals.vgg_weights = '" + model_.vgg_weights + "': " + e.what());
      }
      vgg_->to(device_, dtype_);
    }
  }

  const auto workers = static_cast<size_t>(config.get_int("data.num_workers"));
  workers_ = workers;
  const int world = extras_.dist ? extras_.dist->world_size() : 1;
  const LoaderShard shard{static_cast<size_t>(extras_.dist ? extras_.dist->rank() : 0), static_cast<size_t>(world)};
  for (const StageConfig& sc : train_.stages) {
    if (sc.batch_size % world != 0)
      throw Error("train." + sc.name + ".batch_size = " + std::to_string(sc.batch_size) +
                  " is the global batch and must divide by the world size " + std::to_string(world) +
                  " (each rank takes batch_size / world)");
    if ((sc.batch_size / world) % sc.accumulate != 0)
      throw Error("train." + sc.name + ".accumulate = " + std::to_string(sc.accumulate) + " does not divide the " +
                  std::to_string(sc.batch_size / world) + " images each rank takes per step (train." + sc.name +
                  ".batch_size = " + std::to_string(sc.batch_size) + " over " + std::to_string(world) +
                  " process(es)); pick a divisor");
    auto d = std::make_unique<StageData>();
    d->config = sc;
    d->precision = resolve_precision(sc, train_.device, nn::cpu_has_bf16());
    const PairDatasetOptions o = stage_dataset_options(config, sc);
    d->dataset = std::make_unique<PairDataset>(o);
    d->loader = std::make_unique<PairDataLoader>(make_data_loader(
        *d->dataset, static_cast<size_t>(sc.batch_size / world), workers, true, seed + 17, true, shard));
    if (d->loader->batches_per_epoch() == 0)
      throw Error("train." + sc.name + ".batch_size = " + std::to_string(sc.batch_size) + " is more than the " +
                  std::to_string(*d->dataset->size()) + " sample(s) of split '" +
                  config.get_string("data.train_split") + "' in data.root = '" + config.get_string("data.root") +
                  "' (a step takes a full batch); lower the batch size or use a larger dataset");
    const auto ipe = static_cast<int64_t>(d->loader->batches_per_epoch());
    Stage stage;
    stage.name = sc.name;
    stage.iters_per_epoch = ipe;
    stage.max_iters = sc.iterations(ipe);
    LrSchedule(sc.schedule).check_covers(stage.max_iters, ipe, "train." + sc.name + ".");
    if (sc.precision != "fp32")
      stage.notes.push_back("precision " + sc.precision + ": " +
                            (d->precision == nn::Precision::kBFloat16
                                 ? std::string("bfloat16 autocast (weights, optimizer, norms and loss in float32)")
                                 : std::string("float32 (no AVX512-BF16 on this CPU, or not a CPU)")));
    if (sc.name == "base") {
      stage.optimizers.push_back({"net", make_optimizer(sc, parameters_of({base_net()})), LrSchedule(sc.schedule)});
    } else if (sc.name == "fine") {
      stage.optimizers.push_back({"net", make_optimizer(sc, parameters_of({fine_.get()})), LrSchedule(sc.schedule)});
    } else {
      stage.notes.push_back(vgg_ ? "VGG19 perceptual loss on: lambda " + std::to_string(model_.lambda_vgg) +
                                       ", weights " + model_.vgg_weights
                                 : std::string("VGG19 perceptual loss off (model.normals.lambda_vgg = 0; it needs "
                                               "model.normals.vgg_weights, a torchvision VGG19 state dict)"));
      stage.optimizers.push_back(
          {"G", make_optimizer(sc, parameters_of({normal_front_.get(), normal_back_.get()})), LrSchedule(sc.schedule)});
      if (disc_front_)
        stage.optimizers.push_back(
            {"D", make_optimizer(sc, parameters_of({disc_front_.get(), disc_back_.get()})), LrSchedule(sc.schedule)});
      else
        stage.notes.push_back("no discriminators (model.normals.gan = false): L1 regression of the normal maps");
    }
    if (sc.uniform_fraction > 0 || sc.surface_fraction > 0) {
      const int64_t budget = o.mesh_cache_mb();
      stage.notes.push_back(
          "uniform / surface points: each of the " + std::to_string(*d->dataset->size()) +
          " training samples' mesh and exact-distance structures (about 400 bytes a triangle) are kept " +
          (budget < 0 ? std::string("for the run (data.mesh_cache_mb = -1: no budget)")
                      : "up to data.mesh_cache_mb = " + std::to_string(budget) + " MiB, the rest built at each use"));
    }
    if (sc.accumulate > 1)
      stage.notes.push_back("gradient accumulation: " + std::to_string(sc.accumulate) + " micro-batches of " +
                            std::to_string(sc.batch_size / world / sc.accumulate) + " image(s) per step");
    add_stage(std::move(stage));
    data_[sc.name] = std::move(d);
  }
  PairDatasetOptions vo = pair_dataset_options_from_config(config, config.get_string("data.val_split"));
  val_set_ = std::make_unique<PairDataset>(vo);

  if (extras_.dist) check_ranks_agree(config);
  const bool writer = !extras_.dist || extras_.dist->rank() == 0;
  if (extras_.hooks) {
    register_hook(std::make_shared<LRHook>());
    if (writer) {
      register_hook(std::make_shared<LoggingHook>(train_.log_period));
      register_hook(std::make_shared<TensorBoardHook>(train_.log_period));
      if (extras_.progress) register_hook(std::make_shared<ProgressBarHook>(train_.log_period));
      register_hook(std::make_shared<CheckpointHook>(train_.checkpoint_period));
      register_hook(std::make_shared<ValidationHook>(train_.val_period));
    }
  }
  if (extras_.dist)
    register_hook(std::make_shared<DistSyncHook>(extras_.dist, train_.checkpoint_period, train_.val_period));
}

void RafareTrainer::check_ranks_agree(const Config& config) {
  std::string ids;
  const PairDataset& train_set = *data_.begin()->second->dataset;
  for (const auto& id : train_set.ids()) ids += id + ",";
  extras_.dist->check_same(
      {{"config (hash of the resolved YAML)", fingerprint(options().config_yaml)},
       {"training data (" + std::to_string(train_set.ids().size()) + " samples of " + config.get_string("data.root") +
            ", hash of their ids)",
        fingerprint(ids)},
       {"code version (git revision at configure time)", git_revision()}},
      "the start of training");
}

void RafareTrainer::sync_gradients(torch::optim::Optimizer& opt, const std::string& what) {
  if (!extras_.dist) return;
  std::vector<at::Tensor> grads;
  for (auto& group : opt.param_groups())
    for (auto& p : group.params())
      if (p.grad().defined()) grads.push_back(p.grad());
  extras_.dist->allreduce_mean(grads, what + " of stage '" + stage().name + "', iteration " +
                                          std::to_string(stage_iter() + 1));
}

std::map<std::string, double> RafareTrainer::mean_losses(std::map<std::string, double> losses) {
  if (!extras_.dist) return losses;
  std::vector<double> v;
  for (const auto& [k, x] : losses) v.push_back(x);
  v = extras_.dist->allreduce_mean(v, "the loss allreduce of stage '" + stage().name + "', iteration " +
                                          std::to_string(stage_iter() + 1));
  size_t i = 0;
  for (auto& [k, x] : losses) x = v[i++];
  return losses;
}

RafareTrainer::~RafareTrainer() = default;

void RafareTrainer::build_base() {
  const uint64_t seed = options().seed;
  if (model_.type == "occupancy") {
    occupancy_ = models::OccupancyNet(model_.occupancy);
    nn::init_weights(*occupancy_, seed);
    occupancy_->to(device_, dtype_);
  } else {
    base_ = models::BaseSdfNet(model_.base);
    nn::init_weights(*base_, seed);
    base_->to(device_, dtype_);
  }
}

void RafareTrainer::build_fine() {
  fine_ = models::FineSdfNet(model_.fine);
  nn::init_weights(*fine_, options().seed + 1);
  fine_->to(device_, dtype_);
}

void RafareTrainer::build_normal_nets() {
  const uint64_t seed = options().seed;
  normal_front_ = nn::LocalEnhancer(nn::LocalEnhancerOptions(model_.normal_net).seed(seed + 2));
  normal_back_ = nn::LocalEnhancer(nn::LocalEnhancerOptions(model_.normal_net).seed(seed + 3));
  normal_front_->to(device_, dtype_);
  normal_back_->to(device_, dtype_);
}

std::vector<std::string> RafareTrainer::carry_modules(const std::vector<std::string>& names) {
  auto named = [&](const char* n) { return std::find(names.begin(), names.end(), n) != names.end(); };
  std::vector<std::string> carried;
  std::vector<torch::nn::Module*> built;
  if (named("base") && !base_net()) {
    build_base();
    built.push_back(base_net());
    carried.emplace_back("base");
  }
  // f_fine reads f_base's features: without a base it cannot be used.
  if (named("fine") && !fine_ && model_.type != "occupancy" && base_net()) {
    build_fine();
    built.push_back(fine_.get());
    carried.emplace_back("fine");
  }
  if ((named("normal_front") || named("normal_back")) && !normal_front_) {
    build_normal_nets();
    built.push_back(normal_front_.get());
    built.push_back(normal_back_.get());
    carried.emplace_back("normal_front");
    carried.emplace_back("normal_back");
  }
  for (torch::nn::Module* m : built) {
    m->eval();
    for (auto& p : m->parameters()) p.set_requires_grad(false);
  }
  return carried;
}

void RafareTrainer::prepare_resume(const CheckpointFile& checkpoint) {
  carry_modules(checkpoint.module_names());
}

models::PixelAlignedNetImpl* RafareTrainer::base_net() {
  if (occupancy_) return occupancy_.get();
  return base_ ? base_.get() : nullptr;
}

std::map<std::string, torch::nn::Module*> RafareTrainer::checkpoint_modules() {
  std::map<std::string, torch::nn::Module*> m;
  if (base_net()) m["base"] = base_net();
  if (fine_) m["fine"] = fine_.get();
  if (normal_front_) {
    m["normal_front"] = normal_front_.get();
    m["normal_back"] = normal_back_.get();
  }
  if (disc_front_) {
    m["disc_front"] = disc_front_.get();
    m["disc_back"] = disc_back_.get();
  }
  return m;
}

void RafareTrainer::begin_stage() {
  // A later stage starts from the earlier stages' weights (they live in the
  // same modules) and freezes them: f_fine's released target reads f_base.
  const std::string& name = stage().name;
  // The earlier stages' training data are done with: their loaders and
  // datasets go, and with them their caches (decoded samples, the meshes of
  // uniform points: gigabytes on the embedded data).
  for (int64_t i = 0; i < stage_index(); ++i) {
    StageData& done = *data_.at(stages()[static_cast<size_t>(i)].name);
    done.loader.reset();
    done.dataset.reset();
  }
  if (extras_.dist) {
    // Every rank starts the stage from rank 0's weights and buffers (whatever
    // each loaded: a resume, --load-from, its own initialisation).
    std::vector<at::Tensor> tensors;
    for (auto& [module_name, m] : checkpoint_modules()) {
      for (auto& p : m->parameters()) tensors.push_back(p.detach());
      for (auto& b : m->buffers()) tensors.push_back(b);
    }
    torch::NoGradGuard no_grad;
    extras_.dist->broadcast(tensors, "the weight broadcast at the start of stage '" + name + "'");
  }
  if (base_net()) {
    const bool train_base = name == "base";
    base_net()->train(train_base);
    for (auto& p : base_net()->parameters()) p.set_requires_grad(train_base);
  }
}

PairBatch RafareTrainer::next_batch(StageData& d) {
  // The batch of (epoch(), batch_in_epoch()) whatever happened before: after a
  // resume the loader restarts that epoch (same seeded order) and skips ahead.
  const int64_t e = epoch(), b = batch_in_epoch();
  if (d.loader_epoch != e || d.loader_pos > b) {
    d.loader->start_epoch(e);
    d.loader_epoch = e;
    d.loader_pos = 0;
  }
  while (d.loader_pos < b) {
    if (!d.loader->next()) throw Error("internal: loader ran out while skipping to batch " + std::to_string(b));
    ++d.loader_pos;
  }
  auto batch = d.loader->next();
  if (!batch) throw Error("internal: loader of stage '" + d.config.name + "' ran out at batch " + std::to_string(b));
  ++d.loader_pos;
  return to_device(std::move(*batch), device_, dtype_);
}

std::map<std::string, double> RafareTrainer::run_step() {
  StageData& d = *data_.at(stage().name);
  const PairBatch b = next_batch(d);
  std::vector<PairBatch> parts;
  const int64_t k = d.config.accumulate, n = b.size() / k;
  if (k == 1) parts.push_back(b);
  else
    for (int64_t i = 0; i < k; ++i) parts.push_back(slice_batch(b, i * n, (i + 1) * n));
  if (d.config.name == "base") return mean_losses(step_base(stage(), parts));
  if (d.config.name == "fine") return mean_losses(step_fine(stage(), parts));
  return mean_losses(step_normals(stage(), parts));
}

namespace {

void clear_gradients(const std::map<std::string, torch::nn::Module*>& modules) {
  for (auto& [name, m] : modules)
    for (auto& p : m->parameters()) p.mutable_grad() = at::Tensor();
}

}  // namespace

std::vector<StageMemoryEstimate> RafareTrainer::estimate_memory() {
  if (!device_.is_cpu()) return {};
  TensorMemoryMeter::install();
  const auto modules = checkpoint_modules();
  // What the probes may change, put back afterwards: buffers (GroupNorm has
  // none, but a BatchNorm's running statistics would move), the torch RNG,
  // gradients and train/eval modes (begin_stage sets those at each stage).
  std::vector<std::pair<at::Tensor, at::Tensor>> buffers;
  for (auto& [name, m] : modules)
    for (auto& b : m->buffers()) buffers.emplace_back(b, b.clone());
  auto gen = at::detail::getDefaultCPUGenerator();
  const at::Tensor rng = gen.get_state();
  std::vector<std::pair<at::Tensor, bool>> requires_grad;
  for (auto& [name, m] : modules)
    for (auto& p : m->parameters()) requires_grad.emplace_back(p, p.requires_grad());

  std::vector<StageMemoryEstimate> out;
  probing_ = true;
  try {
    for (size_t i = static_cast<size_t>(stage_index()); i < stages().size(); ++i) {
      Stage& st = stages()[i];
      StageData& d = *data_.at(st.name);
      const StageConfig& sc = d.config;
      const int world = extras_.dist ? extras_.dist->world_size() : 1;
      // Two of the stage's training images (the first twice in a one-image
      // split), loaded as the loader loads them.
      const size_t n = *d.dataset->size();
      std::vector<PairSample> samples{d.dataset->load(0, 0), d.dataset->load(n > 1 ? 1 : 0, 0)};
      const PairBatch one = to_device(collate({samples[0]}), device_, dtype_);
      const PairBatch two = to_device(collate(samples), device_, dtype_);
      if (base_net())
        for (auto& p : base_net()->parameters()) p.set_requires_grad(st.name == "base");
      auto probe = [&](const PairBatch& b) {
        clear_gradients(modules);
        const int64_t before = TensorMemoryMeter::current_bytes();
        TensorMemoryMeter::reset_peak();
        if (st.name == "base") step_base(st, {b});
        else if (st.name == "fine") step_fine(st, {b});
        else step_normals(st, {b});
        const int64_t used = TensorMemoryMeter::peak_bytes() - before;
        clear_gradients(modules);
        return used;
      };
      const int64_t p1 = probe(one), p2 = probe(two);
      StageMemoryEstimate e;
      e.stage = st.name;
      e.rank_batch = sc.batch_size / world;
      e.accumulate = sc.accumulate;
      e.per_image_bytes = std::max<int64_t>(0, p2 - p1);
      e.fixed_bytes = std::max<int64_t>(0, p1 - e.per_image_bytes);
      // RMSprop keeps one tensor per weight (square_avg), Adam and AdamW two; a
      // resumed optimizer already holds its state.
      const int64_t per_weight = sc.optimizer == "adam" || sc.optimizer == "adamw" ? 2 : 1;
      int64_t largest = 0;
      for (auto& o : st.optimizers) {
        const bool fresh = o.optimizer->state().empty();
        for (auto& group : o.optimizer->param_groups())
          for (auto& p : group.params()) {
            const auto b = static_cast<int64_t>(p.nbytes());
            if (fresh) e.optimizer_bytes += per_weight * b;
            e.gradient_bytes += b;
            largest = std::max(largest, b);
          }
      }
      e.step_temporary_bytes = 2 * largest;
      e.loader_bytes_per_image = one.nbytes();
      // The step's batch and the loader's: LibTorch's default max_jobs is 2
      // batches per worker in flight.
      e.loader_batches = 1 + 2 * static_cast<int64_t>(workers_);
      e.resolution_key = st.name == "normals" ? "model.normals.resolution" : "data.resolution";
      e.has_points = st.name != "normals";
      out.push_back(e);
    }
  } catch (...) {
    probing_ = false;
    throw;
  }
  probing_ = false;
  clear_gradients(modules);
  {
    torch::NoGradGuard no_grad;
    for (auto& [b, saved] : buffers) b.copy_(saved);
  }
  for (auto& [p, r] : requires_grad) p.set_requires_grad(r);
  gen.set_state(rng);
  return out;
}

namespace {
// The net's predictions at the batch's points, filter and query under
// `precision`'s autocast, returned in full precision for the loss.
std::vector<at::Tensor> predict(models::PixelAlignedNetImpl& net, const PairBatch& b, nn::Precision precision) {
  std::vector<at::Tensor> preds;
  {
    nn::AutocastScope amp(precision, b.input.device().type());
    net.filter(b.input);
    preds = net.query(b.points, b.calib);
  }
  for (auto& p : preds) p = nn::to_full_precision(p);
  return preds;
}

// A micro-batch's share of the step's loss: of K equal parts each mean loss
// counts 1/K, so the summed gradients are the whole batch's.
at::Tensor share(const at::Tensor& loss, size_t parts) {
  return parts == 1 ? loss : loss / static_cast<double>(parts);
}
}  // namespace

at::Tensor RafareTrainer::with_injection(at::Tensor loss) {
  const auto& f = extras_.inject_nonfinite;
  if (f && !probing_ && f->stage == stage().name && f->iteration == stage_iter() + 1) return loss + f->value;
  return loss;
}

std::map<std::string, double> RafareTrainer::step_base(Stage& st, const std::vector<PairBatch>& parts) {
  auto* net = base_net();
  auto& opt = *st.optimizers[0].optimizer;
  const StageConfig& sc = data_.at(st.name)->config;
  opt.zero_grad();
  double total = 0;
  const nn::Precision precision = data_.at(st.name)->precision;
  for (const PairBatch& b : parts) {
    const std::vector<at::Tensor> preds = predict(*net, b, precision);
    const at::Tensor loss = with_injection(
        model_.type == "occupancy"
            ? models::occupancy_loss(preds, b.sdf)
            : models::sdf_loss(preds, b.sdf,
                               models::SdfLossOptions().kind(models::parse_sdf_loss(sc.loss)).truncation(sc.truncation)));
    share(loss, parts.size()).backward();
    total += loss.item<double>();
  }
  if (probing_) return {};
  sync_gradients(opt, "the gradient allreduce");
  opt.step();
  return {{"loss", total / static_cast<double>(parts.size())}};
}

std::map<std::string, double> RafareTrainer::step_fine(Stage& st, const std::vector<PairBatch>& parts) {
  auto& opt = *st.optimizers[0].optimizer;
  const StageConfig& sc = data_.at(st.name)->config;
  const nn::Precision precision = data_.at(st.name)->precision;
  fine_->train();
  opt.zero_grad();
  double total = 0;
  for (const PairBatch& b : parts) {
    at::Tensor base_pred;
    if (model_.hierarchy.fine_target() == models::FineTarget::kReleasedResidual) {
      torch::NoGradGuard no_grad;
      base_net()->filter(b.input);
      base_pred = base_net()->query(b.points, b.calib).back();
    }
    const at::Tensor target = models::fine_target(b.sdf, b.sdf_box, base_pred, model_.hierarchy);
    const std::vector<at::Tensor> preds = predict(*fine_, b, precision);
    const at::Tensor loss = with_injection(
        models::sdf_loss(preds, target, models::SdfLossOptions().kind(models::parse_sdf_loss(sc.loss))));
    share(loss, parts.size()).backward();
    total += loss.item<double>();
  }
  if (probing_) return {};
  sync_gradients(opt, "the gradient allreduce");
  opt.step();
  return {{"loss", total / static_cast<double>(parts.size())}};
}

// The normal nets' view of a batch: image, normal maps and face mask at
// model.normals.resolution (area averages; the mask kept where mostly face).
PairBatch normal_view(const PairBatch& in, int64_t r) {
  if (in.image.size(-1) == r && in.image.size(-2) == r) return in;
  PairBatch b = in;
  const std::vector<int64_t> size{r, r};
  b.image = at::adaptive_avg_pool2d(in.image, size);
  b.normal_front = at::adaptive_avg_pool2d(in.normal_front, size);
  b.normal_back = at::adaptive_avg_pool2d(in.normal_back, size);
  b.mask = (at::adaptive_avg_pool2d(in.mask, size) > 0.5).to(in.mask.scalar_type());
  return b;
}

std::map<std::string, double> RafareTrainer::step_normals(Stage& st, const std::vector<PairBatch>& parts) {
  const bool gan = static_cast<bool>(disc_front_);
  auto& opt_g = *st.optimizers[0].optimizer;
  const int64_t n_layers = model_.discriminator.n_layers();
  const double k = static_cast<double>(parts.size());
  std::vector<PairBatch> views;
  for (const PairBatch& p : parts) views.push_back(normal_view(p, model_.normal_resolution));
  // The masked L1 is normalised by the face pixels of the whole step: over
  // ranks (their mean) and micro-batches (1/K each), so that the mean of the
  // parts' losses is the global batch's loss and their summed, rank-averaged
  // gradient its gradient.
  std::optional<double> l1_denominator;
  if (collective() || parts.size() > 1) {
    double count = 0;
    for (const PairBatch& b : views) count += b.mask.sum().item<double>() * static_cast<double>(b.normal_front.size(1));
    if (collective())
      count = extras_.dist->allreduce_mean(std::vector<double>{count}, "the face-pixel count of stage 'normals', "
                                                                      "iteration " + std::to_string(stage_iter() + 1))[0];
    l1_denominator = count / k;
  }
  opt_g.zero_grad();
  if (gan) st.optimizers[1].optimizer->zero_grad();
  double total = 0, g_gan_sum = 0, fm = 0, l1 = 0, dl = 0, vgg = 0;
  struct Side {
    nn::LocalEnhancer& g;
    nn::MultiscaleDiscriminator& d;
    at::Tensor PairBatch::*real;
  };
  for (const PairBatch& b : views) {
    at::Tensor loss_g = at::zeros({}, b.image.options()), loss_d = at::zeros({}, b.image.options());
    for (Side s : {Side{normal_front_, disc_front_, &PairBatch::normal_front},
                   Side{normal_back_, disc_back_, &PairBatch::normal_back}}) {
      const at::Tensor& real = b.*s.real;
      s.g->train();
      const at::Tensor fake = s.g->forward(b.image);
      const at::Tensor g_l1 = model_.lambda_l1 * nn::l1_normal_loss(fake, real, b.mask, l1_denominator);
      loss_g = loss_g + g_l1;
      l1 += g_l1.item<double>();
      if (gan) {
        s.d->train();
        const auto pred_fake_d = s.d->forward(at::cat({b.image, fake.detach()}, 1));
        const auto pred_real = s.d->forward(at::cat({b.image, real}, 1));
        const at::Tensor d_loss = 0.5 * (nn::lsgan_loss(pred_fake_d, false) + nn::lsgan_loss(pred_real, true));
        // The generators' adversarial pass: gradients reach the generator
        // through the discriminator, never the discriminator's own weights
        // (they accumulate its loss alone, across micro-batches).
        for (auto& p : s.d->parameters()) p.set_requires_grad(false);
        const auto pred_fake = s.d->forward(at::cat({b.image, fake}, 1));
        for (auto& p : s.d->parameters()) p.set_requires_grad(true);
        const at::Tensor g_gan = nn::lsgan_loss(pred_fake, true);
        nn::ScaleFeatures real_detached = pred_real;
        for (auto& scale : real_detached)
          for (auto& f : scale) f = f.detach();
        const at::Tensor g_fm = nn::feature_matching_loss(pred_fake, real_detached, n_layers, model_.lambda_feat);
        loss_g = loss_g + g_gan + g_fm;
        loss_d = loss_d + d_loss;
        g_gan_sum += g_gan.item<double>(), fm += g_fm.item<double>(), dl += d_loss.item<double>();
      }
      if (vgg_) {
        const at::Tensor g_vgg = vgg_->forward(fake, real);  // lambda_vgg inside
        loss_g = loss_g + g_vgg;
        vgg += g_vgg.item<double>();
      }
    }
    loss_g = with_injection(loss_g);
    share(loss_g, parts.size()).backward();
    total += loss_g.item<double>();
    if (gan) share(loss_d, parts.size()).backward();
  }
  if (probing_) return {};
  sync_gradients(opt_g, "the generators' gradient allreduce");
  opt_g.step();
  std::map<std::string, double> losses{{"loss", total / k}, {"g_l1", l1 / k}};
  if (gan) {
    auto& opt_d = *st.optimizers[1].optimizer;
    sync_gradients(opt_d, "the discriminators' gradient allreduce");
    opt_d.step();
    losses["g_gan"] = g_gan_sum / k, losses["g_feat"] = fm / k, losses["d"] = dl / k;
  }
  if (vgg_) losses["g_vgg"] = vgg / k;
  return losses;
}

std::map<std::string, double> RafareTrainer::validate() {
  const std::string name = stage().name;
  const StageConfig& sc = data_.at(name)->config;
  auto loader = make_data_loader(*val_set_, static_cast<size_t>(std::max<int64_t>(1, sc.batch_size)), 0, false,
                                 options().seed, false);
  loader.start_epoch(0);
  double sum = 0, sum2 = 0;
  int64_t n = 0;
  while (auto batch = loader.next()) {
    const PairBatch full = to_device(std::move(*batch), device_, dtype_);
    const PairBatch& b = full;
    if (name == "base") {
      base_net()->eval();
      base_net()->filter(b.input);
      const at::Tensor p = base_net()->query(b.points, b.calib).back();
      if (model_.type == "occupancy") {
        sum += ((p > 0.5) == (b.sdf < 0)).to(at::kFloat).mean().item<double>() * b.size();
      } else {
        sum += (p - b.sdf).abs().mean().item<double>() * b.size();
      }
      base_net()->train();
    } else if (name == "fine") {
      at::Tensor base_pred;
      if (model_.hierarchy.fine_target() == models::FineTarget::kReleasedResidual) {
        base_net()->filter(b.input);
        base_pred = base_net()->query(b.points, b.calib).back();
      }
      const at::Tensor target = models::fine_target(b.sdf, b.sdf_box, base_pred, model_.hierarchy);
      fine_->eval();
      fine_->filter(b.input);
      sum += (fine_->query(b.points, b.calib).back() - target).abs().mean().item<double>() * b.size();
      fine_->train();
    } else {
      const PairBatch b = normal_view(full, model_.normal_resolution);
      for (auto* pair : {&normal_front_, &normal_back_}) (*pair)->eval();
      const at::Tensor nf = normal_front_->forward(b.image), nb = normal_back_->forward(b.image);
      const at::Tensor m = b.mask.expand_as(nf);
      const double denom = std::max(1.0, m.sum().item<double>());
      sum += (((nf - b.normal_front).abs() * m).sum().item<double>() + ((nb - b.normal_back).abs() * m).sum().item<double>()) /
             (2 * denom) * b.size();
      // Mean angle between predicted and true front normals on the face.
      auto unit = [](const at::Tensor& v) { return v / v.norm(2, {1}, true).clamp_min(1e-8); };
      const at::Tensor cosang = (unit(nf) * unit(b.normal_front)).sum(1, true).clamp(-1, 1);
      sum2 += (at::acos(cosang) * b.mask).sum().item<double>() / std::max(1.0, b.mask.sum().item<double>()) *
              (180.0 / M_PI) * b.size();
      for (auto* pair : {&normal_front_, &normal_back_}) (*pair)->train();
    }
    n += b.size();
  }
  if (name != "normals") write_val_meshes(name);
  const double count = static_cast<double>(std::max<int64_t>(1, n));
  if (name == "base") return {{model_.type == "occupancy" ? "accuracy" : "sdf_l1", sum / count}};
  if (name == "fine") return {{"fine_l1", sum / count}};
  return {{"normal_l1", sum / count}, {"normal_angle_deg", sum2 / count}};
}

void RafareTrainer::write_val_meshes(const std::string& stage_name) {
  const int64_t R = extras_.val_mesh_resolution;
  if (R < 8 || extras_.val_mesh_count < 1) return;
  fs::create_directories(fs::path(work_dir_) / "meshes");
  // Grid nodes in the cube frame, [1, R^3, 3], node [i,j,k] at -1 + 2(i,j,k)/R.
  const at::Tensor axis = at::arange(R, at::TensorOptions().dtype(at::kFloat)) * (2.0f / R) - 1.0f;
  const auto g = at::meshgrid({axis, axis, axis}, "ij");
  const at::Tensor nodes =
      at::stack({g[0].reshape(-1), g[1].reshape(-1), g[2].reshape(-1)}, 1).to(device_, dtype_);
  const int64_t count = std::min<int64_t>(extras_.val_mesh_count, static_cast<int64_t>(*val_set_->size()));
  const int64_t chunk = 65536;
  for (int64_t s = 0; s < count; ++s) {
    const PairSample sample = val_set_->load(static_cast<size_t>(s), 0);
    const at::Tensor input = sample.input.unsqueeze(0).to(device_, dtype_),
                     calib = sample.calib.unsqueeze(0).to(device_, dtype_);
    auto eval_net = [&](models::PixelAlignedNetImpl* net) {
      net->eval();
      net->filter(input);
      std::vector<at::Tensor> parts;
      for (int64_t i = 0; i < nodes.size(0); i += chunk) {
        const at::Tensor p = nodes.slice(0, i, std::min(i + chunk, nodes.size(0))).unsqueeze(0);
        parts.push_back(net->query(p, calib).back().squeeze(0));
      }
      net->train((net == base_net() && stage_name == "base") || (fine_ && net == fine_.get() && stage_name == "fine"));
      return at::cat(parts).reshape({R, R, R});
    };
    at::Tensor grid = eval_net(base_net());
    float level = 0.0f;
    if (model_.type == "occupancy") {
      grid = 0.5f - grid;  // inside > 0.5 -> negative, as an SDF
    } else if (stage_name == "fine") {
      grid = models::compose(grid, eval_net(fine_.get()), model_.hierarchy);
    }
    geometry::Grid cpu;
    cpu.resolution = static_cast<int>(R);
    const at::Tensor c = grid.to(at::kCPU, at::kFloat).contiguous();
    cpu.values.assign(c.data_ptr<float>(), c.data_ptr<float>() + c.numel());
    const auto mesh = geometry::marching_cubes(cpu, level);
    const std::string path = (fs::path(work_dir_) / "meshes" /
                              (stage_name + "_iter" + std::to_string(completed_iters()) + "_" + sample.id + ".ply"))
                                 .string();
    if (mesh.num_faces() > 0) geometry::write_ply(path, geometry::largest_connected_component(mesh));
  }
}

}  // namespace rafare

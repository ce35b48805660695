#include "rafare/engine/train_loop.h"

#include <ATen/Context.h>
#include <torch/optim/optimizer.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <regex>
#include <set>
#include <sstream>

namespace rafare {

Stage Stage::from_epochs(std::string name, int64_t epochs, int64_t iters_per_epoch) {
  Stage s;
  s.name = std::move(name);
  s.iters_per_epoch = iters_per_epoch;
  s.max_iters = epochs * iters_per_epoch;
  return s;
}

TrainerBase::TrainerBase(TrainerOptions options)
    : options_(std::move(options)),
      checkpoints_((std::filesystem::path(options_.work_dir) / "checkpoints").string(), options_.keep_checkpoints) {}

TrainerBase::~TrainerBase() = default;

void TrainerBase::add_stage(Stage stage) {
  static const std::regex name_re("[A-Za-z0-9_]+");
  if (!std::regex_match(stage.name, name_re))
    throw Error("stage name '" + stage.name + "' is invalid; expected letters, digits and '_'");
  for (const auto& s : stages_)
    if (s.name == stage.name) throw Error("stage '" + stage.name + "' is added twice");
  if (stage.max_iters < 1)
    throw Error("stage '" + stage.name + "': max_iters = " + std::to_string(stage.max_iters) + ", expected >= 1");
  if (stage.iters_per_epoch < 1)
    throw Error("stage '" + stage.name + "': iters_per_epoch = " + std::to_string(stage.iters_per_epoch) +
                ", expected >= 1");
  std::set<std::string> names;
  for (const auto& o : stage.optimizers) {
    if (o.name.empty() || !o.optimizer) throw Error("stage '" + stage.name + "': an optimizer without a name or object");
    if (!names.insert(o.name).second) throw Error("stage '" + stage.name + "': optimizer '" + o.name + "' twice");
  }
  stages_.push_back(std::move(stage));
}

void TrainerBase::register_hook(std::shared_ptr<Hook> hook) {
  if (!hook) throw Error("register_hook: null hook");
  hooks_.push_back(std::move(hook));
}

int64_t TrainerBase::epoch() const {
  return stages_.empty() ? 0 : stage_iter_ / stages_.at(static_cast<size_t>(stage_index_)).iters_per_epoch;
}

int64_t TrainerBase::batch_in_epoch() const {
  return stages_.empty() ? 0 : stage_iter_ % stages_.at(static_cast<size_t>(stage_index_)).iters_per_epoch;
}

int64_t TrainerBase::total_iters() const {
  int64_t n = 0;
  for (const auto& s : stages_) n += s.max_iters;
  return n;
}

std::map<std::string, double> TrainerBase::learning_rates() {
  std::map<std::string, double> lrs;
  for (const auto& o : stage().optimizers) lrs[o.name] = get_learning_rate(*o.optimizer);
  return lrs;
}

std::vector<Hook*> TrainerBase::active_hooks() {
  std::vector<Hook*> hooks;
  for (const auto& h : hooks_) hooks.push_back(h.get());
  if (stage_index_ < static_cast<int64_t>(stages_.size()))
    for (const auto& h : stage().hooks) hooks.push_back(h.get());
  std::stable_sort(hooks.begin(), hooks.end(), [](Hook* a, Hook* b) { return a->priority() < b->priority(); });
  return hooks;
}

void TrainerBase::call_on_error(const std::string& message) noexcept {
  for (Hook* h : active_hooks()) h->on_error(*this, message);
}

void TrainerBase::publish_metrics(const std::string& kind, const std::map<std::string, double>& metrics) {
  for (Hook* h : active_hooks()) h->on_metrics(*this, kind, metrics);
}

Checkpoint TrainerBase::make_checkpoint() {
  Checkpoint ck;
  CheckpointState& s = ck.state;
  Stage& st = stage();
  s.stage = st.name;
  s.stage_index = stage_index_;
  s.iteration = completed_iters();
  s.stage_iteration = completed_stage_iters();
  s.epoch = s.stage_iteration / st.iters_per_epoch;
  s.seed = options_.seed;
  s.config_yaml = options_.config_yaml;
  s.rng = capture_torch_rng();
  s.data.epoch = s.epoch;
  s.data.position = s.stage_iteration % st.iters_per_epoch;
  for (auto& o : st.optimizers) {
    ck.optimizers[st.name + "." + o.name] = o.optimizer.get();
    s.schedules[st.name + "." + o.name] = o.schedule.state();
  }
  ck.modules = checkpoint_modules();
  save_extra_state(s);
  return ck;
}

std::string TrainerBase::save_checkpoint() { return checkpoints_.save(make_checkpoint()); }

std::string TrainerBase::resume(const std::string& path_or_last) {
  if (stages_.empty()) throw Error("resume: the trainer has no stages");
  const std::string path = checkpoints_.resolve(path_or_last);
  CheckpointFile file(path);  // read once for everything below
  const CheckpointState peek = file.state();
  if (peek.stage_index < 0 || peek.stage_index >= static_cast<int64_t>(stages_.size()) ||
      stages_[static_cast<size_t>(peek.stage_index)].name != peek.stage)
    throw Error("checkpoint '" + path + "' is of stage '" + peek.stage + "' (index " +
                std::to_string(peek.stage_index) + "), which this trainer's stages do not have at that index");
  Stage& st = stages_[static_cast<size_t>(peek.stage_index)];
  if (peek.stage_iteration > st.max_iters)
    throw Error("checkpoint '" + path + "' is at iteration " + std::to_string(peek.stage_iteration) + " of stage '" +
                st.name + "', which has only " + std::to_string(st.max_iters));
  prepare_resume(file);
  Checkpoint target;
  target.modules = checkpoint_modules();
  for (auto& o : st.optimizers) {
    const std::string key = st.name + "." + o.name;
    target.optimizers[key] = o.optimizer.get();
    auto it = peek.schedules.find(key);
    if (it == peek.schedules.end()) throw Error("checkpoint '" + path + "' has no LR schedule of optimizer '" + key + "'");
    o.schedule.check_state(it->second, "checkpoint '" + path + "', optimizer '" + key + "'");
  }
  checkpoints_.load(file, target);
  const CheckpointState& s = target.state;
  restore_torch_rng(s.rng);
  finished_ = false;
  stage_index_ = s.stage_index;
  iter_ = s.iteration;
  stage_iter_ = s.stage_iteration;
  if (stage_iter_ >= st.max_iters) {  // saved at the stage's end: continue with the next
    ++stage_index_;
    stage_iter_ = 0;
  }
  resumed_ = true;
  load_extra_state(s);
  return path;
}

void TrainerBase::train() {
  if (stages_.empty()) throw Error("train: the trainer has no stages");
  if (finished_) throw Error("train: this trainer has finished all its stages");
  if (options_.deterministic) at::globalContext().setDeterministicAlgorithms(true, false);
  start_iter_ = iter_;
  stop_requested_ = stopped_ = false;
  const int64_t first_stage = stage_index_;
  const bool resumed_mid_stage = resumed_ && stage_iter_ > 0;
  try {
    for (Hook* h : active_hooks()) h->before_train(*this);
    for (; stage_index_ < static_cast<int64_t>(stages_.size()); ++stage_index_) {
      Stage& st = stage();
      stage_resumed_ = stage_index_ == first_stage && resumed_mid_stage;
      if (!stage_resumed_) stage_iter_ = 0;
      begin_stage();
      const std::vector<Hook*> hooks = active_hooks();
      for (Hook* h : hooks) h->before_stage(*this);
      for (; stage_iter_ < st.max_iters; ++stage_iter_, ++iter_) {
        step_done_ = false;
        for (Hook* h : hooks) h->before_step(*this);
        std::map<std::string, double> losses = run_step();
        std::string bad;  // every non-finite loss, "'a' = nan, 'b' = inf"
        for (const auto& [name, value] : losses)
          if (!std::isfinite(value)) {
            std::ostringstream v;
            v << value;
            bad += (bad.empty() ? "'" : ", '") + name + "' = " + v.str();
          }
        if (!bad.empty()) {
          std::ostringstream msg;
          msg << "non-finite loss " << bad << " at stage '" << st.name << "', iteration " << stage_iter_ + 1
              << " of " << st.max_iters << " (global iteration " << iter_ + 1 << ", epoch " << epoch()
              << "); stopping without saving. ";
          try {
            auto last = checkpoints_.last();
            msg << (last ? "The last good checkpoint is '" + *last + "'." : std::string("No checkpoint was saved."));
          } catch (const std::exception&) {
            msg << "No usable checkpoint.";
          }
          last_losses_ = losses;
          throw NonFiniteLossError(msg.str());
        }
        last_losses_ = std::move(losses);
        step_done_ = true;
        for (Hook* h : hooks) h->after_step(*this);
        step_done_ = false;
        if (stop_requested_) {
          ++stage_iter_;
          ++iter_;
          stopped_ = true;
          stage_resumed_ = false;
          return;
        }
      }
      for (Hook* h : hooks) h->after_stage(*this);
      stage_resumed_ = false;
    }
    // Stay on the last stage's end, so stage() and make_checkpoint() stay valid.
    stage_index_ = static_cast<int64_t>(stages_.size()) - 1;
    stage_iter_ = stage().max_iters;
    finished_ = true;
    for (Hook* h : active_hooks()) h->after_train(*this);
  } catch (const std::exception& e) {
    step_done_ = false;
    if (stage_index_ >= static_cast<int64_t>(stages_.size())) stage_index_ = static_cast<int64_t>(stages_.size()) - 1;
    call_on_error(e.what());
    throw;
  }
}

}  // namespace rafare

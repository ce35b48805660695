#include "rafare/engine/hooks.h"

#include "rafare/report/training_report.h"

#include <unistd.h>

#include <ATen/CPUGeneratorImpl.h>
#include <c10/core/GradMode.h>
#include <torch/optim/optimizer.h>

#include <cmath>
#include <ctime>
#include <cstdio>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "rafare/core/atomic_file.h"
#include "rafare/core/process_memory.h"

namespace fs = std::filesystem;

namespace rafare {
namespace {

double unix_now() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

bool due(int64_t period, int64_t completed) { return period > 0 && completed % period == 0; }

bool last_of_stage(TrainerBase& t) { return t.stage_iter() + 1 == t.stage().max_iters; }

std::string fmt_num(double v) {
  std::ostringstream s;
  s << std::setprecision(4) << v;
  return s.str();
}

std::string fmt_duration(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "--:--";
  const auto s = static_cast<long long>(seconds + 0.5);
  char buf[32];
  if (s >= 3600) std::snprintf(buf, sizeof(buf), "%lld:%02lld:%02lld", s / 3600, (s / 60) % 60, s % 60);
  else std::snprintf(buf, sizeof(buf), "%02lld:%02lld", s / 60, s % 60);
  return buf;
}

std::string losses_text(const std::map<std::string, double>& losses) {
  std::string t;
  for (const auto& [k, v] : losses) t += " " + k + " " + fmt_num(v);
  return t;
}

// What the first iteration of a stage in this process cost, so that a user
// knows at once what the run will: "base: first iteration 4.21 s, peak memory
// 3.2 GiB (18.1 GiB more available); 1499 more at that rate: about 01:45:10".
std::string first_step_text(TrainerBase& t, double seconds) {
  char peak[32], avail[32];
  const int64_t left = t.stage().max_iters - t.completed_stage_iters();
  std::ostringstream s;
  s << t.stage().name << ": first iteration " << fmt_num(seconds) << " s, peak memory "
    << format_bytes(peak_resident_bytes(), peak) << " (" << format_bytes(available_memory_bytes(), avail)
    << " more available); " << left << " more at that rate: about " << fmt_duration(seconds * static_cast<double>(left));
  return s.str();
}

std::string timestamp() {
  const std::time_t now = std::time(nullptr);
  std::tm tm{};
  localtime_r(&now, &tm);
  char buf[32];
  std::strftime(buf, sizeof(buf), "%Y-%m-%d %H:%M:%S", &tm);
  return buf;
}

}  // namespace

// --- LRHook -----------------------------------------------------------------

void LRHook::before_step(TrainerBase& t) {
  Stage& st = t.stage();
  for (auto& o : st.optimizers) set_learning_rate(*o.optimizer, o.schedule.lr_at(t.stage_iter(), st.iters_per_epoch));
}

// --- LoggingHook ------------------------------------------------------------

LoggingHook::LoggingHook(int64_t period) : period_(period) {}

void LoggingHook::before_train(TrainerBase& t) {
  const fs::path dir = fs::path(t.options().work_dir) / "logs";
  fs::create_directories(dir);
  const std::string jsonl = (dir / "metrics.jsonl").string();
  if (t.resumed() && fs::exists(jsonl)) {
    // Drop what the interrupted run logged after its checkpoint: the resumed
    // run logs those iterations again.
    std::istringstream in(read_file(jsonl));
    std::string kept, line;
    while (std::getline(in, line)) {
      if (line.empty()) continue;
      const auto j = nlohmann::json::parse(line, nullptr, /*allow_exceptions=*/false);
      if (j.is_object() && j.contains("iter") && j["iter"].is_number() && j["iter"].get<int64_t>() > t.start_iter())
        continue;
      kept += line + "\n";
    }
    write_file_atomically(jsonl, kept);
  }
  text_.open((dir / "train.log").string(), std::ios::app);
  jsonl_.open(jsonl, std::ios::app);
  if (!text_ || !jsonl_) throw Error("cannot open the logs in '" + dir.string() + "' for writing");
  if (t.resumed()) log("resumed at iteration " + std::to_string(t.start_iter()));
  else log("training started: " + std::to_string(t.stages().size()) + " stage(s), " + std::to_string(t.total_iters()) +
           " iterations, seed " + std::to_string(t.options().seed));
}

void LoggingHook::log(const std::string& line) {
  text_ << "[" << timestamp() << "] " << line << "\n";
  text_.flush();
}

void LoggingHook::before_stage(TrainerBase& t) {
  last_time_ = std::chrono::steady_clock::now();
  last_iter_ = t.iter();
  first_logged_ = false;
  log("stage '" + t.stage().name + "' (" + std::to_string(t.stage_index() + 1) + "/" +
      std::to_string(t.stages().size()) + "): iterations " + std::to_string(t.stage_iter() + 1) + ".." +
      std::to_string(t.stage().max_iters) + ", " + std::to_string(t.stage().iters_per_epoch) + " per epoch");
  for (const std::string& note : t.stage().notes) log("stage '" + t.stage().name + "': " + note);
}

void LoggingHook::after_step(TrainerBase& t) {
  const int64_t done = t.completed_iters();
  if (done == last_iter_ + 1 && !first_logged_) {
    first_logged_ = true;
    log(first_step_text(t, std::chrono::duration<double>(std::chrono::steady_clock::now() - last_time_).count()));
  }
  if (!due(period_, done) && !last_of_stage(t)) return;
  const auto now = std::chrono::steady_clock::now();
  const double per_iter =
      std::chrono::duration<double>(now - last_time_).count() / static_cast<double>(std::max<int64_t>(1, done - last_iter_));
  last_time_ = now;
  last_iter_ = done;
  const auto lrs = t.learning_rates();
  nlohmann::json j;
  j["kind"] = "train";
  j["stage"] = t.stage().name;
  j["stage_index"] = t.stage_index();
  j["iter"] = done;
  j["stage_iter"] = t.completed_stage_iters();
  j["stage_max_iters"] = t.stage().max_iters;
  j["total_iters"] = t.total_iters();
  j["epoch"] = t.epoch();
  j["lr"] = lrs.empty() ? 0.0 : lrs.begin()->second;
  j["lrs"] = lrs;
  j["losses"] = t.last_losses();
  j["time"] = per_iter;
  j["wall"] = unix_now();
  jsonl_ << j.dump() << "\n";
  jsonl_.flush();
  std::string lr_text;
  for (const auto& [k, v] : lrs) lr_text += " lr" + (lrs.size() > 1 ? "/" + k : std::string()) + " " + fmt_num(v);
  log(t.stage().name + " iter " + std::to_string(t.completed_stage_iters()) + "/" + std::to_string(t.stage().max_iters) +
      " (global " + std::to_string(done) + ") epoch " + std::to_string(t.epoch()) + lr_text +
      losses_text(t.last_losses()) + " " + fmt_num(per_iter) + " s/it");
}

void LoggingHook::after_stage(TrainerBase& t) { log("stage '" + t.stage().name + "' done"); }
void LoggingHook::after_train(TrainerBase& t) { log("training done at iteration " + std::to_string(t.completed_iters())); }

void LoggingHook::on_metrics(TrainerBase& t, const std::string& kind, const std::map<std::string, double>& metrics) {
  nlohmann::json j;
  j["kind"] = kind;
  j["stage"] = t.stage().name;
  j["iter"] = t.completed_iters();
  j["metrics"] = metrics;
  j["wall"] = unix_now();
  jsonl_ << j.dump() << "\n";
  jsonl_.flush();
  log(kind + " at iteration " + std::to_string(t.completed_iters()) + ":" + losses_text(metrics));
}

void LoggingHook::on_error(TrainerBase&, const std::string& message) noexcept {
  try {
    if (text_.is_open()) log("ERROR: " + message);
  } catch (...) {
  }
}

// --- TensorBoardHook --------------------------------------------------------

TensorBoardHook::TensorBoardHook(int64_t period) : period_(period) {}

void TensorBoardHook::before_train(TrainerBase& t) {
  writer_ = std::make_unique<TensorBoardWriter>((fs::path(t.options().work_dir) / "tb").string());
  // A resumed run relogs the steps after its checkpoint: TensorBoard drops the
  // killed process's copies of them at this marker.
  if (t.start_iter() > 0) {
    writer_->add_session_start(t.start_iter() + 1);
    writer_->flush();
  }
}

void TensorBoardHook::after_step(TrainerBase& t) {
  const int64_t done = t.completed_iters();
  if (!due(period_, done) && !last_of_stage(t)) return;
  const std::string& stage = t.stage().name;
  for (const auto& [k, v] : t.last_losses()) writer_->add_scalar(stage + "/" + k, v, done);
  const auto lrs = t.learning_rates();
  for (const auto& [k, v] : lrs) writer_->add_scalar(stage + "/lr" + (lrs.size() > 1 ? "/" + k : std::string()), v, done);
  writer_->flush();
}

void TensorBoardHook::after_stage(TrainerBase&) { writer_->flush(); }
void TensorBoardHook::after_train(TrainerBase&) { writer_->flush(); }

void TensorBoardHook::on_metrics(TrainerBase& t, const std::string& kind, const std::map<std::string, double>& metrics) {
  for (const auto& [k, v] : metrics) writer_->add_scalar(kind + "/" + k, v, t.completed_iters());
  writer_->flush();
}

void TensorBoardHook::on_error(TrainerBase&, const std::string&) noexcept {
  try {
    if (writer_) writer_->flush();
  } catch (...) {
  }
}

// --- CheckpointHook ---------------------------------------------------------

CheckpointHook::CheckpointHook(int64_t period) : period_(period) {}

void CheckpointHook::after_step(TrainerBase& t) {
  if (!due(period_, t.completed_iters())) return;
  last_path_ = t.save_checkpoint();
  last_saved_ = t.completed_iters();
}

void CheckpointHook::after_stage(TrainerBase& t) {
  if (last_saved_ == t.completed_iters()) return;
  last_path_ = t.save_checkpoint();
  last_saved_ = t.completed_iters();
}

// --- ValidationHook ---------------------------------------------------------

ValidationHook::ValidationHook(int64_t period, bool at_stage_end, bool report)
    : period_(period), at_stage_end_(at_stage_end), report_(report) {}

void ValidationHook::run(TrainerBase& t) {
  last_run_ = t.completed_iters();
  ++runs_;
  const RngState saved = capture_torch_rng();
  std::map<std::string, double> metrics;
  try {
    c10::AutoGradMode no_grad(false);
    metrics = t.validate();
  } catch (...) {
    restore_torch_rng(saved);
    throw;
  }
  restore_torch_rng(saved);
  if (!metrics.empty()) t.publish_metrics("val", metrics);
  // The training report beside the logs (rafare/report/training_report.h),
  // after the metrics are in them. A report that cannot be written is
  // reported and training goes on: it is for looking at, not for the run.
  if (report_ && fs::is_regular_file(fs::path(t.options().work_dir) / "logs" / "metrics.jsonl")) {
    try {
      report::write_training_report({t.options().work_dir}, (fs::path(t.options().work_dir) / "report.html").string());
    } catch (const std::exception& e) {
      std::fprintf(stderr, "train: report.html not written: %s\n", e.what());
    }
  }
}

void ValidationHook::after_step(TrainerBase& t) {
  if (due(period_, t.completed_iters())) run(t);
}

void ValidationHook::after_stage(TrainerBase& t) {
  if (at_stage_end_ && last_run_ != t.completed_iters()) run(t);
}

// --- ProgressBarHook --------------------------------------------------------

ProgressBarHook::ProgressBarHook(int64_t period, std::ostream* out, std::optional<bool> tty)
    : period_(period), out_(out ? out : &std::cerr) {
  tty_ = tty ? *tty : (out_ == &std::cerr && ::isatty(STDERR_FILENO));
}

void ProgressBarHook::before_stage(TrainerBase& t) {
  start_ = last_draw_ = std::chrono::steady_clock::now();
  start_iter_ = t.stage_iter();
  drawn_ = false;
}

std::string ProgressBarHook::line(TrainerBase& t, bool bar) const {
  const Stage& st = t.stage();
  const int64_t done = t.completed_stage_iters();
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  const double rate = elapsed > 0 ? static_cast<double>(done - start_iter_) / elapsed : 0.0;
  const double eta = rate > 0 ? static_cast<double>(st.max_iters - done) / rate : -1;
  std::ostringstream s;
  s << st.name << " ";
  if (bar) {
    constexpr int kWidth = 24;
    const int filled = static_cast<int>(kWidth * done / std::max<int64_t>(1, st.max_iters));
    s << "[" << std::string(filled, '#') << std::string(kWidth - filled, '.') << "] ";
  }
  s << done << "/" << st.max_iters << " " << std::fixed << std::setprecision(2) << rate << " it/s";
  s.unsetf(std::ios::fixed);
  s << losses_text(t.last_losses()) << " ETA " << fmt_duration(eta);
  return s.str();
}

void ProgressBarHook::after_step(TrainerBase& t) {
  const bool end = last_of_stage(t);
  if (t.completed_stage_iters() == start_iter_ + 1) {
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    *out_ << first_step_text(t, seconds) << "\n" << std::flush;
  }
  if (tty_) {
    const auto now = std::chrono::steady_clock::now();
    if (!end && drawn_ && now - last_draw_ < std::chrono::milliseconds(100)) return;
    last_draw_ = now;
    drawn_ = true;
    *out_ << "\r\033[K" << line(t, true) << std::flush;  // \033[K: clear the rest of the line
  } else if (end || due(period_, t.completed_iters())) {
    *out_ << line(t, false) << "\n" << std::flush;
  }
}

void ProgressBarHook::after_stage(TrainerBase&) {
  if (tty_ && drawn_) *out_ << "\n" << std::flush;
  drawn_ = false;
}

void ProgressBarHook::on_error(TrainerBase&, const std::string&) noexcept {
  try {
    if (tty_ && drawn_) *out_ << "\n" << std::flush;
  } catch (...) {
  }
}

}  // namespace rafare

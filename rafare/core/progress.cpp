#include "rafare/core/progress.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>

namespace rafare {

Progress::Progress(std::string what, int64_t total, std::FILE* out, std::optional<bool> tty)
    : what_(std::move(what)), total_(std::max<int64_t>(0, total)), out_(out), start_(std::chrono::steady_clock::now()) {
  tty_ = tty ? *tty : (out_ && ::isatty(::fileno(out_)));
}

void Progress::advance(int64_t n) {
  std::lock_guard<std::mutex> lock(mutex_);
  done_ += n;
  // A terminal line is cheap to rewrite: every item. A log gets a line at
  // each multiple of 5% (each item when there are fewer than 20) and the last.
  const int64_t step = tty_ ? 1 : std::max<int64_t>(1, total_ / 20);
  const bool final = done_ >= total_;
  // Also the first item, so that a log shows the run began and its rate.
  if (final || shown_ < 0 || done_ / step > shown_ / step) show_locked(final);
}

void Progress::set_total(int64_t total) {
  std::lock_guard<std::mutex> lock(mutex_);
  total_ = std::max<int64_t>(0, total);
}

int64_t Progress::done() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return done_;
}

std::string Progress::text() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return text_locked();
}

std::string Progress::text_locked() const {
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  const double rate = s > 0 ? static_cast<double>(done_) / s : 0;
  char buf[160];
  if (done_ >= total_) {
    std::snprintf(buf, sizeof buf, "%s %lld/%lld in %.1f s (%.3g/s)", what_.c_str(), static_cast<long long>(done_),
                  static_cast<long long>(total_), s, rate);
  } else {
    const long long eta = rate > 0 ? std::llround(static_cast<double>(total_ - done_) / rate) : -1;
    char eta_text[32] = "?";
    if (eta >= 0) std::snprintf(eta_text, sizeof eta_text, "%02lld:%02lld:%02lld", eta / 3600, eta / 60 % 60, eta % 60);
    std::snprintf(buf, sizeof buf, "%s %lld/%lld %.3g/s ETA %s", what_.c_str(), static_cast<long long>(done_),
                  static_cast<long long>(total_), rate, eta_text);
  }
  return buf;
}

void Progress::show_locked(bool final) {
  shown_ = done_;
  if (!out_) return;
  const std::string t = text_locked();
  if (tty_) std::fprintf(out_, "\r\033[K%s%s", t.c_str(), final ? "\n" : "");
  else std::fprintf(out_, "%s\n", t.c_str());
  std::fflush(out_);
}

}  // namespace rafare

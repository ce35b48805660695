#pragma once
// Progress of a command over N items, as `train` shows its own: on a terminal
// one line rewritten in place ("make-dataset 12/40 2.31/s ETA 00:00:12");
// otherwise (a log file, a pipe) plain lines: the first item, every 5% and the end,
// so that a log holds readable lines and no carriage returns.
//
//   Progress p("evaluate", cases.size());
//   for (...) { ...; p.advance(); }   // thread-safe
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <mutex>
#include <optional>
#include <string>

namespace rafare {

class Progress {
 public:
  // `tty`: nullopt detects it (isatty of `out`'s descriptor).
  Progress(std::string what, int64_t total, std::FILE* out = stderr, std::optional<bool> tty = std::nullopt);
  // For a total known only once the work runs (the clock runs from the
  // constructor).
  void set_total(int64_t total);
  // Counts `n` more items done and shows the count when due.
  void advance(int64_t n = 1);
  // The text of the current state: "what 12/40 2.31/s ETA 00:00:12".
  std::string text() const;
  int64_t done() const;

 private:
  void show_locked(bool final);
  std::string text_locked() const;

  std::string what_;
  int64_t total_, done_ = 0, shown_ = -1;
  std::FILE* out_;
  bool tty_;
  std::chrono::steady_clock::time_point start_;
  mutable std::mutex mutex_;
};

}  // namespace rafare

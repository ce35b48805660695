#pragma once
// Running a reference tool (Debian's /usr/bin/python3 with python3-torch, or
// the built `rafare` program) from a test and reading what it printed.
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <optional>
#include <string>
#include <thread>

extern char** environ;

namespace rafare::testing {

// The interpreter that has numpy, scikit-image and torch (the default `python3` may not).
inline constexpr const char* kPython = "/usr/bin/python3";

// Runs `cmd` through the shell with stderr folded into stdout; returns the
// output and stores the exit status (as pclose gives it; -1 if it could not start).
inline std::string run_command(const std::string& cmd, int* status) {
  std::string out;
  FILE* p = popen((cmd + " 2>&1").c_str(), "r");
  if (!p) {
    *status = -1;
    return out;
  }
  char buf[4096];
  while (fgets(buf, sizeof buf, p)) out += buf;
  *status = pclose(p);
  return out;
}

// Whether kPython can import torch (checked once).
inline bool python_has_torch() {
  static const bool ok = [] {
    int status = 0;
    run_command(std::string(kPython) + " -c 'import torch'", &status);
    return status == 0;
  }();
  return ok;
}

// Starts `cmd` (VAR=value prefixes allowed) in the background through
// /bin/sh, its stdout and stderr into `log`; returns its pid (that of the
// command itself: the shell execs it) or -1.
inline pid_t spawn_logged(const std::string& cmd, const std::string& log) {
  const std::string sh = "exec env " + cmd + " > " + log + " 2>&1";
  const char* argv[] = {"/bin/sh", "-c", sh.c_str(), nullptr};
  pid_t pid = -1;
  if (posix_spawn(&pid, "/bin/sh", nullptr, nullptr, const_cast<char**>(argv), environ) != 0) return -1;
  return pid;
}

// The wait status of `pid`, or nullopt when it still runs after `timeout`.
inline std::optional<int> wait_for(pid_t pid, std::chrono::seconds timeout) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < end) {
    int status = 0;
    if (::waitpid(pid, &status, WNOHANG) == pid) return status;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return std::nullopt;
}

}  // namespace rafare::testing

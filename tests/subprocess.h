#pragma once
// Running a reference tool (Debian's /usr/bin/python3 with python3-torch, or
// the built `rafare` program) from a test and reading what it printed.
#include <cstdio>
#include <string>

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

}  // namespace rafare::testing

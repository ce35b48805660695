#include "rafare/core/process_memory.h"

#include <cstdio>
#include <cstring>
#include <fstream>
#include <string>

namespace rafare {
namespace {

// The "<key>: <n> kB" line of a /proc file, in bytes.
int64_t proc_kb_field(const char* file, const char* key) {
  std::ifstream in(file);
  std::string line;
  const size_t n = std::strlen(key);
  while (std::getline(in, line))
    if (line.compare(0, n, key) == 0 && line.size() > n && line[n] == ':') {
      long long kb = -1;
      if (std::sscanf(line.c_str() + n + 1, "%lld", &kb) == 1 && kb >= 0) return static_cast<int64_t>(kb) * 1024;
    }
  return -1;
}

}  // namespace

int64_t peak_resident_bytes() { return proc_kb_field("/proc/self/status", "VmHWM"); }
int64_t resident_bytes() { return proc_kb_field("/proc/self/status", "VmRSS"); }
int64_t available_memory_bytes() { return proc_kb_field("/proc/meminfo", "MemAvailable"); }

const char* format_bytes(int64_t bytes, char (&buf)[32]) {
  if (bytes < 0) {
    std::snprintf(buf, sizeof buf, "?");
    return buf;
  }
  const double b = static_cast<double>(bytes);
  if (b >= 1024.0 * 1024 * 1024) std::snprintf(buf, sizeof buf, "%.3g GiB", b / (1024.0 * 1024 * 1024));
  else if (b >= 1024.0 * 1024) std::snprintf(buf, sizeof buf, "%.3g MiB", b / (1024.0 * 1024));
  else std::snprintf(buf, sizeof buf, "%.3g KiB", b / 1024.0);
  return buf;
}

}  // namespace rafare

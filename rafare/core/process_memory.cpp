#include "rafare/core/process_memory.h"

#include <algorithm>
#include <cstdio>
#include <utility>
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
namespace {

int64_t read_number(const std::string& file) {
  std::ifstream in(file);
  long long v = -1;
  if (!(in >> v)) return -1;  // also "max" (no limit)
  return static_cast<int64_t>(v);
}

// {limit, usage} of this process's memory cgroup, or {-1, -1} without a limit.
std::pair<int64_t, int64_t> cgroup_memory() {
  std::ifstream in("/proc/self/cgroup");
  std::string line, v2, v1;
  while (std::getline(in, line)) {
    if (line.rfind("0::", 0) == 0) v2 = line.substr(3);
    const size_t m = line.find(":memory:");
    if (m != std::string::npos) v1 = line.substr(m + 8);
  }
  // Inside a container the cgroup namespace puts the process's own group at
  // the mount's root; outside, it is at the path /proc/self/cgroup names.
  for (const std::string& dir : {"/sys/fs/cgroup" + v2, std::string("/sys/fs/cgroup")}) {
    const int64_t limit = read_number(dir + "/memory.max");
    if (limit > 0) return {limit, read_number(dir + "/memory.current")};
  }
  for (const std::string& dir : {"/sys/fs/cgroup/memory" + v1, std::string("/sys/fs/cgroup/memory")}) {
    const int64_t limit = read_number(dir + "/memory.limit_in_bytes");
    if (limit > 0 && limit < (int64_t{1} << 60)) return {limit, read_number(dir + "/memory.usage_in_bytes")};
  }
  return {-1, -1};
}

}  // namespace

int64_t available_memory_bytes(const char** source) {
  int64_t available = proc_kb_field("/proc/meminfo", "MemAvailable");
  if (source) *source = "MemAvailable of /proc/meminfo";
  const auto [limit, usage] = cgroup_memory();
  if (limit > 0 && usage >= 0 && (available < 0 || limit - usage < available)) {
    available = std::max<int64_t>(0, limit - usage);
    if (source) *source = "the limit of this process's memory cgroup less its usage";
  }
  return available;
}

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

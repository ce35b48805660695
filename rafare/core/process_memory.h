#pragma once
// This process's memory and the machine's, from /proc (Linux): what a run
// costs, logged at its first iteration, and what it may use.
#include <cstdint>

namespace rafare {

// Peak resident set size of this process so far (VmHWM), in bytes; -1 where
// /proc/self/status has no such line.
int64_t peak_resident_bytes();
// Resident set size now (VmRSS), in bytes; -1 where unknown.
int64_t resident_bytes();
// Memory the kernel could give to new allocations without swapping
// (MemAvailable of /proc/meminfo), or less where this process's memory cgroup
// has a limit (its limit less its usage: cgroup v2 memory.max, v1
// memory.limit_in_bytes); in bytes, -1 where unknown. `source`, when given,
// receives which of the two it was.
int64_t available_memory_bytes(const char** source = nullptr);
// "3.21 GiB", "512 MiB" (binary units, 3 significant digits); "?" for < 0.
const char* format_bytes(int64_t bytes, char (&buf)[32]);

}  // namespace rafare

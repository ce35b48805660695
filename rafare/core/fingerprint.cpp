#include "rafare/core/fingerprint.h"

#include <cstdint>
#include <cstdio>

namespace rafare {

std::string fingerprint(const std::string& bytes) {
  uint64_t h = 14695981039346656037ull;  // the 64-bit offset basis, 0xcbf29ce484222325
  for (const unsigned char c : bytes) h = (h ^ c) * 1099511628211ull;
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(h));
  return buf;
}

}  // namespace rafare

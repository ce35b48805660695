#pragma once
// The median the benchmark programs report (of per-round times or ratios).
#include <algorithm>
#include <vector>

namespace bench {

// The middle value of `v` (the mean of the two middle ones for an even count); v not empty.
inline double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

}  // namespace bench

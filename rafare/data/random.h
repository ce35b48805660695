#pragma once
// Reproducible random draws for the data layer. std::mt19937_64 and
// std::seed_seq are bit-exact by the standard, but std::uniform_*_distribution
// and std::shuffle are not (libstdc++ and libc++ differ), so the few draws the
// loader needs are spelled out here: the same seed gives the same points,
// augmentations and batch order on every platform.
#include <cstddef>
#include <cstdint>
#include <initializer_list>
#include <random>
#include <utility>
#include <vector>

namespace rafare {

// A generator seeded by several integers (e.g. seed, item index, epoch, stream):
// distinct tuples give unrelated streams, unlike seed + index + epoch, where
// (index 1, epoch 0) and (index 0, epoch 1) would collide.
inline std::mt19937_64 make_rng(std::initializer_list<uint64_t> keys) {
  std::vector<uint32_t> words;
  for (uint64_t k : keys) {
    words.push_back(static_cast<uint32_t>(k));
    words.push_back(static_cast<uint32_t>(k >> 32));
  }
  std::seed_seq seq(words.begin(), words.end());
  return std::mt19937_64(seq);
}

// Uniform in [0, 1) with 53 random bits.
inline double uniform01(std::mt19937_64& rng) {
  return static_cast<double>(rng() >> 11) * (1.0 / 9007199254740992.0);
}

inline double uniform(std::mt19937_64& rng, double lo, double hi) {
  return lo + (hi - lo) * uniform01(rng);
}

// Uniform integer in [0, n), n > 0 (multiply-high; bias < n / 2^64).
inline uint64_t uniform_index(std::mt19937_64& rng, uint64_t n) {
  return static_cast<uint64_t>((static_cast<unsigned __int128>(rng()) * n) >> 64);
}

// Fisher-Yates with uniform_index.
template <class T>
void shuffle_in_place(std::vector<T>& v, std::mt19937_64& rng) {
  for (size_t i = v.size(); i > 1; --i) std::swap(v[i - 1], v[uniform_index(rng, i)]);
}

}  // namespace rafare

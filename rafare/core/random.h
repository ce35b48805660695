#pragma once
// Reproducible random draws. std::mt19937_64 and
// std::seed_seq are bit-exact by the standard, but std::uniform_*_distribution
// and std::shuffle are not (libstdc++ and libc++ differ), so the few draws the
// loader needs are spelled out here: the same seed gives the same points,
// augmentations, faces and batch order on every platform, so
// `make-dataset --seed S` writes the same bytes everywhere.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <initializer_list>
#include <random>
#include <utility>
#include <vector>

namespace rafare {

// The seed of item i of a run seeded by `seed` (splitmix64 of seed + i): the
// dataset writers give every sample its own seed, so a sample's bytes do not
// depend on how many threads made the others.
inline uint64_t mix_seed(uint64_t seed, uint64_t i) {
  uint64_t z = seed + 0x9E3779B97F4A7C15ull * (i + 1);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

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

// A seeded source with the draws the generators need.
class Random {
 public:
  explicit Random(uint64_t seed) : engine_(seed) {}
  explicit Random(std::mt19937_64 engine) : engine_(std::move(engine)) {}
  double uniform() { return uniform01(engine_); }
  double uniform(double lo, double hi) { return rafare::uniform(engine_, lo, hi); }
  // Uniform integer in [lo, hi_inclusive].
  int integer(int lo, int hi_inclusive) {
    return lo + static_cast<int>(uniform_index(engine_, static_cast<uint64_t>(hi_inclusive - lo + 1)));
  }
  // Standard normal by Box-Muller (std::normal_distribution is not portable).
  double normal() {
    const double u1 = 1.0 - uniform(), u2 = uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
  }
  double normal(double mean, double sigma) { return mean + sigma * normal(); }
  bool chance(double p) { return uniform() < p; }
  uint64_t bits() { return engine_(); }
  std::mt19937_64& engine() { return engine_; }

 private:
  std::mt19937_64 engine_;
};

}  // namespace rafare

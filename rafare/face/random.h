#pragma once
// A portable seeded random source: the same seed gives the same numbers on
// every platform and standard library (std::normal_distribution does not), so
// `make-dataset --seed S` writes the same bytes everywhere.
#include <cmath>
#include <cstdint>
#include <random>

namespace rafare::face {

class Random {
 public:
  explicit Random(uint64_t seed) : engine_(seed) {}
  // Uniform in [0, 1) with 53 random bits.
  double uniform() { return static_cast<double>(engine_() >> 11) * (1.0 / 9007199254740992.0); }
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  int integer(int lo, int hi_inclusive) {
    return lo + static_cast<int>(uniform() * (hi_inclusive - lo + 1)) % (hi_inclusive - lo + 1);
  }
  // Standard normal by Box-Muller.
  double normal() {
    const double u1 = 1.0 - uniform(), u2 = uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
  }
  double normal(double mean, double sigma) { return mean + sigma * normal(); }
  bool chance(double p) { return uniform() < p; }
  uint64_t bits() { return engine_(); }

 private:
  std::mt19937_64 engine_;
};

// Smooth lattice value noise in [-1, 1], C1-continuous, deterministic per seed.
double value_noise(double x, double y, double z, uint64_t seed);
// Sum of `octaves` value-noise octaves, each twice the frequency and `gain` the amplitude.
double fractal_noise(double x, double y, double z, uint64_t seed, int octaves, double gain = 0.5);

}  // namespace rafare::face

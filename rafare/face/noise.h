#pragma once
// Seeded lattice noise for the procedural faces and textures.
#include <cstdint>

namespace rafare::face {

// Smooth lattice value noise in [-1, 1], C1-continuous, deterministic per seed.
double value_noise(double x, double y, double z, uint64_t seed);
// Sum of `octaves` value-noise octaves, each twice the frequency and `gain` the amplitude.
double fractal_noise(double x, double y, double z, uint64_t seed, int octaves, double gain = 0.5);

}  // namespace rafare::face

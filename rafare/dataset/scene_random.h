#pragma once
// Random scene parts of the embedded data, shared by the pair generator
// (`make-dataset`) and the synthesis hosts (`make-hosts`): backgrounds,
// lighting, occluders. Every draw comes from the given rafare::Random, so a
// seed fixes the result on every platform.
#include <nlohmann/json_fwd.hpp>
#include <opencv2/core.hpp>

#include "rafare/core/random.h"
#include "rafare/render/shading.h"

namespace rafare::dataset {

// CV_8UC3 size x size: a flat colour, a vertical gradient or fractal noise.
cv::Mat random_background(Random& rng, int size);

// Lambertian with ambient (70%) or second-order spherical harmonics (30%);
// the parameters are written into *meta (may be null).
render::Lighting random_lighting(Random& rng, nlohmann::json* meta);

// Draws 0..max_count occluders (hands, microphones, hats stand-ins: filled
// ellipses and bars of random colour) over `image` (CV_8UC3) and marks them
// in `labels` (CV_8U, same size; may be null) as background, the way a
// parsing network sees an occluded face. Returns how many were drawn.
int draw_random_occluders(Random& rng, int max_count, cv::Mat* image, cv::Mat* labels);

}  // namespace rafare::dataset

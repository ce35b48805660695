#include "rafare/dataset/scene_random.h"

#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "rafare/face/noise.h"

namespace rafare::dataset {

cv::Mat random_background(Random& rng, int size) {
  cv::Mat bg(size, size, CV_8UC3);
  const int kind = rng.integer(0, 2);
  const cv::Vec3d a(rng.uniform(), rng.uniform(), rng.uniform()), b(rng.uniform(), rng.uniform(), rng.uniform());
  const uint64_t seed = rng.bits();
  const double freq = rng.uniform(2, 8);
  for (int r = 0; r < size; ++r)
    for (int c = 0; c < size; ++c) {
      double t = 0;
      if (kind == 1) t = static_cast<double>(r) / size;
      if (kind == 2) t = 0.5 + 0.5 * face::fractal_noise(c * freq / size, r * freq / size, 0.0, seed, 4);
      const cv::Vec3d col = a * (1 - t) + b * t;
      bg.at<cv::Vec3b>(r, c) = cv::Vec3b(cv::saturate_cast<uint8_t>(255 * col[0]), cv::saturate_cast<uint8_t>(255 * col[1]),
                                         cv::saturate_cast<uint8_t>(255 * col[2]));
    }
  return bg;
}

// Lambertian with ambient (70%) or second-order spherical harmonics (30%):
// a soft environment with a dominant direction and some band-2 variation.
render::Lighting random_lighting(Random& rng, nlohmann::json* meta) {
  render::Lighting l;
  if (rng.chance(0.3)) {
    l.model = render::Lighting::Model::kSphericalHarmonics;
    const Eigen::Vector3f dir = Eigen::Vector3f(static_cast<float>(rng.uniform(-1, 1)), static_cast<float>(rng.uniform(-0.5, 1)),
                                                static_cast<float>(rng.uniform(0.3, 1.2))).normalized();
    const double level = rng.uniform(0.6, 1.0), directional = rng.uniform(0.2, 0.5);
    nlohmann::json coeffs = nlohmann::json::array();
    for (int c = 0; c < 3; ++c) {
      const double tint = rng.uniform(0.92, 1.08);
      // Band order of render::sh_basis: Y00, Y1-1 (y), Y10 (z), Y11 (x), then band 2.
      float k[9];
      k[0] = static_cast<float>(level * tint / 0.2820948);
      k[1] = static_cast<float>(directional * tint * dir.y() / 0.4886025);
      k[2] = static_cast<float>(directional * tint * dir.z() / 0.4886025);
      k[3] = static_cast<float>(directional * tint * dir.x() / 0.4886025);
      for (int b = 4; b < 9; ++b) k[b] = static_cast<float>(rng.normal(0.0, 0.06));
      for (int b = 0; b < 9; ++b) {
        l.sh[b][c] = k[b];
        coeffs.push_back(k[b]);
      }
    }
    if (meta) (*meta)["model"] = "spherical_harmonics";
    if (meta) (*meta)["sh_rgb"] = coeffs;  // 3 channels x 9 coefficients, channel-major
    return l;
  }
  const double ambient = rng.uniform(0.25, 0.55);
  const Eigen::Vector3f tint(static_cast<float>(rng.uniform(0.9, 1.1)), 1.0f, static_cast<float>(rng.uniform(0.9, 1.1)));
  l.ambient = static_cast<float>(ambient) * tint;
  Eigen::Vector3f dir(static_cast<float>(rng.uniform(-1, 1)), static_cast<float>(rng.uniform(-0.6, 1)),
                      static_cast<float>(rng.uniform(0.3, 1.2)));
  l.light_direction = dir.normalized();
  l.light_color = Eigen::Vector3f::Constant(static_cast<float>((1 - ambient) * rng.uniform(0.8, 1.1)));
  l.model = render::Lighting::Model::kLambert;
  if (meta) (*meta)["model"] = "lambert";
  if (meta) (*meta)["ambient"] = {l.ambient.x(), l.ambient.y(), l.ambient.z()};
  if (meta) (*meta)["direction"] = {l.light_direction.x(), l.light_direction.y(), l.light_direction.z()};
  if (meta) (*meta)["color"] = {l.light_color.x(), l.light_color.y(), l.light_color.z()};
  return l;
}

int draw_random_occluders(Random& rng, int max_count, cv::Mat* image, cv::Mat* labels) {
  const int n = rng.integer(0, max_count);
  const int size = image->cols;
  for (int k = 0; k < n; ++k) {
    const cv::Scalar colour(255 * rng.uniform(), 255 * rng.uniform(), 255 * rng.uniform());
    const cv::Point centre(static_cast<int>(rng.uniform(0.1, 0.9) * size), static_cast<int>(rng.uniform(0.1, 0.9) * size));
    cv::Mat shape = cv::Mat::zeros(image->size(), CV_8U);
    if (rng.chance(0.5)) {
      const cv::Size axes(static_cast<int>(rng.uniform(0.04, 0.14) * size), static_cast<int>(rng.uniform(0.04, 0.14) * size));
      cv::ellipse(shape, centre, axes, rng.uniform(0, 180), 0, 360, cv::Scalar(255), cv::FILLED, cv::LINE_8);
    } else {
      const double angle = rng.uniform(0, CV_PI), len = rng.uniform(0.15, 0.5) * size;
      const cv::Point d(static_cast<int>(std::cos(angle) * len / 2), static_cast<int>(std::sin(angle) * len / 2));
      cv::line(shape, centre - d, centre + d, cv::Scalar(255), std::max(2, static_cast<int>(rng.uniform(0.02, 0.06) * size)),
               cv::LINE_8);
    }
    image->setTo(colour, shape);
    if (labels) labels->setTo(cv::Scalar(0), shape);
  }
  return n;
}

}  // namespace rafare::dataset

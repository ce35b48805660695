#include "rafare/render/shading.h"

#include <algorithm>
#include <cmath>

#include "rafare/core/error.h"

namespace rafare::render {

Eigen::Vector3f sample_texture(const cv::Mat& tex, const Eigen::Vector2f& uv) {
  if (tex.empty() || tex.type() != CV_8UC3)
    throw Error("sample_texture: texture is " + std::string(tex.empty() ? "empty" : "not CV_8UC3") +
                " (expected an 8-bit 3-channel BGR image)");
  const int W = tex.cols, H = tex.rows;
  // Continuous texel coordinates with texel centres at integers.
  const float x = std::clamp(uv.x() * W - 0.5f, 0.0f, float(W - 1));
  const float y = std::clamp((1.0f - uv.y()) * H - 0.5f, 0.0f, float(H - 1));
  const int x0 = std::min(int(x), W - 1), y0 = std::min(int(y), H - 1);
  const int x1 = std::min(x0 + 1, W - 1), y1 = std::min(y0 + 1, H - 1);
  const float fx = x - x0, fy = y - y0;
  const cv::Vec3b& p00 = tex.at<cv::Vec3b>(y0, x0);
  const cv::Vec3b& p01 = tex.at<cv::Vec3b>(y0, x1);
  const cv::Vec3b& p10 = tex.at<cv::Vec3b>(y1, x0);
  const cv::Vec3b& p11 = tex.at<cv::Vec3b>(y1, x1);
  Eigen::Vector3f rgb;
  for (int c = 0; c < 3; ++c) {
    const float top = p00[c] + fx * (p01[c] - p00[c]);
    const float bot = p10[c] + fx * (p11[c] - p10[c]);
    rgb[2 - c] = (top + fy * (bot - top)) / 255.0f;  // BGR -> RGB
  }
  return rgb;
}

std::array<float, 9> sh_basis(const Eigen::Vector3f& n) {
  const float x = n.x(), y = n.y(), z = n.z();
  return {0.2820948f,
          0.4886025f * y,
          0.4886025f * z,
          0.4886025f * x,
          1.0925484f * x * y,
          1.0925484f * y * z,
          0.3153916f * (3.0f * z * z - 1.0f),
          1.0925484f * x * z,
          0.5462742f * (x * x - y * y)};
}

Eigen::Vector3f shade(const Eigen::Vector3f& albedo, const Eigen::Vector3f& n, const Lighting& L) {
  Eigen::Vector3f rgb = albedo;
  switch (L.model) {
    case Lighting::Model::kUnlit:
      rgb = albedo;
      break;
    case Lighting::Model::kLambert: {
      const float len = L.light_direction.norm();
      const float ndl = len > 0 ? std::max(0.0f, n.dot(L.light_direction) / len) : 0.0f;
      rgb = albedo.cwiseProduct(L.ambient + L.light_color * ndl);
      break;
    }
    case Lighting::Model::kSphericalHarmonics: {
      const auto Y = sh_basis(n);
      Eigen::Vector3f e = Eigen::Vector3f::Zero();
      for (int k = 0; k < 9; ++k) e += L.sh[k] * Y[k];
      rgb = albedo.cwiseProduct(e);
      break;
    }
  }
  return rgb.cwiseMax(0.0f).cwiseMin(1.0f);
}

cv::Vec3b to_bgr8(const Eigen::Vector3f& rgb) {
  auto q = [](float v) { return static_cast<uchar>(std::clamp(v, 0.0f, 1.0f) * 255.0f + 0.5f); };
  return cv::Vec3b(q(rgb.z()), q(rgb.y()), q(rgb.x()));
}

}  // namespace rafare::render

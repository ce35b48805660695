#include "rafare/face/face_texture.h"

#include <opencv2/imgproc.hpp>

#include <cmath>

namespace rafare::face {
namespace {

std::vector<cv::Point> contour(const std::vector<int>& ids, int size) {
  static const geometry::TriangleMesh patch = mediapipe_face_mesh();
  std::vector<cv::Point> pts;
  for (int id : ids)
    pts.emplace_back(static_cast<int>(std::lround(patch.uvs[id].x() * size)),
                     static_cast<int>(std::lround(patch.uvs[id].y() * size)));
  return pts;
}

cv::Vec3d mix(const cv::Vec3d& a, const cv::Vec3d& b, double t) { return a * (1 - t) + b * t; }

cv::Vec3f sample_bilinear(const cv::Mat& img, double u, double v) {
  const double x = std::clamp(u * img.cols - 0.5, 0.0, img.cols - 1.0), y = std::clamp(v * img.rows - 0.5, 0.0, img.rows - 1.0);
  const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);
  const int x1 = std::min(x0 + 1, img.cols - 1), y1 = std::min(y0 + 1, img.rows - 1);
  const double tx = x - x0, ty = y - y0;
  cv::Vec3f out;
  for (int c = 0; c < 3; ++c) {
    const double a = img.at<cv::Vec3b>(y0, x0)[c] * (1 - tx) + img.at<cv::Vec3b>(y0, x1)[c] * tx;
    const double b = img.at<cv::Vec3b>(y1, x0)[c] * (1 - tx) + img.at<cv::Vec3b>(y1, x1)[c] * tx;
    out[c] = static_cast<float>((a * (1 - ty) + b * ty) / 255.0);
  }
  return out;
}

}  // namespace

TextureParams TextureParams::sample(Random& rng) {
  TextureParams p;
  p.seed = rng.bits();
  // Skin tones from light to dark along a plausible BGR ramp.
  const double t = rng.uniform();
  p.skin = mix(cv::Vec3d(0.72, 0.80, 0.93), cv::Vec3d(0.22, 0.30, 0.42), t) +
           cv::Vec3d(rng.normal(0, 0.02), rng.normal(0, 0.02), rng.normal(0, 0.02));
  const double h = rng.uniform();
  p.hair = h < 0.6 ? cv::Vec3d(0.05, 0.07, 0.10) * rng.uniform(0.6, 1.6)
                   : (h < 0.85 ? cv::Vec3d(0.15, 0.30, 0.45) : cv::Vec3d(0.55, 0.55, 0.58)) * rng.uniform(0.7, 1.2);
  p.lips = mix(p.skin, cv::Vec3d(0.30, 0.28, 0.65), rng.uniform(0.35, 0.75));
  const double e = rng.uniform();
  p.iris = e < 0.6 ? cv::Vec3d(0.08, 0.18, 0.30) : (e < 0.8 ? cv::Vec3d(0.45, 0.35, 0.20) : cv::Vec3d(0.25, 0.40, 0.30));
  p.tint = rng.uniform(0.02, 0.08);
  p.redness = rng.uniform(0.0, 0.12);
  p.blemishes = rng.integer(0, 25);
  p.freckles = rng.chance(0.2) ? rng.integer(20, 120) : 0;
  p.pores = rng.uniform(0.01, 0.05);
  p.brow_density = rng.uniform(0.6, 1.0);
  return p;
}

cv::Mat procedural_texture(const TextureParams& p, int size) {
  Random rng(p.seed);
  cv::Mat f(size, size, CV_64FC3);
  const double s = size;
  static const geometry::TriangleMesh patch = mediapipe_face_mesh();
  auto uvp = [&](int id) { return cv::Point2d(patch.uvs[id].x() * s, patch.uvs[id].y() * s); };
  const cv::Point2d lcheek = uvp(425), rcheek = uvp(205), nose = uvp(MediapipeContours::kNoseTip);
  for (int r = 0; r < size; ++r)
    for (int c = 0; c < size; ++c) {
      const double u = c / s, v = r / s;
      const double low = fractal_noise(u * 6, v * 6, 0.5, p.seed, 3);
      const double pore = value_noise(u * 180, v * 180, 0.25, p.seed + 3) * value_noise(u * 40, v * 40, 0.75, p.seed + 4);
      auto g = [&](const cv::Point2d& q, double sig) {
        return std::exp(-((c - q.x) * (c - q.x) + (r - q.y) * (r - q.y)) / (2 * sig * sig * s * s));
      };
      const double red = p.redness * (g(lcheek, 0.06) + g(rcheek, 0.06) + 0.7 * g(nose, 0.03));
      cv::Vec3d col = p.skin * (1 + p.tint * low + p.pores * pore);
      col = mix(col, cv::Vec3d(0.30, 0.30, 0.75), std::min(1.0, red));
      f.at<cv::Vec3d>(r, c) = col;
    }
  // Blemishes and freckles: small soft spots.
  for (int i = 0; i < p.blemishes + p.freckles; ++i) {
    const bool freckle = i >= p.blemishes;
    const cv::Point centre(static_cast<int>(rng.uniform(0.2, 0.8) * s), static_cast<int>(rng.uniform(0.15, 0.9) * s));
    const int radius = std::max(1, static_cast<int>((freckle ? rng.uniform(0.002, 0.004) : rng.uniform(0.003, 0.008)) * s));
    const cv::Vec3d tone = freckle ? p.skin * 0.7 : mix(p.skin, cv::Vec3d(0.25, 0.25, 0.55), rng.uniform(0.3, 0.7));
    cv::circle(f, centre, radius, cv::Scalar(tone[0], tone[1], tone[2]), cv::FILLED, cv::LINE_AA);
  }
  // Lips, then the mouth interior on top.
  const cv::Vec3d mouth(0.10, 0.10, 0.25);
  std::vector<std::vector<cv::Point>> poly{contour(MediapipeContours::lips_outer(), size)};
  cv::fillPoly(f, poly, cv::Scalar(p.lips[0], p.lips[1], p.lips[2]), cv::LINE_AA);
  poly = {contour(MediapipeContours::lips_inner(), size)};
  cv::fillPoly(f, poly, cv::Scalar(mouth[0], mouth[1], mouth[2]), cv::LINE_AA);
  // Brows: hair strokes inside the brow contours.
  for (const auto* ids : {&MediapipeContours::left_brow(), &MediapipeContours::right_brow()}) {
    const auto pts = contour(*ids, size);
    cv::Mat m = cv::Mat::zeros(size, size, CV_8U);
    cv::fillPoly(m, std::vector<std::vector<cv::Point>>{pts}, cv::Scalar(255));
    const cv::Rect box = cv::boundingRect(pts);
    for (int i = 0; i < 400; ++i) {
      const cv::Point a(box.x + static_cast<int>(rng.uniform() * box.width), box.y + static_cast<int>(rng.uniform() * box.height));
      if (!m.at<uint8_t>(a) || !rng.chance(p.brow_density)) continue;
      const double ang = rng.normal(a.x < s / 2 ? -0.3 : 3.44, 0.25);
      const cv::Point b(a.x + static_cast<int>(std::cos(ang) * 0.012 * s), a.y + static_cast<int>(std::sin(ang) * 0.012 * s));
      cv::line(f, a, b, cv::Scalar(p.hair[0], p.hair[1], p.hair[2]), 1, cv::LINE_AA);
    }
  }
  // Eyes: sclera, iris, pupil.
  for (const auto* ids : {&MediapipeContours::left_eye(), &MediapipeContours::right_eye()}) {
    const auto pts = contour(*ids, size);
    cv::fillPoly(f, std::vector<std::vector<cv::Point>>{pts}, cv::Scalar(0.85, 0.88, 0.90), cv::LINE_AA);
    const cv::Rect box = cv::boundingRect(pts);
    const cv::Point centre(box.x + box.width / 2, box.y + box.height / 2);
    const int radius = std::max(2, static_cast<int>(box.height * 0.55));
    cv::Mat m = cv::Mat::zeros(size, size, CV_8U);
    cv::fillPoly(m, std::vector<std::vector<cv::Point>>{pts}, cv::Scalar(255));
    cv::Mat iris = f.clone();
    cv::circle(iris, centre, radius, cv::Scalar(p.iris[0], p.iris[1], p.iris[2]), cv::FILLED, cv::LINE_AA);
    cv::circle(iris, centre, std::max(1, radius / 2), cv::Scalar(0.03, 0.03, 0.03), cv::FILLED, cv::LINE_AA);
    iris.copyTo(f, m);
  }
  cv::GaussianBlur(f, f, cv::Size(3, 3), 0.6);
  cv::Mat out;
  f.convertTo(out, CV_8UC3, 255.0);
  return out;
}

std::vector<Eigen::Vector3f> bake_vertex_colors(const HeadTemplate& head, const cv::Mat& texture, const TextureParams& p) {
  const size_t nv = head.mesh.vertices.size();
  std::vector<Eigen::Vector3f> colors(nv);
  for (size_t v = 0; v < nv; ++v) {
    const double w = std::clamp(head.face_weight[static_cast<long>(v)], 0.0, 1.0);
    const auto& pos = head.mesh.vertices[v];
    // Hair above the ears, skin (neck) below, with a soft hairline.
    const double yh = head.center.y() - 3.0;
    const double t = std::clamp((pos.y() - (yh - 0.5)) / 1.0, 0.0, 1.0);
    const cv::Vec3d hair = p.hair * (1 + 0.15 * fractal_noise(pos.x() * 3, pos.y() * 0.5, pos.z() * 3, p.seed + 11, 3));
    const cv::Vec3d cap = hair * t + p.skin * (1 - t);
    cv::Vec3f tex(0, 0, 0);
    if (w > 0) tex = sample_bilinear(texture, head.uv(static_cast<long>(v), 0), head.uv(static_cast<long>(v), 1));
    // BGR -> RGB for TriangleMesh::colors.
    Eigen::Vector3f rgb;
    for (int c = 0; c < 3; ++c) rgb[2 - c] = static_cast<float>(std::clamp(w * tex[c] + (1 - w) * cap[c], 0.0, 1.0));
    colors[v] = rgb;
  }
  return colors;
}

}  // namespace rafare::face

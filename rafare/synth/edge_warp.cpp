#include "rafare/synth/edge_warp.h"

#include <cmath>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "rafare/core/error.h"

namespace rafare::synth {

namespace {

constexpr int kSectors = 360;

int sector_of(double dx, double dy) {
  double a = std::atan2(dy, dx);
  if (a < 0) a += 2 * M_PI;
  return std::min(kSectors - 1, static_cast<int>(a / (2 * M_PI) * kSectors));
}

// Farthest pixel radius per sector (-1 where the mask has none).
std::vector<double> edge_radii(const cv::Mat& mask, double cx, double cy) {
  std::vector<double> r(kSectors, -1);
  for (int y = 0; y < mask.rows; ++y)
    for (int x = 0; x < mask.cols; ++x)
      if (mask.at<uint8_t>(y, x)) {
        const double dx = x - cx, dy = y - cy;
        double& s = r[sector_of(dx, dy)];
        s = std::max(s, std::sqrt(dx * dx + dy * dy) + 0.5);  // to the pixel's outer edge
      }
  return r;
}

// Circular mean over 5 sectors of the sectors that have a value.
std::vector<double> smooth(const std::vector<double>& r) {
  std::vector<double> out(kSectors, -1);
  for (int s = 0; s < kSectors; ++s) {
    double sum = 0;
    int n = 0;
    for (int d = -2; d <= 2; ++d) {
      const double v = r[(s + d + kSectors) % kSectors];
      if (v >= 0) sum += v, ++n;
    }
    if (r[s] >= 0 && n) out[s] = sum / n;
  }
  return out;
}

}  // namespace

cv::Mat EdgeWarp::warp_image(const cv::Mat& image) const {
  cv::Mat out;
  cv::remap(image, out, map_x, map_y, cv::INTER_LINEAR, cv::BORDER_REPLICATE);
  return out;
}

cv::Mat EdgeWarp::warp_labels(const cv::Mat& labels) const {
  cv::Mat out;
  cv::remap(labels, out, map_x, map_y, cv::INTER_NEAREST, cv::BORDER_REPLICATE);
  return out;
}

EdgeWarp face_edge_warp(const cv::Mat& host_face, const cv::Mat& target, const EdgeWarpOptions& o) {
  if (host_face.type() != CV_8U || target.type() != CV_8U || host_face.size() != target.size())
    throw Error("face_edge_warp: expected two CV_8U masks of one size");
  if (!(o.reach > 1)) throw Error("face_edge_warp: reach is " + std::to_string(o.reach) + ", expected > 1");
  if (!(o.max_stretch >= 1))
    throw Error("face_edge_warp: max_stretch is " + std::to_string(o.max_stretch) + ", expected >= 1");
  EdgeWarp w;
  w.map_x.create(target.size(), CV_32F);
  w.map_y.create(target.size(), CV_32F);
  for (int y = 0; y < target.rows; ++y)
    for (int x = 0; x < target.cols; ++x) w.map_x.at<float>(y, x) = static_cast<float>(x), w.map_y.at<float>(y, x) = static_cast<float>(y);
  const cv::Moments m = cv::moments(target, true);
  if (m.m00 <= 0 || cv::countNonZero(host_face) == 0) return w;
  const double cx = m.m10 / m.m00, cy = m.m01 / m.m00;
  // The host face's components that overlap the target.
  cv::Mat components;
  const int n = cv::connectedComponents(host_face > 0, components, 8, CV_32S);
  std::vector<char> keep(n, 0);
  for (int y = 0; y < target.rows; ++y)
    for (int x = 0; x < target.cols; ++x)
      if (target.at<uint8_t>(y, x)) keep[components.at<int>(y, x)] = 1;
  keep[0] = 0;
  cv::Mat host = cv::Mat::zeros(target.size(), CV_8U);
  for (int y = 0; y < target.rows; ++y)
    for (int x = 0; x < target.cols; ++x)
      if (keep[components.at<int>(y, x)]) host.at<uint8_t>(y, x) = 255;
  const std::vector<double> rh = smooth(edge_radii(host, cx, cy)), rt_raw = smooth(edge_radii(target, cx, cy));
  std::vector<double> rt(kSectors), rH(kSectors);
  for (int s = 0; s < kSectors; ++s) {
    rH[s] = rh[s];
    rt[s] = rt_raw[s];
    if (rH[s] < 0 || rt[s] < 0) rH[s] = rt[s] = -1;  // no edge to move in this sector
    else rH[s] = std::min(rH[s], o.max_stretch * rt[s]);
  }
  for (int y = 0; y < target.rows; ++y)
    for (int x = 0; x < target.cols; ++x) {
      const double dx = x - cx, dy = y - cy, r = std::sqrt(dx * dx + dy * dy);
      if (r < 1e-9) continue;
      // Interpolate the two radii between sector centres.
      double a = std::atan2(dy, dx);
      if (a < 0) a += 2 * M_PI;
      const double f = a / (2 * M_PI) * kSectors - 0.5;
      const int s0 = (static_cast<int>(std::floor(f)) + kSectors) % kSectors, s1 = (s0 + 1) % kSectors;
      const double t = f - std::floor(f);
      if (rH[s0] < 0 || rH[s1] < 0) continue;
      const double r_h = (1 - t) * rH[s0] + t * rH[s1], r_t = (1 - t) * rt[s0] + t * rt[s1];
      const double r_out = o.reach * std::max(r_h, r_t);
      double r_src = r;
      if (r <= r_t)
        r_src = r * r_h / r_t;
      else if (r < r_out)
        r_src = r_h + (r - r_t) * (r_out - r_h) / (r_out - r_t);
      const double k = r_src / r;
      w.map_x.at<float>(y, x) = static_cast<float>(cx + dx * k);
      w.map_y.at<float>(y, x) = static_cast<float>(cy + dy * k);
    }
  return w;
}

}  // namespace rafare::synth

#include "rafare/video/face_framing.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "rafare/core/error.h"

namespace rafare::video {

namespace {

// The fits described in the header (least squares over the 480 images).
constexpr double kDx[4] = {0.0412, -0.4291, 0.1641, -0.1958};
constexpr double kDy[4] = {-0.0641, 0.0199, -1.0345, 0.4674};
constexpr double kR[4] = {2.8903, -0.2792, -0.0503, -2.5734};
constexpr double kMaskSide = 1.3835;
constexpr double kMaskUp = 0.0215;

double linear(const double (&c)[4], double f, double g, double h) { return c[0] + c[1] * f + c[2] * g + c[3] * h; }

}  // namespace

CropBox crop_from_detection(const FaceDetection& d) {
  const double w = d.box.width;
  if (!(w > 0)) throw Error("crop_from_detection: a face box of width " + std::to_string(w));
  const cv::Point2d eyes = 0.5 * (d.keypoints[0] + d.keypoints[1]);
  const double f = (d.keypoints[2].x - eyes.x) / w, g = (d.keypoints[2].y - eyes.y) / w,
               h = (d.keypoints[3].y - eyes.y) / w;
  CropBox c;
  c.cx = d.box.x + w / 2 + w * linear(kDx, f, g, h);
  c.cy = d.box.y + d.box.height / 2 + w * linear(kDy, f, g, h);
  c.size = w * std::max(1.0, linear(kR, f, g, h));
  return c;
}

cv::Point2d crop_to_frame(const CropBox& box, int size, const cv::Point2d& p) {
  // Crop pixel centres 0 .. size-1 span the box's first to last frame pixel centre.
  const double s = size > 1 ? (box.size - 1) / (size - 1) : 1.0;
  return {box.cx - (box.size - 1) / 2 + p.x * s, box.cy - (box.size - 1) / 2 + p.y * s};
}

std::optional<cv::Rect2d> mask_box(const cv::Mat& mask, const CropBox& within, double min_fraction) {
  if (mask.empty() || mask.type() != CV_8UC1) throw Error("mask_box: expected a CV_8UC1 mask");
  std::vector<cv::Point> on;
  cv::findNonZero(mask, on);
  if (on.empty() || double(on.size()) < min_fraction * mask.total()) return std::nullopt;
  const cv::Rect b = cv::boundingRect(on);
  const int n = mask.cols;
  const double px = within.size / n;  // frame pixels per mask pixel
  const cv::Point2d tl = crop_to_frame(within, n, cv::Point2d(b.x, b.y));
  const cv::Point2d br = crop_to_frame(within, n, cv::Point2d(b.x + b.width - 1, b.y + b.height - 1));
  // Pixel centres of the first and last row and column, widened by half a pixel each side.
  return cv::Rect2d(tl.x - px / 2, tl.y - px / 2, br.x - tl.x + px, br.y - tl.y + px);
}

std::optional<CropBox> crop_from_mask(const cv::Mat& mask, const CropBox& within, double min_fraction) {
  const std::optional<cv::Rect2d> b = mask_box(mask, within, min_fraction);
  if (!b) return std::nullopt;
  CropBox c;
  c.size = kMaskSide * b->height;
  c.cx = b->x + b->width / 2;
  c.cy = b->y + b->height / 2 - kMaskUp * c.size;
  return c;
}

cv::Mat extract_crop(const cv::Mat& frame, const CropBox& box, int size, render::ResizeMode mode) {
  if (frame.empty()) throw Error("extract_crop: an empty frame");
  if (!(box.size >= 2)) throw Error("extract_crop: a crop of side " + std::to_string(box.size) + " pixels");
  const int side = static_cast<int>(std::lround(box.size));
  const int x0 = static_cast<int>(std::lround(box.cx - (side - 1) / 2.0));
  const int y0 = static_cast<int>(std::lround(box.cy - (side - 1) / 2.0));
  // Pad the frame as far as the crop leaves it, repeating its border.
  const int left = std::max(0, -x0), top = std::max(0, -y0);
  const int right = std::max(0, x0 + side - frame.cols), bottom = std::max(0, y0 + side - frame.rows);
  cv::Mat square;
  if (left || top || right || bottom) {
    const cv::Rect inside(std::max(0, x0), std::max(0, y0), std::min(frame.cols, x0 + side) - std::max(0, x0),
                          std::min(frame.rows, y0 + side) - std::max(0, y0));
    if (inside.width <= 0 || inside.height <= 0) throw Error("extract_crop: the crop lies outside the frame");
    cv::copyMakeBorder(frame(inside), square, top, bottom, left, right, cv::BORDER_REPLICATE);
  } else {
    square = frame(cv::Rect(x0, y0, side, side));
  }
  return render::resize_square(square, size, mode);
}

CropBox CropSmoother::filter(const CropBox& m, double t) {
  const double v[3] = {m.cx, m.cy, m.size};
  if (!has_ || !(t > t_)) {
    if (!has_) {
      for (int i = 0; i < 3; ++i) x_[i] = v[i], dx_[i] = 0;
      has_ = true;
      t_ = t;
    }
    return {x_[0], x_[1], x_[2]};
  }
  const double dt = t - t_;
  t_ = t;
  auto alpha = [dt](double cutoff) {
    const double tau = 1.0 / (2 * M_PI * cutoff);
    return 1.0 / (1.0 + tau / dt);
  };
  const double side = std::max(1.0, x_[2]);
  for (int i = 0; i < 3; ++i) {
    const double d = (v[i] - x_[i]) / dt / side;  // side per second
    const double ad = alpha(options_.d_cutoff);
    dx_[i] = ad * d + (1 - ad) * dx_[i];
    const double a = alpha(options_.min_cutoff + options_.beta * std::abs(dx_[i]));
    x_[i] = a * v[i] + (1 - a) * x_[i];
  }
  return {x_[0], x_[1], x_[2]};
}

}  // namespace rafare::video

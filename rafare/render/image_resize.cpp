#include "rafare/render/image_resize.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <string>

#include "rafare/core/error.h"
#include "rafare/core/labels.h"

namespace rafare::render {

cv::Mat resize_square(const cv::Mat& image, int size, ResizeMode mode) {
  if (image.empty()) throw Error("resize_square: the image is empty");
  if (image.rows != image.cols)
    throw Error("resize_square: the image is " + std::to_string(image.cols) + "x" + std::to_string(image.rows) +
                ", expected a square image");
  if (size < 2) throw Error("resize_square: size is " + std::to_string(size) + ", expected >= 2");
  if (image.rows == size) return image.clone();
  // Destination pixel k samples source position k * f: the two border centres map onto each other.
  const double f = static_cast<double>(image.rows - 1) / (size - 1);
  cv::Mat src = image;
  if (mode == ResizeMode::kImage && f > 1) {
    // A Gaussian that, composed with bilinear sampling, approximates an area filter of width f.
    const double sigma = 0.5 * std::sqrt(f * f - 1);
    cv::GaussianBlur(image, src, cv::Size(0, 0), sigma, sigma, cv::BORDER_REPLICATE);
  }
  const cv::Matx23d dst_to_src(f, 0, 0, 0, f, 0);
  cv::Mat out;
  cv::warpAffine(src, out, dst_to_src, cv::Size(size, size),
                 (mode == ResizeMode::kLabels ? cv::INTER_NEAREST : cv::INTER_LINEAR) | cv::WARP_INVERSE_MAP,
                 cv::BORDER_REPLICATE);
  return out;
}

cv::Mat center_square(const cv::Mat& image) {
  const int s = std::min(image.rows, image.cols);
  return image(cv::Rect((image.cols - s) / 2, (image.rows - s) / 2, s, s));
}

cv::Mat flip_parsing(const cv::Mat& parsing) {
  if (parsing.empty() || parsing.type() != CV_8UC1)
    throw Error("flip_parsing: expected a non-empty 8-bit one-channel label map");
  cv::Mat f;
  cv::flip(parsing, f, 1);
  for (auto it = f.begin<uint8_t>(); it != f.end<uint8_t>(); ++it) *it = static_cast<uint8_t>(flip_label(*it));
  return f;
}

}  // namespace rafare::render

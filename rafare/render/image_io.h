#pragma once
// Image files of the project: PNGs written atomically (encoded in memory,
// then rafare/core/atomic_file.h), so no half-written image is ever left, and
// images read with errors that name the file.
#include <opencv2/core.hpp>

#include <string>

namespace rafare::render {

// `image`: 8-bit 1 or 3 channels (BGR, as OpenCV writes), or 16-bit. Throws
// rafare::Error naming the path if it cannot be encoded or written.
void write_png(const std::string& path, const cv::Mat& image);

// cv::imread(path, flags): an empty Mat when the file is missing or not an
// image (callers say what they expected), and rafare::Error naming the file
// where OpenCV throws (a header claiming more than 2^30 pixels, a decoder
// failure), so that no OpenCV assertion reaches the user unnamed.
cv::Mat read_image(const std::string& path, int flags);

}  // namespace rafare::render

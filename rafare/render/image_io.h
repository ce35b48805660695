#pragma once
// Image files of the project: PNGs written atomically (encoded in memory,
// then rafare/core/atomic_file.h), so no half-written image is ever left.
#include <opencv2/core.hpp>

#include <string>

namespace rafare::render {

// `image`: 8-bit 1 or 3 channels (BGR, as OpenCV writes), or 16-bit. Throws
// rafare::Error naming the path if it cannot be encoded or written.
void write_png(const std::string& path, const cv::Mat& image);

}  // namespace rafare::render

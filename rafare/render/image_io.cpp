#include "rafare/render/image_io.h"

#include <opencv2/imgcodecs.hpp>

#include <vector>

#include "rafare/core/atomic_file.h"
#include "rafare/core/error.h"

namespace rafare::render {

void write_png(const std::string& path, const cv::Mat& image) {
  std::vector<uchar> buf;
  if (image.empty() || !cv::imencode(".png", image, buf))
    throw Error("cannot encode '" + path + "' as PNG (image " + std::to_string(image.cols) + "x" +
                std::to_string(image.rows) + ", type " + std::to_string(image.type()) + ")");
  write_file_atomically(path, std::string(buf.begin(), buf.end()));
}

cv::Mat read_image(const std::string& path, int flags) {
  try {
    return cv::imread(path, flags);
  } catch (const cv::Exception& e) {
    const std::string why = e.err.find("CV_IO_MAX_IMAGE_PIXELS") != std::string::npos
                                ? "its header claims more pixels than OpenCV's limit of 2^30 (CV_IO_MAX_IMAGE_PIXELS)"
                                : e.err;
    throw Error("cannot read image '" + path + "': " + why);
  }
}

}  // namespace rafare::render

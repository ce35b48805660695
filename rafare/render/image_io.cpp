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

}  // namespace rafare::render

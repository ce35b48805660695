#include "rafare/synth/poisson_blend.h"

#include <opencv2/imgproc.hpp>
#include <opencv2/photo.hpp>
#include <string>

#include "rafare/core/error.h"

namespace rafare::synth {

cv::Mat poisson_blend(const cv::Mat& host, const cv::Mat& face, const cv::Mat& mask) {
  if (host.type() != CV_8UC3 || face.type() != CV_8UC3 || mask.type() != CV_8UC1)
    throw Error("poisson_blend: expected 8-bit BGR host and face and an 8-bit single-channel mask");
  if (host.size() != face.size() || host.size() != mask.size())
    throw Error("poisson_blend: host " + std::to_string(host.cols) + "x" + std::to_string(host.rows) + ", face " +
                std::to_string(face.cols) + "x" + std::to_string(face.rows) + " and mask " +
                std::to_string(mask.cols) + "x" + std::to_string(mask.rows) + " differ in size");
  // seamlessClone needs the mask off the image border (its Laplacian stencil
  // reads one pixel around): clear a 1-pixel frame.
  cv::Mat m = mask != 0;
  m.row(0).setTo(0);
  m.row(m.rows - 1).setTo(0);
  m.col(0).setTo(0);
  m.col(m.cols - 1).setTo(0);
  if (cv::countNonZero(m) == 0) return host.clone();
  const cv::Rect box = cv::boundingRect(m);
  // seamlessClone places the source's mask box centred at `center` in the destination.
  const cv::Point center(box.x + box.width / 2, box.y + box.height / 2);
  cv::Mat blended;
  cv::seamlessClone(face, host, m, center, blended, cv::NORMAL_CLONE);
  // Outside the mask the host stays exactly as it was.
  cv::Mat out = host.clone();
  blended.copyTo(out, m);
  return out;
}

}  // namespace rafare::synth

#pragma once
// Synthesis stage 6: Poisson blending of the rendered (complemented,
// inpainted) face into the host image (OpenCV seamlessClone, NORMAL_CLONE):
// inside the mask the result keeps the face's gradients and meets the host at
// the mask's edge; outside the mask every pixel is the host's, bit for bit.
#include <opencv2/core.hpp>

namespace rafare::synth {

// host, face: CV_8UC3 of one size; mask: CV_8UC1 of that size, nonzero where
// the face replaces the host. Returns the blended image (CV_8UC3). An empty
// mask returns the host. Throws rafare::Error on mismatched sizes or types.
cv::Mat poisson_blend(const cv::Mat& host, const cv::Mat& face, const cv::Mat& mask);

}  // namespace rafare::synth

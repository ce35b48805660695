#pragma once
// Resizing images between resolutions of the cube frame (FACTS.md): pixel
// centres of column 0 and column W - 1 sit at x = -1 and x = +1 at every
// resolution (grid_sample's align_corners=True), so a resized image stays
// aligned with the 3D points, masks and meshes of its sample. OpenCV's
// cv::resize uses half-pixel centres instead, which shifts content by up to
// half a source pixel at the border. And the parsing map's mirror image,
// whose left and right labels swap.
#include <opencv2/core.hpp>

namespace rafare::render {

// How values are interpolated.
enum class ResizeMode {
  kImage,   // bilinear, with a Gaussian anti-alias prefilter when shrinking
  kLabels,  // nearest (parsing maps, masks): no new values appear
};

// `image`: square, any depth and channel count. Returns a `size` x `size`
// image with the same type; a copy when the size already matches. Throws
// rafare::Error if the image is empty or not square, or size < 2.
cv::Mat resize_square(const cv::Mat& image, int size, ResizeMode mode);

// The centred square of side min(W, H) (a view, no copy).
cv::Mat center_square(const cv::Mat& image);

// `parsing`: an 8-bit one-channel label map (core/labels.h), any size.
// Returns it mirrored left to right with left and right labels swapped
// (flip_label), as a face seen in a mirror is parsed. Throws rafare::Error
// if it is empty or not CV_8UC1.
cv::Mat flip_parsing(const cv::Mat& parsing);

}  // namespace rafare::render

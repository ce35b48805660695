#pragma once
// Where the model's input square lies in a photograph or a video frame: the
// crop that frames a face as the training data is framed (the cube [-1, 1]^2
// is the image; the head about 128 mm per cube unit, the face mask about 0.72
// of the image high; rafare/dataset/random_face.h), from a BlazeFace
// detection or from the face mask of the previous crop's parsing. No torch.
//
// Both mappings are linear fits on the embedded dataset's 480 images
// (seed 0, generator version 3; each image's true crop is centred on its
// head, meta.json head_center, with the side that frames the head at the
// dataset's mean 127.98 mm per cube unit):
//  - detection: features f = (nose - eyes).x / w, g = (nose - eyes).y / w and
//    h = (mouth - eyes).y / w of the box width w and the eye midpoint; the
//    crop's centre is the box centre + w (dx, dy) and its side w r, each of
//    (dx, dy, r) = c0 + c1 f + c2 g + c3 h;
//  - face mask: side 1.3835 x the mask's bounding-box height, centre the
//    box's centre moved up 0.0215 side.
// On 120 random faces of another seed (|yaw| < 35, |pitch| < 10, |roll| < 10
// degrees; tests/video/test_face_framing.cpp) the rms errors are, as
// fractions of the side: detection centre 0.031 and side 0.062, mask centre
// 0.025 and side 0.059; the training images themselves vary the head's scale
// by +-7% and its centre by +-2% of the side.
// Pixel coordinates are the image's: x right, y down, pixel centres at
// integers.
#include <optional>

#include <opencv2/core.hpp>

#include "rafare/render/image_resize.h"
#include "rafare/video/face_detector.h"

namespace rafare::video {

// A square crop: centre and side in pixels of the frame.
struct CropBox {
  double cx = 0, cy = 0, size = 0;
  cv::Rect2d rect() const { return {cx - size / 2, cy - size / 2, size, size}; }
};

// The training framing of the face `d` found.
CropBox crop_from_detection(const FaceDetection& d);

// The bounding box in frame pixels of a mask (CV_8U, nonzero on the face) of
// the `within` crop resampled to mask.cols square; nullopt when fewer than
// min_fraction of its pixels are set.
std::optional<cv::Rect2d> mask_box(const cv::Mat& mask, const CropBox& within, double min_fraction);

// The training framing from the face mask (CV_8U, nonzero on the face) of the
// `within` crop resampled to mask.cols x mask.rows; nullopt when the mask has
// fewer than min_fraction of its pixels set.
std::optional<CropBox> crop_from_mask(const cv::Mat& mask, const CropBox& within, double min_fraction = 0.02);

// The `size` x `size` model input of `frame` inside `box` (the cube frame's
// pixel convention, render/image_resize.h); outside the frame, the border
// pixels repeated.
cv::Mat extract_crop(const cv::Mat& frame, const CropBox& box, int size,
                     render::ResizeMode mode = render::ResizeMode::kImage);

// A crop point (column, row of a crop of `size` pixels shown at `box`) in the frame.
cv::Point2d crop_to_frame(const CropBox& box, int size, const cv::Point2d& p);

// The One Euro filter (Casiez et al., CHI 2012) on the crop's centre and side,
// in units of the side so that it is the same at any image size: a low
// cut-off (little jitter) while the face is still, a higher one (little lag)
// as it moves.
struct OneEuroOptions {
  double min_cutoff = 1.0;  // Hz at rest
  double beta = 1.0;        // cut-off increase per (side per second) of speed
  double d_cutoff = 1.0;    // Hz of the speed estimate
};

class CropSmoother {
 public:
  explicit CropSmoother(const OneEuroOptions& options = {}) : options_(options) {}
  // The filtered box for the measurement at time t (seconds, increasing).
  CropBox filter(const CropBox& measured, double t);
  void reset() { has_ = false; }

 private:
  OneEuroOptions options_;
  bool has_ = false;
  double t_ = 0;
  double x_[3] = {0, 0, 0}, dx_[3] = {0, 0, 0};
};

}  // namespace rafare::video

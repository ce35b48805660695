#include "rafare/video/face_tracker.h"

#include <cmath>

#include "rafare/core/error.h"
#include "rafare/core/labels.h"

namespace rafare::video {

cv::Mat face_pixels(const cv::Mat& labels) {
  cv::Mat m(labels.size(), CV_8UC1);
  for (int r = 0; r < labels.rows; ++r)
    for (int c = 0; c < labels.cols; ++c) m.at<uint8_t>(r, c) = is_face_label(labels.at<uint8_t>(r, c)) ? 255 : 0;
  return m;
}

std::optional<CropBox> FaceTracker::detect_crop(FaceDetector& detector, const cv::Mat& image, float* score) {
  const std::vector<FaceDetection> first = detector.detect(image);
  if (first.empty()) return std::nullopt;
  const CropBox coarse = crop_from_detection(first[0]);
  // Again on that crop, where the face is framed as in the calibration.
  const int n = detector.input_size();
  const std::vector<FaceDetection> again = detector.detect(extract_crop(image, coarse, n));
  if (again.empty()) {
    if (score) *score = first[0].score;
    return coarse;
  }
  FaceDetection d = again[0];
  const cv::Point2d tl = crop_to_frame(coarse, n, d.box.tl()), br = crop_to_frame(coarse, n, d.box.br());
  d.box = cv::Rect2d(tl, br);
  for (auto& k : d.keypoints) k = crop_to_frame(coarse, n, k);
  if (score) *score = d.score;
  return crop_from_detection(d);
}

FaceTracker::FaceTracker(FaceDetector* detector, const FaceTrackerOptions& options, ParseFn parse)
    : detector_(detector), options_(options), parse_(std::move(parse)), smoother_(options.filter) {
  if (!detector_) throw Error("FaceTracker: no detector");
  if (options_.input_size < 2) throw Error("FaceTracker: input_size " + std::to_string(options_.input_size));
}

std::optional<CropBox> FaceTracker::detect_in(const cv::Mat& frame, const CropBox& around, float* score) {
  const int n = detector_->input_size();
  const std::vector<FaceDetection> found = detector_->detect(extract_crop(frame, around, n));
  if (found.empty()) return std::nullopt;
  FaceDetection d = found[0];
  d.box = cv::Rect2d(crop_to_frame(around, n, d.box.tl()), crop_to_frame(around, n, d.box.br()));
  for (auto& k : d.keypoints) k = crop_to_frame(around, n, k);
  *score = d.score;
  return crop_from_detection(d);
}

TrackedFrame FaceTracker::track(const cv::Mat& frame, double t) {
  if (frame.empty() || frame.type() != CV_8UC3) throw Error("FaceTracker: expected a CV_8UC3 frame");
  const int n = options_.input_size;
  TrackedFrame out;
  std::optional<CropBox> measured;
  cv::Mat image, parsing;
  bool parsed = false;
  if (tracking_) {
    // The detector on the previous crop, where the face is framed as in its calibration.
    measured = detect_in(frame, last_, &out.score);
    if (measured) {
      out.source = "track";
    } else if (has_mask_relation_) {
      // The detector lost it in the window: the parsing's face mask places the crop,
      // as the mask stood to the crop at the last detection.
      image = extract_crop(frame, last_, n);
      parsing = parse_(image);
      parsed = true;
      const std::optional<cv::Rect2d> m = mask_box(face_pixels(parsing), last_, options_.min_mask_fraction);
      if (m) {
        CropBox c;
        c.size = mask_side_ * m->height;
        c.cx = m->x + m->width / 2 + mask_dx_ * c.size;
        c.cy = m->y + m->height / 2 + mask_dy_ * c.size;
        if (std::abs(c.size / last_.size - 1) <= options_.max_size_change) measured = c, out.source = "mask";
      }
    }
    if (!measured) tracking_ = false;  // lost: search the whole frame
  }
  if (!tracking_) {
    measured = detect_crop(*detector_, frame, &out.score);
    if (!measured) {
      out.reason = "no face found";
      smoother_.reset();
      return out;
    }
    out.source = "detector";
    parsed = false;
    smoother_.reset();
  }
  const CropBox crop = options_.smooth ? smoother_.filter(*measured, t) : *measured;
  const bool moved = !parsed || std::abs(crop.cx - last_.cx) > options_.recrop_tolerance * crop.size ||
                     std::abs(crop.cy - last_.cy) > options_.recrop_tolerance * crop.size ||
                     std::abs(crop.size - last_.size) > options_.recrop_tolerance * crop.size;
  if (moved) {
    image = extract_crop(frame, crop, n);
    parsing = parse_(image);
  }
  if (out.source != "mask") {
    // How the face mask stands to a crop the detector placed, for the frames it misses.
    if (const std::optional<cv::Rect2d> m = mask_box(face_pixels(parsing), crop, options_.min_mask_fraction)) {
      mask_side_ = crop.size / m->height;
      mask_dx_ = (crop.cx - (m->x + m->width / 2)) / crop.size;
      mask_dy_ = (crop.cy - (m->y + m->height / 2)) / crop.size;
      has_mask_relation_ = true;
    }
  }
  out.found = true;
  out.crop = crop;
  out.image = image;
  out.parsing = parsing;
  last_ = crop;
  tracking_ = true;
  return out;
}

}  // namespace rafare::video

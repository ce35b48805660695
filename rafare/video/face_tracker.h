#pragma once
// Face tracking over video frames (rafare reconstruct --video). BlazeFace
// (face_detector.h) finds the face in the first frame and wherever the track
// is lost, twice (on the whole frame, then on the crop that gave, where the
// face is framed as the detector's calibration was measured). In between it
// runs on the previous frame's crop only (a 128 px window, a few ms); where
// it misses there, the face mask of that crop's parsing places the next crop,
// as the mask stood to the crop at the last detection (so that a parsing
// network's own bias cancels); where the mask is gone too, the track is lost.
// The One Euro filter (face_framing.h) smooths the crop so that the mesh does
// not jump. No torch: the parsing is a callback.
//
// Why not the mask alone between detections: with the 300-iteration parsing
// network of tests/eval/test_video_reconstruction.cpp, the crop placed from
// the previous crop's mask (the absolute calibration of face_framing.h)
// grew from 112 to 179 px in 24 frames and left the moving head behind
// (Chamfer 21.5 mm against 7.3 mm with the true crops): each crop's mask
// feeds the next. The detector on the window has no such loop.
#include <functional>
#include <string>

#include <opencv2/core.hpp>

#include "rafare/video/face_detector.h"
#include "rafare/video/face_framing.h"

namespace rafare::video {

struct FaceTrackerOptions {
  int input_size = 512;      // the model's square input (data.resolution)
  bool smooth = true;        // the One Euro filter on the crop
  OneEuroOptions filter;
  double min_mask_fraction = 0.05;  // of the crop: less face mask than this and the track is lost
  double max_size_change = 0.25;    // a mask-placed crop whose side changes more than this (relative) is lost
  double recrop_tolerance = 0.02;   // of the side: a filtered crop further than this from the parsed one is parsed again
};

// One frame's crop and the model's input.
struct TrackedFrame {
  bool found = false;
  std::string source;    // "detector" (the whole frame), "track" (the previous crop) or "mask"
  std::string reason;    // why not found
  float score = 0;       // the detector's probability (source detector)
  CropBox crop;          // in frame pixels
  cv::Mat image, parsing;  // input_size square: CV_8UC3 BGR and CV_8UC1 labels 0..18
};

// parse(image): CV_8UC3 BGR input_size square -> CV_8UC1 CelebAMask-HQ labels, same size.
using ParseFn = std::function<cv::Mat(const cv::Mat&)>;

class FaceTracker {
 public:
  FaceTracker(FaceDetector* detector, const FaceTrackerOptions& options, ParseFn parse);
  // The crop of `frame` (CV_8UC3) at time t (seconds).
  TrackedFrame track(const cv::Mat& frame, double t);
  // The training framing of the best face in `image`, found twice as above;
  // nullopt when none is found. `score` (may be null) gets its probability.
  static std::optional<CropBox> detect_crop(FaceDetector& detector, const cv::Mat& image, float* score = nullptr);

 private:
  std::optional<CropBox> detect_in(const cv::Mat& frame, const CropBox& around, float* score);
  bool has_mask_relation_ = false;
  double mask_side_ = 0, mask_dx_ = 0, mask_dy_ = 0;
  FaceDetector* detector_;
  FaceTrackerOptions options_;
  ParseFn parse_;
  CropSmoother smoother_;
  bool tracking_ = false;
  CropBox last_;
};

// Face pixels (is_face_label) of a label map, 255 else 0.
cv::Mat face_pixels(const cv::Mat& labels);

}  // namespace rafare::video

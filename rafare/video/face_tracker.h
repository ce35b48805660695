#pragma once
// Face tracking over video frames (rafare reconstruct --video): BlazeFace
// (face_detector.h) finds the face in the first frame and wherever the track
// is lost, each time twice (on the frame, then on the crop it gave, where
// the face is framed as the detector's calibration was measured); in between
// the face mask of the parsing of the previous crop places the next, and the
// One Euro filter (face_framing.h) smooths the crop so that the mesh does not
// jump. No torch: the parsing is a callback.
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
  std::string source;    // "detector" or "mask"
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

#pragma once
// A synthetic talking-head clip with its ground truth (`rafare make-clip`,
// the video tests): one random embedded face (random_face.h: shape, texture,
// lighting, background) whose head turns in yaw and whose jaw opens and
// closes, rendered frame by frame as the training images are (the cube's
// orthographic camera) into a square that moves across a larger frame.
// Each frame's ground truth is its mesh in the cube frame of that square,
// the true crop (video/face_framing.h CropBox conventions: frame pixels,
// pixel centres at integers).
#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

#include "rafare/face/morphable_model.h"
#include "rafare/geometry/triangle_mesh.h"

namespace rafare::dataset {

struct ClipOptions {
  uint64_t seed = 0;
  int frames = 36;
  int width = 160, height = 128;  // frame size, pixels
  int head_pixels = 112;          // side of the true crop (the cube's image)
  double yaw_from = -30, yaw_to = 30;  // degrees, linear over the clip
  double jaw_open = 1.0;          // peak of jaw_open (the embedded range is 0..1.2), sin^2 over the clip
  double drift = 16;              // pixels the crop moves right over the clip (and back up by drift / 4)
  bool still = false;             // the first frame's pose held, no motion: only `noise` differs
  double noise = 0;               // Gaussian pixel noise per frame (8-bit levels)
  int subdivision = 1;            // Loop levels of the head template
  // The head centred in the crop at this many mm per cube unit (the embedded
  // dataset's mean, the framing rafare/video/face_framing.h aims at), or at
  // what keeps it inside the cube when it is larger; 0: random_face's own
  // draw (118-135 mm, off centre by up to 0.04).
  double mm_per_unit = 127.98;
};

struct ClipFrame {
  cv::Mat image;                  // CV_8UC3 BGR, width x height
  geometry::TriangleMesh mesh;    // the ground truth in the true crop's cube frame
  double cx = 0, cy = 0, size = 0;  // the true crop
  double yaw = 0, jaw_open = 0;
  double mm_per_unit = 1;         // of the cube frame
};

// Throws rafare::Error naming the option out of range (a crop that leaves the frame among them).
std::vector<ClipFrame> make_clip(const face::MorphableModel& model, const ClipOptions& options);

}  // namespace rafare::dataset

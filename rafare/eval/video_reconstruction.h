#pragma once
// Video to mesh sequence (`rafare reconstruct --video`): frames read with
// OpenCV (video/video_file.h), the face tracked and framed as the training
// data (video/face_tracker.h: BlazeFace where the track starts or is lost,
// the parsing network's face mask in between, the crop smoothed), each crop
// reconstructed (reconstructor.h), optionally smoothed across frames, and
// written as
//   OUT/frames/NNNNN.obj (or .ply)  the mesh of input frame NNNNN, in its crop's cube frame;
//   OUT/poses.csv                   per input frame considered: status, crop box, timings;
//   OUT/video.mp4                   input | shaded reconstruction, side by side, at the input's rate / every.
// A mesh maps into the frame (x right, y down, pixels) by the crop box of
// its row: column = cx + x (size - 1) / 2, row = cy - y (size - 1) / 2,
// depth = z (size - 1) / 2 (the orthographic cube camera of the training
// images, render/camera.h).
//
// Reading, reconstruction and writing overlap: a thread decodes frames
// ahead and another renders and writes the results while the networks run.
// The whole folder is written beside OUT and put in place at the end
// (core/atomic_file.h ScratchDir): a failure leaves nothing half-written.
#include <functional>
#include <string>

#include "rafare/eval/reconstructor.h"
#include "rafare/video/face_detector.h"
#include "rafare/video/face_tracker.h"

namespace rafare::eval {

struct VideoReconstructOptions {
  ReconstructOptions reconstruct;  // per frame
  video::FaceTrackerOptions tracker;  // input_size is set from the bundle
  int every = 1;          // reconstruct every K-th frame
  double start = 0;       // seconds
  double end = -1;        // seconds (< 0: to the end)
  // Weight of the previous frames in an exponential moving average of the
  // SDF grid (0: off, each frame on its own; the evaluation never smooths).
  // Reset where the face is found again by the detector.
  double temporal_smoothing = 0;
  std::string mesh_format = "obj";  // obj or ply
  bool write_video = true;
};

struct VideoReconstructSummary {
  int frames_read = 0;      // decoded, from the first to the last one considered
  int frames_considered = 0;  // every K-th in [start, end]
  int reconstructed = 0;
  int skipped = 0;          // no face (the reason in poses.csv)
  double input_fps = 0, output_fps = 0;
  double seconds = 0;       // wall clock, reading to the last write
  double frames_per_second = 0;  // reconstructed / seconds
  std::string codec;        // of video.mp4
};

// parse: the parsing network (CV_8UC3 BGR square -> CV_8UC1 labels, same size).
// progress(done, total) after each frame (total 0 when the container does not
// say). Throws rafare::Error naming the input or output: a video that cannot
// be opened or has no frames in range, no face in any frame, an option out of range.
VideoReconstructSummary reconstruct_video(Reconstructor& reconstructor, video::FaceDetector& detector,
                                          const video::ParseFn& parse, const std::string& input,
                                          const std::string& out_dir, const VideoReconstructOptions& options,
                                          const std::function<void(int, int)>& progress = {});

// The shaded panel of a frame: the mesh (crop cube frame) rendered grey with
// the renderer's default light into a frame_size image at the crop, on a dark
// background.
cv::Mat shaded_panel(const geometry::TriangleMesh& mesh, const video::CropBox& crop, cv::Size frame_size);

}  // namespace rafare::eval

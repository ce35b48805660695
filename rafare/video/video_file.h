#pragma once
// Reading and writing video files with OpenCV's videoio (Debian's OpenCV
// reads and writes through ffmpeg). No torch.
#include <memory>
#include <string>

#include <opencv2/core.hpp>
#include <opencv2/videoio.hpp>

namespace rafare::video {

class VideoReader {
 public:
  // Opens `path`; throws rafare::Error naming it when it is missing or no
  // backend can read it, or when it reports no frame size.
  explicit VideoReader(const std::string& path);
  double fps() const { return fps_; }             // the file's frame rate (25 when it reports none)
  int frame_count() const { return count_; }      // as the container reports it (may be 0: unknown)
  cv::Size size() const { return size_; }
  // The next frame (CV_8UC3 BGR); false at the end.
  bool read(cv::Mat* frame);
  int position() const { return next_; }          // index of the frame read() returns next

 private:
  std::string path_;
  cv::VideoCapture capture_;
  double fps_ = 25;
  int count_ = 0, next_ = 0;
  cv::Size size_;
};

class VideoWriter {
 public:
  // Opens `path` (.mp4 or .avi) for frames of `size` at `fps`, with the first
  // codec of H.264 (avc1), MPEG-4 Part 2 (mp4v) and Motion JPEG (MJPG) that
  // this OpenCV can write; throws rafare::Error naming the path when none can.
  // `lossless`: FFV1 instead, into .mkv or .avi (other extensions are
  // refused): a reader gets back the written frames bit for bit, whatever
  // the encoder's threads do (H.264's bytes can vary from run to run).
  VideoWriter(const std::string& path, cv::Size size, double fps, bool lossless = false);
  const std::string& codec() const { return codec_; }  // the fourcc used
  void write(const cv::Mat& frame);  // CV_8UC3 of size()
  void close();

 private:
  std::string path_, codec_;
  cv::Size size_;
  cv::VideoWriter writer_;
};

}  // namespace rafare::video

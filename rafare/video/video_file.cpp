#include "rafare/video/video_file.h"

#include <filesystem>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "rafare/core/error.h"

namespace rafare::video {

VideoReader::VideoReader(const std::string& path) : path_(path) {
  if (!std::filesystem::is_regular_file(path)) throw Error("video '" + path + "' not found");
  try {
    capture_.open(path, cv::CAP_FFMPEG);
  } catch (const cv::Exception& e) {
    throw Error("video '" + path + "' cannot be opened: " + e.msg);
  }
  if (!capture_.isOpened())
    throw Error("video '" + path + "' cannot be opened: expected a video file OpenCV's ffmpeg backend reads (.mp4, .avi, .mov, .mkv)");
  const double fps = capture_.get(cv::CAP_PROP_FPS);
  if (fps > 0 && fps < 1000) fps_ = fps;
  const double count = capture_.get(cv::CAP_PROP_FRAME_COUNT);
  count_ = count > 0 ? static_cast<int>(count) : 0;
  size_ = cv::Size(static_cast<int>(capture_.get(cv::CAP_PROP_FRAME_WIDTH)),
                   static_cast<int>(capture_.get(cv::CAP_PROP_FRAME_HEIGHT)));
  if (size_.width <= 0 || size_.height <= 0) throw Error("video '" + path + "' has no frame size: not a video");
}

bool VideoReader::read(cv::Mat* frame) {
  cv::Mat f;
  if (!capture_.read(f) || f.empty()) return false;
  if (f.type() == CV_8UC1) cv::cvtColor(f, f, cv::COLOR_GRAY2BGR);
  if (f.type() != CV_8UC3) throw Error("video '" + path_ + "', frame " + std::to_string(next_) + ": not 8-bit colour");
  *frame = f;
  ++next_;
  return true;
}

VideoWriter::VideoWriter(const std::string& path, cv::Size size, double fps, bool lossless)
    : path_(path), size_(size) {
  if (lossless) {
    const std::string ext = std::filesystem::path(path).extension().string();
    if (ext != ".mkv" && ext != ".avi")
      throw Error("cannot write lossless video '" + path + "': expected a .mkv or .avi file (FFV1), not '" + ext + "'");
  }
  const std::vector<const char*> codecs = lossless ? std::vector<const char*>{"FFV1"}
                                                   : std::vector<const char*>{"avc1", "mp4v", "MJPG"};
  for (const char* cc : codecs) {
    try {
      if (writer_.open(path, cv::CAP_FFMPEG, cv::VideoWriter::fourcc(cc[0], cc[1], cc[2], cc[3]), fps, size)) {
        codec_ = cc;
        return;
      }
    } catch (const cv::Exception&) {
    }
  }
  throw Error("cannot write video '" + path + "': this OpenCV has no writer for " +
              (lossless ? "FFV1" : "avc1, mp4v or MJPG"));
}

void VideoWriter::write(const cv::Mat& frame) {
  if (frame.size() != size_ || frame.type() != CV_8UC3)
    throw Error("video '" + path_ + "': a frame of another size or type");
  writer_.write(frame);
}

void VideoWriter::close() { writer_.release(); }

}  // namespace rafare::video

#include "rafare/eval/video_reconstruction.h"

#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <deque>
#include <exception>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <optional>
#include <thread>

#include <opencv2/imgproc.hpp>

#include "rafare/core/atomic_file.h"
#include "rafare/core/error.h"
#include "rafare/geometry/marching_cubes.h"
#include "rafare/geometry/mesh_io.h"
#include "rafare/render/camera.h"
#include "rafare/render/renderer.h"
#include "rafare/video/video_file.h"

namespace rafare::eval {

namespace fs = std::filesystem;

namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// A bounded queue between two threads; close() ends it.
template <typename T>
class Channel {
 public:
  explicit Channel(size_t capacity) : capacity_(capacity) {}
  bool push(T v) {
    std::unique_lock<std::mutex> l(m_);
    not_full_.wait(l, [&] { return q_.size() < capacity_ || closed_; });
    if (closed_) return false;
    q_.push_back(std::move(v));
    not_empty_.notify_one();
    return true;
  }
  std::optional<T> pop() {
    std::unique_lock<std::mutex> l(m_);
    not_empty_.wait(l, [&] { return !q_.empty() || closed_; });
    if (q_.empty()) return std::nullopt;
    T v = std::move(q_.front());
    q_.pop_front();
    not_full_.notify_one();
    return v;
  }
  void close() {
    std::lock_guard<std::mutex> l(m_);
    closed_ = true;
    not_empty_.notify_all();
    not_full_.notify_all();
  }

 private:
  size_t capacity_;
  std::mutex m_;
  std::condition_variable not_full_, not_empty_;
  std::deque<T> q_;
  bool closed_ = false;
};

struct InFrame {
  int index = 0;
  double time = 0;
  cv::Mat image;
};

struct OutFrame {
  int index = 0;
  double time = 0;
  cv::Mat image;
  video::TrackedFrame track;
  geometry::TriangleMesh mesh;
  double t_track = 0, t_reconstruct = 0;
};

std::string frame_name(int index) {
  char b[16];
  std::snprintf(b, sizeof b, "%05d", index);
  return b;
}

void validate(const VideoReconstructOptions& o) {
  if (o.every < 1) throw Error("--every " + std::to_string(o.every) + ": expected at least 1");
  if (o.start < 0) throw Error("--start " + std::to_string(o.start) + ": expected seconds >= 0");
  if (o.end >= 0 && o.end <= o.start)
    throw Error("--end " + std::to_string(o.end) + ": expected a time after --start " + std::to_string(o.start));
  if (!(o.temporal_smoothing >= 0 && o.temporal_smoothing < 1))
    throw Error("--temporal-smoothing " + std::to_string(o.temporal_smoothing) + ": expected a weight in [0, 1)");
  if (o.mesh_format != "obj" && o.mesh_format != "ply")
    throw Error("--format '" + o.mesh_format + "': expected obj or ply");
}

}  // namespace

cv::Mat shaded_panel(const geometry::TriangleMesh& mesh, const video::CropBox& crop, cv::Size frame_size) {
  cv::Mat panel(frame_size, CV_8UC3, cv::Scalar(40, 40, 40));
  const int side = static_cast<int>(std::lround(crop.size));
  if (mesh.num_faces() == 0 || side < 2) return panel;
  render::RenderOptions ro;
  ro.background_rgb = Eigen::Vector3f::Constant(40.f / 255.f);
  ro.default_albedo = Eigen::Vector3f::Constant(0.75f);
  geometry::TriangleMesh grey = mesh;
  grey.colors.clear();
  const render::RenderOutputs out = render::render(grey, render::OrthographicCamera(side, side), ro);
  const int x0 = static_cast<int>(std::lround(crop.cx - (side - 1) / 2.0));
  const int y0 = static_cast<int>(std::lround(crop.cy - (side - 1) / 2.0));
  const cv::Rect dst = cv::Rect(x0, y0, side, side) & cv::Rect(0, 0, frame_size.width, frame_size.height);
  if (dst.area() == 0) return panel;
  const cv::Rect src(dst.x - x0, dst.y - y0, dst.width, dst.height);
  out.rgb(src).copyTo(panel(dst), out.coverage(src));
  return panel;
}

VideoReconstructSummary reconstruct_video(Reconstructor& reconstructor, video::FaceDetector& detector,
                                          const video::ParseFn& parse, const std::string& input,
                                          const std::string& out_dir, const VideoReconstructOptions& options,
                                          const std::function<void(int, int)>& progress) {
  validate(options);
  if (fs::exists(out_dir) && !fs::is_empty(out_dir) && !fs::exists(fs::path(out_dir) / "poses.csv"))
    throw Error("--out '" + out_dir + "' exists and is not empty: expected a new or empty folder (or an earlier "
                "reconstruct --video output, which is replaced)");
  const auto t0 = Clock::now();
  video::VideoReader reader(input);
  VideoReconstructSummary summary;
  summary.input_fps = reader.fps();
  summary.output_fps = reader.fps() / options.every;
  const int first = static_cast<int>(std::ceil(options.start * reader.fps() - 1e-9));
  const int last = options.end < 0 ? -1 : static_cast<int>(std::floor(options.end * reader.fps() + 1e-9));
  int total = 0;
  if (reader.frame_count() > 0) {
    const int end_frame = last < 0 ? reader.frame_count() - 1 : std::min(last, reader.frame_count() - 1);
    total = end_frame >= first ? (end_frame - first) / options.every + 1 : 0;
  }

  ScratchDir scratch(out_dir);
  const fs::path dir = scratch.path();
  fs::create_directories(dir / "frames");

  video::FaceTrackerOptions to = options.tracker;
  to.input_size = reconstructor.input_resolution();
  video::FaceTracker tracker(&detector, to, parse);
  ReconstructOptions ro = options.reconstruct;
  const bool smoothing = options.temporal_smoothing > 0;
  if (smoothing) ro.keep_grid = true;

  Channel<InFrame> frames(4);
  Channel<OutFrame> results(4);
  std::exception_ptr read_error, write_error;
  std::thread read_thread([&] {
    try {
      cv::Mat f;
      while (reader.read(&f)) {
        const int i = reader.position() - 1;
        ++summary.frames_read;
        if (last >= 0 && i > last) break;
        if (i < first || (i - first) % options.every) continue;
        if (!frames.push(InFrame{i, i / reader.fps(), f.clone()})) break;
      }
    } catch (...) {
      read_error = std::current_exception();
    }
    frames.close();
  });

  std::ofstream csv(dir / "poses.csv");
  csv << "frame,time_s,status,source,score,crop_cx,crop_cy,crop_size,vertices,faces,track_s,reconstruct_s,reason\n";
  std::optional<video::VideoWriter> writer;
  std::thread write_thread([&] {
    try {
      while (std::optional<OutFrame> r = results.pop()) {
        const std::string name = frame_name(r->index);
        char row[512];
        const auto& t = r->track;
        if (t.found) {
          geometry::write_mesh((dir / "frames" / (name + "." + options.mesh_format)).string(), r->mesh);
          std::snprintf(row, sizeof row, "%d,%.4f,ok,%s,%.3f,%.2f,%.2f,%.2f,%zu,%zu,%.4f,%.4f,\n", r->index, r->time,
                        t.source.c_str(), t.score, t.crop.cx, t.crop.cy, t.crop.size, r->mesh.num_vertices(),
                        r->mesh.num_faces(), r->t_track, r->t_reconstruct);
        } else {
          std::snprintf(row, sizeof row, "%d,%.4f,skipped,,,,,,0,0,%.4f,0,%s\n", r->index, r->time, r->t_track,
                        t.reason.c_str());
        }
        csv << row;
        if (options.write_video) {
          if (!writer) {
            writer.emplace((dir / "video.mp4").string(), cv::Size(2 * r->image.cols, r->image.rows),
                           summary.output_fps);
          }
          cv::Mat panel = t.found ? shaded_panel(r->mesh, t.crop, r->image.size())
                                  : cv::Mat(r->image.size(), CV_8UC3, cv::Scalar(40, 40, 40));
          if (!t.found)
            cv::putText(panel, "no face", {4, panel.rows / 2}, cv::FONT_HERSHEY_SIMPLEX, 0.4, {200, 200, 200});
          cv::Mat side_by_side;
          cv::hconcat(r->image, panel, side_by_side);
          writer->write(side_by_side);
        }
      }
    } catch (...) {
      write_error = std::current_exception();
    }
  });

  auto finish_threads = [&] {
    frames.close();
    results.close();
    if (read_thread.joinable()) read_thread.join();
    if (write_thread.joinable()) write_thread.join();
  };
  try {
    geometry::Grid average;
    int done = 0;
    while (std::optional<InFrame> f = frames.pop()) {
      OutFrame out;
      out.index = f->index, out.time = f->time;
      auto t1 = Clock::now();
      out.track = tracker.track(f->image, f->time);
      out.t_track = since(t1);
      if (out.track.found) {
        t1 = Clock::now();
        Reconstruction r = reconstructor.reconstruct(out.track.image, out.track.parsing, ro);
        if (smoothing) {
          const bool restart = out.track.source == "detector" || average.resolution != r.sdf.resolution;
          if (restart) {
            average = r.sdf;
          } else {
            const float a = static_cast<float>(options.temporal_smoothing);
            for (size_t k = 0; k < average.values.size(); ++k)
              average.values[k] = a * average.values[k] + (1 - a) * r.sdf.values[k];
          }
          r.mesh = geometry::marching_cubes(average, 0.f);
          if (ro.largest_component && r.mesh.num_faces() > 0) r.mesh = geometry::largest_connected_component(r.mesh);
        }
        out.mesh = std::move(r.mesh);
        out.t_reconstruct = since(t1);
        ++summary.reconstructed;
      } else {
        ++summary.skipped;
      }
      ++summary.frames_considered;
      out.image = std::move(f->image);
      if (!results.push(std::move(out))) break;
      if (progress) progress(++done, total);
      if (write_error) break;
    }
  } catch (...) {
    finish_threads();
    throw;
  }
  finish_threads();
  if (read_error) std::rethrow_exception(read_error);
  if (write_error) std::rethrow_exception(write_error);
  if (summary.frames_considered == 0)
    throw Error("video '" + input + "' has no frame" +
                (options.start > 0 || options.end >= 0 ? std::string(" between --start and --end") : std::string("")));
  if (summary.reconstructed == 0)
    throw Error("video '" + input + "': no face found in any of its " + std::to_string(summary.frames_considered) +
                " frames; nothing written");
  if (writer) {
    summary.codec = writer->codec();
    writer->close();
  }
  csv.close();
  if (!csv) throw Error("cannot write '" + (dir / "poses.csv").string() + "'");
  scratch.commit();
  summary.seconds = since(t0);
  summary.frames_per_second = summary.reconstructed / std::max(1e-9, summary.seconds);
  return summary;
}

}  // namespace rafare::eval

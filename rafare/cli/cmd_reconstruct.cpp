// `rafare reconstruct`: image (+ face parsing) -> mesh with an exported model
// bundle (rafare/eval/reconstructor.h).
#include <CLI/CLI.hpp>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <cstdio>
#include <fstream>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "rafare/cli/command.h"
#include "rafare/core/error.h"
#include "rafare/core/progress.h"
#include "rafare/core/labels.h"
#include "rafare/engine/synth_nets.h"
#include "rafare/eval/reconstructor.h"
#include "rafare/eval/video_reconstruction.h"
#include "rafare/geometry/mesh_io.h"
#include "rafare/render/image_io.h"
#include "rafare/render/image_resize.h"
#include "rafare/video/face_detector.h"
#include "rafare/video/face_framing.h"
#include "rafare/video/face_tracker.h"

namespace {

using rafare::Error;

bool ends_with(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

void check_out(const std::string& out, const std::string& where) {
  if (!ends_with(out, ".ply") && !ends_with(out, ".obj"))
    throw Error(where + "output '" + out + "': expected a file name ending in .obj or .ply");
}

// A non-square image is centre-cropped to its shorter side (the face is
// expected in the middle, as the paper's crops), then resized to the model's
// input size in the cube frame's pixel convention, as the training loader does.
cv::Mat to_model_size(const cv::Mat& m, int size, bool labels) {
  return rafare::render::resize_square(rafare::render::center_square(m), size,
                                       labels ? rafare::render::ResizeMode::kLabels
                                              : rafare::render::ResizeMode::kImage);
}

struct Job {
  std::string image, parsing, out;
};

void run_one(rafare::eval::Reconstructor& rec, const Job& job, const rafare::eval::ReconstructOptions& options,
             const rafare::SynthNet* parser, rafare::video::FaceDetector* detector) {
  check_out(job.out, "");
  if (job.parsing.empty() && !parser)
    throw Error("image '" + job.image +
                "': a face parsing is required: --parsing P.png (CelebAMask-HQ labels 0..18, 8-bit) or --parser CKPT "
                "(a parsing network: rafare train-synth --task parsing, or rafare import --map bisenet)");
  cv::Mat image = rafare::render::read_image(job.image, cv::IMREAD_COLOR);
  if (image.empty()) throw Error("cannot read image '" + job.image + "' (expected a PNG or JPEG)");
  std::optional<rafare::video::CropBox> crop;
  if (detector) {  // --detect: the face found and framed as the training data
    float score = 0;
    crop = rafare::video::FaceTracker::detect_crop(*detector, image, &score);
    if (!crop) throw Error("image '" + job.image + "': no face found (--detect)");
    std::printf("%s: face found (p = %.2f), crop centre (%.1f, %.1f), side %.1f px\n", job.image.c_str(), score,
                crop->cx, crop->cy, crop->size);
  }
  cv::Mat parsing = job.parsing.empty() ? cv::Mat() : rafare::render::read_image(job.parsing, cv::IMREAD_UNCHANGED);
  if (!job.parsing.empty() && parsing.empty()) throw Error("cannot read parsing map '" + job.parsing + "'");
  if (job.parsing.empty()) {
    const int n = rec.input_resolution();
    parsing = parser->parse(crop ? rafare::video::extract_crop(image, *crop, n) : rafare::render::center_square(image).clone());
  }
  if (parsing.type() != CV_8UC1)
    throw Error("parsing map '" + job.parsing + "': expected an 8-bit single-channel PNG of labels 0..18");
  if (!job.parsing.empty()) {
    cv::Point at;
    double top = 0;
    cv::minMaxLoc(parsing, nullptr, &top, nullptr, &at);
    if (top > rafare::kNumLabels - 1)
      throw Error("parsing map '" + job.parsing + "': label " + std::to_string(static_cast<int>(top)) + " at row " +
                  std::to_string(at.y) + ", column " + std::to_string(at.x) + "; expected CelebAMask-HQ ids 0..18");
  }
  if (!job.parsing.empty() && parsing.size() != image.size() &&
      (crop || parsing.size() != rafare::render::center_square(image).size()))
    throw Error("parsing map '" + job.parsing + "' is " + std::to_string(parsing.cols) + "x" +
                std::to_string(parsing.rows) + " but image '" + job.image + "' is " + std::to_string(image.cols) + "x" +
                std::to_string(image.rows) + "; expected the same size");
  const int size = rec.input_resolution();
  cv::Mat model_image, model_parsing;
  if (crop) {
    model_image = rafare::video::extract_crop(image, *crop, size);
    model_parsing = job.parsing.empty() ? parsing
                                        : rafare::video::extract_crop(parsing, *crop, size, rafare::render::ResizeMode::kLabels);
  } else {
    model_image = to_model_size(image, size, false);
    model_parsing = to_model_size(parsing, size, true);
  }
  const rafare::eval::Reconstruction r = rec.reconstruct(model_image, model_parsing, options);
  rafare::geometry::write_mesh(job.out, r.mesh);
  const auto& t = r.timing;
  std::printf("%s: %zu vertices, %zu faces (R = %d, %s%s%s)\n", job.out.c_str(), r.mesh.num_vertices(),
              r.mesh.num_faces(), options.resolution, options.coarse_to_fine ? "coarse to fine" : "dense",
              r.used_fine ? ", fine" : "", r.used_normals ? ", normals" : "");
  std::printf("  time: encoders %.3f s, queries %.3f s, compose %.3f s, carving %.3f s, meshing %.3f s, total %.3f s\n",
              t.encoders, t.queries, t.compose, t.carving, t.meshing, t.total);
  const long long q = r.base_queries + r.fine_queries;
  std::printf("  queries: base %lld, fine %lld, total %lld; dense %lld (%.1fx fewer)\n",
              static_cast<long long>(r.base_queries), static_cast<long long>(r.fine_queries), q,
              static_cast<long long>(r.dense_queries), q > 0 ? double(r.dense_queries) / double(q) : 0.0);
  if (r.mesh.num_faces() == 0) std::fprintf(stderr, "rafare reconstruct: warning: %s is empty (no surface found)\n", job.out.c_str());
}

int run_video(const std::string& model, const std::string& device, const std::string& parser_path,
              const std::string& detector_path, const std::string& video_path, const Job& job, const std::string& list,
              const rafare::eval::ReconstructOptions& o, rafare::eval::VideoReconstructOptions vo, bool no_video,
              bool no_box_smoothing) {
  if (!job.image.empty() || !job.parsing.empty() || !list.empty())
    throw Error("--video '" + video_path + "' replaces --image, --parsing and --list; give one or the other");
  if (job.out.empty()) throw Error("--video needs --out DIR (the folder for frames/, poses.csv and video.mp4)");
  if (parser_path.empty())
    throw Error("--video needs --parser CKPT: a parsing network parses every frame (rafare train-synth --task parsing, "
                "or rafare import --map bisenet)");
  const rafare::SynthNet parser = rafare::SynthNet::load(parser_path, device);
  if (parser.task() != rafare::SynthTask::kParsing)
    throw Error("--parser '" + parser_path + "' is a " + rafare::to_string(parser.task()) + " network, expected a parsing network");
  rafare::video::FaceDetectorOptions d;
  d.model = detector_path;
  rafare::video::FaceDetector detector(d);
  rafare::eval::Reconstructor rec(model, device);
  vo.reconstruct = o;
  vo.write_video = !no_video;
  vo.tracker.smooth = !no_box_smoothing;
  rafare::Progress progress("reconstruct --video", 0);
  bool total_set = false;
  const rafare::eval::VideoReconstructSummary s = rafare::eval::reconstruct_video(
      rec, detector, [&](const cv::Mat& crop) { return parser.parse(crop); }, video_path, job.out, vo,
      [&](int, int total) {
        if (!total_set && total > 0) progress.set_total(total), total_set = true;
        progress.advance();
      });
  std::printf("%s: %d of %d frames reconstructed (%d skipped, reasons in poses.csv) in %.1f s: %.2f frames/s\n",
              job.out.c_str(), s.reconstructed, s.frames_considered, s.skipped, s.seconds, s.frames_per_second);
  if (vo.write_video)
    std::printf("  video.mp4: %.3g fps, codec %s (input | shaded reconstruction)\n", s.output_fps, s.codec.c_str());
  return 0;
}

int run_reconstruct(int argc, char** argv) {
  CLI::App app("Reconstruct a face mesh (cube frame, OBJ or PLY) from one image and its face parsing with a bundle\n"
               "written by `rafare export`: f_base, box filter + f_fine, normal carving, clean-up, marching cubes,\n"
               "largest component. A non-square image is centre-cropped to square, then resized to the model's\n"
               "data.resolution.\n"
               "  rafare reconstruct --model bundle/ --image face.png --parsing face_parsing.png --out face.obj\n"
               "  rafare reconstruct --model bundle/ --image face.png --parser parsing_net/ --out face.obj\n"
               "  rafare reconstruct --model bundle/ --list jobs.txt   (lines: IMAGE PARSING OUT, or IMAGE OUT with --parser)\n"
               "  rafare reconstruct --model bundle/ --image photo.jpg --detect --parser parsing_net/ --out face.obj\n"
               "  rafare reconstruct --model bundle/ --video talk.mp4 --parser parsing_net/ --out talk/   (docs/video.md)",
               argv[0]);
  std::string model, device = "cpu", list;
  Job job;
  rafare::eval::ReconstructOptions o;
  bool dense = false, no_fine = false, no_normals = false;
  app.add_option("--model", model, "bundle folder (rafare export)")->required();
  app.add_option("--image", job.image, "input image (PNG/JPEG)");
  app.add_option("--parsing", job.parsing, "face parsing map: 8-bit PNG of CelebAMask-HQ labels");
  std::string parser_path;
  app.add_option("--parser", parser_path,
                 "a parsing network (train-synth --task parsing, or import --map bisenet) instead of --parsing");
  app.add_option("--out", job.out, "output mesh, .obj or .ply");
  app.add_option("--list", list, "batch: a file of lines 'IMAGE PARSING OUT' ('#' starts a comment)");
  app.add_option("--resolution", o.resolution, "SDF grid resolution R")->capture_default_str();
  app.add_flag("--dense", dense, "evaluate all R^3 nodes (the released code) instead of coarse to fine");
  app.add_flag("--no-fine", no_fine, "skip f_fine (and the box filter): the f_base ablation row");
  app.add_flag("--no-normals", no_normals, "skip the normal carving");
  app.add_flag("--flip-average", o.flip_average,
               "also read the image mirrored left to right and average each level with it mirrored back (test-time "
               "augmentation, not in the paper; twice the time)");
  app.add_option("--coarse-step", o.coarse_step, "first node spacing of coarse to fine, in voxels")->capture_default_str();
  app.add_option("--chunk", o.chunk, "points per network query")->capture_default_str();
  app.add_option("--device", device, "cpu, cuda or cuda:N")->capture_default_str();
  // Faces not already framed, and video (docs/video.md).
  bool detect = false;
  std::string video_path, detector_path;
  rafare::eval::VideoReconstructOptions vo;
  bool no_video = false, no_box_smoothing = false;
  app.add_flag("--detect", detect, "find the face (BlazeFace) and crop it as the training data is framed, instead of the centre square");
  app.add_option("--detector", detector_path, "BlazeFace ONNX model (default: third_party/blazeface/, installed by tools/setup.sh)");
  app.add_option("--video", video_path, "input video: a mesh per frame, poses.csv and video.mp4 into the --out folder (needs --parser)");
  app.add_option("--every", vo.every, "--video: reconstruct every K-th frame")->capture_default_str();
  app.add_option("--start", vo.start, "--video: first time, seconds")->capture_default_str();
  app.add_option("--end", vo.end, "--video: last time, seconds (< 0: to the end)")->capture_default_str();
  app.add_option("--temporal-smoothing", vo.temporal_smoothing,
                 "--video: weight of the previous frames in a moving average of the SDF grid (0 = off)")->capture_default_str();
  app.add_flag("--no-box-smoothing", no_box_smoothing, "--video: do not smooth the crop box over frames");
  app.add_option("--format", vo.mesh_format, "--video: mesh format of frames/, obj or ply")->capture_default_str();
  app.add_flag("--no-video", no_video, "--video: do not write video.mp4");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  o.coarse_to_fine = !dense;
  o.use_fine = !no_fine;
  o.use_normals = !no_normals;
  if (!video_path.empty()) return run_video(model, device, parser_path, detector_path, video_path, job, list, o, vo,
                                            no_video, no_box_smoothing);
  std::optional<rafare::video::FaceDetector> detector;
  if (detect || !detector_path.empty()) {
    rafare::video::FaceDetectorOptions d;
    d.model = detector_path;
    detector.emplace(d);
  }

  std::vector<Job> jobs;
  if (!list.empty()) {
    if (!job.image.empty() || !job.parsing.empty() || !job.out.empty())
      throw Error("--list '" + list + "' replaces --image, --parsing and --out; give one or the other");
    std::ifstream f(list);
    if (!f) throw Error("cannot read --list '" + list + "'");
    std::string line;
    for (int n = 1; std::getline(f, line); ++n) {
      if (const auto h = line.find('#'); h != std::string::npos) line.resize(h);
      std::istringstream ss(line);
      Job j;
      std::string extra;
      if (!(ss >> j.image)) continue;
      std::string second, third;
      if (!(ss >> second)) throw Error("--list '" + list + "', line " + std::to_string(n) + ": expected 'IMAGE [PARSING] OUT'");
      if (ss >> third) {
        j.parsing = second, j.out = third;
      } else {
        j.out = second;  // no parsing column: --parser parses
      }
      if (ss >> extra) throw Error("--list '" + list + "', line " + std::to_string(n) + ": expected 'IMAGE [PARSING] OUT'");
      check_out(j.out, "--list '" + list + "', line " + std::to_string(n) + ": ");
      jobs.push_back(j);
    }
    if (jobs.empty()) throw Error("--list '" + list + "' holds no job");
  } else {
    if (job.image.empty()) throw Error("give --image (with --parsing and --out) or --list");
    if (job.out.empty()) throw Error("--out is required with --image");
    check_out(job.out, "--out: ");
    if (job.parsing.empty() && parser_path.empty())
      throw Error("--parsing or --parser is required: give the image's parsing map (8-bit PNG of CelebAMask-HQ labels "
                  "0..18) or a parsing network checkpoint (rafare train-synth --task parsing, rafare import --map bisenet)");
    jobs.push_back(job);
  }

  std::optional<rafare::SynthNet> parser;
  if (!parser_path.empty()) {
    parser.emplace(rafare::SynthNet::load(parser_path, device));
    if (parser->task() != rafare::SynthTask::kParsing)
      throw Error("--parser '" + parser_path + "' is a " + rafare::to_string(parser->task()) + " network, expected a parsing network");
  }
  const rafare::SynthNet* p = parser ? &*parser : nullptr;
  rafare::eval::Reconstructor rec(model, device);
  if (jobs.size() == 1) {
    run_one(rec, jobs[0], o, p, detector ? &*detector : nullptr);
    return 0;
  }
  // Batch: one bad item is reported and the others still run.
  int failed = 0;
  rafare::Progress progress("reconstruct", static_cast<int64_t>(jobs.size()));
  for (const Job& j : jobs) {
    try {
      run_one(rec, j, o, p, detector ? &*detector : nullptr);
    } catch (const Error& e) {
      ++failed;
      std::fprintf(stderr, "rafare reconstruct: %s: %s\n", j.image.c_str(), e.what());
    }
    progress.advance();
  }
  std::printf("%zu of %zu reconstructed\n", jobs.size() - failed, jobs.size());
  return failed ? 1 : 0;
}

}  // namespace

RAFARE_COMMAND(reconstruct, "image (+ face parsing, or a parsing network) -> mesh with an exported model bundle", run_reconstruct);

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
#include "rafare/geometry/mesh_io.h"
#include "rafare/render/image_io.h"
#include "rafare/render/image_resize.h"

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
             const rafare::SynthNet* parser) {
  check_out(job.out, "");
  if (job.parsing.empty() && !parser)
    throw Error("image '" + job.image +
                "': a face parsing is required: --parsing P.png (CelebAMask-HQ labels 0..18, 8-bit) or --parser CKPT "
                "(a parsing network: rafare train-synth --task parsing, or rafare import --map bisenet)");
  const cv::Mat image = rafare::render::read_image(job.image, cv::IMREAD_COLOR);
  if (image.empty()) throw Error("cannot read image '" + job.image + "' (expected a PNG or JPEG)");
  const cv::Mat parsing = job.parsing.empty() ? parser->parse(rafare::render::center_square(image).clone())
                                              : rafare::render::read_image(job.parsing, cv::IMREAD_UNCHANGED);
  if (parsing.empty()) throw Error("cannot read parsing map '" + job.parsing + "'");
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
  if (parsing.size() != rafare::render::center_square(image).size() && parsing.size() != image.size())
    throw Error("parsing map '" + job.parsing + "' is " + std::to_string(parsing.cols) + "x" +
                std::to_string(parsing.rows) + " but image '" + job.image + "' is " + std::to_string(image.cols) + "x" +
                std::to_string(image.rows) + "; expected the same size");
  const int size = rec.input_resolution();
  const rafare::eval::Reconstruction r =
      rec.reconstruct(to_model_size(image, size, false), to_model_size(parsing, size, true), options);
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

int run_reconstruct(int argc, char** argv) {
  CLI::App app("Reconstruct a face mesh (cube frame, OBJ or PLY) from one image and its face parsing with a bundle\n"
               "written by `rafare export`: f_base, box filter + f_fine, normal carving, clean-up, marching cubes,\n"
               "largest component. A non-square image is centre-cropped to square, then resized to the model's\n"
               "data.resolution.\n"
               "  rafare reconstruct --model bundle/ --image face.png --parsing face_parsing.png --out face.obj\n"
               "  rafare reconstruct --model bundle/ --image face.png --parser parsing_net/ --out face.obj\n"
               "  rafare reconstruct --model bundle/ --list jobs.txt   (lines: IMAGE PARSING OUT, or IMAGE OUT with --parser)",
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
  app.add_option("--coarse-step", o.coarse_step, "first node spacing of coarse to fine, in voxels")->capture_default_str();
  app.add_option("--chunk", o.chunk, "points per network query")->capture_default_str();
  app.add_option("--device", device, "cpu, cuda or cuda:N")->capture_default_str();
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  o.coarse_to_fine = !dense;
  o.use_fine = !no_fine;
  o.use_normals = !no_normals;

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
    run_one(rec, jobs[0], o, p);
    return 0;
  }
  // Batch: one bad item is reported and the others still run.
  int failed = 0;
  rafare::Progress progress("reconstruct", static_cast<int64_t>(jobs.size()));
  for (const Job& j : jobs) {
    try {
      run_one(rec, j, o, p);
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

// `rafare evaluate`: the FaceScape single-view protocol (rafare/benchmark) on
// the embedded dataset layout, reconstructing with a bundle or reading
// predicted meshes, or on the FaceScape benchmark's own layout.
#include <CLI/CLI.hpp>

#include <atomic>
#include <exception>

#include <chrono>
#include <cmath>
#include <utility>
#include <cstdio>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "rafare/benchmark/evaluation_report.h"
#include "rafare/benchmark/evaluation_suite.h"
#include "rafare/benchmark/heatmap.h"
#include "rafare/benchmark/mean_shape_baseline.h"
#include "rafare/cli/command.h"
#include "rafare/core/atomic_file.h"
#include "rafare/core/error.h"
#include "rafare/core/progress.h"
#include "rafare/geometry/mesh_io.h"
#include "rafare/render/image_io.h"
#include "rafare/render/image_resize.h"
#include "rafare/render/renderer.h"
#ifdef RAFARE_WITH_TORCH
#include "rafare/data/pair_dataset.h"
#include "rafare/eval/reconstructor.h"
#endif

namespace fs = std::filesystem;
using rafare::Error;
namespace bm = rafare::benchmark;

namespace {

constexpr int kPanel = 256;  // side of each render panel, pixels

// A file-system friendly form of a method name.
std::string slug(const std::string& s) {
  std::string out;
  for (char c : s) out += (std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_') ? c : '_';
  return out.empty() ? "method" : out;
}

cv::Mat shaded(const rafare::geometry::TriangleMesh& mesh) {
  rafare::render::RenderOptions ro;
  ro.background_rgb = Eigen::Vector3f::Ones();
  ro.default_albedo = Eigen::Vector3f(0.75f, 0.75f, 0.78f);
  rafare::geometry::TriangleMesh plain;
  plain.vertices = mesh.vertices;
  plain.faces = mesh.faces;
  return rafare::render::render(plain, rafare::render::OrthographicCamera(kPanel, kPanel), ro).rgb;
}

// A heat mesh (the benchmark's mm frame, posed) shaded with its colours in
// the view of `shaded`: back in the case's frame F, units u.
cv::Mat heat_render(const rafare::geometry::TriangleMesh& heat, const bm::FaceFrame& frame) {
  rafare::geometry::TriangleMesh m = heat;
  for (auto& v : m.vertices) v = frame.head_center + v / frame.mm_per_unit;
  rafare::render::RenderOptions ro;
  ro.background_rgb = Eigen::Vector3f::Ones();
  return rafare::render::render(m, rafare::render::OrthographicCamera(kPanel, kPanel), ro).rgb;
}

// The ground truth's depth-map mesh (every cell it covers), posed as the heat
// meshes are, for the report's viewer.
rafare::geometry::TriangleMesh viewer_ground_truth(const bm::FaceEvaluation& e, const bm::FaceFrame& frame) {
  rafare::geometry::TriangleMesh m = bm::cylinder_mesh(e.gt_map, {});
  for (auto& v : m.vertices) v = frame.rotation * v;
  return m;
}

cv::Mat label(cv::Mat panel, const std::string& text) {
  cv::putText(panel, text, cv::Point(6, 18), cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(40, 40, 40), 1, cv::LINE_AA);
  return panel;
}

// Input, ground truth and each method's mesh side by side (cube frame,
// orthographic), from their shaded panels (an empty one: no input, or a
// missing or unreadable prediction, shown white).
void write_render(const std::string& path, const cv::Mat& input, const cv::Mat& ground_truth,
                  const std::vector<std::string>& methods, const std::vector<cv::Mat>& preds) {
  std::vector<cv::Mat> panels;
  if (!input.empty()) panels.push_back(label(input.clone(), "input"));
  panels.push_back(label(ground_truth.clone(), "ground truth"));
  for (size_t m = 0; m < methods.size(); ++m)
    panels.push_back(label(preds[m].empty() ? cv::Mat(kPanel, kPanel, CV_8UC3, cv::Scalar::all(255)) : preds[m].clone(),
                           methods[m]));
  cv::Mat row;
  cv::hconcat(panels, row);
  rafare::render::write_png(path, row);
}

#ifdef RAFARE_WITH_TORCH
// Mean angle (degrees) between the predicted and ground-truth normals over the
// face pixels where both are valid, front and back maps; -1 without maps.
std::pair<double, double> normal_angles(const rafare::eval::Reconstruction& r, const std::string& sample) {
  double angle[2] = {-1, -1};
  const at::Tensor* pred[2] = {&r.normal_front, &r.normal_back};
  const char* files[2] = {"normal_front.png", "normal_back.png"};
  for (int side = 0; side < 2; ++side) {
    const cv::Mat png = rafare::render::read_image((fs::path(sample) / files[side]).string(), cv::IMREAD_COLOR);
    if (png.empty()) return {-1, -1};
    const int64_t s = pred[side]->size(-1);
    cv::Mat small = png;
    if (png.cols != s) small = rafare::render::resize_square(png, int(s), rafare::render::ResizeMode::kImage);
    const at::Tensor gt = rafare::decode_normal_map(small).unsqueeze(0);
    const at::Tensor p = *pred[side] / pred[side]->norm(2, 1, true).clamp_min(1e-8);
    const at::Tensor g = gt / gt.norm(2, 1, true).clamp_min(1e-8);
    const at::Tensor valid = r.normal_mask.gt(0.5).logical_and(gt.norm(2, 1, true).gt(0.5)).to(at::kFloat);
    const double n = valid.sum().item<double>();
    if (n < 1) return {-1, -1};
    angle[side] = ((p * g).sum(1, true).clamp(-1, 1).acos() * valid).sum().item<double>() / n * 180.0 / M_PI;
  }
  return {angle[0], angle[1]};
}

// The normal nets' maps as the dataset stores them (render/renderer.h's 8-bit
// code, 0 outside the face mask), for a look beside the sample's own.
void write_normal_maps(const rafare::eval::Reconstruction& r, const std::string& stem) {
  const at::Tensor* pred[2] = {&r.normal_front, &r.normal_back};
  const char* suffix[2] = {".normal_front.png", ".normal_back.png"};
  for (int side = 0; side < 2; ++side) {
    const at::Tensor n = pred[side]->detach().to(at::kCPU, at::kDouble).squeeze(0).contiguous();  // [3, S, S]
    const at::Tensor mask = r.normal_mask.detach().to(at::kCPU, at::kFloat).reshape({n.size(1), n.size(2)});
    const auto a = n.accessor<double, 3>();
    const auto m = mask.accessor<float, 2>();
    cv::Mat png(static_cast<int>(n.size(1)), static_cast<int>(n.size(2)), CV_8UC3, cv::Scalar(0, 0, 0));
    for (int y = 0; y < png.rows; ++y)
      for (int x = 0; x < png.cols; ++x) {
        const Eigen::Vector3d v(a[0][y][x], a[1][y][x], a[2][y][x]);
        if (m[y][x] > 0.5f && v.norm() > 1e-8) png.at<cv::Vec3b>(y, x) = rafare::render::encode_normal(v.normalized());
      }
    rafare::render::write_png(stem + suffix[side], png);
  }
}
#endif

int run_evaluate(int argc, char** argv) {
  CLI::App app(
      "Evaluate reconstructions with the FaceScape single-view protocol (depth alignment, cylindrical unwrap,\n"
      "CD in mm, MNE in rad, CR in %, Succ.): per-image CSV, the paper's tables (Markdown, LaTeX, CSV),\n"
      "heatmap PLYs and side-by-side renders.\n"
      "  rafare evaluate --dataset datasets/embedded --split test --model experiments/quick/bundle --out eval/\n"
      "  rafare evaluate --dataset datasets/embedded --pred my_meshes/ --method mine --out eval/\n"
      "  rafare evaluate --benchmark facescape-wild --data facescape/benchmark --pred preds/ --out eval/\n"
      "  rafare evaluate --benchmark facescape-lab --data facescape/benchmark --pred cube_preds/ --pred-frame cube --out eval/",
      argv[0]);
  std::string dataset, split = "test", out, benchmark, data, device = "cpu", pred_frame = "benchmark";
  std::vector<std::string> models, pred_dirs, names;
  bool no_report = false;
  int report_3d = 50;
  std::string three_js = "/usr/share/javascript/three";
  bool no_baseline = false, no_heatmaps = false, no_renders = false, dense = false, no_fine = false,
       no_normals = false, gt_normals = false, stages = false, flip_average = false;
  int resolution = 256, limit = 0, cube_input = 512;
  double heat_max = 5;
  app.add_option("--dataset", dataset, "a dataset in the layout of datasets/README.md");
  app.add_option("--split", split, "split of --dataset to evaluate")->capture_default_str();
  app.add_option("--model", models, "bundle (rafare export): reconstruct every image first; repeat for more rows");
  app.add_option("--pred", pred_dirs, "folder of predicted meshes <id>.obj|.ply; repeat for more rows");
  app.add_option("--benchmark", benchmark, "facescape-wild or facescape-lab (with --data and --pred)");
  app.add_option("--data", data, "the FaceScape benchmark/ folder, its data downloaded");
  app.add_option("--out", out, "output folder")->required();
  app.add_option("--method", names,
                 "row names, one per --model then per --pred (default: rafare, or the --pred folder's name)");
  app.add_flag("--no-baseline", no_baseline, "leave out the mean-shape baseline row (embedded layout only)");
  app.add_flag("--no-heatmaps", no_heatmaps, "do not write heatmap PLYs");
  app.add_flag("--no-renders", no_renders, "do not write side-by-side renders");
  app.add_flag("--no-report", no_report, "do not write report.html (and its renders and report_files/)");
  app.add_option("--report-3d", report_3d, "images whose meshes report.html's 3D viewer gets (the first N)")
      ->capture_default_str();
  app.add_option("--three-js", three_js, "three.js folder (Debian's libjs-three) copied next to report.html")
      ->capture_default_str();
  app.add_option("--heat-max", heat_max, "mm at the red end of the heatmaps")->capture_default_str();
  app.add_option("--limit", limit, "evaluate only the first N images (0: all)")->capture_default_str();
  app.add_option("--resolution", resolution, "SDF grid resolution of --model reconstructions")->capture_default_str();
  app.add_option("--pred-frame", pred_frame,
                 "--pred meshes are in the benchmark's frame (benchmark) or are rafare reconstruct's cube-frame output "
                 "for the benchmark's photographs (cube; facescape-lab: placed in each image's camera)")
      ->capture_default_str();
  app.add_option("--cube-input", cube_input, "--pred-frame cube: the model input size (data.resolution) they were made at")
      ->capture_default_str();
  app.add_flag("--dense", dense, "--model: dense grid evaluation instead of coarse to fine");
  app.add_flag("--no-fine", no_fine, "--model: skip f_fine");
  app.add_flag("--no-normals", no_normals, "--model: skip the normal carving");
  app.add_flag("--flip-average", flip_average,
               "--model: also read each image mirrored left to right and average each level with it mirrored back "
               "(test-time augmentation, not in the paper; twice the time)");
  app.add_flag("--gt-normals", gt_normals,
               "--model: carve with each sample's ground-truth normal maps instead of the normal nets' (the ceiling "
               "of f_norm; the bundle needs no normal nets)");
  app.add_flag("--stages", stages,
               "--model: also rows for the earlier levels from the same reconstruction (<method> f_base, <method> "
               "f_base + f_fine), as --no-fine --no-normals and --no-normals would give");
  app.add_option("--device", device, "--model: cpu, cuda or cuda:N")->capture_default_str();
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  std::setvbuf(stdout, nullptr, _IOLBF, 0);  // progress lines show up as they happen, also through a pipe
  if (dataset.empty() == benchmark.empty())
    throw Error("give either --dataset DIR (the dataset layout) or --benchmark facescape-wild|facescape-lab");
  if (!benchmark.empty() && (data.empty() || pred_dirs.empty()))
    throw Error("--benchmark " + benchmark + " needs --data (the benchmark folder) and --pred (predicted meshes)");
  if (!benchmark.empty() && !models.empty())
    throw Error("--model reconstructs the images of --dataset; with --benchmark give --pred");
  if (!dataset.empty() && models.empty() && pred_dirs.empty())
    throw Error("with --dataset give --model BUNDLE (reconstruct) or --pred DIR (meshes to evaluate), or several");
  for (const auto& p : pred_dirs)
    if (!fs::is_directory(p)) throw Error("--pred '" + p + "': not a directory");
  if (!names.empty() && names.size() != models.size() + pred_dirs.size())
    throw Error("--method given " + std::to_string(names.size()) + " times for " +
                std::to_string(models.size() + pred_dirs.size()) + " rows (--model and --pred); give one per row or none");
  if (!(heat_max > 0)) throw Error("--heat-max is " + std::to_string(heat_max) + ", expected > 0");
  if (limit < 0) throw Error("--limit is " + std::to_string(limit) + ", expected >= 0");
  if (report_3d < 0) throw Error("--report-3d is " + std::to_string(report_3d) + ", expected >= 0");

  if (pred_frame != "benchmark" && pred_frame != "cube")
    throw Error("--pred-frame '" + pred_frame + "': expected benchmark or cube");
  if (pred_frame == "cube" && benchmark != "facescape-lab")
    throw Error("--pred-frame cube places cube-frame meshes in FaceScape-lab's cameras; it needs --benchmark facescape-lab");
  bm::EvalSuite suite = benchmark.empty() ? bm::dataset_suite(dataset, split) : bm::facescape_suite(benchmark, data);
  if (pred_frame == "cube") bm::read_predictions_in_cube_frame(suite, cube_input);
  if (limit > 0 && static_cast<size_t>(limit) < suite.cases.size()) suite.cases.resize(limit);
  std::vector<std::string> methods, dirs;
  // --stages: the rows of model m's earlier levels (index into methods, -1 when none).
  std::vector<int> base_row(models.size(), -1), base_fine_row(models.size(), -1);
  for (size_t m = 0; m < models.size() + pred_dirs.size(); ++m) {
    std::string name;
    if (!names.empty()) {
      name = names[m];
    } else if (m < models.size()) {
      name = models.size() == 1 ? "rafare" : "rafare " + std::to_string(m + 1);
    } else {
      name = fs::path(pred_dirs[m - models.size()]).lexically_normal().filename().string();
      if (name.empty() || name == ".") name = "prediction";
    }
    for (const auto& other : methods)
      if (other == name) throw Error("two rows are named '" + name + "'; name them with --method");
    if (stages && m < models.size()) {
      const bool fine = !no_fine && fs::exists(fs::path(models[m]) / "fine.pth");
      const bool normals = !no_normals && (gt_normals || fs::exists(fs::path(models[m]) / "normal_front.pth"));
      auto add_row = [&](const std::string& row) {
        methods.push_back(row);
        dirs.push_back((fs::path(out) / "pred" / slug(row)).string());
        return int(methods.size()) - 1;
      };
      if (fine || normals) base_row[m] = add_row(name + " f_base");
      if (fine && normals) base_fine_row[m] = add_row(name + " f_base + f_fine");
    }
    methods.push_back(name);
    dirs.push_back(m < models.size() ? (fs::path(out) / "pred" / slug(name)).string() : pred_dirs[m - models.size()]);
  }
  fs::create_directories(out);
  std::vector<int> model_row;
  for (size_t r = 0, m = 0; r < methods.size() && m < models.size(); ++r)
    if (int(r) != base_row[m] && int(r) != base_fine_row[m]) model_row.push_back(int(r)), ++m;

  // Predictions of each model, written to OUT/pred/<method> first.
  for (size_t m = 0; m < models.size(); ++m) {
#ifdef RAFARE_WITH_TORCH
    rafare::eval::Reconstructor rec(models[m], device);
    rafare::eval::ReconstructOptions o;
    o.resolution = resolution;
    o.coarse_to_fine = !dense;
    o.use_fine = !no_fine;
    o.use_normals = !no_normals;
    o.flip_average = flip_average;
    o.stage_meshes = base_row[m] >= 0;
    const std::string& method = methods[model_row[m]];
    const std::string& pred_dir = dirs[model_row[m]];
    fs::create_directories(pred_dir);
    for (int row : {base_row[m], base_fine_row[m]})
      if (row >= 0) fs::create_directories(dirs[row]);
    const int size = rec.input_resolution();
    // The normal nets against the sample's ground-truth maps (face region).
    std::string normals_csv = "id,front_deg,back_deg\n";
    rafare::Progress reconstructing(method + ": reconstruct", static_cast<int64_t>(suite.cases.size()));
    double front_sum = 0, back_sum = 0;
    int normals_n = 0;
    for (size_t i = 0; i < suite.cases.size(); ++i) {
      const bm::EvalCase& c = suite.cases[i];
      const std::string sample = fs::path(c.gt_path).parent_path().string();
      const std::string target = (fs::path(pred_dir) / (c.id + ".obj")).string();
      try {
        const cv::Mat image = rafare::render::read_image((fs::path(sample) / "image.png").string(), cv::IMREAD_COLOR);
        const cv::Mat parsing = rafare::render::read_image((fs::path(sample) / "parsing.png").string(), cv::IMREAD_UNCHANGED);
        if (image.empty() || parsing.empty() || parsing.type() != CV_8UC1)
          throw Error(sample + ": image.png or parsing.png missing or unreadable");
        using rafare::render::ResizeMode;
        rafare::eval::ReconstructOptions oc = o;
        if (gt_normals) {
          for (auto [name, map] : {std::pair{"normal_front.png", &oc.normal_front},
                                   std::pair{"normal_back.png", &oc.normal_back}}) {
            const std::string file = (fs::path(sample) / name).string();
            const cv::Mat png = rafare::render::read_image(file, cv::IMREAD_COLOR);
            if (png.empty()) throw Error(file + ": missing or unreadable (--gt-normals needs the sample's normal maps)");
            *map = rafare::decode_normal_map(png).unsqueeze(0);
          }
        }
        const auto r = rec.reconstruct(rafare::render::resize_square(image, size, ResizeMode::kImage),
                                       rafare::render::resize_square(parsing, size, ResizeMode::kLabels), oc);
        if (r.used_normals && !gt_normals) {
          write_normal_maps(r, (fs::path(pred_dir) / c.id).string());
          const auto [front, back] = normal_angles(r, sample);
          if (front >= 0) {
            char line[160];
            std::snprintf(line, sizeof line, "%s,%.3f,%.3f\n", c.id.c_str(), front, back);
            normals_csv += line;
            front_sum += front, back_sum += back, ++normals_n;
          }
        }
        if (r.mesh.num_faces() == 0) throw Error("no surface found");
        rafare::geometry::write_mesh(target, r.mesh);
        for (auto [row, mesh] : {std::pair{base_row[m], &r.base_mesh}, std::pair{base_fine_row[m], &r.base_fine_mesh}}) {
          const std::string file = row >= 0 ? (fs::path(dirs[row]) / (c.id + ".obj")).string() : "";
          if (row >= 0) fs::remove(file);
          if (row >= 0 && mesh->num_faces() > 0) rafare::geometry::write_mesh(file, *mesh);
        }
        std::printf("%s: reconstructed %s (%zu/%zu) in %.2f s\n", method.c_str(), c.id.c_str(), i + 1,
                    suite.cases.size(), r.timing.total);
      } catch (const Error& e) {
        fs::remove(target);  // a stale mesh of an earlier run must not be evaluated
        for (const char* suffix : {".normal_front.png", ".normal_back.png"}) fs::remove(fs::path(pred_dir) / (c.id + suffix));
        for (int row : {base_row[m], base_fine_row[m]})
          if (row >= 0) fs::remove(fs::path(dirs[row]) / (c.id + ".obj"));
        std::fprintf(stderr, "rafare evaluate: %s: %s: reconstruction failed: %s\n", method.c_str(),
                     c.id.c_str(), e.what());
      }
      reconstructing.advance();
    }
    if (normals_n > 0) {
      const std::string file = (fs::path(out) / ("normals_" + slug(method) + ".csv")).string();
      rafare::write_file_atomically(file, normals_csv);
      std::printf("%s: normal nets' mean angle on the face region: front %.2f deg, back %.2f deg (%d images) -> %s\n",
                  method.c_str(), front_sum / normals_n, back_sum / normals_n, normals_n, file.c_str());
    }
#else
    throw Error("--model needs a build with LibTorch (RAFARE_WITH_TORCH); give --pred instead");
#endif
  }

  // The mean-shape baseline, written to OUT/baseline.
  const bool baseline = !no_baseline && benchmark.empty();
  if (baseline) {
    const std::string base_dir = (fs::path(out) / "baseline").string();
    fs::create_directories(base_dir);
    const rafare::face::MorphableModel face_model;
    for (const bm::EvalCase& c : suite.cases)
      if (c.has_pose)
        rafare::geometry::write_mesh((fs::path(base_dir) / (c.id + ".obj")).string(),
                                     bm::mean_shape_baseline(face_model, c.pose));
    methods.push_back("mean shape");
    dirs.push_back(base_dir);
  }

  std::vector<bm::ImageResult> results;
  std::vector<const bm::EvalCase*> case_of;
  bm::EvaluationReport report;
  report.title = suite.name;
  report.methods = methods;
  report.heat_max = heat_max;
  if (!no_report) {
    report.viewer_note = rafare::report::copy_viewer_scripts(three_js, (fs::path(out) / "report_files").string());
    report.viewer = report.viewer_note.empty();
    if (!report.viewer) std::fprintf(stderr, "rafare evaluate: report.html without its 3D viewer: %s\n", report.viewer_note.c_str());
  }
  // Images are evaluated two (or --threads) at a time; each one's lines,
  // results and report row are taken in image order, so every output is the
  // serial run's (the protocol's sums are serial within an image).
  struct CaseOutput {
    std::string log;
    std::vector<bm::ImageResult> results;
    bm::ReportImage image;
    std::exception_ptr error;
  };
  if (!no_heatmaps)
    for (const std::string& m : methods) fs::create_directories(fs::path(out) / "heatmaps" / slug(m));
  if (!no_renders) fs::create_directories(fs::path(out) / "renders");
  auto evaluate_one = [&](size_t index) {
    const bm::EvalCase& c = suite.cases[index];
    CaseOutput o;
    const rafare::geometry::TriangleMesh gt = bm::load_ground_truth(c);
    bm::ReportImage& image = o.image;
    image.id = c.id;
    image.yaw = c.yaw;
    // The viewer's meshes: each method's heat mesh and the ground truth's
    // depth-map mesh, in the heat meshes' frame.
    std::vector<std::pair<std::string, rafare::geometry::TriangleMesh>> viewer_meshes;
    rafare::geometry::TriangleMesh viewer_gt;
    const bool with_viewer = static_cast<int>(index) < report_3d && report.viewer;
    const fs::path panels = fs::path("renders") / c.id;
    if (!no_report) fs::create_directories(fs::path(out) / panels);
    // Each mesh is read and shaded once, for the report's panels and the render row.
    const bool shade = !no_report || (!no_renders && !c.image_path.empty());
    cv::Mat input_panel;
    if (shade && !c.image_path.empty()) {
      const cv::Mat input = rafare::render::read_image(c.image_path, cv::IMREAD_COLOR);
      if (!input.empty())
        input_panel = rafare::render::resize_square(rafare::render::center_square(input), kPanel,
                                                    rafare::render::ResizeMode::kImage);
    }
    const cv::Mat gt_panel = shade ? shaded(rafare::geometry::read_mesh(c.gt_path)) : cv::Mat();
    std::vector<cv::Mat> pred_panels;
    for (size_t m = 0; m < methods.size(); ++m) {
      const std::string pred = bm::find_prediction(dirs[m], c.id);
      bm::FaceEvaluation detail;
      bm::ImageResult r = bm::evaluate_case(c, gt, methods[m], pred, {}, &detail);
      const rafare::geometry::TriangleMesh heat_colored =
          r.success ? bm::heat_mesh(detail.heat_mesh, detail.heat_error, heat_max) : rafare::geometry::TriangleMesh{};
      if (!no_heatmaps && r.success)
        rafare::geometry::write_ply((fs::path(out) / "heatmaps" / slug(methods[m]) / (c.id + ".ply")).string(),
                                    heat_colored);
      cv::Mat pred_panel;  // empty: no prediction, or an unreadable one (its failure is in the row)
      if (shade && !pred.empty() && fs::is_regular_file(pred)) {
        try {
          pred_panel = shaded(rafare::geometry::read_mesh(pred));
        } catch (const Error&) {
        }
      }
      pred_panels.push_back(pred_panel);
      if (!no_report) {
        std::string shaded_png, heat_png;
        if (!pred_panel.empty()) {
          shaded_png = (panels / (slug(methods[m]) + ".png")).string();
          rafare::render::write_png((fs::path(out) / shaded_png).string(), pred_panel);
        }
        if (r.success) {
          heat_png = (panels / (slug(methods[m]) + "_heat.png")).string();
          rafare::render::write_png((fs::path(out) / heat_png).string(), heat_render(heat_colored, c.frame));
          if (with_viewer) {
            viewer_meshes.emplace_back(methods[m], heat_colored);
            if (viewer_gt.faces.empty()) viewer_gt = viewer_ground_truth(detail, c.frame);
          }
        }
        image.panels.shaded.push_back(shaded_png);
        image.panels.heat.push_back(heat_png);
      }
      char line[512];
      std::snprintf(line, sizeof line, "%-12s %-10s CD %6.2f mm  MNE %.3f rad  CR %5.1f %%%s%s\n", methods[m].c_str(),
                    c.id.c_str(), r.cd, r.mne, 100 * r.cr, r.note.empty() ? "" : "  ", r.note.c_str());
      o.log += line;
      o.results.push_back(std::move(r));
    }
    if (!no_renders && !c.image_path.empty())
      write_render((fs::path(out) / "renders" / (c.id + ".png")).string(), input_panel, gt_panel, methods, pred_panels);
    if (!no_report) {
      if (!input_panel.empty()) {
        image.panels.input = (panels / "input.png").string();
        rafare::render::write_png((fs::path(out) / image.panels.input).string(), input_panel);
      }
      image.panels.ground_truth = (panels / "ground_truth.png").string();
      rafare::render::write_png((fs::path(out) / image.panels.ground_truth).string(), gt_panel);
      if (!viewer_meshes.empty() && !viewer_gt.faces.empty()) {
        const fs::path js = fs::path(out) / "report_files" / "meshes" / (c.id + ".js");
        fs::create_directories(js.parent_path());
        rafare::write_file_atomically(js.string(), bm::viewer_mesh_script(c.id, viewer_gt, viewer_meshes));
        image.has_meshes = true;
      }
    }
    return o;
  };
  rafare::Progress progress("evaluate: images", static_cast<int64_t>(suite.cases.size()));
  std::exception_ptr first_error;
  std::atomic<bool> failed{false};
  const auto n_cases = static_cast<int64_t>(suite.cases.size());
#pragma omp parallel for ordered schedule(dynamic, 1)
  for (int64_t i = 0; i < n_cases; ++i) {
    CaseOutput o;
    if (!failed.load()) {
      try {
        o = evaluate_one(static_cast<size_t>(i));
      } catch (...) {
        o.error = std::current_exception();
        failed = true;
      }
    }
#pragma omp ordered
    {
      if (o.error && !first_error) first_error = o.error;
      if (!first_error) {
        std::fputs(o.log.c_str(), stdout);
        for (bm::ImageResult& r : o.results) {
          results.push_back(std::move(r));
          case_of.push_back(&suite.cases[static_cast<size_t>(i)]);
        }
        if (!no_report) report.images.push_back(std::move(o.image));
        progress.advance();
      }
    }
  }
  if (first_error) std::rethrow_exception(first_error);
  const std::string md = bm::write_report(out, suite, results, case_of);
  if (!no_report) {
    report.tables = bm::summarize_suite(suite, results, case_of);
    report.results = results;
    rafare::write_file_atomically((fs::path(out) / "report.html").string(), bm::evaluation_report_html(report));
  }
  std::printf("\n%s\nwrote %s/results.csv, summary.{md,tex,csv}%s%s%s\n", md.c_str(), out.c_str(),
              no_heatmaps ? "" : ", heatmaps/", no_renders ? "" : ", renders/",
              no_report ? "" : ", report.html (open it in a browser)");
  return 0;
}

}  // namespace

RAFARE_COMMAND(evaluate, "FaceScape protocol: CD / MNE / CR / Succ. tables for a dataset split or the benchmark",
               run_evaluate);

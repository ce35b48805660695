#include "rafare/benchmark/evaluation_suite.h"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <nlohmann/json.hpp>

#include "rafare/core/atomic_file.h"
#include "rafare/core/error.h"
#include "rafare/core/npy.h"
#include "rafare/dataset/split_file.h"
#include "rafare/geometry/mesh_io.h"

namespace fs = std::filesystem;

namespace rafare::benchmark {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
// The FaceScape benchmark's standard pupil distance: mean of male and female, mm.
constexpr double kStdPupilDistance = (64.0 + 61.7) / 2;

std::string join(const std::string& a, const std::string& b) { return (fs::path(a) / b).string(); }

void require_file(const std::string& path, const std::string& what) {
  if (!fs::is_regular_file(path)) throw Error(path + ": missing file (" + what + ")");
}

// A predef array of the benchmark: float32 or float64 of the given shape.
std::vector<double> read_doubles(const std::string& path, const std::vector<int64_t>& shape) {
  require_file(path, "a predef array of the FaceScape benchmark");
  return read_npy_as_double(path, nullptr, shape);
}

Eigen::Matrix3d matrix_at(const std::vector<double>& a, size_t k) {
  Eigen::Matrix3d m;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) m(i, j) = a[9 * k + 3 * i + j];
  return m;
}

Eigen::Vector3d vector_at(const std::vector<double>& a, size_t k) { return {a[3 * k], a[3 * k + 1], a[3 * k + 2]}; }

std::string pad(int v, int width) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "%0*d", width, v);
  return buf;
}

EvalSuite wild_suite(const std::string& dir) {
  EvalSuite s;
  s.name = "facescape-wild";
  TableLayout layout = wild_pose_layout();
  layout.title = "FaceScape-wild (Table 1), bins by image index";
  s.layouts = {layout};
  const std::string predef = join(dir, "code/predef");
  const auto scales = read_doubles(join(predef, "wild_pupil_scales.npy"), {400});
  const auto centres = read_doubles(join(predef, "wild_head_centers.npy"), {400, 3});
  const auto rotations = read_doubles(join(predef, "wild_rotations.npy"), {400, 3, 3});
  static const double kBinYaw[4] = {0, 17.5, 45, 75};  // the middle of each bin, informational
  for (int i = 0; i < 400; ++i) {
    EvalCase c;
    c.id = pad(i, 3);
    c.gt_path = join(dir, "data/wild_gt_mesh/" + c.id + ".obj");
    require_file(c.gt_path, "a FaceScape-wild ground-truth mesh");
    // The benchmark scales both meshes by the pupil scale (to mm) and renders
    // them orthographically over the image's [-1, 1] frame.
    c.frame.mm_per_unit = scales[i];
    c.frame.head_center = vector_at(centres, i);
    c.frame.rotation = matrix_at(rotations, i);
    c.frame.alignment = Alignment::kDepthOffset;
    c.frame.depth_camera = render::OrthographicCamera(256, 256);
    c.bins = {i / 100};
    c.yaw = kBinYaw[i / 100];
    s.cases.push_back(std::move(c));
  }
  return s;
}

EvalSuite lab_suite(const std::string& dir) {
  EvalSuite s;
  s.name = "facescape-lab";
  TableLayout pose = lab_pose_layout();
  pose.title = "FaceScape-lab (Table 2), focal length 1200, by view";
  TableLayout focal{"FaceScape-lab (Table 3), by focal length", {"f 1200", "f 600", "f 300"}};
  s.layouts = {pose, focal};
  const std::string predef = join(dir, "code/predef");
  const auto centres = read_doubles(join(predef, "lab_head_centers.npy"), {3, 3});
  const auto rotations = read_doubles(join(predef, "lab_rotations.npy"), {11, 3, 3});
  static const double kViewYaw[3] = {0, 30, 60};
  for (int subject = 0; subject < 20; ++subject)
    for (int f = 0; f < 3; ++f)
      for (int v = 0; v < 11; ++v) {
        EvalCase c;
        c.id = pad(subject, 2) + "_" + std::to_string(f) + "_" + pad(v, 2);
        c.gt_path = join(dir, "data/lab_gt_mesh/" + pad(subject, 2) + ".obj");
        require_file(c.gt_path, "a FaceScape-lab ground-truth mesh");
        const std::string cam_path = join(dir, "data/lab_cam/" + c.id + ".json");
        require_file(cam_path, "a FaceScape-lab camera");
        nlohmann::json cam;
        try {
          cam = nlohmann::json::parse(read_file(cam_path));
        } catch (const nlohmann::json::exception& e) {
          throw Error(cam_path + ": not valid JSON: " + e.what());
        }
        Eigen::Matrix3d K;
        Eigen::Matrix<double, 3, 4> Rt;
        try {
          if (!cam.is_array() || cam.size() < 2) throw Error("");
          for (int i = 0; i < 3; ++i)
            for (int j = 0; j < 3; ++j) K(i, j) = cam.at(0).at(i).at(j).get<double>();
          for (int i = 0; i < 3; ++i)
            for (int j = 0; j < 4; ++j) Rt(i, j) = cam.at(1).at(i).at(j).get<double>();
        } catch (const std::exception&) {
          throw Error(cam_path + ": expected [K (3x3), Rt (3x4)] as nested number lists");
        }
        // GT in mm, then into the camera frame (translation in pupil units, scaled too).
        c.gt_transform = Eigen::Affine3d::Identity();
        c.gt_transform.linear() = Rt.leftCols<3>() * kStdPupilDistance;
        c.gt_transform.translation() = Rt.col(3) * kStdPupilDistance;
        c.pred_scale = kStdPupilDistance;
        c.frame.mm_per_unit = 1;
        c.frame.head_center = vector_at(centres, f);
        c.frame.rotation = matrix_at(rotations, v);
        c.frame.alignment = Alignment::kScaleAboutCamera;
        // The depth maps at 256 px on the longer side of the image (its size is 2 c).
        const double w = 2 * K(0, 2), h = 2 * K(1, 2);
        if (!(w > 0 && h > 0)) throw Error(cam_path + ": principal point must be positive (it gives the image size)");
        const double scale = 256 / std::max(w, h);
        c.frame.depth_camera = render::PinholeCamera(std::max(1, static_cast<int>(std::lround(w * scale))),
                                                     std::max(1, static_cast<int>(std::lround(h * scale))),
                                                     K(0, 0) * scale, K(1, 1) * scale, K(0, 2) * scale,
                                                     K(1, 2) * scale);
        c.has_cube_placement = true;
        c.cube_placement.fx = K(0, 0);
        c.cube_placement.fy = K(1, 1);
        c.cube_placement.cx = K(0, 2);
        c.cube_placement.cy = K(1, 2);
        c.cube_placement.image_width = std::max(1, static_cast<int>(std::lround(w)));
        c.cube_placement.image_height = std::max(1, static_cast<int>(std::lround(h)));
        c.cube_placement.depth = c.frame.head_center.z();
        c.bins = {f == 0 ? lab_pose_bin(v) : -1, f};
        c.yaw = kViewYaw[lab_pose_bin(v)];
        s.cases.push_back(std::move(c));
      }
  return s;
}

}  // namespace

EvalSuite dataset_suite(const std::string& root, const std::string& split) {
  EvalSuite s;
  s.name = "split '" + split + "' of " + root;
  TableLayout layout = wild_pose_layout();
  layout.title = "FaceScape-wild protocol on " + root + " (" + split + "), by |yaw|";
  s.layouts = {layout};
  const std::vector<std::string> ids = dataset::read_split_file(join(root, "splits/" + split + ".txt"));
  if (ids.empty()) throw Error(join(root, "splits/" + split + ".txt") + ": no sample ids, expected at least one");
  for (const std::string& id : ids) {
    const std::string dir = join(root, "samples/" + id);
    EvalCase c;
    c.id = id;
    c.gt_path = join(dir, "mesh.obj");
    require_file(c.gt_path, "the sample's ground-truth mesh");
    const std::string labels = join(dir, "mesh_labels.npy");
    if (fs::is_regular_file(labels)) c.gt_labels_path = labels;
    c.pose = dataset::read_sample_pose(join(dir, "meta.json"));
    c.has_pose = true;
    c.frame.mm_per_unit = c.pose.mm_per_unit;
    c.frame.head_center = c.pose.head_center;
    c.frame.rotation = c.pose.rotation;
    c.frame.alignment = Alignment::kDepthOffset;
    c.frame.depth_camera = render::OrthographicCamera(256, 256);
    c.bins = {wild_pose_bin(c.pose.yaw)};
    c.yaw = c.pose.yaw;
    c.image_path = join(dir, "image.png");
    s.cases.push_back(std::move(c));
  }
  return s;
}

EvalSuite facescape_suite(const std::string& benchmark, const std::string& dir) {
  if (!fs::is_directory(dir)) throw Error(dir + ": not a directory (expected the FaceScape benchmark/ folder)");
  if (benchmark == "facescape-wild") return wild_suite(dir);
  if (benchmark == "facescape-lab") return lab_suite(dir);
  throw Error("benchmark '" + benchmark + "' is unknown; expected facescape-wild or facescape-lab");
}

geometry::TriangleMesh load_ground_truth(const EvalCase& c) {
  geometry::TriangleMesh gt = geometry::read_mesh(c.gt_path);
  if (!c.gt_labels_path.empty()) {
    std::vector<int64_t> shape;
    const auto labels = read_npy_as<uint8_t>(c.gt_labels_path, &shape, {-1});
    if (labels.size() != gt.faces.size())
      throw Error(c.gt_labels_path + ": " + std::to_string(labels.size()) + " labels, expected one per face of " +
                  c.gt_path + " (" + std::to_string(gt.faces.size()) + ")");
    gt = face_region(gt, labels);
    if (gt.faces.empty()) throw Error(c.gt_labels_path + ": no face carries a face label (1-7, 10-12)");
  }
  for (auto& v : gt.vertices) v = c.gt_transform * v;
  return gt;
}

std::string find_prediction(const std::string& dir, const std::string& id) {
  for (const char* ext : {".obj", ".ply"}) {
    const std::string p = join(dir, id + ext);
    if (fs::is_regular_file(p)) return p;
  }
  return "";
}

void read_predictions_in_cube_frame(EvalSuite& suite, int input_size) {
  if (input_size < 2) throw Error("cube-frame predictions: model input size " + std::to_string(input_size) + ", expected >= 2");
  for (EvalCase& c : suite.cases) {
    if (!c.has_cube_placement)
      throw Error("case '" + c.id + "' of " + suite.name +
                  " has no camera to place a cube-frame prediction with; cube-frame predictions are for facescape-lab");
    if (!(c.cube_placement.depth > 0))
      throw Error("case '" + c.id + "': the head centre's depth " + std::to_string(c.cube_placement.depth) +
                  " (lab_head_centers.npy) must be > 0 to place a cube-frame prediction");
    c.cube_placement.input_size = input_size;
    c.pred_in_cube_frame = true;
  }
}

ImageResult evaluate_case(const EvalCase& c, const geometry::TriangleMesh& gt, const std::string& method,
                          const std::string& pred_path, const ProtocolOptions& options, FaceEvaluation* detail) {
  ImageResult r;
  r.method = method;
  r.id = c.id;
  r.bin = c.bins.empty() ? 0 : c.bins[0];
  r.yaw = c.yaw;
  r.cd = r.mne = r.cr = kNaN;
  if (pred_path.empty() || !fs::is_regular_file(pred_path)) {
    r.note = "no prediction" + (pred_path.empty() ? std::string() : " (" + pred_path + " not found)");
    return r;
  }
  geometry::TriangleMesh pred;
  try {
    pred = geometry::read_mesh(pred_path);
    pred.validate(pred_path);
  } catch (const Error& e) {
    r.note = std::string("prediction not loaded: ") + e.what();
    return r;
  }
  if (pred.faces.empty()) {
    r.note = "prediction has no faces: " + pred_path;
    return r;
  }
  if (c.pred_in_cube_frame) {
    try {
      pred = place_in_camera(pred, c.cube_placement);
    } catch (const Error& e) {
      r.note = std::string("prediction not placed in the camera: ") + e.what();
      return r;
    }
  } else {
    for (auto& v : pred.vertices) v *= c.pred_scale;
  }
  FaceEvaluation e = evaluate_face(gt, pred, c.frame, options);
  r.common_cells = e.common_cells;
  r.gt_cells = e.gt_cells;
  r.depth_offset = e.depth.offset;
  r.cd = e.cd;
  r.mne = e.mne;
  r.cr = e.cr;
  r.success = e.valid();
  if (!r.success) r.note = e.common_cells == 0 ? "prediction shares no cell with the ground truth" : "no CD (no depth-map face)";
  if (detail) *detail = std::move(e);
  return r;
}

std::vector<SuiteTable> summarize_suite(const EvalSuite& suite, const std::vector<ImageResult>& results,
                                        const std::vector<const EvalCase*>& case_of_result) {
  if (case_of_result.size() != results.size())
    throw Error("summarize_suite: " + std::to_string(case_of_result.size()) + " cases for " +
                std::to_string(results.size()) + " results");
  std::vector<SuiteTable> tables;
  for (size_t k = 0; k < suite.layouts.size(); ++k) {
    std::vector<ImageResult> tabled;
    for (size_t i = 0; i < results.size(); ++i) {
      const auto& bins = case_of_result[i]->bins;
      const int bin = k < bins.size() ? bins[k] : -1;
      if (bin < 0) continue;
      ImageResult r = results[i];
      r.bin = bin;
      tabled.push_back(std::move(r));
    }
    tables.push_back({suite.layouts[k], summarize(tabled, suite.layouts[k])});
  }
  return tables;
}

std::string write_report(const std::string& out_dir, const EvalSuite& suite, const std::vector<ImageResult>& results,
                         const std::vector<const EvalCase*>& case_of_result) {
  const std::vector<SuiteTable> tables = summarize_suite(suite, results, case_of_result);
  fs::create_directories(out_dir);
  std::string main_md;
  for (size_t k = 0; k < tables.size(); ++k) {
    const TableLayout& layout = tables[k].layout;
    const auto& rows = tables[k].rows;
    const std::string stem = join(out_dir, k == 0 ? "summary" : "summary_" + std::to_string(k));
    const std::string md = "## " + layout.title + "\n\n" + summary_markdown(rows, layout);
    write_file_atomically(stem + ".csv", summary_csv(rows, layout));
    write_file_atomically(stem + ".md", md);
    write_file_atomically(stem + ".tex", summary_latex(rows, layout));
    if (k == 0) {
      main_md = md;
      std::vector<ImageResult> all = results;
      for (size_t i = 0; i < all.size(); ++i) all[i].bin = case_of_result[i]->bins.empty() ? -1 : case_of_result[i]->bins[0];
      write_file_atomically(join(out_dir, "results.csv"), results_csv(all, layout));
    }
  }
  return main_md;
}

}  // namespace rafare::benchmark

#pragma once
// The images of one evaluation and how each is measured: the embedded
// dataset layout (datasets/README.md) or the FaceScape benchmark's own
// (FaceScape-wild, FaceScape-lab), each image a case with its ground truth,
// frame (face_metrics.h) and table bins (results_table.h).
#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "rafare/benchmark/cube_placement.h"
#include "rafare/benchmark/face_metrics.h"
#include "rafare/benchmark/results_table.h"
#include "rafare/dataset/sample_pose.h"

namespace rafare::benchmark {

struct EvalCase {
  std::string id;              // also the prediction's file stem: <pred dir>/<id>.obj (or .ply)
  std::string gt_path;         // ground-truth mesh (OBJ or PLY)
  std::string gt_labels_path;  // mesh_labels.npy, or "" (the whole mesh is the region)
  // Applied to the ground truth as read (FaceScape-lab: scale to mm, then the camera's Rt).
  Eigen::Affine3d gt_transform = Eigen::Affine3d::Identity();
  double pred_scale = 1;       // applied to the prediction as read (FaceScape-lab: pupil units to mm)
  // FaceScape-lab: how a cube-frame prediction (rafare reconstruct's output
  // for the photograph) is placed in the camera frame, in mm (cube_placement.h;
  // the cube's origin at the depth of the head centre). Used instead of
  // pred_scale when pred_in_cube_frame.
  bool has_cube_placement = false;
  CubePlacement cube_placement;
  bool pred_in_cube_frame = false;
  FaceFrame frame;
  std::vector<int> bins;       // one per layout of the suite; < 0: not in that table
  double yaw = 0;              // degrees, informational
  std::string image_path;      // the input image, for renders ("" if unknown)
  bool has_pose = false;       // embedded data: `pose` holds meta.json's pose (for the baseline)
  dataset::SamplePose pose;
};

struct EvalSuite {
  std::string name;                 // "embedded test split", "facescape-wild", ...
  std::vector<TableLayout> layouts; // the tables; the first is the main one
  std::vector<EvalCase> cases;
};

// Every sample of splits/<split>.txt under `root`: ground truth mesh.obj
// restricted to mesh_labels.npy's face labels (if present), the cube frame in
// mm_per_unit with head_center and rotation of meta.json, the wild protocol's
// orthographic depth alignment and pose bins by |yaw|. Throws rafare::Error
// naming the file or key at fault.
EvalSuite dataset_suite(const std::string& root, const std::string& split);

// The FaceScape benchmark as its repository lays it out (`dir` is its
// benchmark/ folder, data downloaded): FaceScape-wild's 400 images
// (data/wild_gt_mesh/NNN.obj; code/predef/wild_pupil_scales.npy [400],
// wild_head_centers.npy [400, 3], wild_rotations.npy [400, 3, 3]; ids "000"
// .. "399"; bins by index, 100 each: 0-5, 5-30, 30-60, 60-90 degrees) or
// FaceScape-lab's 660 (data/lab_gt_mesh/SS.obj scaled by 62.85 mm and moved
// by the camera's Rt from data/lab_cam/SS_F_VV.json = [K, Rt];
// code/predef/lab_head_centers.npy [3, 3] per focal length,
// lab_rotations.npy [11, 3, 3] per view; ids "SS_F_VV"; a pose table of
// focal length 0 by view (0, 1-8, 9-10, Table 2) and a focal-length table
// (Table 3)). Predictions are read in the frame the benchmark's loaders give:
// wild, its orthographic image frame; lab, the OpenCV camera frame in pupil
// units (scaled by 62.85). Throws rafare::Error naming the missing file.
EvalSuite facescape_suite(const std::string& benchmark, const std::string& dir);

// Reads every case's prediction in the cube frame of `rafare reconstruct`
// (run on the benchmark's photograph at a model input of input_size px)
// and places it in the case's camera (FaceScape-lab). Throws rafare::Error
// when a case has no camera to place it with (FaceScape-wild, the dataset
// layout), naming the case.
void read_predictions_in_cube_frame(EvalSuite& suite, int input_size);

// The region the ground truth is measured on, in the case's frame.
geometry::TriangleMesh load_ground_truth(const EvalCase& c);

// <dir>/<id>.obj, else <dir>/<id>.ply; "" when neither exists.
std::string find_prediction(const std::string& dir, const std::string& id);

// Measures one prediction file against the case. A missing, unreadable or
// empty prediction is a failed ImageResult with the reason in `note`, never
// an error. `detail`, if given, receives the full evaluation.
ImageResult evaluate_case(const EvalCase& c, const geometry::TriangleMesh& gt, const std::string& method,
                          const std::string& pred_path, const ProtocolOptions& options = {},
                          FaceEvaluation* detail = nullptr);

// One summary table of a suite: its layout and a row per method, from the
// results whose case is in that layout (bins >= 0).
struct SuiteTable {
  TableLayout layout;
  std::vector<SummaryRow> rows;
};
// The tables of every layout of the suite, in order (the first is the main
// one). Throws rafare::Error unless there is one case per result.
std::vector<SuiteTable> summarize_suite(const EvalSuite& suite, const std::vector<ImageResult>& results,
                                        const std::vector<const EvalCase*>& case_of_result);

// Writes into `out_dir` (created), each file atomically: results.csv (every
// image of every method, first layout's bins) and per layout k summary[_k].csv,
// .md and .tex. Returns the first layout's Markdown.
std::string write_report(const std::string& out_dir, const EvalSuite& suite, const std::vector<ImageResult>& results,
                         const std::vector<const EvalCase*>& case_of_result);

}  // namespace rafare::benchmark

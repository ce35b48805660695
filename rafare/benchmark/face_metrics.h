#pragma once
// One image of the FaceScape single-view protocol (FACTS.md 2): align the
// prediction by depth, move both meshes into the neutral head frame in
// millimetres, unwrap them on the cylinder and measure
//   CR  = cells both meshes hit / cells the ground truth hits,
//   CD  = mean of the two-way point-to-surface distances (mm) between the two
//         depth-map meshes of the common cells (cylindrical_map.h),
//   MNE = mean arccos(m(n_gt) . m(n_pred)) (radians) over the common cells,
//         n the hit triangles' unit normals in the head frame and
//         m(n) = (n + 1) / |n + 1| (the benchmark's mapping, kept as it is).
// No ICP, no landmarks, no distance threshold.
#include <Eigen/Core>
#include <optional>
#include <vector>

#include "rafare/benchmark/cylindrical_map.h"
#include "rafare/benchmark/depth_alignment.h"
#include "rafare/geometry/triangle_mesh.h"
#include "rafare/render/camera.h"

namespace rafare::benchmark {

// Where a pair lives. Both meshes are given in the image frame F (the cube
// frame of the embedded data and of FaceScape-wild's orthographic crops; the
// OpenCV camera frame of FaceScape-lab) in units u.
struct FaceFrame {
  double mm_per_unit = 1;                                    // u -> mm
  Eigen::Vector3d head_center = Eigen::Vector3d::Zero();     // F, units u
  // Head rotation in F: R^T (v - head_center) is the neutral head frame (y up,
  // the face toward +z) for a vertex v of the posed head.
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Alignment alignment = Alignment::kDepthOffset;
  // The camera of the depth maps (in F, units u): 256 x 256 orthographic over
  // the cube by default.
  render::Camera depth_camera = render::OrthographicCamera(256, 256);
};

struct ProtocolOptions {
  CylinderOptions cylinder;
  double jump = 15;  // mm, faces of the depth-map meshes across larger jumps are dropped
};

struct FaceEvaluation {
  // NaN when undefined (no common cell, or no depth-map face for CD).
  double cd = 0, mne = 0, cr = 0;  // mm, rad, fraction in [0, 1]
  int common_cells = 0, gt_cells = 0, pred_cells = 0;
  DepthOffset depth;               // the alignment's solution (camera depth units)
  // The prediction's depth-map mesh on the common cells, posed back by R
  // (mm, origin at the head centre, as the benchmark's heat meshes), and the
  // distance of each of its vertices to the ground truth's (mm): the heatmap.
  geometry::TriangleMesh heat_mesh;
  std::vector<double> heat_error;
  // Both cylindrical maps (head frame, mm), for inspection.
  CylindricalMap gt_map, pred_map;
  bool valid() const;  // every metric defined
};

// `gt`: the ground-truth region (FaceScape's GT meshes are face crops; pass
// the face-labelled part of a full head). `pred`: the reconstruction in the
// same frame F. Throws rafare::Error on an invalid mesh or frame.
FaceEvaluation evaluate_face(const geometry::TriangleMesh& gt, const geometry::TriangleMesh& pred,
                             const FaceFrame& frame, const ProtocolOptions& options = {});

// mesh in F, units u -> the neutral head frame in mm: R^T (v - c) * mm_per_unit.
geometry::TriangleMesh to_head_frame(const geometry::TriangleMesh& mesh, const FaceFrame& frame);

// Two-way point-to-surface Chamfer distance: the mean over the vertices of
// both meshes of their distance to the other mesh's surface (the benchmark's
// compute_chamfer: one mean over the concatenated distances). `a_to_b` and
// `b_to_a` receive the per-vertex distances if given. NaN if either mesh has
// no face.
double chamfer_distance(const geometry::TriangleMesh& a, const geometry::TriangleMesh& b,
                        std::vector<double>* a_to_b = nullptr, std::vector<double>* b_to_a = nullptr);

// The faces of `mesh` whose label is a face label (rafare/core/labels.h,
// is_face_label), unreferenced vertices dropped. `labels`: #F CelebAMask-HQ ids.
geometry::TriangleMesh face_region(const geometry::TriangleMesh& mesh, const std::vector<uint8_t>& labels);

}  // namespace rafare::benchmark

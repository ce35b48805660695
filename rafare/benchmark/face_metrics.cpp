#include "rafare/benchmark/face_metrics.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "rafare/core/error.h"
#include "rafare/core/labels.h"
#include "rafare/geometry/aabb_tree.h"

namespace rafare::benchmark {

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

std::vector<double> distances_to(const std::vector<Eigen::Vector3d>& points, const geometry::AabbTree& tree) {
  std::vector<double> d(points.size());
  int hint = -1;
#pragma omp parallel for schedule(static) firstprivate(hint)
  for (size_t i = 0; i < points.size(); ++i) {
    const geometry::ClosestHit h = tree.closest(points[i], std::numeric_limits<double>::infinity(), hint);
    d[i] = h.distance;
    hint = h.triangle;
  }
  return d;
}

Eigen::Vector3d benchmark_normal_map(const Eigen::Vector3d& n) {
  const Eigen::Vector3d m = n + Eigen::Vector3d::Ones();
  const double len = m.norm();
  return len > 0 ? Eigen::Vector3d(m / len) : Eigen::Vector3d::Zero();
}
}  // namespace

bool FaceEvaluation::valid() const { return std::isfinite(cd) && std::isfinite(mne) && std::isfinite(cr); }

geometry::TriangleMesh to_head_frame(const geometry::TriangleMesh& mesh, const FaceFrame& frame) {
  geometry::TriangleMesh out;
  out.faces = mesh.faces;
  out.vertices.reserve(mesh.vertices.size());
  const Eigen::Matrix3d Rt = frame.rotation.transpose();
  for (const auto& v : mesh.vertices) out.vertices.push_back(Rt * (v - frame.head_center) * frame.mm_per_unit);
  return out;
}

double chamfer_distance(const geometry::TriangleMesh& a, const geometry::TriangleMesh& b, std::vector<double>* a_to_b,
                        std::vector<double>* b_to_a) {
  if (a.faces.empty() || b.faces.empty()) {
    if (a_to_b) a_to_b->assign(a.vertices.size(), kNaN);
    if (b_to_a) b_to_a->assign(b.vertices.size(), kNaN);
    return kNaN;
  }
  const geometry::AabbTree ta(a), tb(b);
  std::vector<double> ab = distances_to(a.vertices, tb), ba = distances_to(b.vertices, ta);
  double sum = 0;
  for (double d : ab) sum += d;
  for (double d : ba) sum += d;
  const double cd = sum / static_cast<double>(ab.size() + ba.size());
  if (a_to_b) *a_to_b = std::move(ab);
  if (b_to_a) *b_to_a = std::move(ba);
  return cd;
}

geometry::TriangleMesh face_region(const geometry::TriangleMesh& mesh, const std::vector<uint8_t>& labels) {
  if (labels.size() != mesh.faces.size())
    throw Error("face_region: " + std::to_string(labels.size()) + " labels for " +
                std::to_string(mesh.faces.size()) + " faces");
  geometry::TriangleMesh out;
  out.vertices = mesh.vertices;
  for (size_t f = 0; f < mesh.faces.size(); ++f)
    if (is_face_label(labels[f])) out.faces.push_back(mesh.faces[f]);
  return geometry::remove_unreferenced_vertices(out);
}

FaceEvaluation evaluate_face(const geometry::TriangleMesh& gt, const geometry::TriangleMesh& pred,
                             const FaceFrame& frame, const ProtocolOptions& options) {
  gt.validate("ground-truth mesh");
  pred.validate("predicted mesh");
  if (gt.faces.empty()) throw Error("evaluate_face: the ground-truth mesh has no faces");
  if (!(frame.mm_per_unit > 0) || !std::isfinite(frame.mm_per_unit))
    throw Error("evaluate_face: mm_per_unit is " + std::to_string(frame.mm_per_unit) + ", expected > 0");
  frame.depth_camera.validate();
  FaceEvaluation e;
  e.cd = e.mne = e.cr = kNaN;
  if (pred.faces.empty()) return e;

  const geometry::TriangleMesh aligned = align_prediction(gt, pred, frame.depth_camera, frame.alignment, &e.depth);
  const geometry::TriangleMesh gt_head = to_head_frame(gt, frame), pred_head = to_head_frame(aligned, frame);
  e.gt_map = unwrap_cylinder(geometry::AabbTree(gt_head), options.cylinder);
  e.pred_map = unwrap_cylinder(geometry::AabbTree(pred_head), options.cylinder);
  const size_t n = e.gt_map.triangle.size();
  std::vector<uint8_t> common(n, 0);
  const std::vector<Eigen::Vector3d> gt_normals = geometry::face_normals(gt_head),
                                     pred_normals = geometry::face_normals(pred_head);
  double angle_sum = 0;
  for (size_t c = 0; c < n; ++c) {
    const bool g = e.gt_map.hit(static_cast<int>(c)), p = e.pred_map.hit(static_cast<int>(c));
    e.gt_cells += g;
    e.pred_cells += p;
    if (!(g && p)) continue;
    common[c] = 1;
    ++e.common_cells;
    const double dot = benchmark_normal_map(gt_normals[e.gt_map.triangle[c]])
                           .dot(benchmark_normal_map(pred_normals[e.pred_map.triangle[c]]));
    angle_sum += std::acos(std::clamp(dot, -1.0, 1.0));
  }
  if (e.gt_cells > 0) e.cr = static_cast<double>(e.common_cells) / e.gt_cells;
  if (e.common_cells == 0) return e;
  e.mne = angle_sum / e.common_cells;

  const geometry::TriangleMesh gt_cyl = cylinder_mesh(e.gt_map, common, options.jump);
  geometry::TriangleMesh pred_cyl = cylinder_mesh(e.pred_map, common, options.jump);
  std::vector<double> pred_to_gt;
  e.cd = chamfer_distance(pred_cyl, gt_cyl, &pred_to_gt, nullptr);
  for (auto& v : pred_cyl.vertices) v = frame.rotation * v;
  e.heat_mesh = std::move(pred_cyl);
  e.heat_error = std::move(pred_to_gt);
  return e;
}

}  // namespace rafare::benchmark

#include "rafare/synth/head_transfer.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <limits>

#include "rafare/core/error.h"
#include "rafare/geometry/aabb_tree.h"
#include "rafare/geometry/thin_plate_spline.h"
#include "rafare/synth/ibug68.h"

namespace rafare::synth {

face::HeadTemplate transfer_head(const geometry::TriangleMesh& target, const std::vector<int>& landmarks,
                                 int template_levels) {
  target.validate("transfer_head: the target head");
  const face::HeadTemplate& src = face::head_template(template_levels);
  const std::vector<int>& src_lm = ibug68_vertices();
  if (landmarks.size() != src_lm.size())
    throw Error("transfer_head: " + std::to_string(landmarks.size()) + " landmarks, expected 68 (iBUG)");
  Eigen::MatrixXd from(68, 3), to(68, 3);
  for (int k = 0; k < 68; ++k) {
    if (landmarks[k] < 0 || landmarks[k] >= static_cast<int>(target.vertices.size()))
      throw Error("transfer_head: landmark " + std::to_string(k) + " is vertex " + std::to_string(landmarks[k]) +
                  ", out of range for " + std::to_string(target.vertices.size()) + " vertices");
    from.row(k) = src.mesh.vertices[src_lm[k]].transpose();
    to.row(k) = target.vertices[landmarks[k]].transpose();
  }
  // Slightly regularised (0.05 cm): the two faces' landmark layouts differ in
  // small ways a strict interpolant would turn into folds.
  const geometry::ThinPlateSpline warp(from, to, 0.05);
  geometry::TriangleMesh warped = src.mesh;
  for (auto& v : warped.vertices) v = warp(v);
  const geometry::AabbTree tree(warped);

  face::HeadTemplate out;
  out.mesh = target;
  out.mesh.normals.clear();
  out.center = warp(src.center);
  out.semi_axes = src.semi_axes;
  out.subdivision_levels = 0;
  const Eigen::Index nv = static_cast<Eigen::Index>(target.vertices.size());
  out.uv.resize(nv, 2);
  out.face_weight.resize(nv);
  int hint = -1;
  for (Eigen::Index v = 0; v < nv; ++v) {
    const geometry::ClosestHit h = tree.closest(target.vertices[v], std::numeric_limits<double>::infinity(), hint);
    hint = h.triangle;
    const Eigen::Vector3i& t = warped.faces[h.triangle];
    const Eigen::Vector3d a = warped.vertices[t[0]], b = warped.vertices[t[1]], c = warped.vertices[t[2]];
    // Barycentric coordinates of the closest point (clamped: it lies on the triangle).
    const Eigen::Vector3d n = (b - a).cross(c - a);
    Eigen::Vector3d w(1.0 / 3, 1.0 / 3, 1.0 / 3);
    if (n.squaredNorm() > 0) {
      w[0] = (c - b).cross(h.point - b).dot(n) / n.squaredNorm();
      w[1] = (a - c).cross(h.point - c).dot(n) / n.squaredNorm();
      w = w.cwiseMax(0.0);
      w[2] = std::max(0.0, 1 - w[0] - w[1]);
      w /= w.sum();
    }
    out.uv.row(v) = w[0] * src.uv.row(t[0]) + w[1] * src.uv.row(t[1]) + w[2] * src.uv.row(t[2]);
    out.face_weight[v] = w[0] * src.face_weight[t[0]] + w[1] * src.face_weight[t[1]] + w[2] * src.face_weight[t[2]];
  }
  out.mesh.face_labels.resize(target.faces.size());
  for (size_t f = 0; f < target.faces.size(); ++f) {
    Eigen::Vector2d uv = Eigen::Vector2d::Zero();
    Eigen::Vector3d p = Eigen::Vector3d::Zero();
    double w = 0;
    for (int k = 0; k < 3; ++k) {
      const int v = target.faces[f][k];
      uv += out.uv.row(v).transpose() / 3.0;
      p += target.vertices[v] / 3.0;
      w += out.face_weight[v] / 3.0;
    }
    out.mesh.face_labels[f] = face::head_label(uv, w, p, out.center);
  }
  return out;
}

}  // namespace rafare::synth

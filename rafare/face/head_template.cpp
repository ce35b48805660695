#include "rafare/face/head_template.h"

#include <Eigen/Geometry>
#include <cmath>
#include <map>
#include <memory>
#include <mutex>
#include <sstream>
#include <string>
#include <unordered_map>

#include "rafare/core/error.h"
#include "rafare/geometry/loop_subdivision.h"

namespace rafare::face {

extern const char* const kMediapipeFaceObj;  // generated from datasets/template/mediapipe_face.obj

const std::vector<int>& MediapipeContours::lips_outer() {
  static const std::vector<int> v{61, 146, 91, 181, 84, 17, 314, 405, 321, 375, 291,
                                  409, 270, 269, 267, 0, 37, 39, 40, 185};
  return v;
}
const std::vector<int>& MediapipeContours::lips_inner() {
  static const std::vector<int> v{78, 95, 88, 178, 87, 14, 317, 402, 318, 324, 308,
                                  415, 310, 311, 312, 13, 82, 81, 80, 191};
  return v;
}
const std::vector<int>& MediapipeContours::left_eye() {
  static const std::vector<int> v{263, 249, 390, 373, 374, 380, 381, 382, 362, 398, 384, 385, 386, 387, 388, 466};
  return v;
}
const std::vector<int>& MediapipeContours::right_eye() {
  static const std::vector<int> v{33, 7, 163, 144, 145, 153, 154, 155, 133, 173, 157, 158, 159, 160, 161, 246};
  return v;
}
const std::vector<int>& MediapipeContours::left_brow() {
  static const std::vector<int> v{300, 293, 334, 296, 336, 285, 295, 282, 283, 276};
  return v;
}
const std::vector<int>& MediapipeContours::right_brow() {
  static const std::vector<int> v{70, 63, 105, 66, 107, 55, 65, 52, 53, 46};
  return v;
}

geometry::TriangleMesh mediapipe_face_mesh() {
  geometry::TriangleMesh m;
  std::istringstream in(kMediapipeFaceObj);
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream ls(line);
    std::string tag;
    ls >> tag;
    if (tag == "v") {
      Eigen::Vector3d p;
      ls >> p.x() >> p.y() >> p.z();
      m.vertices.push_back(p);
    } else if (tag == "vt") {
      Eigen::Vector2f t;
      ls >> t.x() >> t.y();
      m.uvs.push_back(t);
    } else if (tag == "f") {
      Eigen::Vector3i f;
      for (int k = 0; k < 3; ++k) {
        std::string c;
        ls >> c;
        f[k] = std::stoi(c.substr(0, c.find('/'))) - 1;
      }
      m.faces.push_back(f);
    }
  }
  if (m.vertices.size() != 468 || m.faces.size() != 898 || m.uvs.size() != 468)
    throw Error("embedded MediaPipe template: expected 468 vertices/uvs and 898 faces, found " +
                std::to_string(m.vertices.size()) + "/" + std::to_string(m.uvs.size()) + " and " +
                std::to_string(m.faces.size()));
  m.validate("embedded MediaPipe template");
  return m;
}

namespace {

// The boundary of an open patch as one loop, in the direction the patch's
// faces traverse it.
std::vector<int> boundary_loop(const geometry::TriangleMesh& m) {
  std::map<std::pair<int, int>, int> directed;
  for (const auto& f : m.faces)
    for (int k = 0; k < 3; ++k) directed[{f[k], f[(k + 1) % 3]}]++;
  std::unordered_map<int, int> next;
  for (const auto& [e, n] : directed)
    if (!directed.count({e.second, e.first})) next[e.first] = e.second;
  if (next.empty()) throw Error("MediaPipe template has no boundary");
  std::vector<int> loop{next.begin()->first};
  while (true) {
    const int n = next.at(loop.back());
    if (n == loop.front()) break;
    loop.push_back(n);
    if (loop.size() > next.size()) throw Error("MediaPipe template boundary is not a single loop");
  }
  if (loop.size() != next.size()) throw Error("MediaPipe template has more than one boundary loop");
  return loop;
}

double point_in_polygon(const Eigen::Vector2d& p, const std::vector<Eigen::Vector2d>& poly) {
  bool inside = false;
  for (size_t i = 0, j = poly.size() - 1; i < poly.size(); j = i++) {
    const auto& a = poly[i];
    const auto& b = poly[j];
    if ((a.y() > p.y()) != (b.y() > p.y()) && p.x() < (b.x() - a.x()) * (p.y() - a.y()) / (b.y() - a.y()) + a.x())
      inside = !inside;
  }
  return inside;
}

std::unique_ptr<HeadTemplate> build(int levels) {
  geometry::TriangleMesh face = mediapipe_face_mesh();
  const std::vector<int> loop = boundary_loop(face);
  auto t = std::make_unique<HeadTemplate>();
  t->center = {0.0, 0.5, -2.5};
  t->semi_axes = {8.0, 11.0, 10.0};
  const Eigen::Vector3d c = t->center, ax = t->semi_axes;
  auto ellipsoid_radius = [&](const Eigen::Vector3d& d) {
    return 1.0 / std::sqrt(std::pow(d.x() / ax.x(), 2) + std::pow(d.y() / ax.y(), 2) + std::pow(d.z() / ax.z(), 2));
  };

  geometry::TriangleMesh head = face;
  std::vector<double> weight(face.vertices.size(), 1.0);
  // Sweep each boundary vertex along the great circle from its direction (seen
  // from the head centre) to the back pole, blending its radius into the
  // ellipsoid's: the cap meets the face exactly and closes behind the head.
  const Eigen::Vector3d pole = Eigen::Vector3d(0.0, -0.15, -1.0).normalized();
  const int rings = 8;
  const int nb = static_cast<int>(loop.size());
  std::vector<std::vector<int>> ring_ids(rings + 1, std::vector<int>(nb));
  for (int i = 0; i < nb; ++i) ring_ids[0][i] = loop[i];
  for (int r = 1; r <= rings; ++r) {
    const double s = static_cast<double>(r) / (rings + 1);
    const double blend = std::min(1.0, s / 0.45);
    const double smooth = blend * blend * (3 - 2 * blend);
    for (int i = 0; i < nb; ++i) {
      const Eigen::Vector3d rel = face.vertices[loop[i]] - c;
      const Eigen::Vector3d d0 = rel.normalized();
      const double omega = std::acos(std::clamp(d0.dot(pole), -1.0, 1.0));
      const Eigen::Vector3d dir =
          (std::sin((1 - s) * omega) * d0 + std::sin(s * omega) * pole) / std::sin(omega);
      const double radius = (1 - smooth) * rel.norm() + smooth * ellipsoid_radius(dir);
      ring_ids[r][i] = static_cast<int>(head.vertices.size());
      head.vertices.push_back(c + radius * dir.normalized());
      const Eigen::Vector2f uv0 = face.uvs[loop[i]];
      head.uvs.push_back(uv0 + (uv0 - Eigen::Vector2f(0.5f, 0.5f)) * static_cast<float>(s));
      weight.push_back(0.0);
    }
  }
  const int pole_id = static_cast<int>(head.vertices.size());
  head.vertices.push_back(c + ellipsoid_radius(pole) * pole);
  head.uvs.emplace_back(0.5f, 0.5f);
  weight.push_back(0.0);
  // The face traverses the loop a -> b, so the cap uses b -> a.
  for (int r = 0; r < rings; ++r)
    for (int i = 0; i < nb; ++i) {
      const int j = (i + 1) % nb;
      const int a0 = ring_ids[r][i], b0 = ring_ids[r][j], a1 = ring_ids[r + 1][i], b1 = ring_ids[r + 1][j];
      head.faces.emplace_back(b0, a0, a1);
      head.faces.emplace_back(b0, a1, b1);
    }
  for (int i = 0; i < nb; ++i) head.faces.emplace_back(ring_ids[rings][(i + 1) % nb], ring_ids[rings][i], pole_id);

  Eigen::MatrixXd attr(head.vertices.size(), 3);
  for (size_t v = 0; v < head.vertices.size(); ++v) attr.row(v) << head.uvs[v].x(), head.uvs[v].y(), weight[v];
  head.uvs.clear();
  t->mesh = geometry::loop_subdivide(head, levels, &attr);
  t->uv = attr.leftCols(2);
  t->face_weight = attr.col(2);
  t->subdivision_levels = levels;

  const auto& M = t->mesh;
  t->mesh.face_labels.resize(M.faces.size());
  for (size_t f = 0; f < M.faces.size(); ++f) {
    Eigen::Vector2d uv = Eigen::Vector2d::Zero();
    Eigen::Vector3d p = Eigen::Vector3d::Zero();
    double w = 0;
    for (int k = 0; k < 3; ++k) {
      uv += t->uv.row(M.faces[f][k]).transpose() / 3.0;
      p += M.vertices[M.faces[f][k]] / 3.0;
      w += t->face_weight[M.faces[f][k]] / 3.0;
    }
    t->mesh.face_labels[f] = head_label(uv, w, p, c);
  }
  return t;
}

}  // namespace

uint8_t head_label(const Eigen::Vector2d& uv, double face_weight, const Eigen::Vector3d& position,
                   const Eigen::Vector3d& head_center) {
  // The MediaPipe contours, tested in texture space where they are clean polygons.
  struct Polygons {
    std::vector<Eigen::Vector2d> lips_outer, lips_inner, l_eye, r_eye, l_brow, r_brow;
    double lip_mid_v = 0, bridge_v = 0;
  };
  static const Polygons P = [] {
    const geometry::TriangleMesh face = mediapipe_face_mesh();
    auto polygon = [&](const std::vector<int>& ids) {
      std::vector<Eigen::Vector2d> p;
      for (int id : ids) p.emplace_back(face.uvs[id].cast<double>());
      return p;
    };
    Polygons q;
    q.lips_outer = polygon(MediapipeContours::lips_outer());
    q.lips_inner = polygon(MediapipeContours::lips_inner());
    q.l_eye = polygon(MediapipeContours::left_eye()), q.r_eye = polygon(MediapipeContours::right_eye());
    q.l_brow = polygon(MediapipeContours::left_brow()), q.r_brow = polygon(MediapipeContours::right_brow());
    q.lip_mid_v = 0.5 * (face.uvs[MediapipeContours::kUpperLipInner].y() + face.uvs[MediapipeContours::kLowerLipInner].y());
    q.bridge_v = face.uvs[MediapipeContours::kNoseBridge].y();
    return q;
  }();
  if (face_weight < 0.5) return position.y() > head_center.y() - 3.0 ? kHair : kNeck;
  if (point_in_polygon(uv, P.lips_inner)) return kMouth;
  if (point_in_polygon(uv, P.lips_outer)) return uv.y() < P.lip_mid_v ? kUpperLip : kLowerLip;
  if (point_in_polygon(uv, P.l_eye)) return kLeftEye;
  if (point_in_polygon(uv, P.r_eye)) return kRightEye;
  if (point_in_polygon(uv, P.l_brow)) return kLeftBrow;
  if (point_in_polygon(uv, P.r_brow)) return kRightBrow;
  // The nose: a wedge widening from the bridge to the alae.
  const double v = uv.y(), du = std::abs(uv.x() - 0.5);
  const double s = (v - P.bridge_v) / (0.585 - P.bridge_v);
  if (s > 0.02 && s < 1.0 && du < 0.035 + 0.055 * s * s) return kNose;
  return kSkin;
}

const HeadTemplate& head_template(int levels) {
  static std::mutex mutex;
  static std::map<int, std::unique_ptr<HeadTemplate>> cache;
  std::lock_guard<std::mutex> lock(mutex);
  auto& slot = cache[levels];
  if (!slot) slot = build(levels);
  return *slot;
}

}  // namespace rafare::face

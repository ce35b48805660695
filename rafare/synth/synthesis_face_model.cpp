#include "rafare/synth/synthesis_face_model.h"

#include <Eigen/Geometry>
#include <cmath>
#include <filesystem>

#include "rafare/core/error.h"
#include "rafare/core/labels.h"
#include "rafare/geometry/boundary_caps.h"
#include "rafare/synth/head_transfer.h"
#include "rafare/synth/ibug68.h"

namespace rafare::synth {

SynthesisFaceModel::SynthesisFaceModel(std::shared_ptr<const face::MorphableModel> embedded)
    : embedded_(std::move(embedded)) {
  if (!embedded_) throw Error("SynthesisFaceModel: no model");
  head_ = std::shared_ptr<const face::HeadTemplate>(embedded_, &embedded_->head());
}

SynthesisFaceModel SynthesisFaceModel::open(const std::string& name, int subdivision) {
  if (name == "embedded") return SynthesisFaceModel(std::make_shared<const face::MorphableModel>(subdivision));
  const std::string ext = std::filesystem::path(name).extension().string();
  if (ext != ".npz")
    throw Error("--model '" + name + "': expected embedded or a FaceScape bilinear model file (.npz)");
  SynthesisFaceModel m;
  auto bm = std::make_shared<const BilinearFaceModel>(BilinearFaceModel::load(name));
  if (bm->faces().empty())
    throw Error(name + ": the model has no fv_indices (faces): the pairs' meshes need them");
  if (bm->landmarks().size() != 68)
    throw Error(name + ": lm_list_v16 has " + std::to_string(bm->landmarks().size()) + " landmarks, expected 68");
  m.path_ = name;
  const std::vector<double> c0(bm->num_identity(), 0.0), w0(bm->num_expression(), 0.0);
  geometry::TriangleMesh mean = bm->mesh(c0, w0);

  // Frame: rotation and translation onto the template's landmarks, the unit
  // snapped to a power of ten.
  const face::HeadTemplate& tpl = face::head_template(subdivision);
  Eigen::Matrix<double, 3, 68> src, dst;
  for (int k = 0; k < 68; ++k) {
    src.col(k) = mean.vertices[bm->landmarks()[k]];
    dst.col(k) = tpl.mesh.vertices[ibug68_vertices()[k]];
  }
  const Eigen::Matrix4d T = Eigen::umeyama(src, dst, true);
  const double scale = std::cbrt(T.topLeftCorner<3, 3>().determinant());
  if (!(scale > 0) || !std::isfinite(scale))
    throw Error(name + ": the mean face's 68 landmarks (lm_list_v16) cannot be aligned to a face");
  m.unit_ = std::pow(10.0, std::round(std::log10(scale)));
  m.rotation_ = T.topLeftCorner<3, 3>() / scale;
  m.translation_ = dst.rowwise().mean() - m.unit_ * m.rotation_ * src.rowwise().mean();
  double spread = 0, err = 0;
  for (int k = 0; k < 68; ++k) {
    spread += (dst.col(k) - dst.rowwise().mean()).squaredNorm();
    err += (m.unit_ * m.rotation_ * src.col(k) + m.translation_ - dst.col(k)).squaredNorm();
  }
  m.alignment_rms_ = std::sqrt(err / 68);
  const double relative = std::sqrt(err / spread);
  if (relative > 0.2) {
    char buf[320];
    std::snprintf(buf, sizeof buf,
                  "%s: the mean face's 68 landmarks (lm_list_v16, iBUG order) miss the template face's by %.0f%% of "
                  "the face's size after alignment (at most 20%%): the landmark list or the mesh is not a face in "
                  "iBUG order",
                  name.c_str(), 100 * relative);
    throw Error(buf);
  }
  for (auto& v : mean.vertices) v = m.unit_ * m.rotation_ * v + m.translation_;

  // Closed, then labelled and textured from the template.
  try {
    m.caps_ = geometry::boundary_loops(mean);
  } catch (const Error& e) {
    throw Error(name + ": " + e.what());
  }
  const geometry::TriangleMesh closed = geometry::cap_boundary_loops(mean, m.caps_);
  m.head_ = std::make_shared<const face::HeadTemplate>(transfer_head(closed, bm->landmarks(), subdivision));
  m.bilinear_ = std::move(bm);
  return m;
}

int SynthesisFaceModel::num_identity() const {
  return embedded_ ? embedded_->num_identity() : bilinear_->num_identity();
}
int SynthesisFaceModel::num_expression() const {
  return embedded_ ? embedded_->num_expression() : bilinear_->num_expression();
}

std::vector<std::string> SynthesisFaceModel::identity_names() const {
  if (embedded_) return embedded_->identity_names();
  std::vector<std::string> n;
  for (int i = 0; i < bilinear_->num_identity(); ++i) n.push_back("id_" + std::to_string(i));
  return n;
}

std::vector<std::string> SynthesisFaceModel::expression_names() const {
  if (embedded_) return embedded_->expression_names();
  std::vector<std::string> n;
  for (int j = 1; j <= bilinear_->num_expression(); ++j) n.push_back("exp_" + std::to_string(j));
  return n;
}

bool SynthesisFaceModel::fits_landmarks(int count, std::string* why) const {
  if (count == 68 || (embedded_ && count == 468)) return true;
  if (why)
    *why = std::to_string(count) + " landmarks, expected 68 (iBUG)" +
           (embedded_ ? std::string(" or 468 (MediaPipe)")
                      : std::string(": the FaceScape model has 68 landmark vertices (468 MediaPipe points need the "
                                    "embedded model)"));
  return false;
}

LinearFaceModel SynthesisFaceModel::landmark_model(int count) const {
  std::string why;
  if (!fits_landmarks(count, &why)) throw Error("landmark_model: " + why);
  if (embedded_) {
    std::vector<int> v = ibug68_vertices();
    if (count == 468) {
      v.resize(468);
      for (int k = 0; k < 468; ++k) v[k] = k;
    }
    return LinearFaceModel::from(*embedded_, v);
  }
  LinearFaceModel lin = bilinear_->linearized();
  const Eigen::Matrix3d A = unit_ * rotation_;
  lin.mean = (lin.mean * A.transpose()).rowwise() + translation_.transpose();
  for (auto& b : lin.identity) b = b * A.transpose();
  for (auto& b : lin.expression) b = b * A.transpose();
  return lin;
}

face::DetailParams SynthesisFaceModel::sample_detail(Random& rng) const {
  return embedded_ ? embedded_->sample(rng).detail : face::DetailParams{};
}

geometry::TriangleMesh SynthesisFaceModel::instance(const std::vector<double>& identity,
                                                    const std::vector<double>& expression,
                                                    const face::DetailParams& detail) const {
  if (embedded_) {
    face::FaceCoefficients c;
    c.identity = identity, c.expression = expression, c.detail = detail;
    return embedded_->instance(c);
  }
  const Eigen::MatrixXd X = bilinear_->vertices(identity, expression);
  geometry::TriangleMesh m;
  m.vertices.reserve(head_->mesh.vertices.size());
  for (Eigen::Index v = 0; v < X.rows(); ++v) m.vertices.push_back(unit_ * rotation_ * X.row(v).transpose() + translation_);
  for (const auto& loop : caps_) {
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    for (int v : loop) c += m.vertices[v];
    m.vertices.push_back(c / static_cast<double>(loop.size()));
  }
  m.faces = head_->mesh.faces;
  m.face_labels = head_->mesh.face_labels;
  return m;
}

nlohmann::json SynthesisFaceModel::describe() const {
  if (embedded_) return {{"kind", "embedded"}};
  nlohmann::json caps = nlohmann::json::array();
  const size_t first_cap_face = head_->mesh.faces.size() - [&] {
    size_t n = 0;
    for (const auto& l : caps_) n += l.size();
    return n;
  }();
  size_t f = first_cap_face;
  for (const auto& loop : caps_) {
    caps.push_back({{"loop_vertices", loop.size()}, {"label", kLabelNames[head_->mesh.face_labels[f]]}});
    f += loop.size();
  }
  const Eigen::Matrix3d& R = rotation_;
  return {{"kind", "facescape_bilinear"},
          {"file", std::filesystem::path(path_).filename().string()},
          {"cm_per_file_unit", unit_},
          {"rotation", {{R(0, 0), R(0, 1), R(0, 2)}, {R(1, 0), R(1, 1), R(1, 2)}, {R(2, 0), R(2, 1), R(2, 2)}}},
          {"translation_cm", {translation_.x(), translation_.y(), translation_.z()}},
          {"landmark_alignment_rms_cm", alignment_rms_},
          {"caps", caps}};
}

}  // namespace rafare::synth

#include "rafare/synth/bilinear_face_model.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "rafare/core/error.h"
#include "rafare/core/npz.h"

namespace rafare::synth {

namespace {

std::vector<double> as_doubles(const NpyArray& a, const std::string& what) {
  std::vector<double> v(static_cast<size_t>(a.numel()));
  if (a.descr == "<f8") {
    std::memcpy(v.data(), a.bytes.data(), v.size() * 8);
  } else if (a.descr == "<f4") {
    for (size_t i = 0; i < v.size(); ++i) {
      float f;
      std::memcpy(&f, a.bytes.data() + 4 * i, 4);
      v[i] = f;
    }
  } else {
    throw Error(what + " has dtype " + a.descr + ", expected float32 or float64");
  }
  return v;
}

std::vector<int64_t> as_ints(const NpyArray& a, const std::string& what) {
  std::vector<int64_t> v(static_cast<size_t>(a.numel()));
  for (size_t i = 0; i < v.size(); ++i) {
    if (a.descr == "<i8" || a.descr == "<u8") {
      std::memcpy(&v[i], a.bytes.data() + 8 * i, 8);
    } else if (a.descr == "<i4" || a.descr == "<u4") {
      int32_t x;
      std::memcpy(&x, a.bytes.data() + 4 * i, 4);
      v[i] = x;
    } else {
      throw Error(what + " has dtype " + a.descr + ", expected an integer array");
    }
  }
  return v;
}

}  // namespace

BilinearFaceModel BilinearFaceModel::load(const std::string& path) {
  const NpzFile f = read_npz(path);
  BilinearFaceModel m;
  const NpyArray& core = f.at("shape_bm_core");
  const std::string core_what = path + ": shape_bm_core";
  if (core.shape.size() != 3 || core.shape[0] % 3 != 0 || core.shape[1] < 1 || core.shape[2] < 1)
    throw Error(core_what + " has shape " + shape_string(core.shape) + ", expected [3V, E, I]");
  m.vertices_ = static_cast<int>(core.shape[0] / 3);
  m.expressions_ = static_cast<int>(core.shape[1]);
  m.identity_ = static_cast<int>(core.shape[2]);
  const std::vector<double> c = as_doubles(core, core_what);
  m.core_.assign(c.begin(), c.end());
  const size_t E = m.expressions_, I = m.identity_;
  // The toolkit's residual form: slices e >= 1 become C_e - C_0.
  for (size_t r = 0; r < static_cast<size_t>(3 * m.vertices_); ++r)
    for (size_t e = 1; e < E; ++e)
      for (size_t i = 0; i < I; ++i) m.core_[(r * E + e) * I + i] -= m.core_[(r * E) * I + i];

  const std::vector<int64_t> lm = as_ints(f.at("lm_list_v16"), path + ": lm_list_v16");
  for (int64_t v : lm) {
    if (v < 0 || v >= m.vertices_)
      throw Error(path + ": lm_list_v16 holds vertex " + std::to_string(v) + ", outside [0, " +
                  std::to_string(m.vertices_ - 1) + "]");
    m.landmarks_.push_back(static_cast<int>(v));
  }
  m.id_mean_ = Eigen::VectorXd::Zero(m.identity_);
  m.id_mean_[0] = 1;
  m.id_std_ = Eigen::VectorXd::Ones(m.identity_);
  for (const char* key : {"id_mean", "id_var"}) {
    if (!f.has(key)) continue;
    const std::vector<double> v = as_doubles(f.at(key), path + ": " + key);
    if (static_cast<int>(v.size()) != m.identity_)
      throw Error(path + ": " + key + " has " + std::to_string(v.size()) + " values, expected " + std::to_string(m.identity_));
    for (int i = 0; i < m.identity_; ++i) {
      if (std::string(key) == "id_mean") m.id_mean_[i] = v[i];
      else {
        if (!(v[i] >= 0)) throw Error(path + ": id_var[" + std::to_string(i) + "] is negative");
        m.id_std_[i] = std::sqrt(v[i]);
      }
    }
  }
  if (f.has("fv_indices")) {
    const NpyArray& fv = f.at("fv_indices");
    if (fv.shape.size() != 2 || fv.shape[1] != 3)
      throw Error(path + ": fv_indices has shape " + shape_string(fv.shape) + ", expected [F, 3]");
    std::vector<int64_t> v = as_ints(fv, path + ": fv_indices");
    int64_t lo = v.empty() ? 0 : *std::min_element(v.begin(), v.end());
    const int64_t base = lo >= 1 ? 1 : 0;
    for (size_t k = 0; k + 2 < v.size(); k += 3) {
      Eigen::Vector3i t(static_cast<int>(v[k] - base), static_cast<int>(v[k + 1] - base), static_cast<int>(v[k + 2] - base));
      if (t.minCoeff() < 0 || t.maxCoeff() >= m.vertices_)
        throw Error(path + ": fv_indices row " + std::to_string(k / 3) + " names a vertex outside the model");
      m.faces_.push_back(t);
    }
  }
  return m;
}

Eigen::Vector3d BilinearFaceModel::row(int vertex, int e, const Eigen::VectorXd& id) const {
  Eigen::Vector3d out;
  const size_t E = expressions_, I = identity_;
  for (int k = 0; k < 3; ++k) {
    const float* p = core_.data() + ((static_cast<size_t>(3 * vertex + k) * E + e) * I);
    double s = 0;
    for (size_t i = 0; i < I; ++i) s += p[i] * id[static_cast<Eigen::Index>(i)];
    out[k] = s;
  }
  return out;
}

Eigen::MatrixXd BilinearFaceModel::vertices(const std::vector<double>& c, const std::vector<double>& w) const {
  if (static_cast<int>(c.size()) != identity_ || static_cast<int>(w.size()) != expressions_ - 1)
    throw Error("BilinearFaceModel: " + std::to_string(c.size()) + " identity and " + std::to_string(w.size()) +
                " expression coefficients, expected " + std::to_string(identity_) + " and " +
                std::to_string(expressions_ - 1));
  Eigen::VectorXd id = id_mean_;
  for (int i = 0; i < identity_; ++i) id[i] += id_std_[i] * c[i];
  Eigen::MatrixXd X(vertices_, 3);
  for (int v = 0; v < vertices_; ++v) {
    Eigen::Vector3d x = row(v, 0, id);
    for (int j = 1; j < expressions_; ++j)
      if (w[j - 1] != 0) x += w[j - 1] * row(v, j, id);
    X.row(v) = x.transpose();
  }
  return X;
}

geometry::TriangleMesh BilinearFaceModel::mesh(const std::vector<double>& c, const std::vector<double>& w) const {
  const Eigen::MatrixXd X = vertices(c, w);
  geometry::TriangleMesh m;
  for (int v = 0; v < vertices_; ++v) m.vertices.push_back(X.row(v).transpose());
  m.faces = faces_;
  return m;
}

LinearFaceModel BilinearFaceModel::linearized() const {
  LinearFaceModel lin;
  const int L = static_cast<int>(landmarks_.size());
  lin.mean.resize(L, 3);
  for (int k = 0; k < L; ++k) lin.mean.row(k) = row(landmarks_[k], 0, id_mean_).transpose();
  for (int i = 0; i < identity_; ++i) {
    Eigen::VectorXd e = Eigen::VectorXd::Zero(identity_);
    e[i] = id_std_[i];
    Eigen::MatrixXd b(L, 3);
    for (int k = 0; k < L; ++k) b.row(k) = row(landmarks_[k], 0, e).transpose();
    lin.identity.push_back(b);
  }
  for (int j = 1; j < expressions_; ++j) {
    Eigen::MatrixXd b(L, 3);
    for (int k = 0; k < L; ++k) b.row(k) = row(landmarks_[k], j, id_mean_).transpose();
    lin.expression.push_back(b);
  }
  return lin;
}

}  // namespace rafare::synth

#include "rafare/synth/landmark_fitting.h"

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>

#include "rafare/core/error.h"
#include "rafare/render/pose.h"

namespace rafare::synth {

namespace {

Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}

Eigen::Matrix3d exp_so3(const Eigen::Vector3d& w) {
  const double a = w.norm();
  if (a < 1e-15) return Eigen::Matrix3d::Identity() + skew(w);
  return Eigen::AngleAxisd(a, w / a).toRotationMatrix();
}

// The state being optimised and its parameter layout:
// [omega (3), t (2 ortho / 3 persp), log scale (ortho only), identity, expression].
struct State {
  FacePose pose;
  std::vector<double> id, ex;
};

struct Layout {
  int t = 3, n_t = 0, s = -1, id = 0, ex = 0, n = 0;
  Layout(bool ortho, int n_id, int n_ex, bool fit_id, bool fit_ex) {
    n_t = ortho ? 2 : 3;
    s = ortho ? t + n_t : -1;
    id = t + n_t + (ortho ? 1 : 0);
    ex = id + (fit_id ? n_id : 0);
    n = ex + (fit_ex ? n_ex : 0);
  }
};

class Problem {
 public:
  Problem(const LinearFaceModel& m, const Eigen::MatrixXd& l, const FitCamera& c, const FitOptions& o)
      : m_(m), l_(l), c_(c), o_(o), ortho_(c.type == FitCamera::Type::kOrthographic),
        lay_(ortho_, static_cast<int>(m.identity.size()), static_cast<int>(m.expression.size()), o.fit_identity,
             o.fit_expression) {}

  int num_params() const { return lay_.n; }
  int num_residuals() const { return 2 * m_.num_landmarks() + n_reg(); }

  // Residuals (landmarks weighted by w, then the priors) and, if J, their Jacobian.
  void evaluate(const State& s, const Eigen::VectorXd& w, Eigen::VectorXd* r, Eigen::MatrixXd* J) const {
    const int L = m_.num_landmarks();
    r->resize(num_residuals());
    if (J) J->setZero(num_residuals(), num_params());
    const Eigen::MatrixXd X = m_.shape(s.id, s.ex);
    const Eigen::Matrix3d& R = s.pose.rotation;
    for (int k = 0; k < L; ++k) {
      const Eigen::Vector3d Y = R * X.row(k).transpose();
      Eigen::Vector2d p;
      Eigen::Matrix<double, 2, 3> dp_dY;  // d(col, row) / dY (ortho: Y = RX; persp: Y = RX + t)
      if (ortho_) {
        const double sc = s.pose.scale;
        p << sc * Y.x() + s.pose.translation.x(), -sc * Y.y() + s.pose.translation.y();
        dp_dY << sc, 0, 0, 0, -sc, 0;
      } else {
        const Eigen::Vector3d V = Y + s.pose.translation;
        const double z = -V.z();
        p << c_.cx + c_.focal * V.x() / z, c_.cy - c_.focal * V.y() / z;
        dp_dY << c_.focal / z, 0, c_.focal * V.x() / (z * z), 0, -c_.focal / z, -c_.focal * V.y() / (z * z);
      }
      r->segment<2>(2 * k) = w[k] * (p - l_.row(k).transpose());
      if (!J) continue;
      auto Jk = J->middleRows<2>(2 * k);
      Jk.middleCols<3>(0) = w[k] * dp_dY * (-skew(Y));  // left update R <- exp(omega) R
      if (ortho_) {
        Jk(0, lay_.t) = w[k];
        Jk(1, lay_.t + 1) = w[k];
        Jk(0, lay_.s) = w[k] * s.pose.scale * Y.x();
        Jk(1, lay_.s) = -w[k] * s.pose.scale * Y.y();
      } else {
        Jk.middleCols<3>(lay_.t) = w[k] * dp_dY;
      }
      if (o_.fit_identity)
        for (size_t i = 0; i < m_.identity.size(); ++i)
          Jk.col(lay_.id + static_cast<int>(i)) = w[k] * dp_dY * (R * m_.identity[i].row(k).transpose());
      if (o_.fit_expression)
        for (size_t j = 0; j < m_.expression.size(); ++j)
          Jk.col(lay_.ex + static_cast<int>(j)) = w[k] * dp_dY * (R * m_.expression[j].row(k).transpose());
    }
    int row = 2 * L;
    const double si = std::sqrt(o_.lambda_identity), se = std::sqrt(o_.lambda_expression);
    if (o_.fit_identity)
      for (size_t i = 0; i < s.id.size(); ++i, ++row) {
        (*r)[row] = si * s.id[i];
        if (J) (*J)(row, lay_.id + static_cast<int>(i)) = si;
      }
    if (o_.fit_expression)
      for (size_t j = 0; j < s.ex.size(); ++j, ++row) {
        (*r)[row] = se * s.ex[j];
        if (J) (*J)(row, lay_.ex + static_cast<int>(j)) = se;
      }
  }

  State step(const State& s, const Eigen::VectorXd& d) const {
    State n = s;
    n.pose.rotation = exp_so3(d.segment<3>(0)) * s.pose.rotation;
    if (ortho_) {
      n.pose.translation.x() += d[lay_.t];
      n.pose.translation.y() += d[lay_.t + 1];
      n.pose.scale *= std::exp(d[lay_.s]);
    } else {
      n.pose.translation += d.segment<3>(lay_.t);
    }
    if (o_.fit_identity)
      for (size_t i = 0; i < n.id.size(); ++i) n.id[i] += d[lay_.id + static_cast<int>(i)];
    if (o_.fit_expression)
      for (size_t j = 0; j < n.ex.size(); ++j) n.ex[j] += d[lay_.ex + static_cast<int>(j)];
    return n;
  }

  // Huber IRLS weights from the unweighted landmark residuals of s.
  Eigen::VectorXd weights(const State& s) const {
    const Eigen::MatrixXd p = project(m_, s.id, s.ex, s.pose, c_);
    Eigen::VectorXd w = Eigen::VectorXd::Ones(m_.num_landmarks());
    if (o_.huber_delta <= 0) return w;
    for (int k = 0; k < m_.num_landmarks(); ++k) {
      const double e = (p.row(k) - l_.row(k)).norm();
      if (e > o_.huber_delta) w[k] = std::sqrt(o_.huber_delta / e);
    }
    return w;
  }

  double rms(const State& s) const {
    const Eigen::MatrixXd p = project(m_, s.id, s.ex, s.pose, c_);
    return std::sqrt((p - l_).rowwise().squaredNorm().mean());
  }

  bool valid(const State& s) const {
    if (ortho_) return s.pose.scale > 0 && std::isfinite(s.pose.scale);
    const Eigen::MatrixXd X = m_.shape(s.id, s.ex);
    for (int k = 0; k < m_.num_landmarks(); ++k)
      if ((s.pose.rotation * X.row(k).transpose() + s.pose.translation).z() >= 0) return false;  // behind the camera
    return true;
  }

 private:
  int n_reg() const {
    return (o_.fit_identity ? static_cast<int>(m_.identity.size()) : 0) +
           (o_.fit_expression ? static_cast<int>(m_.expression.size()) : 0);
  }
  const LinearFaceModel& m_;
  const Eigen::MatrixXd& l_;
  const FitCamera& c_;
  const FitOptions& o_;
  bool ortho_;
  Layout lay_;
};

// Levenberg-Marquardt with IRLS weights refreshed every outer iteration.
State solve(const Problem& pb, State s, int max_iters, int* iters, bool* stationary) {
  double mu = 1e-3;
  *stationary = false;
  Eigen::VectorXd r, rn;
  Eigen::MatrixXd J;
  int it = 0;
  for (; it < max_iters; ++it) {
    const Eigen::VectorXd w = pb.weights(s);
    pb.evaluate(s, w, &r, &J);
    const double cost = r.squaredNorm();
    const Eigen::MatrixXd A = J.transpose() * J;
    const Eigen::VectorXd g = J.transpose() * r;
    bool accepted = false;
    for (int tries = 0; tries < 12 && !accepted; ++tries) {
      Eigen::MatrixXd Ad = A;
      Ad.diagonal() += mu * (A.diagonal().array() + 1e-9).matrix();
      const Eigen::VectorXd d = Ad.ldlt().solve(-g);
      const State n = pb.step(s, d);
      if (!pb.valid(n)) {
        mu *= 4;
        continue;
      }
      pb.evaluate(n, w, &rn, nullptr);
      if (rn.squaredNorm() < cost) {
        accepted = true;
        const double gain = cost - rn.squaredNorm();
        s = n;
        mu = std::max(mu / 3, 1e-12);
        if (gain <= 1e-9 * cost + 1e-8 || d.norm() < 1e-10) {  // px^2: a negligible change
          *stationary = true;
          ++it;
          *iters = it;
          return s;
        }
      } else {
        mu *= 4;
      }
    }
    if (!accepted) {  // no descent direction left: a stationary point (to the solver's precision)
      *stationary = true;
      ++it;
      break;
    }
  }
  *iters = it;
  return s;
}

}  // namespace

LinearFaceModel LinearFaceModel::from(const face::MorphableModel& model, const std::vector<int>& vertices) {
  const int V = static_cast<int>(model.mean().rows());
  LinearFaceModel m;
  auto rows = [&](const Eigen::MatrixXd& full) {
    Eigen::MatrixXd out(vertices.size(), 3);
    for (size_t k = 0; k < vertices.size(); ++k) out.row(k) = full.row(vertices[k]);
    return out;
  };
  for (int v : vertices)
    if (v < 0 || v >= V)
      throw Error("landmark vertex " + std::to_string(v) + " is out of range: the model has " + std::to_string(V) +
                  " vertices");
  if (vertices.size() < 6) throw Error("fitting needs at least 6 landmarks, got " + std::to_string(vertices.size()));
  m.mean = rows(model.mean());
  for (int i = 0; i < model.num_identity(); ++i) m.identity.push_back(rows(model.identity_basis(i)));
  for (int j = 0; j < model.num_expression(); ++j) m.expression.push_back(rows(model.expression_basis(j)));
  return m;
}

Eigen::MatrixXd LinearFaceModel::shape(const std::vector<double>& id, const std::vector<double>& ex) const {
  if (id.size() != identity.size() || ex.size() != expression.size())
    throw Error("LinearFaceModel::shape: " + std::to_string(id.size()) + " identity and " +
                std::to_string(ex.size()) + " expression coefficients, the model has " +
                std::to_string(identity.size()) + " and " + std::to_string(expression.size()));
  Eigen::MatrixXd s = mean;
  for (size_t i = 0; i < id.size(); ++i)
    if (id[i] != 0) s += id[i] * identity[i];
  for (size_t j = 0; j < ex.size(); ++j)
    if (ex[j] != 0) s += ex[j] * expression[j];
  return s;
}

Eigen::MatrixXd project(const LinearFaceModel& model, const std::vector<double>& identity,
                        const std::vector<double>& expression, const FacePose& pose, const FitCamera& camera) {
  const Eigen::MatrixXd X = model.shape(identity, expression);
  Eigen::MatrixXd p(X.rows(), 2);
  for (int k = 0; k < X.rows(); ++k) {
    const Eigen::Vector3d Y = pose.rotation * X.row(k).transpose();
    if (camera.type == FitCamera::Type::kOrthographic) {
      p(k, 0) = pose.scale * Y.x() + pose.translation.x();
      p(k, 1) = -pose.scale * Y.y() + pose.translation.y();
    } else {
      const Eigen::Vector3d V = Y + pose.translation;
      p(k, 0) = camera.cx + camera.focal * V.x() / -V.z();
      p(k, 1) = camera.cy - camera.focal * V.y() / -V.z();
    }
  }
  return p;
}

FitResult fit_landmarks(const LinearFaceModel& model, const Eigen::MatrixXd& landmarks, const FitCamera& camera,
                        const FitOptions& o) {
  const int L = model.num_landmarks();
  if (landmarks.rows() != L || landmarks.cols() != 2)
    throw Error("fit_landmarks: " + std::to_string(landmarks.rows()) + " x " + std::to_string(landmarks.cols()) +
                " landmarks given, expected " + std::to_string(L) + " x 2 (the model's landmark set)");
  if (camera.width <= 0 || camera.height <= 0) throw Error("fit_landmarks: the camera has no image size");
  if (camera.type == FitCamera::Type::kPerspective && !(camera.focal > 0))
    throw Error("fit_landmarks: the perspective camera's focal length is " + std::to_string(camera.focal) +
                ", expected > 0 pixels");
  if (o.start_yaws.empty()) throw Error("fit_landmarks: start_yaws is empty, expected at least one start");
  if (o.max_iterations < 1) throw Error("fit_landmarks: max_iterations must be >= 1");
  if (!landmarks.allFinite()) throw Error("fit_landmarks: a landmark is not finite");

  const Problem pb(model, landmarks, camera, o);
  const std::vector<double> zid(model.identity.size(), 0.0), zex(model.expression.size(), 0.0);
  const Eigen::RowVector2d lc = landmarks.colwise().mean();
  const double spread = std::sqrt((landmarks.rowwise() - lc).rowwise().squaredNorm().mean());
  FitResult best;
  double best_cost = std::numeric_limits<double>::infinity();
  for (double yaw : o.start_yaws) {
    State s;
    s.id = zid;
    s.ex = zex;
    s.pose.rotation = render::head_rotation(yaw, 0, 0);
    // Scale and translation from the landmarks' centroid and spread.
    FacePose unit;
    unit.rotation = s.pose.rotation;
    FitCamera ortho = camera;
    ortho.type = FitCamera::Type::kOrthographic;
    const Eigen::MatrixXd p0 = project(model, zid, zex, unit, ortho);
    const Eigen::RowVector2d pc = p0.colwise().mean();
    const double s0 = spread / std::max(1e-9, std::sqrt((p0.rowwise() - pc).rowwise().squaredNorm().mean()));
    if (camera.type == FitCamera::Type::kOrthographic) {
      s.pose.scale = s0;
      s.pose.translation = Eigen::Vector3d(lc.x() - s0 * pc.x(), lc.y() - s0 * pc.y(), 0);
    } else {
      const double z = camera.focal / s0;  // depth at which the face has the landmarks' size
      const Eigen::Vector3d c3 = s.pose.rotation * model.mean.colwise().mean().transpose();
      s.pose.translation = Eigen::Vector3d((lc.x() - camera.cx) * z / camera.focal - c3.x(),
                                           -(lc.y() - camera.cy) * z / camera.focal - c3.y(), -z - c3.z());
    }
    int iters = 0;
    bool stationary = false;
    const State fit = solve(pb, s, o.max_iterations, &iters, &stationary);
    Eigen::VectorXd r;
    pb.evaluate(fit, pb.weights(fit), &r, nullptr);
    const double cost = r.squaredNorm();
    if (cost < best_cost) {
      best_cost = cost;
      best.pose = fit.pose;
      best.identity = fit.id;
      best.expression = fit.ex;
      best.iterations = iters;
      best.converged = stationary;
      best.rms = pb.rms(fit);
    }
  }
  if (!best.converged) {
    char buf[160];
    std::snprintf(buf, sizeof buf, "no start converged in %d iterations (landmark RMS %.2f px)", o.max_iterations,
                  best.rms);
    best.failure = buf;
  } else if (best.rms > o.max_rms) {
    best.converged = false;
    char buf[128];
    std::snprintf(buf, sizeof buf, "landmark RMS %.2f px exceeds max_rms %.2f px", best.rms, o.max_rms);
    best.failure = buf;
  }
  return best;
}

}  // namespace rafare::synth

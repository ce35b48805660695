#include "rafare/geometry/thin_plate_spline.h"

#include <Eigen/LU>
#include <string>

#include "rafare/core/error.h"

namespace rafare::geometry {

ThinPlateSpline::ThinPlateSpline(const Eigen::MatrixXd& source, const Eigen::MatrixXd& target, double reg)
    : source_(source) {
  const Eigen::Index n = source.rows();
  if (source.cols() != 3 || target.cols() != 3 || target.rows() != n)
    throw Error("ThinPlateSpline: source and target must both be N x 3 (got " + std::to_string(source.rows()) + "x" +
                std::to_string(source.cols()) + " and " + std::to_string(target.rows()) + "x" +
                std::to_string(target.cols()) + ")");
  if (n < 4) throw Error("ThinPlateSpline: " + std::to_string(n) + " control points, at least 4 needed");
  if (!(reg >= 0)) throw Error("ThinPlateSpline: regularization must be >= 0");
  // [K + reg I, P; P^T, 0] [W; [A^T; b^T]] = [Y; 0], P = [X, 1].
  Eigen::MatrixXd L = Eigen::MatrixXd::Zero(n + 4, n + 4);
  for (Eigen::Index i = 0; i < n; ++i) {
    for (Eigen::Index j = 0; j < n; ++j) L(i, j) = (source.row(i) - source.row(j)).norm();
    L(i, i) += reg;
    L.block(i, n, 1, 3) = source.row(i);
    L(i, n + 3) = 1;
  }
  L.block(n, 0, 4, n) = L.block(0, n, n, 4).transpose();
  Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(n + 4, 3);
  rhs.topRows(n) = target;
  const Eigen::FullPivLU<Eigen::MatrixXd> lu(L);
  if (lu.rank() < n + 4)
    throw Error("ThinPlateSpline: the control points are degenerate (repeated, or all on one plane)");
  const Eigen::MatrixXd sol = lu.solve(rhs);
  weights_ = sol.topRows(n);
  linear_ = sol.block(n, 0, 3, 3).transpose();
  offset_ = sol.row(n + 3).transpose();
}

Eigen::Vector3d ThinPlateSpline::operator()(const Eigen::Vector3d& x) const {
  Eigen::Vector3d y = linear_ * x + offset_;
  for (Eigen::Index k = 0; k < source_.rows(); ++k)
    y += (x - source_.row(k).transpose()).norm() * weights_.row(k).transpose();
  return y;
}

}  // namespace rafare::geometry

#pragma once
// A 3D thin-plate spline: the smooth space warp that carries control points
// onto their targets (Bookstein 1989, with the 3D biharmonic kernel r),
//   f(x) = A x + b + sum_k w_k |x - p_k|,   sum_k w_k = 0, sum_k w_k p_k^T = 0,
// so an affine map between the control points is reproduced exactly and the
// warp is affine far from them. Points in any one frame and unit.
#include <Eigen/Core>

namespace rafare::geometry {

class ThinPlateSpline {
 public:
  // source, target: N by 3 (N >= 4, not all on one plane). regularization
  // >= 0 (the target's units) trades exact interpolation for smoothness
  // (0: interpolating). Throws rafare::Error on mismatched or too few
  // points, or when the system is singular (coplanar or repeated points).
  ThinPlateSpline(const Eigen::MatrixXd& source, const Eigen::MatrixXd& target, double regularization = 0);

  Eigen::Vector3d operator()(const Eigen::Vector3d& x) const;

 private:
  Eigen::MatrixXd source_;   // N by 3
  Eigen::MatrixXd weights_;  // N by 3
  Eigen::Matrix3d linear_;   // A
  Eigen::Vector3d offset_;   // b
};

}  // namespace rafare::geometry

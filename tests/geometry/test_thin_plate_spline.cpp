// The thin-plate spline interpolates its control points and reproduces
// affine maps everywhere.
#include "rafare/geometry/thin_plate_spline.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <random>

#include "rafare/core/error.h"

namespace rafare::geometry {
namespace {

Eigen::MatrixXd random_points(int n, unsigned seed) {
  std::mt19937 g(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  Eigen::MatrixXd p(n, 3);
  for (int i = 0; i < n; ++i) p.row(i) << u(g), u(g), u(g);
  return p;
}

TEST(ThinPlateSpline, AnAffineMapIsReproducedEverywhere) {
  const Eigen::MatrixXd src = random_points(30, 1);
  Eigen::Matrix3d A = Eigen::AngleAxisd(0.4, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix() * 1.7;
  A(0, 1) += 0.2;
  const Eigen::Vector3d b(0.3, -2, 5);
  Eigen::MatrixXd dst(30, 3);
  for (int i = 0; i < 30; ++i) dst.row(i) = (A * src.row(i).transpose() + b).transpose();
  const ThinPlateSpline f(src, dst);
  const Eigen::MatrixXd q = random_points(50, 2) * 3;  // far outside the control points too
  for (int i = 0; i < 50; ++i) {
    const Eigen::Vector3d x = q.row(i).transpose();
    EXPECT_LT((f(x) - (A * x + b)).norm(), 1e-9);
  }
}

TEST(ThinPlateSpline, InterpolatesItsControlPointsAndIsSmoothBetween) {
  const Eigen::MatrixXd src = random_points(20, 3);
  Eigen::MatrixXd dst = src;
  for (int i = 0; i < 20; ++i) dst.row(i) += 0.1 * Eigen::RowVector3d(std::sin(3 * src(i, 1)), 0, std::cos(2 * src(i, 0)));
  const ThinPlateSpline f(src, dst);
  for (int i = 0; i < 20; ++i) EXPECT_LT((f(src.row(i).transpose()) - dst.row(i).transpose()).norm(), 1e-9);
  // Continuous: a small step moves the image by a comparable amount.
  const Eigen::Vector3d x(0.1, 0.2, -0.3), dx(1e-4, -1e-4, 1e-4);
  EXPECT_LT((f(x + dx) - f(x)).norm(), 10 * dx.norm());
  // Regularized: no longer interpolating, but close.
  const ThinPlateSpline g(src, dst, 0.01);
  double worst = 0;
  for (int i = 0; i < 20; ++i) worst = std::max(worst, (g(src.row(i).transpose()) - dst.row(i).transpose()).norm());
  EXPECT_GT(worst, 1e-6);
  EXPECT_LT(worst, 0.05);
}

TEST(ThinPlateSpline, DegenerateControlPointsAreRefused) {
  Eigen::MatrixXd flat = random_points(10, 4);
  flat.col(2).setZero();
  EXPECT_THROW(ThinPlateSpline(flat, flat), Error);
  EXPECT_THROW(ThinPlateSpline(random_points(3, 5), random_points(3, 6)), Error);
  EXPECT_THROW(ThinPlateSpline(random_points(8, 5), random_points(7, 6)), Error);
}

}  // namespace
}  // namespace rafare::geometry

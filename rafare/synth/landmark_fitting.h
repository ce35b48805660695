#pragma once
// Landmark-driven fitting of the morphable face model (synthesis stage 1,
// the paper's "Pseudo 2D&3D Pairs"): pose (rotation, translation, scale) and
// identity / expression coefficients of a linear face model
//   X_k = mean_k + sum_i identity_i B_ik + sum_j expression_j E_jk   (cm, template frame)
// such that the camera's projections of the landmark vertices X_k meet the
// host image's 2D landmarks. Levenberg-Marquardt (Eigen) on
//   sum_k rho(|proj(X_k) - l_k|) + lambda_id |identity|^2 + lambda_exp |expression|^2,
// rho the Huber loss (iteratively reweighted), analytic Jacobians, several
// starting yaws, the best kept.
//
// 2D landmarks do not separate the global scale (perspective: the depth) from
// the model's size bases (head width, face length, head depth); the prior
// resolves that toward the mean size, so with a weak prior the size
// coefficients and the scale trade off while the pose, the projections and
// the other coefficients (relative to the scale) are determined.
#include <Eigen/Core>
#include <string>
#include <vector>

#include "rafare/face/morphable_model.h"

namespace rafare::synth {

// The linear model the fit sees: only its landmark rows matter.
struct LinearFaceModel {
  Eigen::MatrixXd mean;                    // #L by 3, cm
  std::vector<Eigen::MatrixXd> identity;   // each #L by 3, cm per unit coefficient
  std::vector<Eigen::MatrixXd> expression; // each #L by 3
  // The rows of `model` at the vertex indices `landmark_vertices` (throws
  // rafare::Error on an index out of range).
  static LinearFaceModel from(const face::MorphableModel& model, const std::vector<int>& landmark_vertices);
  int num_landmarks() const { return static_cast<int>(mean.rows()); }
  // #L by 3 landmark positions for coefficients (sizes must match).
  Eigen::MatrixXd shape(const std::vector<double>& identity_coeffs, const std::vector<double>& expression_coeffs) const;
};

// Pixel coordinates: column right, row down, pixel centres at integers.
struct FitCamera {
  enum class Type { kOrthographic, kPerspective };
  Type type = Type::kOrthographic;
  int width = 0, height = 0;      // image size, pixels (landmarks must lie inside)
  double focal = 0;               // perspective: pixels
  double cx = 0, cy = 0;          // perspective: principal point, pixels
};

// Where the head is. The model point X (cm) is seen at Y = R X (+ t):
//   orthographic: col = scale * Y.x + t.x, row = -scale * Y.y + t.y (scale in px per cm, t.z unused);
//   perspective:  Y = R X + t (cm, view frame x right, y up, the camera on +z
//                 looking along -z), col = cx + f Y.x / (-Y.z), row = cy - f Y.y / (-Y.z).
struct FacePose {
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  double scale = 1;
};

struct FitOptions {
  double lambda_identity = 1.0;    // px^2 per unit coefficient^2
  double lambda_expression = 1.0;
  double huber_delta = 3.0;        // px; residuals beyond count linearly (0: plain least squares)
  int max_iterations = 200;
  std::vector<double> start_yaws = {-60, -20, 20, 60};  // degrees (render/pose.h head_rotation)
  bool fit_identity = true, fit_expression = true;
  double max_rms = 5.0;            // px: a fit whose landmark RMS is larger is reported as failed
};

struct FitResult {
  FacePose pose;
  std::vector<double> identity, expression;  // model coefficients
  double rms = 0;                  // px, landmark reprojection RMS (unweighted)
  int iterations = 0;              // of the kept start
  bool converged = false;          // the kept start reached a stationary point and rms <= max_rms
  std::string failure;             // why not, empty when converged
};

// Projections (#L by 2, col, row) of the model's landmarks.
Eigen::MatrixXd project(const LinearFaceModel& model, const std::vector<double>& identity,
                        const std::vector<double>& expression, const FacePose& pose, const FitCamera& camera);

// landmarks: #L by 2 (col, row) in pixels, in the model's landmark order.
// Throws rafare::Error on a count mismatch, an invalid camera or options; a
// fit that does not converge is a FitResult with converged false, not an error.
FitResult fit_landmarks(const LinearFaceModel& model, const Eigen::MatrixXd& landmarks, const FitCamera& camera,
                        const FitOptions& options = {});

}  // namespace rafare::synth

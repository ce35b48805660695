#pragma once
// The embedded procedural morphable face model: a linear shape model on the
// closed MediaPipe head (head_template.h) plus procedural fine-scale detail.
//
//   shape = mean + sum_i identity[i] * B_id[i] + sum_j expression[j] * B_exp[j]
//   face  = shape + detail(shape) * n(shape)          (displacement along normals)
//
// Each basis is a smooth, local displacement field (Gaussian falloff around
// MediaPipe landmarks, in cm per unit coefficient); a coefficient of 1 is one
// standard deviation of plausible variation. Detail is wrinkles (forehead,
// nasolabial folds, crow's feet) and bumps from seeded value noise; it lives
// on the face patch only. Units: cm, template frame (head_template.h).
#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "rafare/face/head_template.h"
#include "rafare/core/random.h"
#include "rafare/face/noise.h"

namespace rafare::face {

// Mid- and fine-scale shape (depths in cm, grooves along the surface normal):
// what f_fine (narrower than the 5-voxel box filter, ~5 mm) and f_norm are for.
// sample() draws them within what real faces show (0.3-3 mm deep creases).
struct DetailParams {
  uint64_t seed = 0;
  double bumps = 0.0;          // cm, amplitude of low-frequency bumps
  double forehead_wrinkles = 0.0;  // cm, groove depth
  double wrinkle_spacing = 1.2;    // cm between forehead folds
  double nasolabial = 0.0;     // cm, depth of the nasolabial folds
  double nasolabial_width = 0.3;   // cm, the folds' Gaussian width
  double crows_feet = 0.0;     // cm, depth of the eye-corner wrinkles
  double mentolabial = 0.0;    // cm, depth of the crease between lower lip and chin
  double eyelid = 0.0;         // cm, depth of the upper-eyelid creases
  double tear_trough = 0.0;    // cm, depth of the grooves below the eyes
  double glabella = 0.0;       // cm, depth of the vertical frown lines between the brows
};

struct FaceCoefficients {
  std::vector<double> identity;    // num_identity() entries
  std::vector<double> expression;  // num_expression() entries
  DetailParams detail;
};

class MorphableModel {
 public:
  explicit MorphableModel(int subdivision_levels = 2);

  const HeadTemplate& head() const { return *head_; }
  int num_identity() const { return static_cast<int>(identity_names_.size()); }
  int num_expression() const { return static_cast<int>(expression_names_.size()); }
  const std::vector<std::string>& identity_names() const { return identity_names_; }
  const std::vector<std::string>& expression_names() const { return expression_names_; }
  // Basis k as #V by 3 (cm per unit coefficient).
  const Eigen::MatrixXd& identity_basis(int k) const { return identity_[k]; }
  const Eigen::MatrixXd& expression_basis(int k) const { return expression_[k]; }
  const Eigen::MatrixXd& mean() const { return mean_; }  // #V by 3

  // Coefficient vectors of the wrong length are an error naming both lengths.
  Eigen::MatrixXd shape(const FaceCoefficients& c) const;  // #V by 3, no detail
  // The full face: shape plus detail, with the template's faces and labels.
  geometry::TriangleMesh instance(const FaceCoefficients& c) const;
  // Per-vertex detail displacement (cm along the normal) of a shape.
  Eigen::VectorXd detail(const Eigen::MatrixXd& shape, const DetailParams& p) const;

  // A random plausible face: identity ~ N(0, 1) clipped at 2.5, sparse
  // expressions (jaw open, smile, brows, ...), random detail amplitudes.
  FaceCoefficients sample(Random& rng) const;

 private:
  const HeadTemplate* head_;
  Eigen::MatrixXd mean_;
  std::vector<Eigen::MatrixXd> identity_, expression_;
  std::vector<std::string> identity_names_, expression_names_;
};

}  // namespace rafare::face

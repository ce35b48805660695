#pragma once
// The FaceScape bilinear model file (facescape_bm_*.npz, as FaceScape's
// toolkit loads it) as a fitting model for synthesis stage 1:
//   shape_bm_core  [3V, E, I] float32/64: vertex coordinates (x, y, z per
//                  vertex, C order) over E expression blendshapes and I
//                  identity components; slice e = 0 is the neutral expression
//   lm_list_v16    [68] int: landmark vertex indices (0-based), iBUG order
//   id_mean, id_var [I] (optional): the identity prior; without them the mean
//                  identity is (1, 0, ..., 0) and the variances 1
//   fv_indices     [F, 3] int (optional): faces, 1-based as FaceScape writes
//                  them (0-based when the smallest index is 0)
// Other members (colour model, texture coordinates, dictionaries stored as
// pickled objects) are ignored.
//
// Evaluation follows the toolkit's residual form: with identity vector
// id = id_mean + sqrt(id_var) * c and expression weights w (E - 1 of them),
//   X = C_0 id + sum_j w_j (C_j - C_0) id.
// For the Levenberg-Marquardt fit (landmark_fitting.h, linear in both
// coefficient sets) the expression term is linearised at the mean identity:
// identity bases C_0 sqrt(id_var_k) e_k, expression bases (C_j - C_0) id_mean.
// The fitted mesh is then evaluated bilinearly at the fitted (c, w).
#include <Eigen/Core>
#include <string>
#include <vector>

#include "rafare/geometry/triangle_mesh.h"
#include "rafare/synth/landmark_fitting.h"

namespace rafare::synth {

class BilinearFaceModel {
 public:
  // Throws rafare::Error naming the file and the member that is missing or of
  // the wrong shape or dtype.
  static BilinearFaceModel load(const std::string& npz_path);

  int num_vertices() const { return vertices_; }
  int num_identity() const { return identity_; }
  int num_expression() const { return expressions_ - 1; }  // free weights (slice 0 is neutral)
  const std::vector<int>& landmarks() const { return landmarks_; }
  const std::vector<Eigen::Vector3i>& faces() const { return faces_; }  // 0-based; empty without fv_indices

  // #V by 3 in the file's units; c: num_identity(), w: num_expression()
  // (throws rafare::Error on other sizes).
  Eigen::MatrixXd vertices(const std::vector<double>& c, const std::vector<double>& w) const;
  // vertices() with the file's faces (0-based; none if the file has no fv_indices).
  geometry::TriangleMesh mesh(const std::vector<double>& c, const std::vector<double>& w) const;
  // The landmark rows, linearised as above.
  LinearFaceModel linearized() const;

 private:
  Eigen::Vector3d row(int vertex, int e, const Eigen::VectorXd& id) const;  // C_e id at one vertex
  int vertices_ = 0, expressions_ = 0, identity_ = 0;
  std::vector<float> core_;  // [3V, E, I]
  Eigen::VectorXd id_mean_, id_std_;
  std::vector<int> landmarks_;
  std::vector<Eigen::Vector3i> faces_;
};

}  // namespace rafare::synth

#pragma once
// The face model whose fitted instances are the pseudo pairs' meshes: the
// embedded procedural model (face::MorphableModel), or the FaceScape
// bilinear model (bilinear_face_model.h), as the paper makes its pairs.
//
// Both are seen in the template frame and units of head_template.h (cm, x to
// the subject's left, y up, +z out of the face), closed, with CelebAMask-HQ
// face labels and MediaPipe texture coordinates, so that the synthesis chain
// (pseudo_pair.h) fits, renders, labels and samples either the same way.
//
// The FaceScape model is brought there as follows:
//   - frame: its mean neutral face's 68 landmarks are aligned to the
//     template's (Umeyama: rotation and translation); its unit is the power of
//     ten nearest the alignment's scale (mm gives 0.1), so a face keeps its
//     size. A face whose aligned landmarks miss the template's by more than
//     20% of the face's size (rms, relative to the landmarks' spread) is
//     refused: the file is not a face model in a y-up frame;
//   - closed: each boundary loop of its mesh (the neck; any other opening)
//     gets a fan cap (geometry/boundary_caps.h), whose centre vertex follows
//     the loop's mean in every instance;
//   - labels and uvs: carried from the template head (head_transfer.h) on the
//     capped mean face; the neck cap comes out labelled neck.
// It has no procedural detail: its instances are the model's own shape.
#include <Eigen/Core>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "rafare/core/random.h"
#include "rafare/face/head_template.h"
#include "rafare/face/morphable_model.h"
#include "rafare/geometry/triangle_mesh.h"
#include "rafare/synth/bilinear_face_model.h"
#include "rafare/synth/landmark_fitting.h"

namespace rafare::synth {

class SynthesisFaceModel {
 public:
  // The embedded model (shared; the caller may keep using it).
  explicit SynthesisFaceModel(std::shared_ptr<const face::MorphableModel> embedded);
  // "embedded" (at `subdivision` levels) or the path of a FaceScape bilinear
  // model .npz (its labels and uvs carried from the template at
  // `subdivision` levels). Throws rafare::Error naming the file and what is
  // wrong with it (no faces, landmarks that are not a face, an unreadable
  // member).
  static SynthesisFaceModel open(const std::string& name, int subdivision);

  bool is_embedded() const { return embedded_ != nullptr; }
  // Topology, face labels, uvs, face weights, head centre (template frame).
  const face::HeadTemplate& head() const { return *head_; }
  int num_identity() const;
  int num_expression() const;
  std::vector<std::string> identity_names() const;
  std::vector<std::string> expression_names() const;

  // Whether a host's `count` landmarks can be fitted: 68 (iBUG) for both, 468
  // (MediaPipe) for the embedded model only; *why says why not.
  bool fits_landmarks(int count, std::string* why = nullptr) const;
  // The linear model the landmark fit sees (throws if !fits_landmarks).
  LinearFaceModel landmark_model(int count) const;

  // The random skin detail of a pair (the embedded model's draw; nothing for
  // FaceScape's, which draws nothing from rng).
  face::DetailParams sample_detail(Random& rng) const;
  // The closed, labelled instance (template frame, head().mesh's topology).
  geometry::TriangleMesh instance(const std::vector<double>& identity, const std::vector<double>& expression,
                                  const face::DetailParams& detail = {}) const;

  // What dataset meta.json records of the model: kind, and for FaceScape the
  // file, its unit in cm, its frame and its caps.
  nlohmann::json describe() const;

 private:
  SynthesisFaceModel() = default;
  std::shared_ptr<const face::MorphableModel> embedded_;
  std::shared_ptr<const BilinearFaceModel> bilinear_;
  std::shared_ptr<const face::HeadTemplate> head_;
  // FaceScape: template point = unit * rotation * file point + translation.
  double unit_ = 1;
  Eigen::Matrix3d rotation_ = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation_ = Eigen::Vector3d::Zero();
  std::vector<std::vector<int>> caps_;  // boundary loops; loop k's centre is vertex #V + k
  std::string path_;
  double alignment_rms_ = 0;  // cm
};

}  // namespace rafare::synth

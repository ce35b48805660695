#pragma once
// A FaceScape-layout bilinear model file made by numpy from the embedded
// model (tools/reference/make_bilinear_model.py --from-head): millimetres, its
// own origin and tilt, another vertex order, open at the neck.
#include <string>
#include <vector>

#include "rafare/core/npy.h"
#include "rafare/face/morphable_model.h"
#include "rafare/synth/ibug68.h"
#include "tests/subprocess.h"
#include "tests/temp_dir.h"

namespace rafare::testing {

inline std::string facescape_like_model(const TempDir& dir, int levels = 1) {
  const face::MorphableModel m(levels);
  const auto& head = m.head();
  const int64_t V = static_cast<int64_t>(head.mesh.vertices.size()), F = static_cast<int64_t>(head.mesh.faces.size());
  auto flat = [](const Eigen::MatrixXd& x, std::vector<double>* out) {
    for (Eigen::Index r = 0; r < x.rows(); ++r)
      for (int k = 0; k < 3; ++k) out->push_back(x(r, k));
  };
  std::vector<double> mean, ident, expr, uv, fw;
  flat(m.mean(), &mean);
  for (int i = 0; i < m.num_identity(); ++i) flat(m.identity_basis(i), &ident);
  for (int j = 0; j < m.num_expression(); ++j) flat(m.expression_basis(j), &expr);
  for (int64_t v = 0; v < V; ++v) uv.push_back(head.uv(v, 0)), uv.push_back(head.uv(v, 1)), fw.push_back(head.face_weight[v]);
  std::vector<int32_t> faces;
  for (const auto& f : head.mesh.faces) faces.insert(faces.end(), {f[0], f[1], f[2]});
  std::vector<int64_t> lm(synth::ibug68_vertices().begin(), synth::ibug68_vertices().end());
  const std::string in = dir.path("head_npy");
  std::filesystem::create_directories(in);
  write_npy(in + "/mean.npy", mean, {V, 3});
  write_npy(in + "/identity.npy", ident, {m.num_identity(), V, 3});
  write_npy(in + "/expression.npy", expr, {m.num_expression(), V, 3});
  write_npy(in + "/faces.npy", faces, {F, 3});
  write_npy(in + "/labels.npy", head.mesh.face_labels, {F});
  write_npy(in + "/uv.npy", uv, {V, 2});
  write_npy(in + "/face_weight.npy", fw, {V});
  write_npy(in + "/landmarks.npy", lm, {68});
  const std::string out = dir.path("facescape_like.npz");
  int status = 0;
  const std::string text = run_command(std::string(kPython) + " " RAFARE_SOURCE_DIR
                                       "/tools/reference/make_bilinear_model.py " + out + " --from-head " + in,
                                       &status);
  if (status != 0) throw std::runtime_error("make_bilinear_model.py --from-head failed: " + text);
  return out;
}

}  // namespace rafare::testing

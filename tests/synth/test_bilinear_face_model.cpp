// The FaceScape bilinear model file: read from an .npz of the same layout made
// by numpy (tools/reference/make_bilinear_model.py), evaluated as FaceScape's
// toolkit evaluates it, and fitted to landmarks.
#include "rafare/synth/bilinear_face_model.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cstring>
#include <fstream>

#include "rafare/core/error.h"
#include "rafare/core/npz.h"
#include "rafare/render/pose.h"
#include "tests/subprocess.h"
#include "tests/temp_dir.h"

namespace rafare::synth {
namespace {

std::string make_model(const rafare::testing::TempDir& dir, bool compressed) {
  const std::string out = dir.path(compressed ? "bm_compressed.npz" : "bm.npz");
  int status = 0;
  const std::string text = rafare::testing::run_command(std::string(rafare::testing::kPython) + " " RAFARE_SOURCE_DIR
                                                        "/tools/reference/make_bilinear_model.py " + out +
                                                        (compressed ? " --compressed" : ""),
                                                        &status);
  EXPECT_EQ(status, 0) << text;
  return out;
}

std::vector<double> doubles(const NpyArray& a) {
  std::vector<double> v(static_cast<size_t>(a.numel()));
  std::memcpy(v.data(), a.bytes.data(), v.size() * 8);
  return v;
}

TEST(BilinearFaceModel, ReadsTheLayoutAndEvaluatesAsTheToolkit) {
  rafare::testing::TempDir dir("rafare_bm");
  for (bool compressed : {false, true}) {
    const std::string path = make_model(dir, compressed);
    const NpzFile f = read_npz(path);
    EXPECT_TRUE(f.unreadable.count("sym_dict")) << "the pickled member is set aside, not an error";
    const BilinearFaceModel m = BilinearFaceModel::load(path);
    EXPECT_EQ(m.num_vertices(), 400);
    EXPECT_EQ(m.num_identity(), 5);
    EXPECT_EQ(m.num_expression(), 5);
    ASSERT_EQ(m.landmarks().size(), 68u);
    // test_id = id_mean + sqrt(id_var) c with c below; test_exp = (1, w).
    const std::vector<double> c{0.0, 0.8, -0.5, 0.3, 0.6}, w{0.3, -0.2, 0.0, 0.5, 0.1};
    const std::vector<double> expected = doubles(f.at("test_vertices"));
    const Eigen::MatrixXd X = m.vertices(c, w);
    double worst = 0;
    for (int v = 0; v < 400; ++v)
      for (int k = 0; k < 3; ++k) worst = std::max(worst, std::abs(X(v, k) - expected[3 * v + k]));
    EXPECT_LT(worst, 1e-4) << (compressed ? "compressed" : "stored");
    const geometry::TriangleMesh mesh = m.mesh(c, w);
    ASSERT_EQ(mesh.faces.size(), 10u);
    EXPECT_EQ(mesh.faces[0], Eigen::Vector3i(0, 1, 2));  // 1-based in the file
    EXPECT_THROW(m.vertices({1.0}, w), Error);
  }
}

// Landmarks projected from a known pose and coefficients come back.
TEST(BilinearFaceModel, FitsPoseAndCoefficientsToLandmarks) {
  rafare::testing::TempDir dir("rafare_bm_fit");
  const BilinearFaceModel m = BilinearFaceModel::load(make_model(dir, false));
  const std::vector<double> c{0.4, -0.6, 0.2, 0.5, -0.3}, w{0.2, 0.0, -0.1, 0.15, 0.0};
  const Eigen::MatrixXd X = m.vertices(c, w);
  FacePose pose;
  pose.rotation = render::head_rotation(25, -10, 5);
  pose.scale = 9;
  pose.translation = Eigen::Vector3d(128, 128, 0);
  FitCamera cam;
  cam.width = cam.height = 256;
  Eigen::MatrixXd l(68, 2);
  for (int k = 0; k < 68; ++k) {
    const Eigen::Vector3d Y = pose.rotation * X.row(m.landmarks()[k]).transpose();
    l(k, 0) = pose.scale * Y.x() + pose.translation.x();
    l(k, 1) = -pose.scale * Y.y() + pose.translation.y();
  }
  FitOptions o;
  o.lambda_identity = o.lambda_expression = 1e-3;
  const FitResult fit = fit_landmarks(m.linearized(), l, cam, o);
  ASSERT_TRUE(fit.converged) << fit.failure;
  const double angle = Eigen::AngleAxisd(fit.pose.rotation.transpose() * pose.rotation).angle() * 180 / M_PI;
  EXPECT_LT(angle, 1.0);
  // The bilinear mesh at the fitted coefficients reprojects onto the landmarks
  // (the fit's linearisation at the mean identity costs little here).
  const Eigen::MatrixXd F = m.vertices(fit.identity, fit.expression);
  double rms = 0;
  for (int k = 0; k < 68; ++k) {
    const Eigen::Vector3d Y = fit.pose.rotation * F.row(m.landmarks()[k]).transpose();
    rms += std::pow(fit.pose.scale * Y.x() + fit.pose.translation.x() - l(k, 0), 2) +
           std::pow(-fit.pose.scale * Y.y() + fit.pose.translation.y() - l(k, 1), 2);
  }
  EXPECT_LT(std::sqrt(rms / 68), 1.5);
  EXPECT_LT(fit.rms, 1.0);
}

TEST(BilinearFaceModel, MissingMembersAreNamed) {
  rafare::testing::TempDir dir("rafare_bm_bad");
  int status = 0;
  const std::string path = dir.path("other.npz");
  rafare::testing::run_command(std::string(rafare::testing::kPython) + " -c \"import numpy as np; np.savez('" + path +
                                   "', shape_bm_core=np.zeros((9, 2, 3), np.float32))\"",
                               &status);
  ASSERT_EQ(status, 0);
  try {
    BilinearFaceModel::load(path);
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("lm_list_v16"), std::string::npos) << e.what();
  }
  EXPECT_THROW(BilinearFaceModel::load(dir.path("missing.npz")), Error);
  std::ofstream(dir.path("junk.npz")) << "not a zip";
  EXPECT_THROW(BilinearFaceModel::load(dir.path("junk.npz")), Error);
}

}  // namespace
}  // namespace rafare::synth

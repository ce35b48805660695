// The FaceScape bilinear model as a synthesis model: a numpy-made file of its
// layout (the embedded head in millimetres, its own origin, tilt and vertex
// order, open at the neck) comes back closed, in the template frame, with the
// labels and texture coordinates of the head it was made from.
#include "rafare/synth/synthesis_face_model.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cstring>

#include "rafare/core/error.h"
#include "rafare/core/labels.h"
#include "rafare/core/npz.h"
#include "rafare/geometry/boundary_caps.h"
#include "tests/synth/facescape_like_model.h"

namespace rafare::synth {
namespace {

std::vector<double> doubles(const NpyArray& a) {
  std::vector<double> v(static_cast<size_t>(a.numel()));
  std::memcpy(v.data(), a.bytes.data(), v.size() * 8);
  return v;
}

struct Fixture {
  rafare::testing::TempDir dir{"rafare_synthesis_face_model"};
  std::string path = rafare::testing::facescape_like_model(dir);
  NpzFile file = read_npz(path);
  SynthesisFaceModel model = SynthesisFaceModel::open(path, 2);
};

Fixture& fixture() {
  static Fixture f;
  return f;
}

TEST(SynthesisFaceModel, TheFileFrameAndUnitAreUndone) {
  const SynthesisFaceModel& m = fixture().model;
  EXPECT_FALSE(m.is_embedded());
  const face::MorphableModel embedded(1);
  EXPECT_EQ(m.num_identity(), embedded.num_identity() + 1);
  EXPECT_EQ(m.num_expression(), embedded.num_expression());
  const nlohmann::json d = m.describe();
  EXPECT_EQ(d["kind"], "facescape_bilinear");
  EXPECT_DOUBLE_EQ(d["cm_per_file_unit"].get<double>(), 0.1) << "millimetres detected";
  // file = R (10 cm) + t: the model's rotation undoes R (to within the two
  // subdivision levels' landmark offsets).
  const std::vector<double> r = doubles(fixture().file.at("test_rotation"));
  Eigen::Matrix3d R, Rm;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) R(i, j) = r[3 * i + j], Rm(i, j) = d["rotation"][i][j].get<double>();
  const double angle = Eigen::AngleAxisd(Rm * R).angle() * 180 / M_PI;
  EXPECT_LT(angle, 0.5) << "degrees";
  EXPECT_LT(d["landmark_alignment_rms_cm"].get<double>(), 0.1);
}

TEST(SynthesisFaceModel, ClosedAtTheNeckWithANeckCap) {
  const SynthesisFaceModel& m = fixture().model;
  const geometry::TriangleMesh& mesh = m.head().mesh;
  EXPECT_TRUE(geometry::is_watertight_and_oriented(mesh));
  EXPECT_EQ(geometry::euler_characteristic(mesh), 2);
  const nlohmann::json caps = m.describe()["caps"];
  ASSERT_EQ(caps.size(), 1u) << caps.dump();
  EXPECT_EQ(caps[0]["label"], "neck");
  // Every instance is closed the same way: its cap centre follows the loop.
  std::vector<double> c(m.num_identity(), 0.0), w(m.num_expression(), 0.0);
  c[1] = 1.5, c[3] = -1, w[0] = 0.7;
  const geometry::TriangleMesh inst = m.instance(c, w);
  ASSERT_EQ(inst.vertices.size(), mesh.vertices.size());
  EXPECT_EQ(inst.faces, mesh.faces);
  EXPECT_EQ(inst.face_labels, mesh.face_labels);
  EXPECT_TRUE(geometry::is_watertight_and_oriented(inst));
  // At zero coefficients the instance is the head itself.
  const geometry::TriangleMesh zero = m.instance(std::vector<double>(m.num_identity(), 0.0),
                                                 std::vector<double>(m.num_expression(), 0.0));
  double worst = 0;
  for (size_t v = 0; v < zero.vertices.size(); ++v) worst = std::max(worst, (zero.vertices[v] - mesh.vertices[v]).norm());
  EXPECT_LT(worst, 1e-9);
}

// The labels and uvs carried from the level-2 template onto the level-1
// head (another vertex order) are that head's own.
TEST(SynthesisFaceModel, LabelsAndTextureCoordinatesAreTheSourceHeads) {
  const SynthesisFaceModel& m = fixture().model;
  const NpzFile& f = fixture().file;
  const NpyArray& labels = f.at("test_labels");
  const std::vector<double> uv = doubles(f.at("test_uv")), fw = doubles(f.at("test_face_weight"));
  const face::HeadTemplate& head = m.head();
  const size_t open_faces = static_cast<size_t>(labels.numel());
  ASSERT_LT(open_faces, head.mesh.faces.size());
  int same = 0;
  std::array<int, kNumLabels> count{}, hit{};
  for (size_t k = 0; k < open_faces; ++k) {
    const int want = static_cast<uint8_t>(labels.bytes[k]);
    ++count[want];
    if (head.mesh.face_labels[k] == want) ++same, ++hit[want];
  }
  const double agree = static_cast<double>(same) / open_faces;
  std::printf("labels agree on %.4f of %zu faces; by label:", agree, open_faces);
  for (int l = 0; l < kNumLabels; ++l)
    if (count[l]) std::printf(" %s %.3f", kLabelNames[l], static_cast<double>(hit[l]) / count[l]);
  std::printf("\n");
  EXPECT_GT(agree, 0.99);  // printed 0.996
  // Printed: eyes and nose 1.000, brows 0.969, mouth 0.887, lips 0.98, skin, hair and neck 0.998-1.000.
  const std::vector<std::pair<int, double>> floor = {{kLeftEye, 0.99},  {kRightEye, 0.99}, {kNose, 0.99},
                                                     {kLeftBrow, 0.96}, {kRightBrow, 0.96}, {kMouth, 0.88},
                                                     {kUpperLip, 0.97}, {kLowerLip, 0.97}, {kSkin, 0.99},
                                                     {kHair, 0.99},     {kNeck, 0.99}};
  for (const auto& [l, least] : floor)
    EXPECT_GT(static_cast<double>(hit[l]) / std::max(1, count[l]), least) << kLabelNames[l];
  std::vector<double> err;
  double weight_err = 0;
  const size_t nv = fw.size();
  for (size_t v = 0; v < nv; ++v) {
    weight_err += std::abs(head.face_weight[static_cast<long>(v)] - fw[v]) / nv;
    if (fw[v] > 0.99) err.push_back(std::hypot(head.uv(v, 0) - uv[2 * v], head.uv(v, 1) - uv[2 * v + 1]));
  }
  std::sort(err.begin(), err.end());
  const double median = err[err.size() / 2], p95 = err[err.size() * 95 / 100];
  std::printf("uv error on the face patch: median %.5f, 95th percentile %.5f; face weight mean error %.4f\n", median,
              p95, weight_err);
  EXPECT_LT(median, 0.001);  // printed 0.0004
  EXPECT_LT(p95, 0.003);     // printed 0.0015
  EXPECT_LT(weight_err, 0.005);
}

// The fit's linear landmark model is the instance's landmark rows (exactly
// at neutral expression; the bilinear cross term is what it leaves out).
TEST(SynthesisFaceModel, TheLandmarkModelIsTheInstancesLandmarks) {
  const SynthesisFaceModel& m = fixture().model;
  const LinearFaceModel lin = m.landmark_model(68);
  std::string why;
  EXPECT_FALSE(m.fits_landmarks(468, &why));
  EXPECT_NE(why.find("embedded"), std::string::npos) << why;
  EXPECT_THROW(m.landmark_model(468), Error);
  const std::vector<int> lm = BilinearFaceModel::load(fixture().path).landmarks();
  std::vector<double> c(m.num_identity(), 0.0), w(m.num_expression(), 0.0);
  c[2] = 1.2, c[5] = -0.8;
  auto worst = [&](const std::vector<double>& ci, const std::vector<double>& wi) {
    const geometry::TriangleMesh inst = m.instance(ci, wi);
    const Eigen::MatrixXd s = lin.shape(ci, wi);
    double e = 0;
    for (int k = 0; k < 68; ++k) e = std::max(e, (inst.vertices[lm[k]] - s.row(k).transpose()).norm());
    return e;
  };
  EXPECT_LT(worst(c, w), 1e-4);
  std::vector<double> w1 = w;
  w1[1] = 0.6;
  EXPECT_LT(worst(std::vector<double>(m.num_identity(), 0.0), w1), 1e-4);  // at the mean identity
  EXPECT_GT(worst(c, w1), 1e-3) << "the cross term is evaluated, not linearised";
}

TEST(SynthesisFaceModel, FilesThatAreNotAFaceModelAreNamed) {
  rafare::testing::TempDir dir("rafare_synthesis_face_model_bad");
  auto message = [](const std::string& name) {
    try {
      SynthesisFaceModel::open(name, 1);
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message("flame.pkl").find("expected embedded or a FaceScape"), std::string::npos);
  EXPECT_NE(message(dir.path("missing.npz")).find("missing.npz"), std::string::npos);
  // The small random model of test_bilinear_face_model: its landmarks are random vertices.
  int status = 0;
  const std::string random = dir.path("random.npz");
  rafare::testing::run_command(std::string(rafare::testing::kPython) + " " RAFARE_SOURCE_DIR
                               "/tools/reference/make_bilinear_model.py " + random, &status);
  ASSERT_EQ(status, 0);
  const std::string m = message(random);
  EXPECT_NE(m.find("random.npz"), std::string::npos) << m;
  EXPECT_NE(m.find("not a face in iBUG order"), std::string::npos) << m;
  EXPECT_TRUE(SynthesisFaceModel::open("embedded", 1).is_embedded());
}

}  // namespace
}  // namespace rafare::synth

#include "rafare/face/morphable_model.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include "rafare/core/error.h"
#include "rafare/face/face_texture.h"

using namespace rafare;
using face::MorphableModel;

namespace {
const MorphableModel& model() {
  static MorphableModel m(2);
  return m;
}
face::FaceCoefficients zero() {
  face::FaceCoefficients c;
  c.identity.assign(model().num_identity(), 0.0);
  c.expression.assign(model().num_expression(), 0.0);
  return c;
}
}  // namespace

TEST(MorphableModel, ZeroCoefficientsGiveTheTemplate) {
  const auto m = model().instance(zero());
  const auto& t = model().head().mesh;
  ASSERT_EQ(m.vertices.size(), t.vertices.size());
  for (size_t v = 0; v < m.vertices.size(); ++v) EXPECT_EQ(m.vertices[v], t.vertices[v]);
  EXPECT_EQ(m.face_labels, t.face_labels);
}

TEST(MorphableModel, ShapeIsLinearInTheCoefficients) {
  Random rng(3);
  auto a = model().sample(rng), b = model().sample(rng), sum = zero();
  for (int k = 0; k < model().num_identity(); ++k) sum.identity[k] = a.identity[k] + b.identity[k];
  for (int k = 0; k < model().num_expression(); ++k) sum.expression[k] = a.expression[k] + b.expression[k];
  const Eigen::MatrixXd lhs = model().shape(sum) - model().mean();
  const Eigen::MatrixXd rhs = (model().shape(a) - model().mean()) + (model().shape(b) - model().mean());
  EXPECT_LT((lhs - rhs).cwiseAbs().maxCoeff(), 1e-9);
}

TEST(MorphableModel, BasesAreFiniteNonTrivialAndLocal) {
  const auto& head = model().head();
  const int nv = static_cast<int>(head.mesh.vertices.size());
  auto check = [&](const Eigen::MatrixXd& B, const std::string& name, bool local) {
    EXPECT_TRUE(B.allFinite()) << name;
    const double peak = B.rowwise().norm().maxCoeff();
    EXPECT_GT(peak, 0.05) << name << " (cm per unit)";
    EXPECT_LT(peak, 2.5) << name;
    if (!local) return;
    // A local feature basis leaves the back of the head alone.
    for (int v = 0; v < nv; ++v)
      if (head.mesh.vertices[v].z() < head.center.z() - 5.0) EXPECT_LT(B.row(v).norm(), 1e-3) << name;
  };
  for (int k = 0; k < model().num_identity(); ++k) {
    const std::string& n = model().identity_names()[k];
    check(model().identity_basis(k), n, n != "head_width" && n != "face_length" && n != "head_depth");
  }
  for (int k = 0; k < model().num_expression(); ++k)
    check(model().expression_basis(k), model().expression_names()[k], model().expression_names()[k] != "jaw_open");
}

TEST(MorphableModel, RandomFacesAreClosedFiniteAndVaried) {
  Random rng(11);
  Eigen::MatrixXd first;
  for (int i = 0; i < 5; ++i) {
    const auto c = model().sample(rng);
    const auto m = model().instance(c);
    EXPECT_TRUE(geometry::is_watertight_and_oriented(m));
    for (const auto& v : m.vertices) ASSERT_TRUE(v.allFinite());
    double volume = 0;
    for (auto& f : m.faces) volume += m.vertices[f[0]].dot(m.vertices[f[1]].cross(m.vertices[f[2]])) / 6.0;
    EXPECT_GT(volume, 1500.0);
    // The detail is fine-scale, zero on the cap: each fold at most 3 mm deep
    // (cm units), plus at most 0.8 mm of bumps where they overlap.
    const Eigen::VectorXd h = model().detail(model().shape(c), c.detail);
    EXPECT_LT(h.cwiseAbs().maxCoeff(), 0.38);
    for (int v = 0; v < h.size(); ++v)
      if (model().head().face_weight[v] == 0) EXPECT_EQ(h[v], 0.0);
  }
}

TEST(MorphableModel, WrongCoefficientLengthIsAnError) {
  auto c = zero();
  c.identity.pop_back();
  try {
    model().shape(c);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("identity"), std::string::npos);
  }
}

TEST(FaceTexture, DeterministicAndDrawsTheEyes) {
  Random rng(5);
  const auto p = face::TextureParams::sample(rng);
  const cv::Mat a = face::procedural_texture(p, 256), b = face::procedural_texture(p, 256);
  ASSERT_EQ(a.type(), CV_8UC3);
  EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0);
  // The sclera at the eye contour's inner corner side is light.
  const auto patch = face::mediapipe_face_mesh();
  const auto& inner = patch.uvs[133];  // right eye inner corner
  const auto& outer = patch.uvs[33];
  const cv::Point q(static_cast<int>((0.8 * inner.x() + 0.2 * outer.x()) * 256), static_cast<int>(inner.y() * 256));
  const cv::Vec3b s = a.at<cv::Vec3b>(q);
  EXPECT_GT(s[0] + s[1] + s[2], 3 * 150) << q;
  const auto colors = face::bake_vertex_colors(model().head(), a, p);
  ASSERT_EQ(colors.size(), model().head().mesh.vertices.size());
  for (const auto& c : colors) EXPECT_TRUE((c.array() >= 0).all() && (c.array() <= 1).all());
}

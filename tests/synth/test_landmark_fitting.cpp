#include "rafare/synth/landmark_fitting.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <numeric>
#include <random>

#include "rafare/core/error.h"
#include "rafare/core/random.h"
#include "rafare/render/pose.h"

namespace rafare::synth {
namespace {

const face::MorphableModel& model() {
  static const face::MorphableModel m(1);
  return m;
}

// Every MediaPipe landmark (vertices 0..467 of the template).
const LinearFaceModel& mp_model() {
  static const LinearFaceModel m = [] {
    std::vector<int> v(468);
    std::iota(v.begin(), v.end(), 0);
    return LinearFaceModel::from(model(), v);
  }();
  return m;
}

double angle_deg(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return Eigen::AngleAxisd(a.transpose() * b).angle() * 180 / M_PI;
}

struct Truth {
  FacePose pose;
  std::vector<double> id, ex;
};

Truth random_truth(uint64_t seed, const FitCamera& cam) {
  Random rng(seed);
  const face::FaceCoefficients c = model().sample(rng);
  Truth t;
  t.id = c.identity;
  t.ex = c.expression;
  t.pose.rotation = render::head_rotation(rng.uniform(-40, 40), rng.uniform(-15, 15), rng.uniform(-10, 10));
  if (cam.type == FitCamera::Type::kOrthographic) {
    t.pose.scale = rng.uniform(14, 20);  // px per cm: a 15 cm face spans 210-300 px
    t.pose.translation = Eigen::Vector3d(256 + rng.uniform(-20, 20), 256 + rng.uniform(-20, 20), 0);
  } else {
    t.pose.translation = Eigen::Vector3d(rng.uniform(-1, 1), rng.uniform(-1, 1), -rng.uniform(45, 60));
  }
  return t;
}

FitCamera ortho() {
  FitCamera c;
  c.width = c.height = 512;
  return c;
}

FitCamera persp() {
  FitCamera c;
  c.type = FitCamera::Type::kPerspective;
  c.width = c.height = 512;
  c.focal = 900;
  c.cx = c.cy = 255.5;
  return c;
}

// Noise-free landmarks of the embedded model: pose and coefficients come
// back. One ambiguity is the model's own: the global scale (perspective: the
// depth) and the three size bases (head width, face length, head depth)
// explain the same 2D landmarks, so the other coefficients are compared after
// undoing the scale the fit chose (c * s_fit / s_true), and the size bases not
// at all (landmark_fitting.h).
TEST(LandmarkFitting, RecoversPoseAndCoefficientsFromExactLandmarks) {
  for (const FitCamera& cam : {ortho(), persp()}) {
    for (uint64_t seed : {1, 2, 3}) {
      const Truth t = random_truth(seed, cam);
      const Eigen::MatrixXd l = project(mp_model(), t.id, t.ex, t.pose, cam);
      FitOptions o;
      o.lambda_identity = o.lambda_expression = 1e-6;  // exact data: the prior only breaks ties
      const FitResult f = fit_landmarks(mp_model(), l, cam, o);
      ASSERT_TRUE(f.converged) << f.failure;
      const std::string what = "seed " + std::to_string(seed) +
                               (cam.type == FitCamera::Type::kOrthographic ? " ortho" : " persp");
      EXPECT_LT(f.rms, 0.01) << what;
      EXPECT_LT(angle_deg(f.pose.rotation, t.pose.rotation), 0.1) << what;
      // Pixels per cm at the face: the scale, or focal / depth.
      auto px_per_cm = [&](const FacePose& p) {
        return cam.type == FitCamera::Type::kOrthographic ? p.scale : cam.focal / -p.translation.z();
      };
      const double k = px_per_cm(f.pose) / px_per_cm(t.pose);
      EXPECT_NEAR(k, 1.0, 0.15) << what;  // the size bases absorb the rest
      double worst = 0;
      for (size_t i = 3; i < t.id.size(); ++i) worst = std::max(worst, std::abs(f.identity[i] * k - t.id[i]));
      for (size_t j = 0; j < t.ex.size(); ++j) worst = std::max(worst, std::abs(f.expression[j] * k - t.ex[j]));
      EXPECT_LT(worst, 0.05) << what;
    }
  }
}

// Gaussian noise of 1 px: the fit degrades gracefully (pose within a degree
// or two, RMS about the noise); 10% of the landmarks thrown 60 px away barely
// move the robust fit.
TEST(LandmarkFitting, DegradesGracefullyWithNoiseAndOutliers) {
  const FitCamera cam = ortho();
  std::mt19937 gen(5);
  std::normal_distribution<double> noise(0, 1.0);
  for (uint64_t seed : {4, 5}) {
    const Truth t = random_truth(seed, cam);
    Eigen::MatrixXd l = project(mp_model(), t.id, t.ex, t.pose, cam);
    for (int k = 0; k < l.rows(); ++k) l.row(k) += Eigen::RowVector2d(noise(gen), noise(gen));
    const FitResult f = fit_landmarks(mp_model(), l, cam);
    ASSERT_TRUE(f.converged) << f.failure;
    EXPECT_LT(f.rms, 1.5);  // sqrt(2) px is the noise's own 2D RMS
    EXPECT_LT(angle_deg(f.pose.rotation, t.pose.rotation), 2.0);
    for (int k = 0; k < l.rows(); k += 10) l.row(k) += Eigen::RowVector2d(60, -45);
    const FitResult r = fit_landmarks(mp_model(), l, cam);
    EXPECT_LT(angle_deg(r.pose.rotation, t.pose.rotation), 3.0);
    FitOptions plain;
    plain.huber_delta = 0;
    plain.max_rms = 1e9;
    const FitResult ls = fit_landmarks(mp_model(), l, cam, plain);
    EXPECT_GT(angle_deg(ls.pose.rotation, t.pose.rotation), angle_deg(r.pose.rotation, t.pose.rotation));
  }
}

TEST(LandmarkFitting, ReportsFailuresAndRejectsBadInput) {
  const FitCamera cam = ortho();
  // Landmarks no face can explain: random points.
  std::mt19937 gen(9);
  std::uniform_real_distribution<double> u(0, 511);
  Eigen::MatrixXd junk(468, 2);
  for (int k = 0; k < 468; ++k) junk.row(k) << u(gen), u(gen);
  const FitResult f = fit_landmarks(mp_model(), junk, cam);
  EXPECT_FALSE(f.converged);
  EXPECT_NE(f.failure.find("landmark RMS"), std::string::npos) << f.failure;
  EXPECT_GT(f.rms, 50);
  EXPECT_THROW(fit_landmarks(mp_model(), Eigen::MatrixXd::Zero(10, 2), cam), Error);
  FitCamera bad = persp();
  bad.focal = 0;
  EXPECT_THROW(fit_landmarks(mp_model(), junk, bad), Error);
  EXPECT_THROW(LinearFaceModel::from(model(), {0, 1, 2, 3, 4, 1 << 30}), Error);
}

}  // namespace
}  // namespace rafare::synth

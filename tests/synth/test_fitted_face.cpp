#include "rafare/synth/fitted_face.h"

#include <gtest/gtest.h>

#include <numeric>

#include "rafare/core/error.h"
#include "rafare/core/random.h"
#include "rafare/render/pose.h"
#include "rafare/render/renderer.h"

namespace rafare::synth {
namespace {

// A fit recovered from a face's landmarks, turned into the cube frame, lands
// every landmark vertex on its 2D landmark through the renderer's camera,
// and its render covers the landmarks' face region.
TEST(FittedFace, ProjectsOntoTheLandmarksThroughTheOrthographicCamera) {
  const face::MorphableModel model(1);
  std::vector<int> lm(468);
  std::iota(lm.begin(), lm.end(), 0);
  const LinearFaceModel lin = LinearFaceModel::from(model, lm);
  Random rng(11);
  const face::FaceCoefficients truth = model.sample(rng);
  FacePose pose;
  pose.rotation = render::head_rotation(25, -10, 5);
  pose.scale = 12;
  pose.translation = Eigen::Vector3d(130, 125, 0);
  FitCamera cam;
  cam.width = cam.height = 256;
  const Eigen::MatrixXd l = project(lin, truth.identity, truth.expression, pose, cam);
  const FitResult fit = fit_landmarks(lin, l, cam);
  ASSERT_TRUE(fit.converged) << fit.failure;
  const geometry::TriangleMesh head = fitted_head_in_cube(model, fit, cam);
  const render::OrthographicCamera ortho(256, 256);
  const Eigen::MatrixXd fitted = project(lin, fit.identity, fit.expression, fit.pose, cam);
  for (int k = 0; k < 468; ++k) {
    const Eigen::Vector3d p = ortho.project(head.vertices[k]);
    ASSERT_NEAR(p.x(), fitted(k, 0), 1e-9);
    ASSERT_NEAR(p.y(), fitted(k, 1), 1e-9);
    ASSERT_NEAR(p.x(), l(k, 0), 1.0);  // the fit itself is within its RMS of the landmarks
  }
  // The render's face mask holds the landmarks (the nose tip is face).
  const render::RenderOutputs out = render::render(head, ortho);
  const int tip = face::MediapipeContours::kNoseTip;
  EXPECT_EQ(out.mask.at<uint8_t>(static_cast<int>(std::lround(l(tip, 1))), static_cast<int>(std::lround(l(tip, 0)))),
            255);
  EXPECT_THROW(fitted_head_in_cube(model, fit, FitCamera{FitCamera::Type::kPerspective, 256, 256, 500, 128, 128}),
               Error);
}

}  // namespace
}  // namespace rafare::synth

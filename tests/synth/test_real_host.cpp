// The synthesis chain on a real photograph: scikit-image's astronaut.png
// (python3-skimage) with the hand-placed iBUG-68 landmarks of
// datasets/hosts/astronaut.pts.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "rafare/render/pose.h"
#include "rafare/render/renderer.h"
#include "rafare/synth/fitted_face.h"
#include "rafare/synth/host_set.h"
#include "rafare/synth/ibug68.h"
#include "rafare/synth/landmark_io.h"
#include "rafare/synth/pseudo_pair.h"
#include "rafare/face/face_texture.h"

namespace rafare::synth {
namespace {

constexpr const char* kPhoto = "/usr/lib/python3/dist-packages/skimage/data/astronaut.png";

TEST(RealHost, TheAstronautFitsAndSynthesizes) {
  if (!std::filesystem::exists(kPhoto)) GTEST_SKIP() << kPhoto << " is missing (apt-get install python3-skimage)";
  HostImage host;
  host.id = "astronaut";
  host.image = cv::imread(kPhoto, cv::IMREAD_COLOR);
  ASSERT_EQ(host.image.size(), cv::Size(512, 512));
  host.landmarks = read_landmarks(RAFARE_SOURCE_DIR "/datasets/hosts/astronaut.pts");
  check_landmarks_in_image(host.landmarks, 512, 512, "astronaut.pts");
  const face::MorphableModel model(2);
  const LinearFaceModel lin = LinearFaceModel::from(model, ibug68_vertices());
  FitCamera cam;
  cam.width = cam.height = 512;
  const FitResult fit = fit_landmarks(lin, host.landmarks, cam);
  ASSERT_TRUE(fit.converged) << fit.failure;
  // Hand-placed points on another person than the model's mean: docs/synthesis.md prints 1.96 px.
  std::printf("astronaut fit: %.3f px RMS\n", fit.rms);
  EXPECT_LT(fit.rms, 2.0);
  const render::HeadAngles a = render::head_angles(fit.pose.rotation);
  EXPECT_LT(std::abs(a.yaw), 15.0);   // she faces the camera
  EXPECT_LT(std::abs(a.roll), 10.0);
  // The chain, with the fitted face's own face mask as the host parsing.
  Random rng(0);
  std::vector<cv::Mat> textures{face::procedural_texture(face::TextureParams::sample(rng), 256)};
  SynthesisOptions o;
  o.resolution = 512;
  const geometry::TriangleMesh head = fitted_head_in_cube(model, fit, cam);
  host.parsing = render::render(head, render::OrthographicCamera(512, 512)).labels;
  const PseudoPair p = synthesize_pair(model, host, textures, {}, o, rng);
  ASSERT_TRUE(p.ok) << p.reason;
  // The corners of the photograph (background, suit) are untouched.
  const cv::Rect corner(0, 400, 100, 112);
  EXPECT_EQ(cv::norm(p.image(corner), host.image(corner), cv::NORM_INF), 0.0);
  EXPECT_GT(cv::norm(p.image, host.image, cv::NORM_L1), 0.0);
}

}  // namespace
}  // namespace rafare::synth

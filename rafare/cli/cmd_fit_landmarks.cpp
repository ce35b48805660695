// rafare fit-landmarks: synthesis stage 1 on its own: a face model fitted to
// an image's landmarks, written as a mesh in the image's cube frame.
#include <CLI/CLI.hpp>

#include <cstdio>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "rafare/cli/command.h"
#include "rafare/core/atomic_file.h"
#include "rafare/core/error.h"
#include "rafare/face/morphable_model.h"
#include "rafare/geometry/mesh_io.h"
#include "rafare/render/image_io.h"
#include "rafare/render/pose.h"
#include "rafare/synth/bilinear_face_model.h"
#include "rafare/synth/fitted_face.h"
#include "rafare/synth/ibug68.h"
#include "rafare/synth/landmark_io.h"

namespace {

using rafare::Error;

int run_fit_landmarks(int argc, char** argv) {
  std::string landmarks, image, model = "embedded", out, json;
  int size = 0;
  rafare::synth::FitOptions fo;
  CLI::App app{"Fit a face model to 2D landmarks (synthesis stage 1) and write the fitted mesh in the image's cube "
               "frame (x, y in [-1, 1] across the square image, y up, z toward the camera)",
               argv[0]};
  app.add_option("--landmarks", landmarks, ".pts / .txt / .npy: 68 iBUG points (or 468 MediaPipe for the embedded model)")
      ->required();
  app.add_option("--image", image, "the square image the landmarks are on (for its size)");
  app.add_option("--size", size, "the image size instead of --image");
  app.add_option("--model", model, "embedded (the procedural model) or a FaceScape bilinear model .npz")
      ->capture_default_str();
  app.add_option("--out", out, "fitted mesh, .obj or .ply")->required();
  app.add_option("--json", json, "also write the pose, coefficients and RMS as JSON");
  app.add_option("--lambda", fo.lambda_identity, "prior weight (px^2 per coefficient^2)")->capture_default_str();
  app.add_option("--max-rms", fo.max_rms, "landmark RMS (px) above which the fit has failed")->capture_default_str();
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  fo.lambda_expression = fo.lambda_identity;
  if (image.empty() == (size == 0)) throw Error("give one of --image and --size");
  if (!image.empty()) {
    const cv::Mat im = rafare::render::read_image(image, cv::IMREAD_COLOR);
    if (im.empty()) throw Error("cannot read --image '" + image + "'");
    if (im.rows != im.cols) throw Error("--image '" + image + "' is not square");
    size = im.cols;
  }
  const Eigen::MatrixXd l = rafare::synth::read_landmarks(landmarks);
  rafare::synth::check_landmarks_in_image(l, size, size, landmarks);
  rafare::synth::FitCamera cam;
  cam.width = cam.height = size;
  rafare::synth::FitResult fit;
  rafare::geometry::TriangleMesh mesh;
  if (model == "embedded") {
    const rafare::face::MorphableModel m(2);
    std::vector<int> vertices = rafare::synth::ibug68_vertices();
    if (l.rows() == 468) {
      vertices.resize(468);
      for (int k = 0; k < 468; ++k) vertices[k] = k;
    } else if (l.rows() != 68) {
      throw Error(landmarks + ": " + std::to_string(l.rows()) + " landmarks, expected 68 (iBUG) or 468 (MediaPipe)");
    }
    fit = rafare::synth::fit_landmarks(rafare::synth::LinearFaceModel::from(m, vertices), l, cam, fo);
    mesh = rafare::synth::fitted_head_in_cube(m, fit, cam);
  } else {
    const auto bm = rafare::synth::BilinearFaceModel::load(model);
    if (l.rows() != static_cast<Eigen::Index>(bm.landmarks().size()))
      throw Error(landmarks + ": " + std::to_string(l.rows()) + " landmarks, the model '" + model + "' has " +
                  std::to_string(bm.landmarks().size()));
    fit = rafare::synth::fit_landmarks(bm.linearized(), l, cam, fo);
    mesh = bm.mesh(fit.identity, fit.expression);
    for (auto& v : mesh.vertices) v = rafare::synth::fitted_point_in_cube(v, fit, cam);
  }
  if (!fit.converged) throw Error(landmarks + ": the fit did not converge: " + fit.failure);
  rafare::geometry::write_mesh(out, mesh);
  const rafare::render::HeadAngles a = rafare::render::head_angles(fit.pose.rotation);
  if (!json.empty()) {
    nlohmann::json j;
    j["rms_px"] = fit.rms;
    j["iterations"] = fit.iterations;
    j["yaw"] = a.yaw, j["pitch"] = a.pitch, j["roll"] = a.roll;
    j["scale_px_per_unit"] = fit.pose.scale;
    j["translation_px"] = {fit.pose.translation.x(), fit.pose.translation.y()};
    j["identity"] = fit.identity;
    j["expression"] = fit.expression;
    rafare::write_file_atomically(json, j.dump(2) + "\n");
  }
  std::printf("fitted %s to %lld landmarks: RMS %.3f px, yaw %.1f pitch %.1f roll %.1f; wrote %s\n", model.c_str(),
              static_cast<long long>(l.rows()), fit.rms, a.yaw, a.pitch, a.roll, out.c_str());
  return 0;
}

}  // namespace

RAFARE_COMMAND_NAMED(fit_landmarks, "fit-landmarks", "fit a face model to an image's landmarks (mesh in the cube frame)",
                     run_fit_landmarks);

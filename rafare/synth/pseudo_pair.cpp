#include "rafare/synth/pseudo_pair.h"

#include <Eigen/Geometry>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <opencv2/imgproc.hpp>

#include <sstream>

#include "rafare/core/error.h"
#include "rafare/core/labels.h"
#include "rafare/dataset/random_face.h"
#include "rafare/dataset/scene_random.h"
#include "rafare/face/face_texture.h"
#include "rafare/geometry/triangle_mesh.h"
#include "rafare/render/image_resize.h"
#include "rafare/render/renderer.h"
#include "rafare/render/pose.h"
#include "rafare/synth/face_render.h"
#include "rafare/synth/fitted_face.h"
#include "rafare/synth/ibug68.h"
#include "rafare/synth/poisson_blend.h"

namespace rafare::synth {

namespace {

double lap(std::chrono::steady_clock::time_point* last) {
  const auto now = std::chrono::steady_clock::now();
  const double s = std::chrono::duration<double>(now - *last).count();
  *last = now;
  return s;
}

}  // namespace

PseudoPair synthesize_pair(const face::MorphableModel& model, const HostImage& host,
                           const std::vector<cv::Mat>& textures, const SynthesisStages& stages,
                           const SynthesisOptions& o, Random& rng, SynthesisTimes* times, bool keep_debug) {
  const SynthesisFaceModel borrowed(std::shared_ptr<const face::MorphableModel>(&model, [](const auto*) {}));
  return synthesize_pair(borrowed, host, textures, stages, o, rng, times, keep_debug);
}

PseudoPair synthesize_pair(const SynthesisFaceModel& model, const HostImage& host,
                           const std::vector<cv::Mat>& textures, const SynthesisStages& stages,
                           const SynthesisOptions& o, Random& rng, SynthesisTimes* times, bool keep_debug) {
  if (textures.empty()) throw Error("synthesize: the texture set is empty");
  if (host.image.empty() || host.image.type() != CV_8UC3 || host.image.rows != host.image.cols)
    throw Error("synthesize: host '" + host.id + "' must be a square 8-bit colour image");
  SynthesisTimes local;
  SynthesisTimes* t = times ? times : &local;
  auto last = std::chrono::steady_clock::now();
  PseudoPair pair;
  auto skip = [&](const std::string& reason) {
    pair.ok = false;
    pair.reason = reason;
    return pair;
  };
  const int R = o.resolution;
  // The host at the pair's resolution, in the cube frame's pixel convention.
  const double s = static_cast<double>(R - 1) / (host.image.cols - 1);
  const cv::Mat image = render::resize_square(host.image, R, render::ResizeMode::kImage);
  std::string why;
  if (!model.fits_landmarks(static_cast<int>(host.landmarks.rows()), &why)) return skip(why);
  if (host.landmarks.cols() != 2) return skip("landmarks are not N x 2");
  const Eigen::MatrixXd landmarks = host.landmarks * s;
  for (Eigen::Index k = 0; k < landmarks.rows(); ++k)
    if (!landmarks.row(k).allFinite() || landmarks(k, 0) < 0 || landmarks(k, 1) < 0 || landmarks(k, 0) > R - 1 ||
        landmarks(k, 1) > R - 1)
      return skip("landmark " + std::to_string(k) + " lies outside the image");
  if (keep_debug) pair.debug["0_host"] = image;

  // 1. Fit.
  const LinearFaceModel lin = model.landmark_model(static_cast<int>(landmarks.rows()));
  FitCamera camera;
  camera.width = camera.height = R;
  const FitResult fit = fit_landmarks(lin, landmarks, camera, o.fit);
  pair.fit_rms = fit.rms;
  t->fit += lap(&last);
  if (!fit.converged) return skip("the fit did not converge: " + fit.failure);
  face::DetailParams detail;
  if (o.random_detail) detail = model.sample_detail(rng);
  const geometry::TriangleMesh model_mesh = model.instance(fit.identity, fit.expression, detail);
  geometry::TriangleMesh mesh = mesh_in_cube(model_mesh, fit, camera);
  for (const auto& v : mesh.vertices)
    if (!v.allFinite() || v.cwiseAbs().maxCoeff() >= 0.995) {
      std::ostringstream why;
      why << "the fitted head leaves the cube (vertex at " << v.x() << ", " << v.y() << ", " << v.z()
          << "; |coordinates| must stay below 0.995)";
      return skip(why.str());
    }

  // 2. Textured render under the host's camera.
  const int texture_index = rng.integer(0, static_cast<int>(textures.size()) - 1);
  const face::TextureParams hair = face::TextureParams::sample(rng);
  nlohmann::json light_meta;
  const render::Lighting lighting = dataset::random_lighting(rng, &light_meta);
  const render::RenderOutputs ren = render_textured_face(model.head(), mesh, textures[texture_index], hair, lighting, R);
  t->render += lap(&last);
  if (keep_debug) pair.debug["1_render"] = ren.rgb;

  // 3. Host parsing and the blend region.
  cv::Mat host_labels;
  std::string parsing_source;
  if (stages.parse) {
    host_labels = stages.parse(image);
    parsing_source = "network";
  } else {
    if (host.parsing.empty()) return skip("no parsing for the host (give a parsing map or a parsing network)");
    if (host.parsing.type() != CV_8U || host.parsing.size() != host.image.size())
      return skip("the host parsing is not an 8-bit label map of the image's size");
    host_labels = render::resize_square(host.parsing, R, render::ResizeMode::kLabels);
    parsing_source = "file";
  }
  if (host_labels.type() != CV_8U || host_labels.size() != image.size())
    throw Error("synthesize: the parsing stage returned a map of the wrong size or type");
  t->parse += lap(&last);
  const cv::Mat H = render::face_mask(host_labels), F = ren.mask;
  cv::Mat M;
  cv::bitwise_and(H, F, M);
  if (keep_debug) pair.debug["2_host_parsing"] = host_labels * 12, pair.debug["2_region"] = M;
  if (cv::countNonZero(M) < o.min_region_fraction * R * R)
    return skip("the face region (host face mask and rendered face) is empty or too small");
  const double coverage = static_cast<double>(cv::countNonZero(M)) / std::max(1, cv::countNonZero(F));
  if (coverage < o.min_region_coverage) {
    char buf[200];
    std::snprintf(buf, sizeof buf,
                  "the host's face parsing covers %.0f%% of the fitted face (min_region_coverage %.0f%%): the parsing or "
                  "the landmarks do not match the face",
                  100 * coverage, 100 * o.min_region_coverage);
    return skip(buf);
  }

  // 4. Complement eyes and mouth.
  cv::Mat face = ren.rgb;
  if (stages.complement) {
    cv::Mat holes;
    const cv::Mat scan = blank_eyes_and_mouth(ren.rgb, ren.labels, &holes);
    face = stages.complement(scan, holes);
    if (keep_debug) pair.debug["3_scan"] = scan, pair.debug["3_complemented"] = face;
  }
  t->complement += lap(&last);

  // 5. Inpaint on M; warp the host's face edge to M's.
  if (stages.inpaint) {
    face = stages.inpaint(face, M);
    if (keep_debug) pair.debug["4_inpainted"] = face;
  }
  t->inpaint += lap(&last);
  const EdgeWarp warp = face_edge_warp(H, M, o.warp);
  const cv::Mat warped = warp.warp_image(image), warped_labels = warp.warp_labels(host_labels);
  t->warp += lap(&last);
  if (keep_debug) pair.debug["5_warped_host"] = warped;

  // 6. Blend.
  pair.image = poisson_blend(warped, face, M);
  t->blend += lap(&last);
  if (keep_debug) pair.debug["6_blended"] = pair.image;
  pair.parsing = warped_labels.clone();
  ren.labels.copyTo(pair.parsing, M);
  pair.normal_front = ren.normal_front;
  pair.normal_back = ren.normal_back;

  // Meta: the pose in make-dataset's terms (sample_pose.h): cube vertex =
  // S R (v - c) + head_center, S = 10 / mm_per_unit, c the model head's
  // bounding-box centre (cm).
  const double half = (R - 1) / 2.0, S = fit.pose.scale / half;
  Eigen::Vector3d lo, hi;
  geometry::bounds(model_mesh, &lo, &hi);
  const Eigen::Vector3d c = 0.5 * (lo + hi);
  const Eigen::Matrix3d& Rot = fit.pose.rotation;
  const Eigen::Vector3d b(fit.pose.translation.x() / half - 1, 1 - fit.pose.translation.y() / half, 0);
  const Eigen::Vector3d centre = S * (Rot * c) + b;
  const render::HeadAngles a = render::head_angles(Rot);
  nlohmann::json& meta = pair.meta;
  meta["yaw"] = a.yaw, meta["pitch"] = a.pitch, meta["roll"] = a.roll;
  meta["rotation"] = {{Rot(0, 0), Rot(0, 1), Rot(0, 2)}, {Rot(1, 0), Rot(1, 1), Rot(1, 2)}, {Rot(2, 0), Rot(2, 1), Rot(2, 2)}};
  meta["mm_per_unit"] = 10.0 / S;
  meta["head_center"] = {centre.x(), centre.y(), centre.z()};
  meta["model"]["identity"] = fit.identity;
  meta["model"]["identity_names"] = model.identity_names();
  meta["model"]["expression"] = fit.expression;
  meta["model"]["expression_names"] = model.expression_names();
  meta["model"]["detail"] = dataset::detail_meta(detail);
  meta["model"]["source"] = model.describe();
  meta["lighting"] = light_meta;
  meta["synthesis"] = {{"host", host.id},
                       {"fit_rms_px", fit.rms},
                       {"fit_iterations", fit.iterations},
                       {"landmarks", landmarks.rows()},
                       {"texture_index", texture_index},
                       {"parsing", parsing_source},
                       {"complement", stages.complement ? "network" : "none (the texture has eyes and mouth)"},
                       {"inpaint", stages.inpaint ? "network" : "none (the render is complete on the region)"},
                       {"region_pixels", cv::countNonZero(M)}};
  pair.mesh = std::move(mesh);
  pair.ok = true;
  return pair;
}

}  // namespace rafare::synth

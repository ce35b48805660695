#pragma once
// The pseudo 2D&3D pair synthesis chain for one host image (the paper's
// Figure 3), torch-free; the network stages come in as callables so that
// rafare/engine can supply trained networks and tests can supply exact ones.
//
//   1. fit the face model to the host's landmarks (landmark_fitting.h);
//      the fitted head (with random skin detail) is the pair's mesh;
//   2. render it with a texture of the texture set under the host's camera
//      (face_render.h); F = the render's face mask;
//   3. the host's parsing: a parsing network, or a given parsing map;
//      H = its face mask; the blend region M = H and F;
//   4. complement: fill eyes and mouth into the scan-like render (net);
//   5. inpaint: the complete face on M from (M, render) (net); warp the
//      host so that its face edge meets M's (edge_warp.h);
//   6. Poisson-blend the face into the warped host on M (poisson_blend.h).
// The pair is the blended image, its parsing (the render's labels on M, the
// warped host's elsewhere), the fitted mesh's normal maps and the mesh.
#include <Eigen/Core>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "rafare/core/random.h"
#include "rafare/face/morphable_model.h"
#include "rafare/geometry/triangle_mesh.h"
#include "rafare/synth/edge_warp.h"
#include "rafare/synth/landmark_fitting.h"
#include "rafare/synth/synthesis_face_model.h"

namespace rafare::synth {

struct SynthesisStages {
  // image (CV_8UC3 BGR) -> labels (CV_8U, 0..18, same size).
  std::function<cv::Mat(const cv::Mat& image)> parse;
  // (scan-like render CV_8UC3, holes CV_8U 255 where eyes / mouth are missing) -> CV_8UC3.
  std::function<cv::Mat(const cv::Mat& face, const cv::Mat& holes)> complement;
  // (render CV_8UC3, region M CV_8U 255 inside) -> CV_8UC3, the complete face on M.
  std::function<cv::Mat(const cv::Mat& face, const cv::Mat& region)> inpaint;
};

struct SynthesisOptions {
  int resolution = 512;            // the pair's size; square hosts are resized to it
  FitOptions fit;
  EdgeWarpOptions warp;
  double min_region_fraction = 0.01;  // M smaller than this fraction of the image: skipped
  // M smaller than this fraction of the rendered face F: the host's parsing
  // and the fit disagree (a failed parsing or fit), skipped.
  double min_region_coverage = 0.6;
  bool random_detail = true;       // the model's random skin detail on the fitted shape (embedded model only)
};

struct HostImage {
  std::string id;
  cv::Mat image;                   // CV_8UC3, square
  Eigen::MatrixXd landmarks;       // #L by 2 pixels of `image`: 68 (iBUG) or 468 (MediaPipe)
  cv::Mat parsing;                 // CV_8U labels of `image`, or empty (then stages.parse is required)
};

struct SynthesisTimes {
  double fit = 0, render = 0, parse = 0, complement = 0, inpaint = 0, warp = 0, blend = 0;  // seconds
};

struct PseudoPair {
  bool ok = false;
  std::string reason;              // why the host was skipped, when !ok
  cv::Mat image, parsing, normal_front, normal_back;
  geometry::TriangleMesh mesh;     // cube frame, watertight, face labels
  nlohmann::json meta;             // datasets/README.md meta.json keys plus "synthesis"
  std::map<std::string, cv::Mat> debug;  // intermediate images by stage name
  double fit_rms = 0;
};

// textures: CV_8UC3 UV textures (at least one). Skips (ok false, reason set)
// a host whose landmark count the model cannot fit (68, or 468 for the embedded model), whose landmarks leave
// the image, whose fit does not converge, whose fitted head leaves the cube,
// whose parsing is missing or of the wrong size, or whose region M is
// (nearly) empty or covers less than min_region_coverage of the rendered face; throws rafare::Error only on invalid arguments (no texture,
// a non-square or empty image).
PseudoPair synthesize_pair(const SynthesisFaceModel& model, const HostImage& host,
                           const std::vector<cv::Mat>& textures, const SynthesisStages& stages,
                           const SynthesisOptions& options, Random& rng, SynthesisTimes* times = nullptr,
                           bool keep_debug = false);
// The same with the embedded model.
PseudoPair synthesize_pair(const face::MorphableModel& model, const HostImage& host,
                           const std::vector<cv::Mat>& textures, const SynthesisStages& stages,
                           const SynthesisOptions& options, Random& rng, SynthesisTimes* times = nullptr,
                           bool keep_debug = false);

}  // namespace rafare::synth

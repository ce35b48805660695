#pragma once
// Writes one pair sample folder of datasets/README.md from its images and its
// ground-truth mesh: the images, mesh.obj and mesh_labels.npy, the SDF
// samples of the mesh's narrow band (exact d and the 5^3 box-filtered d) and
// meta.json. Shared by the embedded generator and `rafare synthesize`, so
// both write byte-compatible samples.
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <string>

#include "rafare/core/random.h"
#include "rafare/geometry/triangle_mesh.h"

namespace rafare::dataset {

struct PairImages {
  cv::Mat image;         // CV_8UC3 BGR, resolution x resolution
  cv::Mat parsing;       // CV_8U labels 0..18
  cv::Mat normal_front;  // CV_8UC3, render::RenderOutputs' normal code
  cv::Mat normal_back;
};

struct SdfSampling {
  int grid = 256;        // grid resolution R: nodes at -1 + 2i/R
  double band = 0.04;    // |d| < band nodes are sampled (cube units)
  int points = 50000;    // samples (all band nodes if fewer)
};

struct SampleWriteTimes {
  double write_images = 0, write_mesh = 0, band = 0, box_filter = 0, write_samples = 0;  // seconds
};

// mesh: cube frame, watertight and consistently oriented, every vertex inside
// (-1, 1)^3; face_labels (if any) are written as mesh_labels.npy. The band
// subset is drawn from `rng`. meta gets "band_nodes" added. Writes into
// `dir` (which must exist). Throws rafare::Error naming `what` (the sample)
// when the mesh is not watertight or leaves the cube, or an image is missing
// or of the wrong type or size.
void write_pair_sample(const std::string& dir, const std::string& what, const PairImages& images,
                       const geometry::TriangleMesh& mesh, const SdfSampling& sampling, Random& rng,
                       nlohmann::json meta, SampleWriteTimes* times = nullptr);

}  // namespace rafare::dataset

#pragma once
// Image to mesh with an exported model bundle (`rafare export`,
// rafare/engine/model_bundle.h): the full hierarchy of the paper (FACTS.md 1,
// "Reconstruction"), each level switchable for the ablation.
//
//  1. Encoders, once per image: f_base (and f_fine) filter the 4-channel input
//     (network_input below); the two normal nets regress front and back
//     normal maps from the unmasked RGB in [-1, 1] at model.normals.resolution.
//  2. Queries: f_base on the R^3 grid (node [i,j,k] at -1 + 2[i,j,k]/R, cube
//     frame, calib diag(1, -1, 1, 1)), coarse to fine (grid_evaluator.h) or
//     dense; then f_fine on the surface set only (dense: everywhere).
//  3. Composition: sdf = box_k(base) + scale * fine (models::compose,
//     model.box_size / model.fine_target); without f_fine the raw base grid.
//     An occupancy bundle (model.type: occupancy) gives sdf = 0.5 - occupancy
//     and is always evaluated densely (an occupancy value is no distance, so
//     the refine test of grid_evaluator.h does not apply).
//  4. Carving (models::NormalCarving, model.carving.*) with the predicted maps
//     and the parsing's face mask.
//  5. Clean-up: columns outside the face mask dilated by 13 px (at 512 px;
//     scaled with the image) set to +1 along z (the released code's
//     "non-face labels eroded 13 px"); a 5-voxel border set to +0.04.
//  6. Marching cubes at level 0, the largest connected component. The mesh is
//     in the cube frame.
//
// Coarse to fine matches dense where the SDF behaves as a distance (within
// train.base.truncation of the surface when the bundle's f_base was trained
// with a truncated loss: grid_evaluator.h starts where its test holds): its
// refine band adds `margin_voxels` (room for the fine residual and the box
// filter) to half of each cell's diagonal, plus the carving's shift of the
// cell's own columns (grid_evaluator.h column_band), and the base grid is
// exact k/2 voxels around the surface set, so box_k(base) is exact there.
// Columns outside the clean-up mask (dilated by k/2 for the box filter) are
// not queried.
#include <cstdint>
#include <memory>
#include <string>

#include <ATen/core/Tensor.h>
#include <opencv2/core/mat.hpp>

#include "rafare/engine/model_config.h"
#include "rafare/geometry/grid.h"
#include "rafare/geometry/triangle_mesh.h"

namespace rafare::eval {

struct ReconstructOptions {
  int resolution = 256;       // R of the SDF grid
  bool use_fine = true;       // f_fine (ignored when the bundle has none)
  bool use_normals = true;    // normal carving (ignored when the bundle has no normal nets)
  bool coarse_to_fine = true; // false: the dense R^3 evaluation of the released code
  int coarse_step = 8;        // first node spacing in voxels (8 at R = 256: 32^3 cells)
  // Refine band beyond the cell diagonal, in voxels: room for what is added
  // to f_base after the refinement. < 0 (default): 1 voxel with f_fine (its
  // residual is 0.001 x its output, p99 0.19 mm on the embedded faces, 0.2
  // voxels at 256), 0 without (the carving has its own per-column room).
  double margin_voxels = -1;
  int64_t chunk = 65536;      // points per network query
  int background_dilation = 13;  // px at 512 px input, scaled to the input size
  int border = 5;             // voxels set to border_value on each face of the volume
  float border_value = 0.04f;
  bool largest_component = true;
  bool keep_grid = false;     // also return the final SDF grid
  // Also mesh the earlier levels from the same queries (Reconstruction::
  // stage_meshes): f_base alone, and f_base + f_fine when carving follows.
  // The base grid is exact around its own surface, so each equals what
  // --no-fine / --no-normals reconstruct.
  bool stage_meshes = false;
  // Test-time mirror averaging (not in the paper; the nets were trained with
  // data.augment's horizontal flips): every net also reads the image mirrored
  // left to right (the parsing's left and right labels swapped, as the
  // augmentation does), and each level is the mean of the two fields, the
  // mirrored one mirrored back: f_base and f_fine (f(I)(x, y, z) + f(I')(-x,
  // y, z)) / 2, the nets' normal maps (n(I) + m(n(I'))) / 2 renormalized, m
  // mirroring the map and negating n_x. Given normal maps are used as given.
  // Twice the encoders and the queries (base_queries, fine_queries and
  // dense_queries count both).
  bool flip_average = false;
  // Given front and back normal maps, float [1, 3, S, S] in [-1, 1] (the
  // loader's decoding, data/pair_dataset.h decode_normal_map): carved with
  // instead of the normal nets' (which the bundle then need not have), e.g.
  // the ground truth's, for the ceiling of f_norm. use_normals still applies.
  at::Tensor normal_front, normal_back;
};

// Seconds per step (wall clock).
struct ReconstructTiming {
  double encoders = 0;  // image filters and normal nets
  double queries = 0;   // f_base and f_fine point queries
  double compose = 0;   // box filter and composition
  double carving = 0;   // normal carving and clean-up
  double meshing = 0;   // marching cubes and largest component
  double total = 0;
};

struct Reconstruction {
  geometry::TriangleMesh mesh;  // cube frame
  ReconstructTiming timing;
  int64_t base_queries = 0, fine_queries = 0;
  int64_t dense_queries = 0;    // what the dense evaluation sends to the same nets (R^3 per net)
  bool used_fine = false, used_normals = false;
  geometry::Grid sdf;           // the final grid when keep_grid
  // stage_meshes: f_base's mesh when a later level was used, f_base +
  // f_fine's when used_fine and used_normals (otherwise empty: `mesh` is
  // that level).
  geometry::TriangleMesh base_mesh, base_fine_mesh;
  // The normal maps carved with when used_normals, [1, 3, S, S] float CPU
  // (the nets' at model.normals.resolution, or the given ones), and the face
  // mask at that size [1, 1, S, S].
  at::Tensor normal_front, normal_back, normal_mask;
};

// The networks' 4-channel input [1, 4, H, W] float32 CPU, exactly as the
// training loader builds it (rafare/data/pair_dataset.cpp, PairDataset::load):
// RGB in [-1, 1] (v / 127.5 - 1) and kLabelGroup[label] * 20 / 255, all four
// times the face mask (is_face_label). image_bgr CV_8UC3 (OpenCV's order),
// parsing CV_8UC1 labels 0..18, same size. Throws rafare::Error naming the
// size or the label at fault.
at::Tensor network_input(const cv::Mat& image_bgr, const cv::Mat& parsing);
// Unmasked RGB in [-1, 1], [1, 3, H, W] (the normal nets' input).
at::Tensor rgb_input(const cv::Mat& image_bgr);
// The face mask [1, 1, H, W] float32 (1 on is_face_label).
at::Tensor face_mask(const cv::Mat& parsing);

class Reconstructor {
 public:
  // Loads DIR/model.yaml (the resolved config) and DIR/base.pth, and
  // DIR/fine.pth and DIR/normal_front.pth + normal_back.pth where present,
  // into the networks model_config_from builds; eval mode, on `device`
  // ("cpu", "cuda", "cuda:1"). Throws rafare::Error naming the file: missing
  // bundle, model.yaml or base.pth, a key missing or extra, a shape that
  // differs; an unknown device.
  explicit Reconstructor(const std::string& bundle_dir, const std::string& device = "cpu");
  ~Reconstructor();
  Reconstructor(const Reconstructor&) = delete;
  Reconstructor& operator=(const Reconstructor&) = delete;

  // data.resolution of the bundle's config: the square input size.
  int input_resolution() const;
  bool has_fine() const;
  bool has_normals() const;
  const ModelConfig& model() const;

  // image_bgr CV_8UC3 and parsing CV_8UC1 (labels 0..18), both
  // input_resolution() square (resize first; the CLI does). Throws
  // rafare::Error naming the size or option at fault.
  Reconstruction reconstruct(const cv::Mat& image_bgr, const cv::Mat& parsing, const ReconstructOptions& options = {});
  // The same from tensors: image RGB uint8 [H, W, 3], parsing uint8 [H, W].
  Reconstruction reconstruct(const at::Tensor& image_rgb, const at::Tensor& parsing,
                             const ReconstructOptions& options = {});

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace rafare::eval

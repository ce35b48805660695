#pragma once
// One split of a rafare dataset (datasets/README.md is the layout contract) as a
// LibTorch dataset of 2D&3D training pairs: the 4-channel network input, the raw
// image and labels, the normal maps and N query points with their SDF.
//
// Copies share one immutable index and one epoch counter (LibTorch's data loader
// copies the dataset into every worker thread), so set_epoch() on any copy is
// seen by all, and get() is safe to call from several threads at once.
#include <array>
#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <torch/arg.h>
#include <torch/data/datasets/base.h>
#include <torch/types.h>

#include "rafare/core/labels.h"
#include "rafare/data/augmentation.h"

namespace cv {
class Mat;
}

namespace rafare {

// The PairSample fields a dataset fills (bits of PairDatasetOptions::fields).
// A stage reads only some of them: the SDF stages the input and the points,
// the normal nets the image, the mask and the normal maps.
enum PairField : uint32_t {
  kPairInput = 1u << 0,    // input (decodes image.png and parsing.png)
  kPairImage = 1u << 1,    // image (image.png)
  kPairMask = 1u << 2,     // mask (parsing.png)
  kPairParsing = 1u << 3,  // parsing (parsing.png)
  kPairNormals = 1u << 4,  // normal_front and normal_back (their PNGs)
  kPairPoints = 1u << 5,   // points, sdf and sdf_box (sdf_samples.npy; mesh.obj for uniform / surface points)
};
constexpr uint32_t kAllPairFields = (1u << 6) - 1;

struct PairDatasetOptions {
  PairDatasetOptions() = default;
  PairDatasetOptions(std::string root, std::string split) : root_(std::move(root)), split_(std::move(split)) {}

  // Dataset directory (holds dataset.yaml, splits/, samples/).
  TORCH_ARG(std::string, root);
  // Split name: reads splits/<split>.txt ("train", "val", "test").
  TORCH_ARG(std::string, split) = "train";
  // Input size (square, pixels). Square PNGs of another size are resized to it
  // in the cube frame's pixel convention (render/image_resize.h): bilinear with
  // an anti-alias prefilter for image and normals, nearest for the parsing.
  TORCH_ARG(int64_t, resolution) = 512;
  // Query points per item, drawn with replacement from sdf_samples.npy.
  TORCH_ARG(int64_t, points_per_item) = 5000;
  // Point sources, in this order in `points`: the band samples of
  // sdf_samples.npy, then surface points, then uniform points (below).
  // Fraction in [0, 1] of each item's points drawn uniformly in the cube
  // [-1, 1]^3 (before augmentation) instead of from sdf_samples.npy, with
  // their exact signed distance to the sample's mesh.obj (PIFu's N/4 uniform
  // points, DeepSDF's 6%): the band samples alone leave the far field
  // untaught, and coarse-to-fine reconstruction's refine test needs it to be
  // distance-like. Their d_box5 is set to d (the fine target is 0 there).
  // Each sample's mesh is read and its distance tree built on first use and
  // kept (about 8 MB per embedded sample).
  TORCH_ARG(double, uniform_fraction) = 0;
  // > 0: the uniform points' d is clamped to [-uniform_clamp, uniform_clamp]
  // (DeepSDF's truncation: still 1-Lipschitz, so coarse to fine stays exact,
  // and far targets no longer dominate the squared loss); 0: exact d.
  TORCH_ARG(double, uniform_clamp) = 0;
  // Fraction in [0, 1) of each item's points drawn on mesh.obj's surface
  // (area-weighted) and moved by N(0, surface_sigma^2) along each axis, with
  // their exact signed distance to the mesh: PIFu's sampling (4N surface points
  // + N/4 uniform: surface_fraction 16/17, uniform_fraction 1/17). Their d_box5
  // is set to d. The mesh is read and its distance tree built on first use,
  // as for uniform_fraction. surface_fraction + uniform_fraction < 1 unless the
  // band takes no points (their sum may then be exactly 1).
  TORCH_ARG(double, surface_fraction) = 0;
  TORCH_ARG(double, surface_sigma) = 0.04;  // cube units
  // true: every point (band, surface and uniform) lies in a column the
  // reconstruction keeps: its pixel (before augmentation) is in the face mask
  // dilated by face_dilation pixels at 512 px (scaled to the image), the
  // released clean-up's 13 px. The other columns are set outside at
  // reconstruction, so their points (the back of the head and the hair, about
  // two thirds of the band) only take capacity from the face. Points are drawn
  // again until they fall in (at most 64 tries each; a sample with no face
  // pixel keeps its draws).
  TORCH_ARG(bool, face_columns) = false;
  TORCH_ARG(int64_t, face_dilation) = 13;
  TORCH_ARG(AugmentOptions, augment);
  // The fields load() fills, an OR of PairField bits (not 0); the others stay
  // undefined tensors and their files are not decoded at load (construction
  // still checks every file exists, and skip_bad_samples still decodes them
  // all, so a split keeps the same samples whatever the fields). The filled
  // fields are the same, bit for bit, as with every field: the point draws and
  // the augmentation have their own random streams. calib, augmentation,
  // index and id are always filled.
  TORCH_ARG(uint32_t, fields) = kAllPairFields;
  // > 0: decoded samples (the resized images and sdf_samples.npy, about 1.7 MB
  // each at 256 px) are kept in memory, shared by all copies and workers, until
  // this many MiB are used, so later epochs do not decode PNGs again. 0: off.
  TORCH_ARG(int64_t, cache_mb) = 0;
  // uniform_fraction or surface_fraction > 0: each sample's mesh and exact
  // distance structures (about 10 MB for the embedded faces' 24160
  // triangles) are built on first use and kept, shared by all copies and
  // workers, until this many MiB are used; the samples beyond the budget
  // build theirs again at every use (keeping none made the demo's f_base
  // step 2.3x as long, at a quarter of the memory).
  // The points and distances are the same either way. -1: no budget (every
  // sample's is kept: memory grows with the dataset); 0: none kept.
  TORCH_ARG(int64_t, mesh_cache_mb) = -1;
  // true: validate every sample at construction (decode all files, in parallel)
  // and drop the bad ones, listed by skipped(); false: construction only checks
  // that files exist and a bad file throws when its item is loaded.
  TORCH_ARG(bool, skip_bad_samples) = false;
  // Point draws and augmentation of item i in epoch e come from a generator
  // seeded by (seed, i, e): reproducible, and different per item and per epoch.
  TORCH_ARG(uint64_t, seed) = 0;
};

// One item. H = W = resolution, N = points_per_item. All tensors are CPU; a
// field outside PairDatasetOptions::fields is an undefined tensor.
struct PairSample {
  // float32 [4, H, W]: R, G, B in [-1, 1] (v / 127.5 - 1) and the semantic channel
  // kLabelGroup[label] * 20 / 255, all four multiplied by `mask`. RGB order, while
  // the released code feeds BGR (FACTS.md 1): weights ported from it need their
  // first conv's input channels 0 and 2 swapped.
  torch::Tensor input;
  // float32 [3, H, W]: RGB in [-1, 1], not masked (the normal nets' input).
  torch::Tensor image;
  // float32 [1, H, W]: 1 on face labels (is_face_label), else 0.
  torch::Tensor mask;
  // int64 [H, W]: CelebAMask-HQ labels 0..18 (left/right swapped on a flip).
  torch::Tensor parsing;
  // float32 [N, 3]: query points in the (augmented) cube frame.
  torch::Tensor points;
  // float32 [N]: signed distance d at `points` (cube units, > 0 outside), scaled
  // with the scene.
  torch::Tensor sdf;
  // float32 [N]: d_box5, the 5x5x5 box mean of d at the same points, scaled alike.
  torch::Tensor sdf_box;
  // float32 [3, H, W]: camera-space normals (n_x, n_y, n_z) of the nearest
  // (front) and farthest (back) surface, decoded n = v / 127.5 - 1; background
  // pixels (all channels 0 in the PNG) are the zero vector, so |n| > 0.5 tells a
  // valid pixel. n_x negated on a flip.
  torch::Tensor normal_front;
  torch::Tensor normal_back;
  // float32 [4, 4]: maps a homogeneous cube-frame point to (u, v, z, 1) with
  // (u, v) the grid_sample(align_corners=True) coordinates of `input`/`image`:
  // diag(1, -1, 1, 1) for the orthographic camera (u = x, v = -y). Points are
  // already in the augmented frame, so this is the same for every item; it is a
  // field so that other cameras can be represented without changing the nets.
  torch::Tensor calib;
  // float32 [4, 4]: the augmentation applied, original cube frame -> this item's
  // frame (Similarity::cube_matrix); identity when not augmented. Its scale
  // (row 1, column 1) is the factor the SDF values were multiplied by.
  torch::Tensor augmentation;
  // Position in the dataset (after any skipped samples) and the sample folder name.
  int64_t index = 0;
  std::string id;
};

// A sample dropped by skip_bad_samples and why (the error message).
struct SkippedSample {
  std::string id;
  std::string reason;
};

// A normal map PNG as OpenCV decodes it (CV_8UC3, BGR) -> float32 [3, H, W]
// (n_x, n_y, n_z) = v / 127.5 - 1 (R, G, B), background (all 0) the zero
// vector, n_x negated when flip (PairSample::normal_front).
torch::Tensor decode_normal_map(const cv::Mat& bgr, bool flip = false);

class PairDataset : public torch::data::datasets::Dataset<PairDataset, PairSample> {
 public:
  // Reads dataset.yaml and splits/<split>.txt and indexes the sample folders.
  // Throws rafare::Error (naming the file and what was wrong) on a missing split
  // file, a duplicate or missing id, a missing sample file, a resolution mismatch
  // or (skip_bad_samples) a split with no good sample left.
  explicit PairDataset(PairDatasetOptions options);

  // Item `index` for the current epoch. Throws rafare::Error naming the file on a
  // corrupt or missing PNG, wrong image size, labels > 18, NPY not float32
  // [N, 5] or non-finite, or a meta.json that does not parse.
  PairSample get(size_t index) override;
  // The same for an explicit epoch (thread-safe; get() calls this).
  PairSample load(size_t index, int64_t epoch) const;

  torch::optional<size_t> size() const override;

  // Epoch for the next loads; shared by all copies (and the data loader's workers).
  void set_epoch(int64_t epoch);
  int64_t epoch() const;

  const std::string& id(size_t index) const;
  const std::vector<std::string>& ids() const;
  size_t skipped() const;
  const std::vector<SkippedSample>& skipped_samples() const;
  const PairDatasetOptions& options() const;
  // The meshes kept for uniform and surface points (mesh_cache_mb): how many,
  // and the bytes they hold.
  size_t kept_meshes() const;
  size_t kept_mesh_bytes() const;

  // The files every sample folder must hold, in the order they are checked.
  static const std::vector<std::string>& required_files();

 private:
  struct Index;
  std::shared_ptr<const Index> index_;
  std::shared_ptr<std::atomic<int64_t>> epoch_;
};

}  // namespace rafare

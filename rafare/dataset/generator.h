#pragma once
// The embedded pseudo 2D&3D pair generator (`rafare make-dataset`): random
// faces of the procedural morphable model (rafare/face), posed, lit and
// rendered by rafare/render, with ground-truth SDF samples from
// rafare/geometry, written in the layout of datasets/README.md.
//
// Determinism: sample i is made from its own seed, derived from (seed, i)
// alone, and every random number comes from rafare::Random (core/random.h), so the same options
// write the same bytes whatever `jobs` is.
#include <cstdint>
#include <functional>
#include <string>

#include "rafare/dataset/dataset_shard.h"

namespace rafare::dataset {

struct GeneratorOptions {
  std::string out;          // dataset folder; must not already hold a dataset.yaml unless overwrite
  int count = 16;           // samples
  int resolution = 512;     // image size (pixels, square)
  int grid = 256;           // SDF grid resolution R
  double band = 0.04;       // |d| < band nodes are sampled (cube units)
  int points = 50000;       // SDF samples per mesh (all band nodes if fewer)
  double holdout = kDefaultHoldout;  // val and test each hold this fraction (sample_folders.h split_sizes)
  uint64_t seed = 0;
  int jobs = 0;             // parallel samples; 0 = all cores
  int subdivision = 2;      // Loop levels of the head template (2: ~30k triangles)
  double max_yaw = 90, max_pitch = 30, max_roll = 15;  // degrees, uniform in [-max, max]
  bool overwrite = false;
  Shard shard;              // --shard K/N: only samples i % N == K, and shard.yaml instead of dataset.yaml
};

// 2: mesh_labels.npy (the ground truth's per-face labels, for the evaluation).
// 3: deeper and more skin creases (face/morphable_model.h DetailParams:
//    forehead, nasolabial, mentolabial, eyelid, tear-trough and glabellar
//    lines, 0.3-3 mm), so that the mid- and small-scale levels have shape to recover.
constexpr int kGeneratorVersion = 3;

// The id of sample i: zero-padded to six digits.
std::string sample_id(int i);

// Seconds spent per stage (shape: the random face scene, texture and pose included), summed over samples (threads run samples in parallel).
struct StageTimes {
  double shape = 0, render = 0, write_images = 0, write_mesh = 0, band = 0, box_filter = 0, write_samples = 0;
  std::string to_string() const;
};

// Writes the whole dataset into a scratch folder next to options.out and puts
// it in place once complete (core/atomic_file.h ScratchDir): a failure (a full
// disk, a kill) leaves no half-made dataset and an earlier one (--overwrite)
// as it was. An options.out that exists must be empty or hold a dataset
// (dataset.yaml or shard.yaml, replaced only with overwrite); throws
// rafare::Error naming it otherwise. `progress` (may be empty) is called after
// each finished sample with (done, count).
StageTimes make_dataset(const GeneratorOptions& options, const std::function<void(int, int)>& progress = {});

// Validates options; throws rafare::Error naming the option, its value and the
// valid range.
void validate(const GeneratorOptions& options);

}  // namespace rafare::dataset

#pragma once
// `rafare synthesize`: the pseudo-pair chain (pseudo_pair.h) over a folder of
// host images, writing a dataset in the layout of datasets/README.md (so
// `train` reads it unchanged) and synthesis_report.csv, one row per pair
// attempted: made, or skipped with the reason.
#include <functional>
#include <string>

#include "rafare/dataset/dataset_shard.h"
#include "rafare/dataset/sample_writer.h"
#include "rafare/synth/pseudo_pair.h"

namespace rafare::synth {

struct SynthesizeOptions {
  std::string hosts;           // folder of host images (.png / .jpg)
  std::string landmarks;       // folder of <stem>.pts / .txt / .npy
  std::string host_parsing;    // folder of <stem>.png label maps; "" when a parsing network is given
  std::string textures;        // folder of UV textures (.png)
  std::string out;             // the dataset folder
  std::string debug_dir;       // "" or a folder for every stage's intermediate image
  int count = 0;               // pairs to attempt; 0 = one per host; more cycle through the hosts
  int jobs = 0;                // parallel pairs; 0 = all cores
  uint64_t seed = 0;
  // The pairs' face model: "embedded" or a FaceScape bilinear model .npz
  // (synthesis_face_model.h).
  std::string model = "embedded";
  int subdivision = 2;         // of the embedded model (and of the template FaceScape's labels come from)
  SynthesisOptions pair;
  dataset::SdfSampling sampling;
  bool overwrite = false;
  dataset::Shard shard;  // --shard K/N: only pairs i % N == K, and shard.yaml instead of dataset.yaml
};

struct SynthesizeSummary {
  int attempted = 0, made = 0;
  SynthesisTimes stage_seconds;      // summed over pairs
  dataset::SampleWriteTimes write_seconds;
  double wall_seconds = 0;
};

void validate(const SynthesizeOptions& options);

// Throws rafare::Error on invalid options, an unreadable texture, or when
// `out` holds a dataset.yaml and overwrite is false. A host that cannot be
// used is skipped with its reason in the report, never half-written.
// dataset.yaml, the splits and synthesis_report.csv are written last.
SynthesizeSummary synthesize_dataset(const SynthesizeOptions& options, const SynthesisStages& stages,
                                     const std::function<void(int, int)>& progress = {});

}  // namespace rafare::synth

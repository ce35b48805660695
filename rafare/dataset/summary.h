#pragma once
// A human-readable summary of a dataset folder (datasets/README.md layout):
// counts per split, poses by the benchmark's yaw bins, scales, SDF samples,
// label coverage and disk use. Reads dataset.yaml, the split files and every
// sample's meta.json, sdf_samples.npy header and parsing.png.
#include <string>

namespace rafare::dataset {

// Throws rafare::Error naming the first missing or malformed file.
std::string summarize_dataset(const std::string& root);

}  // namespace rafare::dataset

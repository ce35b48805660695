#pragma once
// Datasets made in parts on several machines (a Slurm array job): `rafare
// make-dataset ... --shard K/N` and `rafare synthesize ... --shard K/N` make
// the samples i with i % N == K, each byte-identical to a single run's (a
// sample depends on (seed, i) only), and leave shard.yaml instead of
// dataset.yaml, so a part never reads as a dataset. `rafare merge-datasets
// OUT PART...` joins the N parts into the dataset a single run writes: the
// same sample folders, split files, report and dataset.yaml, byte for byte.
// No torch.
#include <string>
#include <utility>
#include <vector>

#include "rafare/dataset/sample_folders.h"

namespace rafare::dataset {

struct Shard {
  int index = 0;  // K, 0 .. count-1
  int count = 1;  // N; 1 = the whole dataset
  bool whole() const { return count == 1; }
  bool has(int i) const { return i % count == index; }
  std::string str() const { return std::to_string(index) + "/" + std::to_string(count); }
};

// "K/N" with 0 <= K < N; throws rafare::Error naming `option` and the value.
Shard parse_shard(const std::string& text, const std::string& option = "--shard");

// What a dataset writer has made, to be written as a dataset or a part.
struct DatasetParts {
  std::string root;
  std::string writer;         // "make-dataset" | "synthesize": named in shard.yaml
  // dataset.yaml with @COUNT@, @TRAIN@, @VAL@ and @TEST@ where the sample
  // count and the split sizes go (the parts' must be identical to merge).
  std::string yaml_template;
  std::vector<std::pair<int, std::string>> samples;  // (index, id) made, ascending index
  std::string report_name;    // "" or a per-index CSV report (synthesis_report.csv)
  std::string report_header;  // its header line, with "\n"
  std::vector<std::pair<int, std::string>> report_rows;  // (index, line with "\n") of the indices attempted
  double holdout = kDefaultHoldout;  // the val and the test split's fraction (sample_folders.h split_sizes)
};

// A whole dataset: root/splits/*.txt, the report and dataset.yaml (last).
// A shard: root/shard.yaml (with the report rows inside). Both atomic per file.
void write_dataset_parts(const DatasetParts& parts, const Shard& shard);

struct MergeSummary {
  int parts = 0;
  int samples = 0;
};

// Joins parts written with --shard K/N for every K of one N into `out`
// (which must not hold a dataset.yaml): sample folders copied (or renamed
// with `move`), then splits, report and dataset.yaml as a single run writes
// them. Throws rafare::Error naming the part at fault: not a part, parts of
// different N, a missing or repeated K, parts made with different settings,
// a listed sample folder that is missing.
MergeSummary merge_datasets(const std::string& out, const std::vector<std::string>& parts, bool move = false);

}  // namespace rafare::dataset

// data.* and runtime.seed map onto PairDatasetOptions; augmentation only on the
// training split.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <utility>
#include <vector>
#include <unistd.h>

#include "rafare/core/config.h"
#include "rafare/core/rafare_schema.h"
#include "rafare/data/pair_dataset_config.h"

namespace fs = std::filesystem;
using namespace rafare;

TEST(PairDatasetConfig, DefaultsMatchTheSchemaAndTheOptionsStruct) {
  const Config c = Config::defaults(rafare_schema());
  const PairDatasetOptions o = pair_dataset_options_from_config(c, c.get_string("data.train_split"));
  EXPECT_EQ(o.root(), c.get_string("data.root"));
  EXPECT_EQ(o.split(), "train");
  EXPECT_EQ(o.resolution(), c.get_int("data.resolution"));
  EXPECT_EQ(o.points_per_item(), c.get_int("data.points_per_item"));
  EXPECT_EQ(o.skip_bad_samples(), c.get_bool("data.skip_bad_samples"));
  EXPECT_EQ(o.seed(), static_cast<uint64_t>(c.get_int("runtime.seed")));
  EXPECT_EQ(o.augment().enabled(), c.get_bool("data.augment.enabled"));
  // The struct's own defaults (FACTS.md 1) equal the schema's, except that the
  // struct keeps augmentation off unless asked.
  const PairDatasetOptions plain;
  EXPECT_EQ(plain.resolution(), o.resolution());
  EXPECT_EQ(plain.points_per_item(), o.points_per_item());
  EXPECT_DOUBLE_EQ(plain.augment().pad(), o.augment().pad());
  EXPECT_DOUBLE_EQ(plain.augment().flip_prob(), o.augment().flip_prob());
  EXPECT_DOUBLE_EQ(plain.augment().scale_min(), o.augment().scale_min());
  EXPECT_DOUBLE_EQ(plain.augment().scale_max(), o.augment().scale_max());
  EXPECT_EQ(plain.augment().translate(), o.augment().translate());
  EXPECT_FALSE(plain.augment().enabled());
  // Colour jitter is off by default, in the schema and in the struct.
  for (const AugmentOptions& a : {plain.augment(), o.augment()}) {
    EXPECT_EQ(a.brightness(), 0.0);
    EXPECT_EQ(a.contrast(), 0.0);
    EXPECT_EQ(a.saturation(), 0.0);
    EXPECT_EQ(a.hue(), 0.0);
  }
}

TEST(PairDatasetConfig, FileAndOverridesReachTheOptions) {
  const fs::path dir = fs::temp_directory_path() / ("rafare_pair_cfg_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const std::string path = (dir / "exp.yaml").string();
  std::ofstream(path) << "data:\n  root: /data/pairs\n  train_split: fit\n  val_split: holdout\n"
                         "  resolution: 256\n  points_per_item: 1234\n  skip_bad_samples: true\n"
                         "  augment:\n    pad: 0.2\n    flip_prob: 0.25\n    scale_min: 0.8\n"
                         "    scale_max: 1.3\n    translate: false\n    brightness: 0.2\n    contrast: 0.3\n"
                         "    saturation: 0.4\n    hue: 0.05\n"
                         "runtime:\n  seed: 99\n";
  const Config c = load_config(path, {"data.points_per_item=77"}, rafare_schema());
  const Config off = load_config(path, {"data.augment.enabled=false"}, rafare_schema());
  fs::remove_all(dir);

  const PairDatasetOptions t = pair_dataset_options_from_config(c, "fit");
  EXPECT_EQ(t.root(), "/data/pairs");
  EXPECT_EQ(t.split(), "fit");
  EXPECT_EQ(t.resolution(), 256);
  EXPECT_EQ(t.points_per_item(), 77);
  EXPECT_TRUE(t.skip_bad_samples());
  EXPECT_EQ(t.seed(), 99u);
  EXPECT_TRUE(t.augment().enabled());
  EXPECT_DOUBLE_EQ(t.augment().pad(), 0.2);
  EXPECT_DOUBLE_EQ(t.augment().flip_prob(), 0.25);
  EXPECT_DOUBLE_EQ(t.augment().scale_min(), 0.8);
  EXPECT_DOUBLE_EQ(t.augment().scale_max(), 1.3);
  EXPECT_FALSE(t.augment().translate());
  EXPECT_DOUBLE_EQ(t.augment().brightness(), 0.2);
  EXPECT_DOUBLE_EQ(t.augment().contrast(), 0.3);
  EXPECT_DOUBLE_EQ(t.augment().saturation(), 0.4);
  EXPECT_DOUBLE_EQ(t.augment().hue(), 0.05);

  // Validation (and any other split) is never augmented; the rest is shared.
  const PairDatasetOptions v = pair_dataset_options_from_config(c, c.get_string("data.val_split"));
  EXPECT_EQ(v.split(), "holdout");
  EXPECT_FALSE(v.augment().enabled());
  EXPECT_EQ(v.resolution(), 256);
  EXPECT_EQ(v.seed(), 99u);
  EXPECT_FALSE(pair_dataset_options_from_config(c, "test").augment().enabled());
  EXPECT_FALSE(pair_dataset_options_from_config(off, "fit").augment().enabled());
}

// The colour jitter's ranges are checked where the config is read, naming the key.
TEST(PairDatasetConfig, ColourJitterOutOfRangeIsRefusedByKey) {
  const fs::path dir = fs::temp_directory_path() / ("rafare_pair_jitter_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const std::string path = (dir / "exp.yaml").string();
  std::ofstream(path) << "data:\n  augment:\n    hue: 0.5\n";
  EXPECT_DOUBLE_EQ(load_config(path, {}, rafare_schema()).get_float("data.augment.hue"), 0.5);
  for (const auto& [override, key] : std::vector<std::pair<std::string, std::string>>{
           {"data.augment.brightness=1.5", "data.augment.brightness"},
           {"data.augment.contrast=-0.1", "data.augment.contrast"},
           {"data.augment.saturation=2", "data.augment.saturation"},
           {"data.augment.hue=0.7", "data.augment.hue"}}) {
    std::string what = "<accepted>";
    try {
      load_config(path, {override}, rafare_schema());
    } catch (const std::exception& e) {
      what = e.what();
    }
    EXPECT_NE(what.find(key), std::string::npos) << override << ": " << what;
  }
  fs::remove_all(dir);
}

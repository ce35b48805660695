// train.* keys to StageConfig, the stage's compute precision
// (train.<stage>.precision): which precision each setting trains in on which
// device and CPU, and the refusals, each naming the key and the choices; and
// the stage's training data options.
#include "rafare/engine/train_config.h"

#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "rafare/core/config.h"
#include "rafare/core/rafare_schema.h"
#include "rafare/data/pair_dataset.h"
#include "tests/expect_error.h"

using namespace rafare;
using rafare::testing::error_of;
using rafare::testing::expect_mentions;

namespace {

Config quick(std::vector<std::string> overrides) {
  return load_config(std::string(RAFARE_SOURCE_DIR) + "/configs/quick.yaml", overrides, rafare_schema());
}

StageConfig stage(const std::string& name, const std::string& precision) {
  StageConfig s;
  s.name = name;
  s.precision = precision;
  return s;
}

}  // namespace

TEST(TrainConfig, PrecisionIsFp32UnlessSetAndReadPerSdfStage) {
  const Config c = quick({"train.base.precision=bf16"});
  EXPECT_EQ(stage_config_from(c, "base").precision, "bf16");
  EXPECT_EQ(stage_config_from(c, "fine").precision, "fp32");
  EXPECT_EQ(stage_config_from(quick({}), "base").precision, "fp32");
}

TEST(TrainConfig, ResolvedPrecisionPerSettingDeviceAndCpu) {
  using P = nn::Precision;
  for (const bool has : {false, true}) {
    EXPECT_EQ(resolve_precision(stage("base", "fp32"), "cpu", has), P::kFloat32);
    EXPECT_EQ(resolve_precision(stage("base", "auto"), "cpu", has), has ? P::kBFloat16 : P::kFloat32);
    EXPECT_EQ(resolve_precision(stage("fine", "auto"), "cuda", has), P::kFloat32);
    EXPECT_EQ(resolve_precision(stage("fine", "bf16"), "cuda:1", has), P::kBFloat16);
  }
  EXPECT_EQ(resolve_precision(stage("base", "bf16"), "cpu", true), P::kBFloat16);
}

TEST(TrainConfig, Bf16OnACpuWithoutItIsRefusedNamingTheKeyAndTheWayOut) {
  expect_mentions(error_of([] { resolve_precision(stage("fine", "bf16"), "cpu", false); }),
                  {"train.fine.precision = 'bf16'", "AVX512-BF16", "fp32", "auto"});
  expect_mentions(error_of([] { resolve_precision(stage("base", "fp16"), "cpu", true); }),
                  {"train.base.precision = 'fp16'", "fp32, bf16, auto"});
}

TEST(TrainConfig, ThePrecisionKeyTakesItsChoicesOnlyAndOnlyOnTheSdfStages) {
  expect_mentions(error_of([] { quick({"train.base.precision=fp16"}); }), {"train.base.precision", "fp16", "bf16"});
  expect_mentions(error_of([] { quick({"train.normals.precision=bf16"}); }), {"train.normals.precision"});
}

// A stage's training data: the stage's points and point sources over data.*,
// and only the fields its step reads (the others are neither decoded nor
// collated: PairDatasetTest.FieldsFillOnlyTheirTensorsBitForBit).
TEST(TrainConfig, EachStagesDataFillsOnlyWhatItsStepReads) {
  const Config c = quick({"train.base.points=700", "train.base.uniform_fraction=0.1", "train.base.uniform_clamp=0.04",
                          "train.base.face_columns=true", "train.fine.surface_fraction=0.5"});
  const TrainConfig t = train_config_from(c);
  ASSERT_EQ(t.stages.size(), 3u);
  const PairDatasetOptions base = stage_dataset_options(c, t.stages[0]), fine = stage_dataset_options(c, t.stages[1]),
                           normals = stage_dataset_options(c, t.stages[2]);
  EXPECT_EQ(base.root(), c.get_string("data.root"));
  EXPECT_EQ(base.split(), c.get_string("data.train_split"));
  EXPECT_EQ(base.points_per_item(), 700);
  EXPECT_DOUBLE_EQ(base.uniform_fraction(), 0.1);
  EXPECT_DOUBLE_EQ(base.uniform_clamp(), 0.04);
  EXPECT_TRUE(base.face_columns());
  EXPECT_DOUBLE_EQ(fine.surface_fraction(), 0.5);
  EXPECT_FALSE(fine.face_columns());
  EXPECT_EQ(fine.points_per_item(), t.stages[1].points);
  EXPECT_EQ(base.fields(), kPairInput | kPairPoints);
  EXPECT_EQ(fine.fields(), kPairInput | kPairPoints);
  EXPECT_EQ(normals.fields(), kPairImage | kPairMask | kPairNormals);
  EXPECT_TRUE(base.augment().enabled() == c.get_bool("data.augment.enabled"));
}

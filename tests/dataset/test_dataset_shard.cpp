// A dataset made in parts (--shard K/N) and joined by merge-datasets is the
// dataset one run makes, byte for byte; parts that do not fit together are
// refused, naming the part.
#include "rafare/dataset/dataset_shard.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iterator>

#include "rafare/dataset/generator.h"
#include "tests/expect_error.h"
#include "tests/file_tree.h"
#include "tests/temp_dir.h"

namespace fs = std::filesystem;
using namespace rafare;
using namespace rafare::dataset;
using rafare::testing::error_of;
using rafare::testing::expect_mentions;

namespace {

GeneratorOptions tiny(const std::string& out, const std::string& shard = "0/1") {
  GeneratorOptions o;
  o.out = out;
  o.count = 7;
  o.resolution = 48;
  o.grid = 32;
  o.band = 0.08;
  o.points = 500;
  o.seed = 9;
  o.subdivision = 0;
  o.jobs = 2;
  o.shard = parse_shard(shard);
  return o;
}

}  // namespace

TEST(DatasetShard, ParsesKOverN) {
  EXPECT_EQ(parse_shard("2/5").index, 2);
  EXPECT_EQ(parse_shard("2/5").count, 5);
  EXPECT_TRUE(parse_shard("0/1").whole());
  EXPECT_TRUE(parse_shard("1/3").has(4));
  EXPECT_FALSE(parse_shard("1/3").has(5));
  for (const char* bad : {"3/3", "-1/2", "1", "a/b", "1/0", "1/2x", ""})
    expect_mentions(error_of([&] { parse_shard(bad); }), {"--shard = '" + std::string(bad) + "'", "K/N"});
}

TEST(DatasetShard, ThreePartsMergedAreTheSingleRunByteForByte) {
  rafare::testing::TempDir dir("rafare_shard");
  make_dataset(tiny(dir.path("single")));
  for (int k = 0; k < 3; ++k) make_dataset(tiny(dir.path("part" + std::to_string(k)), std::to_string(k) + "/3"));
  // A part is not a dataset.
  EXPECT_TRUE(fs::exists(dir.path("part1/shard.yaml")));
  EXPECT_FALSE(fs::exists(dir.path("part1/dataset.yaml")));
  EXPECT_FALSE(fs::exists(dir.path("part1/splits")));
  std::vector<std::string> in_part1;
  for (const auto& e : fs::directory_iterator(dir.path("part1/samples"))) in_part1.push_back(e.path().filename().string());
  std::sort(in_part1.begin(), in_part1.end());
  EXPECT_EQ(in_part1, (std::vector<std::string>{"000001", "000004"}));
  // Parts in any order.
  const MergeSummary s = merge_datasets(dir.path("merged"), {dir.path("part2"), dir.path("part0"), dir.path("part1")});
  EXPECT_EQ(s.parts, 3);
  EXPECT_EQ(s.samples, 7);
  const size_t files = rafare::testing::expect_same_files(dir.path("single"), dir.path("merged"));
  EXPECT_GT(files, 7u * 5);
  // --move leaves the parts without their samples and gives the same dataset.
  for (int k = 0; k < 3; ++k) make_dataset(tiny(dir.path("m" + std::to_string(k)), std::to_string(k) + "/3"));
  merge_datasets(dir.path("moved"), {dir.path("m0"), dir.path("m1"), dir.path("m2")}, true);
  rafare::testing::expect_same_files(dir.path("single"), dir.path("moved"));
  EXPECT_FALSE(fs::exists(dir.path("m1/samples/000001")));
}

// --holdout travels in shard.yaml: the merged parts split as the single run
// does, and parts of different holdouts do not merge.
TEST(DatasetShard, PartsKeepTheirHoldout) {
  rafare::testing::TempDir dir("rafare_shard_holdout");
  auto single = tiny(dir.path("single"));
  single.holdout = 0.3;
  make_dataset(single);
  std::ifstream yaml(dir.path("single/dataset.yaml"));
  const std::string text((std::istreambuf_iterator<char>(yaml)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("holdout: 0.3\nsplits: {train: 3, val: 2, test: 2}\n"), std::string::npos) << text;
  for (int k = 0; k < 2; ++k) {
    auto part = tiny(dir.path("part" + std::to_string(k)), std::to_string(k) + "/2");
    part.holdout = 0.3;
    make_dataset(part);
  }
  merge_datasets(dir.path("merged"), {dir.path("part0"), dir.path("part1")});
  rafare::testing::expect_same_files(dir.path("single"), dir.path("merged"));
  make_dataset(tiny(dir.path("plain1"), "1/2"));
  expect_mentions(error_of([&] { merge_datasets(dir.path("out"), {dir.path("part0"), dir.path("plain1")}); }),
                  {dir.path("plain1"), "made with other settings", "holdout"});
  EXPECT_FALSE(std::filesystem::exists(dir.path("out/dataset.yaml")));
}

TEST(DatasetShard, PartsThatDoNotFitAreRefusedNamingThePart) {
  rafare::testing::TempDir dir("rafare_shard_bad");
  for (int k = 0; k < 2; ++k) make_dataset(tiny(dir.path("p" + std::to_string(k)), std::to_string(k) + "/2"));
  auto other = tiny(dir.path("seed"), "1/2");
  other.seed = 10;
  make_dataset(other);
  make_dataset(tiny(dir.path("third"), "1/3"));
  make_dataset(tiny(dir.path("whole")));
  const std::string out = dir.path("out");
  expect_mentions(error_of([&] { merge_datasets(out, {dir.path("p0")}); }), {"shard 1/2 is missing", "1 of 2 parts"});
  expect_mentions(error_of([&] { merge_datasets(out, {dir.path("p0"), dir.path("p0")}); }),
                  {"shard 0/2 is given twice"});
  expect_mentions(error_of([&] { merge_datasets(out, {dir.path("p0"), dir.path("seed")}); }),
                  {dir.path("seed"), "made with other settings"});
  expect_mentions(error_of([&] { merge_datasets(out, {dir.path("p0"), dir.path("third")}); }),
                  {"is shard 1/3", "share N"});
  expect_mentions(error_of([&] { merge_datasets(out, {dir.path("whole")}); }), {"is a whole dataset"});
  expect_mentions(error_of([&] { merge_datasets(out, {dir.path("nothing")}); }), {"shard.yaml' does not exist"});
  fs::remove_all(dir.path("p1/samples/000003"));
  expect_mentions(error_of([&] { merge_datasets(out, {dir.path("p0"), dir.path("p1")}); }),
                  {"samples/000003' is missing"});
  EXPECT_FALSE(fs::exists(out + "/dataset.yaml")) << "nothing merged";
  expect_mentions(error_of([&] { merge_datasets(dir.path("whole"), {dir.path("p0")}); }),
                  {"already holds a dataset"});
  // A part is not overwritten by accident either.
  expect_mentions(error_of([&] { make_dataset(tiny(dir.path("p0"), "0/2")); }), {"shard.yaml' exists"});
}

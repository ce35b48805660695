// The split rule every rafare writer shares (split_sizes, write_splits): the
// default 80 / 10 / 10, a holdout fraction, and its limits.
#include "rafare/dataset/sample_folders.h"

#include <gtest/gtest.h>

#include <array>
#include <fstream>
#include <string>
#include <vector>

#include "tests/expect_error.h"
#include "tests/temp_dir.h"

using namespace rafare::dataset;
using rafare::testing::error_of;
using rafare::testing::expect_mentions;

namespace {

std::vector<std::string> lines(const std::string& path) {
  std::ifstream f(path);
  std::vector<std::string> out;
  for (std::string l; std::getline(f, l);) out.push_back(l);
  return out;
}

}  // namespace

TEST(SplitSizes, TheDefaultIsEightyTenTen) {
  EXPECT_EQ(split_sizes(720), (std::array<int, 3>{576, 72, 72}));
  EXPECT_EQ(split_sizes(960), (std::array<int, 3>{768, 96, 96}));
  EXPECT_EQ(split_sizes(40), (std::array<int, 3>{32, 4, 4}));
  EXPECT_EQ(split_sizes(7), (std::array<int, 3>{5, 1, 1}));
  EXPECT_EQ(split_sizes(2), (std::array<int, 3>{2, 0, 0}));
  EXPECT_EQ(split_sizes(720), split_sizes(720, kDefaultHoldout));
}

TEST(SplitSizes, AHoldoutSetsTheValAndTestFraction) {
  EXPECT_EQ(split_sizes(960, 0.05), (std::array<int, 3>{864, 48, 48}));
  EXPECT_EQ(split_sizes(100, 0.25), (std::array<int, 3>{50, 25, 25}));
  EXPECT_EQ(split_sizes(20, 0.01), (std::array<int, 3>{18, 1, 1}));  // at least one each
  // at most (count - 1) / 2 each, so that one sample is left to train on
  EXPECT_EQ(split_sizes(4, 0.4), (std::array<int, 3>{2, 1, 1}));
  EXPECT_EQ(split_sizes(5, 0.4), (std::array<int, 3>{1, 2, 2}));
  for (const int n : {3, 4, 5, 6, 9, 10, 11, 100, 1001})
    for (const double h : {0.01, 0.05, 0.1, 0.2, 0.3, 0.4}) {
      const auto s = split_sizes(n, h);
      EXPECT_EQ(s[0] + s[1] + s[2], n) << n << " " << h;
      EXPECT_GE(s[0], 1) << n << " " << h;
      EXPECT_EQ(s[1], s[2]) << n << " " << h;
      EXPECT_GE(s[2], 1) << n << " " << h;
    }
}

TEST(SplitSizes, AHoldoutOutOfRangeIsRefusedNamingIt) {
  for (const double h : {0.0, -0.1, 0.41, 0.5, 1.0})
    expect_mentions(error_of([&] { split_sizes(100, h); }), {"split holdout", "(0, 0.4]"});
  EXPECT_EQ(holdout_error(0.05, "--holdout"), "");
  expect_mentions(holdout_error(0.5, "make-dataset: --holdout"), {"make-dataset: --holdout 0.5", "(0, 0.4]"});
}

TEST(WriteSplits, TheLastIdsByIndexAreTestAndValBeforeThem) {
  rafare::testing::TempDir dir("rafare_splits");
  std::vector<std::string> ids;
  for (int i = 0; i < 20; ++i) ids.push_back("s" + std::to_string(i));
  EXPECT_EQ(write_splits(dir.path("a"), ids, 0.15), (std::array<int, 3>{14, 3, 3}));
  EXPECT_EQ(lines(dir.path("a/splits/test.txt")), (std::vector<std::string>{"s17", "s18", "s19"}));
  EXPECT_EQ(lines(dir.path("a/splits/val.txt")), (std::vector<std::string>{"s14", "s15", "s16"}));
  EXPECT_EQ(lines(dir.path("a/splits/train.txt")).size(), 14u);
  EXPECT_EQ(lines(dir.path("a/splits/train.txt")).back(), "s13");
}

#include "rafare/benchmark/results_table.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "rafare/core/error.h"

namespace rafare::benchmark {
namespace {

ImageResult ok(const std::string& method, const std::string& id, double yaw, double cd, double mne, double cr) {
  ImageResult r;
  r.method = method;
  r.id = id;
  r.yaw = yaw;
  r.bin = wild_pose_bin(yaw);
  r.success = true;
  r.cd = cd;
  r.mne = mne;
  r.cr = cr;
  return r;
}

ImageResult failed(const std::string& method, const std::string& id, double yaw) {
  ImageResult r;
  r.method = method;
  r.id = id;
  r.yaw = yaw;
  r.bin = wild_pose_bin(yaw);
  r.cd = r.mne = r.cr = std::numeric_limits<double>::quiet_NaN();
  r.note = "no mesh, \"empty\"";
  return r;
}

TEST(ResultsTable, PoseBins) {
  EXPECT_EQ(wild_pose_bin(0), 0);
  EXPECT_EQ(wild_pose_bin(-5), 0);
  EXPECT_EQ(wild_pose_bin(5.1), 1);
  EXPECT_EQ(wild_pose_bin(-30), 1);
  EXPECT_EQ(wild_pose_bin(45), 2);
  EXPECT_EQ(wild_pose_bin(-89), 3);
  EXPECT_EQ(lab_pose_bin(0), 0);
  EXPECT_EQ(lab_pose_bin(8), 1);
  EXPECT_EQ(lab_pose_bin(10), 2);
  EXPECT_THROW(lab_pose_bin(11), Error);
}

// A missing prediction counts against Succ. and not in the means.
TEST(ResultsTable, SummaryMeansOverSuccessesAndSuccessRate) {
  const std::vector<ImageResult> rs = {ok("net", "a", 2, 1.0, 0.1, 0.9), ok("net", "b", 3, 3.0, 0.3, 0.7),
                                       failed("net", "c", 40), ok("net", "d", 70, 2.0, 0.2, 0.8),
                                       ok("mean", "a", 2, 4.0, 0.4, 1.0)};
  const auto rows = summarize(rs, wild_pose_layout());
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[0].method, "net");
  EXPECT_DOUBLE_EQ(rows[0].bins[0].cd, 2.0);
  EXPECT_DOUBLE_EQ(rows[0].bins[0].mne, 0.2);
  EXPECT_DOUBLE_EQ(rows[0].bins[0].cr, 0.8);
  EXPECT_EQ(rows[0].bins[1].images, 0);
  EXPECT_EQ(rows[0].bins[2].images, 1);
  EXPECT_TRUE(std::isnan(rows[0].bins[2].cd));
  EXPECT_DOUBLE_EQ(rows[0].all.cd, 2.0);
  EXPECT_DOUBLE_EQ(rows[0].success_rate, 0.75);
  EXPECT_DOUBLE_EQ(rows[1].success_rate, 1.0);

  const std::string md = summary_markdown(rows, wild_pose_layout());
  EXPECT_NE(md.find("| net | 2.00 | 0.200 | 80.0 | - | - | - | - | - | - | 2.00 | 0.200 | 80.0 | 2.00 | 0.200 | 80.0 | 75.0 |"),
            std::string::npos)
      << md;
  const std::string tex = summary_latex(rows, wild_pose_layout());
  EXPECT_NE(tex.find("\\multicolumn{3}{c}{$\\pm$5$^\\circ$}"), std::string::npos) << tex;
  EXPECT_NE(tex.find("net & 2.00 & 0.200 & 80.0"), std::string::npos) << tex;
  const std::string csv = results_csv(rs, wild_pose_layout());
  EXPECT_NE(csv.find("net,c,\xC2\xB1" "60\xC2\xB0,40.00,0,-,-,-,0,0,0,\"no mesh, \"\"empty\"\"\""), std::string::npos)
      << csv;
  const std::string sum = summary_csv(rows, wild_pose_layout());
  EXPECT_NE(sum.find("mean,4.000000,0.400000,100.0000,-,-,-"), std::string::npos) << sum;
}

// summary.csv keeps the means that the tables round: a mean of 1.2345679 mm
// is 1.234568 there and 1.23 in Markdown, so that scripts compare and divide
// the means themselves (two rows 0.004 mm apart are one figure in the table).
// A bin whose only image failed has no mean: "-", as a bin without images.
TEST(ResultsTable, SummaryCsvKeepsTheMeansTheTablesRound) {
  const std::vector<ImageResult> rs = {ok("net", "a", 2, 1.2, 0.06, 0.5), ok("net", "b", 70, 1.26913578, 0.0612346,
                                                                             0.5123456),
                                       failed("net", "c", 40)};
  const auto rows = summarize(rs, wild_pose_layout());
  const std::string sum = summary_csv(rows, wild_pose_layout());
  EXPECT_NE(sum.find("\nnet,1.200000,0.060000,50.0000,-,-,-,-,-,-,1.269136,0.061235,51.2346,"
                     "1.234568,0.060617,50.6173,66.6667\n"),
            std::string::npos)
      << sum;
  EXPECT_NE(summary_markdown(rows, wild_pose_layout()).find("| 1.23 | 0.061 | 50.6 | 66.7 |"), std::string::npos);
}

TEST(ResultsTable, BadBinIsAnError) {
  ImageResult r = ok("net", "a", 2, 1, 1, 1);
  r.bin = 7;
  EXPECT_THROW(summarize({r}, wild_pose_layout()), Error);
}

}  // namespace
}  // namespace rafare::benchmark

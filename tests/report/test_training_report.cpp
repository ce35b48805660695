// The training report from a work dir as the trainer leaves it: records read
// back (a torn last line left out), the ETA from the logged totals, a chart
// per loss and stage with a line per run, and the newest validation meshes.
#include "rafare/report/training_report.h"

#include <gtest/gtest.h>

#include "rafare/core/atomic_file.h"
#include "rafare/core/error.h"
#include "tests/temp_dir.h"

using namespace rafare;
using namespace rafare::report;

namespace {

size_t count(const std::string& text, const std::string& what) {
  size_t n = 0;
  for (size_t p = text.find(what); p != std::string::npos; p = text.find(what, p + 1)) ++n;
  return n;
}

// Two stages of 100 iterations logged every 50, a validation, a torn line.
void fake_run(const rafare::testing::TempDir& d, const std::string& name, double scale) {
  std::string jsonl;
  for (int it : {50, 100})
    jsonl += "{\"kind\":\"train\",\"stage\":\"base\",\"iter\":" + std::to_string(it) + ",\"stage_iter\":" +
             std::to_string(it) + ",\"stage_max_iters\":100,\"total_iters\":200,\"lr\":0.001,\"time\":0.5,"
             "\"losses\":{\"loss\":" + std::to_string(scale / it) + "}}\n";
  jsonl += "{\"kind\":\"val\",\"stage\":\"base\",\"iter\":100,\"metrics\":{\"sdf_l1\":0.02}}\n";
  jsonl += "{\"kind\":\"train\",\"stage\":\"fine\",\"iter\":150,\"stage_iter\":50,\"stage_max_iters\":100,"
           "\"total_iters\":200,\"lr\":0.001,\"time\":2.0,\"losses\":{\"loss\":0.5}}\n";
  jsonl += "{\"kind\":\"train\",\"stage\":\"fi";  // killed mid-write
  d.write(name + "/logs/metrics.jsonl", jsonl);
  d.write(name + "/config.yaml", "train: {base: {batch_size: 4}}\n");
  d.write(name + "/meshes/base_iter50_000001.ply", "ply\n");
  d.write(name + "/meshes/base_iter100_000001.ply", "ply\n");
  d.write(name + "/meshes/base_iter100_000002.ply", "ply\n");
}

}  // namespace

TEST(TrainingReport, ReadsTheRunAsTheTrainerLeavesIt) {
  rafare::testing::TempDir d("rafare_training_report");
  fake_run(d, "a", 1.0);
  const TrainingRun r = read_training_run(d.path("a"));
  EXPECT_EQ(r.name, "a");
  ASSERT_EQ(r.train.size(), 3u);
  EXPECT_EQ(r.skipped_lines, 1);
  EXPECT_EQ(r.train[2].stage, "fine");
  EXPECT_EQ(r.train[2].stage_iter, 50);
  EXPECT_DOUBLE_EQ(r.train[0].losses.at("loss"), 0.02);
  ASSERT_EQ(r.val.size(), 1u);
  EXPECT_DOUBLE_EQ(r.val[0].metrics.at("sdf_l1"), 0.02);
  EXPECT_EQ(r.latest_meshes, (std::vector<std::string>{"meshes/base_iter100_000001.ply", "meshes/base_iter100_000002.ply"}));
  // 50 iterations left at the fine stage's 2 s/it.
  EXPECT_EQ(eta_text(r), "about 00:01:40 left (50 iterations at 2 s/it)");
  EXPECT_THROW(read_training_run(d.path("nowhere")), Error);
}

TEST(TrainingReport, TwoRunsShareEachChartWithALineEach) {
  rafare::testing::TempDir d("rafare_training_report_two");
  fake_run(d, "a", 1.0);
  fake_run(d, "b", 2.0);
  const std::string html = training_report_html({read_training_run(d.path("a")), read_training_run(d.path("b"))}, {});
  EXPECT_EQ(count(html, "<tr data-run="), 2u);
  // base: loss, LR, validation sdf_l1; fine: loss, LR.
  EXPECT_EQ(count(html, "<svg class=\"chart\""), 5u);
  EXPECT_EQ(count(html, "<polyline data-series=\"a\""), 5u);
  EXPECT_EQ(count(html, "<polyline data-series=\"b\""), 5u);
  EXPECT_NE(html.find("1 line(s) of logs/metrics.jsonl could not be read"), std::string::npos);
  EXPECT_NE(html.find("batch_size: 4"), std::string::npos) << "the resolved config is in the page";
  EXPECT_NE(html.find("No 3D viewer"), std::string::npos);
}

TEST(TrainingReport, WritesThePageAndEachNewestMeshsScript) {
  rafare::testing::TempDir d("rafare_training_report_write");
  fake_run(d, "a", 1.0);
  for (const char* f : {"build/three.min.js", "examples/js/controls/OrbitControls.js", "examples/js/loaders/PLYLoader.js"})
    d.write(std::string("three/") + f, "//\n");
  const TrainingReportOptions o = write_training_report({d.path("a")}, d.path("a/report.html"), d.path("three"));
  EXPECT_TRUE(o.viewer) << o.viewer_note;
  ASSERT_EQ(o.mesh_scripts.size(), 1u);
  EXPECT_EQ(o.mesh_scripts[0].size(), 2u);
  const std::string js = read_file(d.path("a/" + o.mesh_scripts[0].at("meshes/base_iter100_000001.ply")));
  EXPECT_NE(js.find("rafareAddMeshes(\"a/meshes/base_iter100_000001.ply\", {\"mesh\": \"cGx5Cg==\"});"),
            std::string::npos)
      << js;
  EXPECT_EQ(count(read_file(d.path("a/report.html")), "<button data-mesh="), 2u);
}

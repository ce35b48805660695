// report.html's parts: base64 (RFC 4648 vectors), the embedded meshes round
// trip through PLY, the summary table and the per-bin plot carry every
// method, and the page has a row per image with each method's numbers.
#include "rafare/benchmark/evaluation_report.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <regex>

#include "rafare/core/error.h"
#include "rafare/geometry/mesh_io.h"
#include "tests/temp_dir.h"

using namespace rafare;
using namespace rafare::benchmark;

namespace {

std::string unbase64(const std::string& s) {
  std::string out;
  int bits = 0, value = 0;
  for (char c : s) {
    if (c == '=') break;
    const char* table = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    value = value * 64 + static_cast<int>(std::strchr(table, c) - table);
    bits += 6;
    if (bits >= 8) {
      bits -= 8;
      out += static_cast<char>((value >> bits) & 255);
    }
  }
  return out;
}

size_t count(const std::string& text, const std::string& what) {
  size_t n = 0;
  for (size_t p = text.find(what); p != std::string::npos; p = text.find(what, p + 1)) ++n;
  return n;
}

ImageResult result(const std::string& method, const std::string& id, int bin, double cd, bool success = true) {
  ImageResult r;
  r.method = method, r.id = id, r.bin = bin, r.success = success;
  r.cd = success ? cd : NAN, r.mne = success ? 0.05 : NAN, r.cr = success ? 0.9 : NAN;
  if (!success) r.note = "no prediction";
  return r;
}

}  // namespace

TEST(EvaluationReport, TheViewersMeshesAreThePlyOfEachMesh) {
  geometry::TriangleMesh gt, pred;
  gt.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  gt.faces = {{0, 1, 2}};
  pred = gt;
  pred.vertices[2].z() = 0.5;
  pred.colors = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  const std::string js = viewer_mesh_script("000147", gt, {{"rafare", pred}});
  std::smatch m;
  ASSERT_TRUE(std::regex_search(js, m, std::regex(R"re(rafareAddMeshes\("000147", \{"ground_truth":"([^"]+)","predictions":\{"rafare":"([^"]+)"\}\}\);)re")))
      << js;
  EXPECT_EQ(unbase64(m[1].str()), geometry::ply_bytes(gt));
  EXPECT_EQ(unbase64(m[2].str()), geometry::ply_bytes(pred));
  rafare::testing::TempDir dir("rafare_report_ply");
  std::ofstream(dir.path("p.ply"), std::ios::binary) << unbase64(m[2].str());
  const geometry::TriangleMesh back = geometry::read_mesh(dir.path("p.ply"));
  EXPECT_EQ(back.faces, pred.faces);
  ASSERT_EQ(back.colors.size(), 3u);
  EXPECT_FLOAT_EQ(back.colors[1].y(), 1.0f);
  EXPECT_FLOAT_EQ(static_cast<float>(back.vertices[2].z()), 0.5f);
}

TEST(EvaluationReport, ThePageHasARowPerImageAndEachMethodsNumbers) {
  EvaluationReport rep;
  rep.title = "a <test> split";
  rep.methods = {"rafare", "mean shape"};
  TableLayout layout{"by |yaw|", {"0-5", "5-30"}};
  rep.results = {result("rafare", "a", 0, 1.5), result("mean shape", "a", 0, 2.5), result("rafare", "b", 1, 1.25),
                 result("mean shape", "b", 1, 3.0, false)};
  rep.tables = {{layout, summarize(rep.results, layout)}};
  rep.images = {{"a", 3.0, {"renders/a/input.png", "renders/a/ground_truth.png", {"renders/a/rafare.png", ""}, {}}, true},
                {"b", -20.0, {}, false}};
  rep.viewer = true;
  const std::string html = evaluation_report_html(rep);
  EXPECT_EQ(count(html, "<tr data-id="), 2u);
  EXPECT_NE(html.find("data-cd0=\"1.5000\""), std::string::npos);
  EXPECT_NE(html.find("data-cd1=\"\""), std::string::npos) << "a failure sorts last";
  EXPECT_NE(html.find("failed: no prediction"), std::string::npos);
  EXPECT_EQ(count(html, "data-view=\""), 1u) << "only a row with meshes opens the viewer";
  EXPECT_NE(html.find("a &lt;test&gt; split"), std::string::npos) << "text is escaped";
  EXPECT_NE(html.find("<script src=\"report_files/three.min.js\"></script>"), std::string::npos);
  EXPECT_NE(html.find("<table class=\"summary\">"), std::string::npos);
  EXPECT_EQ(count(html, "<polyline"), 2u) << "a line per method in the per-bin plot";
  // No network: every src and href is relative.
  EXPECT_EQ(html.find("http://"), html.find("http://www.w3.org/2000/svg"));
  EXPECT_EQ(html.find("https://"), std::string::npos);
  rep.results.push_back(result("other", "a", 0, 1.0));
  EXPECT_THROW(evaluation_report_html(rep), Error);
}

TEST(EvaluationReport, TheBinPlotPlacesEachMeanOnItsAxis) {
  TableLayout layout{"by |yaw|", {"0-5", "5-30", "30-60"}};
  const std::vector<ImageResult> results{result("m", "a", 0, 2.0), result("m", "b", 2, 4.0)};
  const std::string svg = bin_plot_svg({layout, summarize(results, layout)}, 560, 300);
  // Axis top 5 mm (the round value above 4 x 1.05); plot area y from 16 to 260.
  EXPECT_NE(svg.find(">5</text>"), std::string::npos) << svg;
  EXPECT_EQ(count(svg, "<circle"), 2u) << "the empty bin has no point";
  EXPECT_NE(svg.find("cy=\"162.4\""), std::string::npos) << svg;  // 16 + 244 (1 - 2/5)
  EXPECT_NE(svg.find("cy=\"64.8\""), std::string::npos) << svg;   // 16 + 244 (1 - 4/5)
}

TEST(EvaluationReport, ViewerScriptsAreCopiedOrTheReasonIsGiven) {
  rafare::testing::TempDir dir("rafare_report_three");
  EXPECT_NE(report::copy_viewer_scripts(dir.path("nowhere"), dir.path("files")).find("libjs-three"), std::string::npos);
  for (const char* f : {"build/three.min.js", "examples/js/controls/OrbitControls.js", "examples/js/loaders/PLYLoader.js"})
    dir.write(std::string("three/") + f, std::string("// ") + f + "\n");
  EXPECT_EQ(report::copy_viewer_scripts(dir.path("three"), dir.path("files")), "");
  std::ifstream in(dir.path("files/PLYLoader.js"));
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, "// examples/js/loaders/PLYLoader.js");
}

#pragma once
// report.html of `rafare evaluate`: one page that opens from its folder with
// no network and no server (file://), laid out as the paper's Figures 5-7 and
// tables are read:
//   - the summary tables (every method and the mean-shape row) and, as SVG,
//     CD per pose bin, a line per method;
//   - a row per image, sortable by yaw and by each method's CD, MNE and CR:
//     input, ground truth, each method's shaded render and heatmap, numbers;
//   - a 3D viewer (three.js, copied next to the page from Debian's
//     libjs-three): prediction with its heatmap colours and ground truth, side
//     by side or overlaid, one camera for both (orbit, zoom, pan).
// The viewer's meshes are binary PLY (what three.js's PLYLoader reads)
// embedded base64 in one script per image, report_files/meshes/<id>.js, loaded
// when its row is opened: browsers refuse to fetch files from a file:// page,
// but run the scripts it names.
//
// Paths in these structs are relative to the report's folder. The page's
// script exposes window.rafareReport: ready (true once set up), sort(key,
// method), openViewer(row, method) -> Promise (resolves once drawn),
// frames (frames drawn); the browser test (tests/report) drives it.
#include <string>
#include <utility>
#include <vector>

#include "rafare/benchmark/evaluation_suite.h"
#include "rafare/benchmark/results_table.h"
#include "rafare/geometry/triangle_mesh.h"
#include "rafare/report/html.h"

namespace rafare::benchmark {

// One image's pictures ("" where there is none).
struct ReportPanels {
  std::string input, ground_truth;
  std::vector<std::string> shaded, heat;  // per method, in EvaluationReport::methods order
};

struct ReportImage {
  std::string id;
  double yaw = 0;       // degrees
  ReportPanels panels;
  bool has_meshes = false;  // report_files/meshes/<id>.js was written
};

struct EvaluationReport {
  std::string title;                  // e.g. "embedded test split"
  std::vector<std::string> methods;   // column order (the mean shape last)
  std::vector<SuiteTable> tables;     // summarize_suite
  std::vector<ImageResult> results;   // every (method, image)
  std::vector<ReportImage> images;    // row order
  bool viewer = false;                // report_files/ has three.js (report::copy_viewer_scripts)
  std::string viewer_note;            // why there is no viewer, shown in the page
  double heat_max = 10;               // mm at the red end of the heatmaps
};

// The page. Throws rafare::Error when a result names a method or image the
// report does not list.
std::string evaluation_report_html(const EvaluationReport& report);

// report_files/meshes/<id>.js for the viewer: the ground truth and each
// method's heat mesh (vertex colours), all in one frame (the heat meshes' mm
// frame: the benchmark's depth-map meshes posed back by the head rotation).
std::string viewer_mesh_script(const std::string& id, const geometry::TriangleMesh& ground_truth,
                               const std::vector<std::pair<std::string, geometry::TriangleMesh>>& predictions);

// CD (mm) by pose bin, one line per method, as an inline SVG (width x height px).
std::string bin_plot_svg(const SuiteTable& table, int width = 560, int height = 300);

}  // namespace rafare::benchmark

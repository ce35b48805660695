#pragma once
// Pieces of the HTML reports (the evaluation's report.html, the training
// report): escaping, base64 for embedded files, and SVG line charts, so that
// a page is one self-contained file with no network.
#include <string>
#include <vector>

namespace rafare::report {

// &, <, >, " and ' as HTML entities.
std::string html_escape(const std::string& s);

// RFC 4648 base64 of `bytes`.
std::string base64(const std::string& bytes);

struct ChartSeries {
  std::string name;                 // legend entry
  std::vector<double> x, y;         // same length; non-finite y values are gaps
};

struct ChartOptions {
  std::string title;                // <title> and the caption above the plot
  std::string x_label, y_label;
  int width = 560, height = 300;    // px
  bool log_y = false;               // a log10 axis (values <= 0 dropped)
};

// One polyline per series (distinct colours, a legend on the right), axes with
// round ticks; an empty chart says "no data".
std::string line_chart_svg(const std::vector<ChartSeries>& series, const ChartOptions& options);

// Copies three.min.js, OrbitControls.js and PLYLoader.js from a libjs-three
// folder (Debian: /usr/share/javascript/three) into `report_files_dir`, for a
// page's 3D viewer. Returns "" on success, else why not (the file it missed).
std::string copy_viewer_scripts(const std::string& three_dir, const std::string& report_files_dir);

// The colour line_chart_svg gives series i ("#1f77b4", ...; 8, then repeating).
const char* series_color(size_t i);

}  // namespace rafare::report

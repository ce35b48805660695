#pragma once
// Per-image results of the benchmark protocol and the paper-style summary
// tables (Tables 1 and 2 of the paper, the FaceScape benchmark's
// export_table): pose bins as columns, CD (mm) / MNE (rad) / CR (%) per bin,
// then the success rate, one row per method.
#include <string>
#include <vector>

namespace rafare::benchmark {

struct ImageResult {
  std::string method;   // row of the table ("rafare", "mean shape", ...)
  std::string id;       // image id
  int bin = 0;          // index into TableLayout::bins
  double yaw = 0;       // degrees (informational)
  bool success = false; // a mesh was produced, loaded and shares cells with the ground truth
  double cd = 0, mne = 0, cr = 0;  // mm, rad, fraction; NaN unless success
  int common_cells = 0, gt_cells = 0;
  double depth_offset = 0;
  std::string note;     // why it failed, empty on success
};

struct TableLayout {
  std::string title;                // caption
  std::vector<std::string> bins;    // column group names, e.g. "±5°"
};

// The pose bins of FaceScape-wild (Table 1), used for the embedded data too:
// |yaw| in [0, 5], (5, 30], (30, 60], (60, 90] degrees.
TableLayout wild_pose_layout();
int wild_pose_bin(double yaw_degrees);
// FaceScape-lab (Table 2): views 0 (0°), 1-8 (30°), 9-10 (60°).
TableLayout lab_pose_layout();
int lab_pose_bin(int view);

struct SummaryCell {
  int images = 0, successes = 0;
  double cd = 0, mne = 0, cr = 0;  // means over successes; NaN when none
};
struct SummaryRow {
  std::string method;
  std::vector<SummaryCell> bins;   // per bin
  SummaryCell all;
  double success_rate = 0;         // successes / images over all bins, in [0, 1]
};

// Rows in order of first appearance of each method.
std::vector<SummaryRow> summarize(const std::vector<ImageResult>& results, const TableLayout& layout);

// Per-image CSV (header: method,id,bin,yaw,success,cd_mm,mne_rad,cr_percent,
// common_cells,gt_cells,depth_offset,note); a bin outside the layout prints "-".
std::string results_csv(const std::vector<ImageResult>& results, const TableLayout& layout);
// The summary as CSV, Markdown and LaTeX (booktabs); a bin without a successful
// image (none there, or all failed) shows "-" (fmt prints no NaN).
// The CSV is for scripts: CD and MNE to 6 decimals, CR and Succ. (in %) to 4;
// Markdown, LaTeX and HTML round for reading (CD 2 decimals, MNE 3, CR 1).
std::string summary_csv(const std::vector<SummaryRow>& rows, const TableLayout& layout);
std::string summary_markdown(const std::vector<SummaryRow>& rows, const TableLayout& layout);
std::string summary_latex(const std::vector<SummaryRow>& rows, const TableLayout& layout);
// The same as an HTML <table class="summary"> with the layout's title as its
// caption (text escaped).
std::string summary_html(const std::vector<SummaryRow>& rows, const TableLayout& layout);


}  // namespace rafare::benchmark

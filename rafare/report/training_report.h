#pragma once
// The training report: one HTML page for one or more work dirs, from what the
// trainer writes there (logs/metrics.jsonl, config.yaml, meshes/), opened
// from its folder with no network (file://). Written by `rafare report
// --work-dir A [--work-dir B ...] [--out F.html]` and by the trainer itself
// at each validation (<work_dir>/report.html). Several runs share each chart's
// axes, a line per run, as an ablation is read.
//
// The page: per run its stage, iteration, time per iteration and ETA, its
// last losses and validation metrics; per stage a chart of each loss and of
// the LR against the stage's iteration, and of each validation metric; each
// run's resolved config; its latest validation meshes in a three.js viewer
// (as the evaluation report, evaluation_report.h: three.js copied into
// report_files/, each mesh a base64 PLY script in report_files/meshes/).
#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace rafare::report {

struct TrainRecord {           // a "train" line of metrics.jsonl
  std::string stage;
  int64_t iter = 0;            // global, completed iterations
  int64_t stage_iter = 0;      // within the stage
  int64_t stage_max_iters = -1, total_iters = -1;  // -1 in logs written before they were recorded
  double lr = 0;
  double seconds_per_iter = 0;
  std::map<std::string, double> losses;
};

struct ValRecord {             // a "val" line
  std::string stage;
  int64_t iter = 0;
  std::map<std::string, double> metrics;
};

struct TrainingRun {
  std::string work_dir, name;  // name: the folder's name
  std::string config_yaml;     // config.yaml, "" where absent
  std::vector<TrainRecord> train;
  std::vector<ValRecord> val;
  // The newest validation meshes (meshes/<stage>_iter<N>_<id>.ply of the
  // largest N), paths relative to work_dir.
  std::vector<std::string> latest_meshes;
  int skipped_lines = 0;       // lines of metrics.jsonl that do not parse (a torn last line)
};

// Reads a work dir. Throws rafare::Error naming the folder when it has no
// logs/metrics.jsonl.
TrainingRun read_training_run(const std::string& work_dir);

// "about 01:02:03 left (1234 iterations at 3.02 s/it)", "done", or "?" when
// the log does not say how many iterations the run has.
std::string eta_text(const TrainingRun& run);

struct TrainingReportOptions {
  bool viewer = false;                 // report_files/ has three.js
  std::string viewer_note;             // why not, when not
  // Mesh scripts written next to the page, by run index and mesh path.
  std::vector<std::map<std::string, std::string>> mesh_scripts;
};

// The page (rafare::report::html pieces; the viewer's script names
// report_files/three.min.js etc. when options.viewer).
std::string training_report_html(const std::vector<TrainingRun>& runs, const TrainingReportOptions& options);

// Reads each work dir, copies three.js from `three_js_dir` (when there),
// writes the latest validation meshes' scripts and the page at `out_html`,
// every file atomically. Returns the options it used (viewer or why not).
TrainingReportOptions write_training_report(const std::vector<std::string>& work_dirs, const std::string& out_html,
                                            const std::string& three_js_dir = "/usr/share/javascript/three");

}  // namespace rafare::report

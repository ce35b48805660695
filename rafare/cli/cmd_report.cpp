// `rafare report`: the training report of one or more work dirs
// (rafare/report/training_report.h).
#include <CLI/CLI.hpp>

#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "rafare/cli/command.h"
#include "rafare/core/error.h"
#include "rafare/report/training_report.h"

namespace fs = std::filesystem;

namespace {

int run_report(int argc, char** argv) {
  CLI::App app(
      "Write the training report of a run, or of several on the same axes: loss, LR and validation curves per\n"
      "stage, time per iteration and ETA, the resolved configs and the newest validation meshes in a 3D viewer.\n"
      "  rafare report --work-dir experiments/demo                       # experiments/demo/report.html\n"
      "  rafare report --work-dir experiments/a --work-dir experiments/b --out compare.html",
      argv[0]);
  std::vector<std::string> work_dirs;
  std::string out, three_js = "/usr/share/javascript/three";
  app.add_option("--work-dir", work_dirs, "a training run's folder (logs/metrics.jsonl); repeat to compare")->required();
  app.add_option("--out", out, "the page (default: <the first work dir>/report.html)");
  app.add_option("--three-js", three_js, "three.js folder (Debian's libjs-three) copied next to the page")
      ->capture_default_str();
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  if (out.empty()) out = (fs::path(work_dirs.front()) / "report.html").string();
  if (fs::path(out).extension() != ".html") throw rafare::Error("--out '" + out + "': expected a .html file");
  const auto options = rafare::report::write_training_report(work_dirs, out, three_js);
  std::printf("wrote %s (%zu run(s)%s)\n", out.c_str(), work_dirs.size(),
              options.viewer ? "" : ("; no 3D viewer: " + options.viewer_note).c_str());
  return 0;
}

}  // namespace

RAFARE_COMMAND(report, "training report (HTML) of one or more work dirs: curves, ETA, configs, validation meshes",
               run_report);

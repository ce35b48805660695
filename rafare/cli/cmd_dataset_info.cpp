// rafare dataset-info DIR: what a dataset folder holds.
#include <CLI/CLI.hpp>

#include <cstdio>

#include "rafare/cli/command.h"
#include "rafare/dataset/summary.h"

namespace {

int run_dataset_info(int argc, char** argv) {
  std::string root;
  CLI::App app{"Summarise a dataset folder (layout: datasets/README.md)", argv[0]};
  app.add_option("dir", root, "dataset folder")->required();
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  std::fputs(rafare::dataset::summarize_dataset(root).c_str(), stdout);
  return 0;
}

}  // namespace

RAFARE_COMMAND_NAMED(dataset_info, "dataset-info", "summarise a dataset folder", run_dataset_info);

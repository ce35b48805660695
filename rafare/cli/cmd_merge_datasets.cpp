// rafare merge-datasets OUT PART...: joins the parts of a dataset made with
// `make-dataset --shard K/N` or `synthesize --shard K/N` (rafare/dataset/dataset_shard.h).
#include <CLI/CLI.hpp>

#include <cstdio>

#include "rafare/cli/command.h"
#include "rafare/dataset/dataset_shard.h"

namespace {

int run_merge_datasets(int argc, char** argv) {
  std::string out;
  std::vector<std::string> parts;
  bool move = false;
  CLI::App app{"Join the N parts of a dataset made with --shard K/N into the dataset a single run writes", argv[0]};
  app.add_option("out", out, "dataset folder to write (must not hold a dataset.yaml)")->required();
  app.add_option("parts", parts, "the part folders, one per K of 0..N-1, in any order")->required();
  app.add_flag("--move", move, "rename the sample folders out of the parts instead of copying them");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  const auto s = rafare::dataset::merge_datasets(out, parts, move);
  std::printf("merged %d parts, %d samples, into %s\n", s.parts, s.samples, out.c_str());
  return 0;
}

}  // namespace

RAFARE_COMMAND_NAMED(merge_datasets, "merge-datasets", "join the parts of a dataset made with --shard K/N",
                     run_merge_datasets);

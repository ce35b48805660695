// rafare check-dataset: every item of a dataset through the training loader.
#include <CLI/CLI.hpp>
#include <yaml-cpp/yaml.h>

#include <chrono>
#include <cstdio>
#include <filesystem>

#include "rafare/cli/command.h"
#include "rafare/core/error.h"
#include "rafare/data/pair_dataset.h"
#include "rafare/data/pair_loader.h"

namespace {

int run_check_dataset(int argc, char** argv) {
  std::string root;
  int64_t points = 5000;
  size_t workers = 2, batch = 4;
  bool augment = true, skip = false;
  CLI::App app{"Load every item of a dataset through the training loader (rafare/data) and report", argv[0]};
  app.add_option("dir", root, "dataset folder")->required();
  app.add_option("--points", points, "query points per item")->capture_default_str();
  app.add_option("--workers", workers, "loader worker threads")->capture_default_str();
  app.add_option("--batch", batch, "batch size")->capture_default_str();
  app.add_flag("!--no-augment", augment, "load the train split without augmentation");
  app.add_flag("--skip-bad", skip, "skip unreadable samples and list them instead of failing");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  const std::string yaml = (std::filesystem::path(root) / "dataset.yaml").string();
  if (!std::filesystem::exists(yaml)) throw rafare::Error("'" + yaml + "' not found: not a dataset folder");
  const int64_t resolution = YAML::LoadFile(yaml)["resolution"].as<int64_t>();
  for (const char* split : {"train", "val", "test"}) {
    rafare::PairDatasetOptions o(root, split);
    o.resolution(resolution).points_per_item(points).skip_bad_samples(skip);
    o.augment().enabled(augment && std::string(split) == "train");
    rafare::PairDataset ds(o);
    auto loader = rafare::make_data_loader(ds, batch, workers, true, 0);
    const auto t0 = std::chrono::steady_clock::now();
    loader.start_epoch(0);
    size_t items = 0;
    double mask = 0, inside = 0, sdf_abs = 0;
    while (auto b = loader.next()) {
      items += static_cast<size_t>(b->size());
      mask += b->mask.mean().item<double>() * static_cast<double>(b->size());
      inside += (b->sdf < 0).to(torch::kFloat).mean().item<double>() * static_cast<double>(b->size());
      sdf_abs += b->sdf.abs().mean().item<double>() * static_cast<double>(b->size());
    }
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const double n = std::max<double>(1, static_cast<double>(items));
    std::printf("%-5s %3zu items (%zu skipped) in %.2f s (%.1f items/s): face mask %.1f%% of pixels, "
                "%.1f%% of points inside, mean |sdf| %.4f\n",
                split, items, ds.skipped(), s, items / std::max(s, 1e-9), 100 * mask / n, 100 * inside / n,
                sdf_abs / n);
    for (const auto& bad : ds.skipped_samples()) std::printf("      skipped %s: %s\n", bad.id.c_str(), bad.reason.c_str());
  }
  return 0;
}

}  // namespace

RAFARE_COMMAND_NAMED(check_dataset, "check-dataset", "load every item of a dataset through the training loader",
                     run_check_dataset);

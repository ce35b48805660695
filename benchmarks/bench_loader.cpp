// A training stage's data loader with every PairSample field against the
// fields its step reads (stage_dataset_options: the SDF stages the input and
// the points, the normal nets the image, mask and normal maps), side by side:
// the stage's points, point sources, augmentation, batch and workers of a
// config (default configs/demo.yaml), on its validation split (so the caches
// stay small; the work per item is the training split's).
//
//   bench_loader [--config PATH] [--stage base|fine|normals] [--rounds R] [--epochs E]
//
// Both loaders first run one epoch, which fills the decoded-sample and mesh
// caches as a training run's first epoch does. Each round then times E epochs
// with every field, then E with the stage's, so the two share the machine's
// state; prints
//   all_fields <median> s/batch, <MiB> MiB/batch
//   stage_fields <median> s/batch, <MiB> MiB/batch
//   stage_fields_speedup <median>x (range <min>-<max>x over R rounds)
// Threads: the loader's workers (data.num_workers) and $RAFARE_THREADS or all
// cores for the rest (tools/bench.sh sets 2).
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>
#include <vector>

#include <ATen/Parallel.h>

#include "rafare/core/config.h"
#include "rafare/core/error.h"
#include "rafare/core/rafare_schema.h"
#include "rafare/core/threads.h"
#include "rafare/data/pair_dataset.h"
#include "rafare/data/pair_loader.h"
#include "rafare/engine/train_config.h"
#include "benchmarks/bench_median.h"

namespace {

using Clock = std::chrono::steady_clock;

struct Timed {
  double seconds = 0;
  int64_t batches = 0, bytes = 0;
};

// Epochs [first, first + epochs) of the loader, every batch taken.
Timed run_epochs(rafare::PairDataLoader& loader, int64_t first, int epochs) {
  Timed t;
  const auto start = Clock::now();
  for (int64_t e = first; e < first + epochs; ++e) {
    loader.start_epoch(e);
    while (auto b = loader.next()) {
      ++t.batches;
      t.bytes = b->nbytes();
    }
  }
  t.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  return t;
}

int usage(const char* argv0) {
  std::fprintf(stderr, "usage: %s [--config PATH] [--stage base|fine|normals] [--rounds R] [--epochs E]\n", argv0);
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  std::string config_path = "configs/demo.yaml", stage = "base";
  int rounds = 5, epochs = 4;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--config" && i + 1 < argc) config_path = argv[++i];
    else if (a == "--stage" && i + 1 < argc) stage = argv[++i];
    else if (a == "--rounds" && i + 1 < argc) rounds = std::atoi(argv[++i]);
    else if (a == "--epochs" && i + 1 < argc) epochs = std::atoi(argv[++i]);
    else return usage(argv[0]);
  }
  if (rounds < 1 || epochs < 1 || (stage != "base" && stage != "fine" && stage != "normals")) return usage(argv[0]);
  try {
    const int threads = rafare::set_thread_count(0);
    at::set_num_threads(threads);
    const rafare::Config config = rafare::load_config(config_path, rafare::rafare_schema());
    const rafare::StageConfig sc = rafare::stage_config_from(config, stage);
    rafare::PairDatasetOptions light = rafare::stage_dataset_options(config, sc);
    light.split(config.get_string("data.val_split"));  // the training split's augmentation kept
    rafare::PairDatasetOptions all = light;
    all.fields(rafare::kAllPairFields);
    const auto workers = static_cast<size_t>(config.get_int("data.num_workers"));
    const rafare::PairDataset all_set(all), light_set(light);
    const auto batch = static_cast<size_t>(sc.batch_size);
    rafare::PairDataLoader all_loader = rafare::make_data_loader(all_set, batch, workers, true, 1, true);
    rafare::PairDataLoader light_loader = rafare::make_data_loader(light_set, batch, workers, true, 1, true);
    if (all_loader.batches_per_epoch() == 0)
      throw rafare::Error("train." + stage + ".batch_size = " + std::to_string(sc.batch_size) + " is more than the " +
                          std::to_string(*all_set.size()) + " samples of split '" + light.split() + "' in " +
                          light.root());
    std::printf("threads %d, %zu loader workers, config %s, stage %s: split '%s' (%zu samples), %zu images x %lld "
                "points a batch, uniform %.3g, face columns %s, augmentation %s\n",
                threads, workers, config_path.c_str(), stage.c_str(), light.split().c_str(), *all_set.size(), batch,
                static_cast<long long>(light.points_per_item()), light.uniform_fraction(),
                light.face_columns() ? "on" : "off", light.augment().enabled() ? "on" : "off");
    run_epochs(all_loader, 0, 1);  // fills the caches, as a run's first epoch
    run_epochs(light_loader, 0, 1);
    std::vector<double> a, l, ratio;
    int64_t all_bytes = 0, light_bytes = 0;
    for (int r = 0; r < rounds; ++r) {
      const Timed ta = run_epochs(all_loader, 1 + r * epochs, epochs);
      const Timed tl = run_epochs(light_loader, 1 + r * epochs, epochs);
      a.push_back(ta.seconds / static_cast<double>(ta.batches));
      l.push_back(tl.seconds / static_cast<double>(tl.batches));
      all_bytes = ta.bytes, light_bytes = tl.bytes;
      ratio.push_back(a.back() / l.back());
      std::printf("  round %d: every field %.4f s/batch, the stage's %.4f s/batch (%.2fx)\n", r + 1, a.back(),
                  l.back(), ratio.back());
    }
    const double mib = 1024.0 * 1024.0;
    std::printf("all_fields %.4f s/batch, %.1f MiB/batch\n", bench::median(a), static_cast<double>(all_bytes) / mib);
    std::printf("stage_fields %.4f s/batch, %.1f MiB/batch\n", bench::median(l), static_cast<double>(light_bytes) / mib);
    std::printf("stage_fields_speedup %.2fx (range %.2f-%.2fx over %d rounds)\n", bench::median(ratio),
                *std::min_element(ratio.begin(), ratio.end()), *std::max_element(ratio.begin(), ratio.end()), rounds);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_loader: %s\n", e.what());
    return 1;
  }
  return 0;
}

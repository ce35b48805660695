// rafare make-dataset: the embedded procedural pseudo-pair dataset.
#include <CLI/CLI.hpp>

#include <chrono>
#include <cstdio>
#include <optional>

#include "rafare/cli/command.h"
#include "rafare/core/progress.h"
#include "rafare/dataset/generator.h"

namespace {

int run_make_dataset(int argc, char** argv) {
  rafare::dataset::GeneratorOptions o;
  CLI::App app{"Generate the embedded pseudo 2D&3D pair dataset (layout: datasets/README.md)", argv[0]};
  app.add_option("--out", o.out, "dataset folder")->required();
  app.add_option("--count", o.count, "number of samples")->capture_default_str();
  app.add_option("--resolution", o.resolution, "image size in pixels")->capture_default_str();
  app.add_option("--grid", o.grid, "SDF grid resolution")->capture_default_str();
  app.add_option("--band", o.band, "narrow band |d| < band (cube units)")->capture_default_str();
  app.add_option("--points", o.points, "SDF samples per mesh")->capture_default_str();
  app.add_option("--seed", o.seed, "random seed (same seed, same bytes)")->capture_default_str();
  app.add_option("--holdout", o.holdout,
                 "fraction of the samples in each of the val and test splits, the last ones by index (0.1: 80/10/10)")
      ->capture_default_str();
  app.add_option("--jobs", o.jobs, "samples made in parallel (0 = all cores)")->capture_default_str();
  app.add_option("--subdivision", o.subdivision, "Loop subdivision levels of the head (2: ~30k triangles)")
      ->capture_default_str();
  app.add_option("--max-yaw", o.max_yaw, "yaw range in degrees")->capture_default_str();
  app.add_option("--max-pitch", o.max_pitch, "pitch range in degrees")->capture_default_str();
  app.add_option("--max-roll", o.max_roll, "roll range in degrees")->capture_default_str();
  app.add_flag("--overwrite", o.overwrite, "replace an existing dataset in --out");
  std::string shard = "0/1";
  app.add_option("--shard", shard,
                 "make part K of N (samples i % N == K) and shard.yaml; `rafare merge-datasets` joins the N parts")
      ->capture_default_str();
  bool show_timing = false;
  app.add_flag("--timing", show_timing, "print the time spent per stage");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  o.shard = rafare::dataset::parse_shard(shard);
  const auto t0 = std::chrono::steady_clock::now();
  int made = 0;
  rafare::Progress progress("make-dataset: samples", 0);
  const auto times = rafare::dataset::make_dataset(o, [&](int done, int count) {
    progress.set_total(count);
    progress.advance(done - progress.done());
    made = done;
  });
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("wrote %d samples to %s in %.1f s (%.2f samples/s)%s\n", made, o.out.c_str(), s, made / s,
              o.shard.whole() ? "" : (", part " + o.shard.str() + ": shard.yaml; join the parts with `rafare "
                                      "merge-datasets`").c_str());
  if (show_timing) std::printf("stage times (summed over samples): %s\n", times.to_string().c_str());
  return 0;
}

}  // namespace

RAFARE_COMMAND_NAMED(make_dataset, "make-dataset", "generate the embedded pseudo-pair dataset", run_make_dataset);

// train --config configs/base.yaml [--work-dir D] [--resume [CKPT]] [--load-from CKPT] [key.path=value ...]
//
// Trains the stages a config enables (base -> fine -> normals) into a work dir
// (default experiments/<config name>/): config.yaml (resolved), checkpoints/,
// logs/ (train.log, metrics.jsonl), tb/ (TensorBoard events), meshes/
// (validation reconstructions). Only main catches.
#include <ATen/Parallel.h>
#include <CLI/CLI.hpp>

#include <cstdio>
#include <filesystem>

#include "rafare/core/config.h"
#include "rafare/core/error.h"
#include "rafare/core/rafare_schema.h"
#include "rafare/core/threads.h"
#include "rafare/engine/checkpoint.h"
#include "rafare/engine/rafare_trainer.h"

int main(int argc, char** argv) {
  std::string config_path, work_dir, load_from, resume_path;
  bool resume = false;
  std::vector<std::string> overrides;
  CLI::App app{"Train the RAFaRe hierarchical SDF (stages base -> fine -> normals)", "train"};
  app.add_option("--config", config_path, "config file (YAML, _base_ inheritance)")->required();
  app.add_option("--work-dir", work_dir, "run folder (default: train.work_dir or experiments/<config name>)");
  auto* r = app.add_option("--resume", resume_path, "continue from a checkpoint (default: <work dir>/checkpoints/last)")
                ->expected(0, 1);
  app.add_option("--load-from", load_from, "initialise weights from a checkpoint (fine-tuning; no optimizer state)");
  app.add_option("overrides", overrides, "key.path=value overrides, applied last");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  resume = r->count() > 0;
  try {
    if (!work_dir.empty()) overrides.push_back("train.work_dir=" + work_dir);
    const rafare::Config config = rafare::load_config(config_path, overrides, rafare::rafare_schema());
    const int threads = rafare::set_thread_count(static_cast<int>(config.get_int("runtime.threads")));
    at::set_num_threads(threads);
    rafare::RafareTrainer trainer(config);
    const std::string dir = trainer.options().work_dir;
    std::filesystem::create_directories(dir);
    config.save((std::filesystem::path(dir) / "config.yaml").string());
    std::fprintf(stderr, "train: %s -> %s (%d threads, device %s)\n", config_path.c_str(), dir.c_str(), threads,
                 trainer.device().str().c_str());
    if (!load_from.empty()) {
      const auto report = rafare::load_weights_only(load_from, trainer.checkpoint_modules());
      std::fprintf(stderr, "train: loaded %zu tensors from %s; missing %zu, unexpected %zu\n", report.loaded.size(),
                   load_from.c_str(), report.missing.size(), report.unexpected.size());
      for (const auto& k : report.missing) std::fprintf(stderr, "  missing: %s\n", k.c_str());
      for (const auto& k : report.unexpected) std::fprintf(stderr, "  unexpected: %s\n", k.c_str());
    }
    if (resume) {
      const std::string from = trainer.resume(resume_path.empty() ? "last" : resume_path);
      std::fprintf(stderr, "train: resuming from %s\n", from.c_str());
    }
    trainer.train();
    std::fprintf(stderr, "train: done; checkpoints in %s/checkpoints\n", dir.c_str());
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "train: error: %s\n", e.what());
    return 1;
  }
}

// train --config configs/base.yaml [--work-dir D] [--resume [CKPT]] [--load-from CKPT] [key.path=value ...]
//       [--nproc-per-node N [--nnodes M --node-rank K --master-addr HOST --master-port P]] [--threads T]
//
// Trains the stages a config enables (base -> fine -> normals) into a work dir
// (default experiments/<config name>/): config.yaml (resolved), checkpoints/,
// logs/ (train.log, metrics.jsonl), tb/ (TensorBoard events), meshes/
// (validation reconstructions). Only main catches.
//
// Distributed (docs/distributed.md): with --nproc-per-node this process is a
// launcher that starts N workers of this same command; a worker (or a process
// under torchrun or srun) reads its rank from the environment
// (rafare/dist/dist_env.h) and joins the others through c10d. Rank 0 alone
// writes the work dir.
#include <csignal>
#include <ATen/Parallel.h>
#include <CLI/CLI.hpp>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <thread>

#include "rafare/core/atomic_file.h"
#include "rafare/core/config.h"
#include "rafare/core/error.h"
#include "rafare/core/process_memory.h"
#include "rafare/core/rafare_schema.h"
#include "rafare/core/threads.h"
#include "rafare/dist/dist_env.h"
#include "rafare/dist/dist_group.h"
#include "rafare/dist/launcher.h"
#include "rafare/engine/checkpoint.h"
#include "rafare/engine/rafare_trainer.h"
#include "rafare/engine/work_dir_lock.h"

namespace {

// train.memory_check: each stage's estimated peak against what this process
// may still take (train.memory_limit_gib, else the machine's or cgroup's
// available memory, shared by the processes of this machine); the estimates
// go to the terminal and, as stage notes, into logs/.
void check_memory(rafare::RafareTrainer& trainer, const rafare::Config& config, const rafare::dist::DistEnv& env,
                  bool writer) {
  // What may still be taken is read before the probes: their pages stay
  // with the process (jemalloc keeps them), and the stages will reuse them.
  const double limit_gib = config.get_float("train.memory_limit_gib");
  int64_t available = -1;
  std::string what;
  char held[32];
  if (limit_gib > 0) {
    const int64_t rss = rafare::resident_bytes();
    available = std::max<int64_t>(0, static_cast<int64_t>(limit_gib * 1073741824.0) - rss);
    char limit_text[32];
    std::snprintf(limit_text, sizeof limit_text, "%g", limit_gib);
    what = std::string("train.memory_limit_gib = ") + limit_text + " less the " +
           rafare::format_bytes(rss, held) + " this process holds";
  } else {
    const char* source = "";
    available = rafare::available_memory_bytes(&source);
    what = source;
    if (env.local_world_size > 1 && available > 0) {
      available /= env.local_world_size;
      what += ", shared by the " + std::to_string(env.local_world_size) + " processes of this machine";
    }
  }
  const int64_t resident = rafare::resident_bytes();
  const auto estimates = trainer.estimate_memory();
  if (estimates.empty()) {
    if (writer)
      std::fprintf(stderr, "train: memory estimate skipped on device %s (it counts CPU tensors)\n",
                   trainer.device().str().c_str());
    return;
  }
  char held_now[32];
  if (writer)
    std::fprintf(stderr, "train: memory estimate (probes of 1 and 2 images per stage; this process holds %s)\n",
                 rafare::format_bytes(resident, held_now));
  for (const auto& e : estimates) {
    const std::string line = "memory estimate, " + rafare::describe(e);
    if (writer) std::fprintf(stderr, "train: %s\n", line.c_str());
    for (auto& st : trainer.stages())
      if (st.name == e.stage) st.notes.push_back(line);
  }
  rafare::check_memory_fits(estimates, available, what);
}

}  // namespace

int main(int argc, char** argv) {
  // Past a file size limit (ulimit -f) a write then fails with EFBIG and a
  // message naming the file, as on a full disk, instead of killing the program.
  std::signal(SIGXFSZ, SIG_IGN);
  std::string config_path, work_dir, load_from, resume_path;
  bool resume = false;
  std::vector<std::string> overrides;
  rafare::dist::LaunchOptions launch;
  int threads_flag = 0;
  CLI::App app{"Train the RAFaRe hierarchical SDF (stages base -> fine -> normals)", "train"};
  app.add_option("--config", config_path, "config file (YAML, _base_ inheritance)")->required();
  app.add_option("--work-dir", work_dir, "run folder (default: train.work_dir or experiments/<config name>)");
  auto* r = app.add_option("--resume", resume_path, "continue from a checkpoint (default: <work dir>/checkpoints/last)")
                ->expected(0, 1);
  app.add_option("--load-from", load_from, "initialise weights from a checkpoint (fine-tuning; no optimizer state)");
  auto* nproc = app.add_option("--nproc-per-node", launch.nproc_per_node,
                               "start N worker processes on this machine (a launcher, as torchrun)")
                    ->check(CLI::Range(1, 1024));
  app.add_option("--nnodes", launch.nnodes, "machines of the run (with --nproc-per-node)")->check(CLI::Range(1, 65536));
  app.add_option("--node-rank", launch.node_rank, "this machine's index, 0 .. nnodes-1 (with --nproc-per-node)");
  app.add_option("--master-addr", launch.master_addr, "host of rank 0 (with --nproc-per-node; default 127.0.0.1)");
  app.add_option("--master-port", launch.master_port, "port of rank 0's rendezvous store (default 29500)")
      ->check(CLI::Range(1, 65535));
  app.add_option("--threads", threads_flag,
                 "CPU threads of each process (default: runtime.threads, else the cores / processes on this machine)")
      ->check(CLI::Range(1, 4096));
  app.add_option("overrides", overrides, "key.path=value overrides, applied last");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  resume = r->count() > 0;
  // `--resume` takes an optional path, so `--resume key=value` hands it an
  // override: give it back to the overrides, in its place on the command line.
  if (resume && resume_path.find('=') != std::string::npos && !std::filesystem::exists(resume_path)) {
    std::vector<std::string> ordered;
    for (int i = 1; i < argc; ++i) {
      const std::string a = argv[i];
      if (a == resume_path || a == "--resume=" + resume_path)
        ordered.push_back(resume_path);
      else if (std::find(overrides.begin(), overrides.end(), a) != overrides.end())
        ordered.push_back(a);
    }
    overrides = ordered;
    resume_path.clear();
  }
  if (!work_dir.empty()) overrides.push_back("train.work_dir=" + work_dir);

  rafare::dist::DistEnv env;
  std::string who = "train";
  try {
    if (nproc->count() > 0) {
      if (std::getenv("RANK") || std::getenv("SLURM_PROCID"))
        throw rafare::Error("--nproc-per-node is given, but this process already has a rank (RANK or SLURM_PROCID "
                            "is set): use either the built-in launcher or torchrun / srun, not both");
      // Check the config before starting anyone, and give the workers time to
      // name a lost peer before they are stopped.
      const rafare::Config config = rafare::load_config(config_path, overrides, rafare::rafare_schema());
      launch.grace = std::chrono::milliseconds(1000 * (config.get_int("train.dist_timeout") + 10));
      std::vector<std::string> args(argv, argv + argc);
      return rafare::dist::launch_local_workers(rafare::dist::strip_launcher_options(args), launch);
    }
    env = rafare::dist::dist_env_from_environment();
    if (env.distributed()) who = "train [rank " + std::to_string(env.rank) + "]";
  } catch (const std::exception& e) {
    std::fprintf(stderr, "train: error: %s\n", e.what());
    return 1;
  }

  try {
    const rafare::Config config = rafare::load_config(config_path, overrides, rafare::rafare_schema());
    int threads = threads_flag > 0 ? threads_flag : static_cast<int>(config.get_int("runtime.threads"));
    if (threads == 0 && env.local_world_size > 1 && !std::getenv("RAFARE_THREADS"))
      threads = std::max(1, static_cast<int>(std::thread::hardware_concurrency()) / env.local_world_size);
    threads = rafare::set_thread_count(threads);
    at::set_num_threads(threads);

    rafare::RafareTrainerExtras extras;
    if (env.distributed()) {
      rafare::dist::DistGroupOptions o;
      o.timeout = std::chrono::milliseconds(1000 * config.get_int("train.dist_timeout"));
      o.backend = config.get_string("train.dist_backend");
      o.device = config.get_string("runtime.device");
      if (o.device == "cuda") o.device = "cuda:" + std::to_string(env.local_rank);
      extras.dist = rafare::dist::DistGroup::connect(env, o);
    }
    const bool writer = env.rank == 0;
    rafare::RafareTrainer trainer(config, extras);
    const std::string dir = trainer.options().work_dir;
    // Rank 0 alone writes the work dir, so it alone holds its lock, taken
    // before anything is written there.
    std::optional<rafare::WorkDirLock> lock;
    // A run that fails before its first step in a work dir it created takes
    // the folder away again: nothing half-written is left.
    const bool fresh_dir = writer && !std::filesystem::exists(dir);
    try {
    if (writer) {
      lock.emplace(dir);
      // What a killed run left mid-write; no one else writes here now.
      int stale = 0;
      for (const char* sub : {"checkpoints", "meshes"})
        stale += rafare::remove_stale_temporaries((std::filesystem::path(dir) / sub).string());
      if (stale > 0)
        std::fprintf(stderr, "train: removed %d temporary file(s) a killed run left in %s\n", stale, dir.c_str());
      std::fprintf(stderr, "train: %s -> %s (%d threads, device %s%s)\n", config_path.c_str(), dir.c_str(), threads,
                   trainer.device().str().c_str(),
                   env.distributed() ? (", " + std::to_string(env.world_size) + " processes, " +
                                        extras.dist->backend() + ", " + env.source)
                                           .c_str()
                                     : "");
    }
    if (!load_from.empty()) {
      // The loaded modules of stages switched off go along, frozen, into this
      // run's checkpoints and export (fine-tuning one stage keeps the others).
      const rafare::CheckpointFile file(rafare::resolve_checkpoint_path(load_from));  // read once
      const auto carried = trainer.carry_modules(file.module_names());
      const auto report = file.load_weights_only(trainer.checkpoint_modules());
      if (writer && !carried.empty()) {
        std::string list;
        for (const auto& n : carried) list += (list.empty() ? "" : ", ") + n;
        std::fprintf(stderr, "train: carrying %s from %s, frozen (no enabled stage trains them)\n", list.c_str(),
                     load_from.c_str());
      }
      if (writer) {
        std::fprintf(stderr, "train: loaded %zu tensors from %s; missing %zu, unexpected %zu\n", report.loaded.size(),
                     load_from.c_str(), report.missing.size(), report.unexpected.size());
        for (const auto& k : report.missing) std::fprintf(stderr, "  missing: %s\n", k.c_str());
        for (const auto& k : report.unexpected) std::fprintf(stderr, "  unexpected: %s\n", k.c_str());
      }
    }
    if (resume) {
      const std::string from =
          trainer.resume(resume_path.empty() ? "last" : rafare::resolve_checkpoint_path(resume_path));
      if (writer) std::fprintf(stderr, "train: resuming from %s\n", from.c_str());
    }
    if (config.get_bool("train.memory_check")) check_memory(trainer, config, env, writer);
    // Only now: a resume or --load-from that fails leaves the old config.yaml.
    if (writer) config.save((std::filesystem::path(dir) / "config.yaml").string());
    } catch (...) {
      if (fresh_dir) {
        lock.reset();
        std::error_code ec;
        std::filesystem::remove_all(dir, ec);
      }
      throw;
    }
    trainer.train();
    if (extras.dist) extras.dist->finish();
    if (writer) std::fprintf(stderr, "train: done; checkpoints in %s/checkpoints\n", dir.c_str());
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: error: %s\n", who.c_str(), e.what());
    std::fflush(stderr);
    // A failed rank leaves at once: its peers see it gone and name it, and no
    // destructor waits on a collective that will never complete.
    if (env.distributed()) std::_Exit(1);
    return 1;
  }
}

// rafare train-synth: the synthesis pipeline's parsing, complementing and inpainting networks.
#include <CLI/CLI.hpp>

#include <cstdio>

#include "rafare/cli/command.h"
#include "rafare/engine/synth_nets.h"

namespace {

int run_train_synth(int argc, char** argv) {
  rafare::SynthNetOptions o;
  std::string task, resume;
  CLI::App app{"Train a network of the synthesis pipeline: parsing (BiSeNet), complement or inpaint (pix2pixHD "
               "generators); the checkpoint is what `rafare synthesize --parser/--complement/--inpaint` takes",
               argv[0]};
  app.add_option("--task", task, "parsing, complement or inpaint")->required();
  app.add_option("--data", o.data, "a dataset (dataset.yaml; its train split) or a host set (hosts.yaml)")->required();
  app.add_option("--work-dir", o.work_dir, "run folder (checkpoints/, logs/)")->required();
  app.add_option("--device", o.device, "cpu, cuda or cuda:N")->capture_default_str();
  app.add_option("--resolution", o.resolution, "training and inference size (multiple of 32)")->capture_default_str();
  app.add_option("--batch", o.batch, "images per step")->capture_default_str();
  app.add_option("--iters", o.iters, "training iterations")->capture_default_str();
  app.add_option("--lr", o.lr, "Adam learning rate")->capture_default_str();
  app.add_option("--ngf", o.ngf, "generator width")->capture_default_str();
  app.add_option("--n-downsampling", o.n_downsampling, "generator downsamplings")->capture_default_str();
  app.add_option("--n-blocks", o.n_blocks, "generator residual blocks")->capture_default_str();
  app.add_option("--seed", o.seed, "random seed")->capture_default_str();
  app.add_option("--checkpoint-period", o.checkpoint_period, "iterations between checkpoints (0: at the end)")
      ->capture_default_str();
  app.add_option("--log-period", o.log_period, "iterations between log lines")->capture_default_str();
  auto* r = app.add_option("--resume", resume, "continue from a checkpoint (default: <work dir>/checkpoints/last)");
  r->expected(0, 1)->default_str("last");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  o.task = rafare::parse_synth_task(task);
  rafare::SynthNetTrainer trainer(o);
  if (app.count("--resume")) trainer.resume(resume.empty() ? "last" : resume);
  trainer.train();
  std::printf("trained the %s network on %lld images; last losses:", task.c_str(),
              static_cast<long long>(trainer.num_images()));
  for (const auto& [k, v] : trainer.last_losses()) std::printf(" %s %.4f", k.c_str(), v);
  std::printf("\ncheckpoint: %s\n", trainer.checkpoints().resolve("last").c_str());
  return 0;
}

}  // namespace

RAFARE_COMMAND_NAMED(train_synth, "train-synth", "train the synthesis pipeline's parsing / complement / inpaint nets",
                     run_train_synth);

// `rafare import`: a released PyTorch state dict -> a weights-only checkpoint
// for `train --load-from` (rafare/engine/model_bundle.h).
#include <CLI/CLI.hpp>

#include <cstdio>

#include "rafare/cli/command.h"
#include "rafare/engine/model_bundle.h"

namespace {

void list(const char* what, const std::vector<std::string>& keys) {
  std::printf("%s: %zu\n", what, keys.size());
  for (const auto& k : keys) std::printf("  %s\n", k.c_str());
}

int run_import(int argc, char** argv) {
  CLI::App app("Map a released PyTorch state dict onto one of our networks and write a weights-only checkpoint\n"
               "(train --load-from CKPT). --map rafare: RAFaRe's checkpoint dict (model_state_dict) or a bare state\n"
               "dict of f_base / f_fine, through the released key table; --map pix2pixhd: pix2pixHD's\n"
               "latest_net_G.pth (identical keys) for normal_front / normal_back; --map bisenet: face-parsing.PyTorch's\n"
               "79999_iter.pth as a parsing checkpoint for `synthesize --parser`; --map vgg19: torchvision's vgg19\n"
               "state dict (vgg19-dcbb9e9d.pth) as the normals stage's perceptual-loss weights\n"
               "(model.normals.vgg_weights). The network is built from\n"
               "--config (+ key.path=value overrides), by default the paper's sizes.\n"
               "  rafare import --state-dict base.pth --map rafare --out base_import.pt\n"
               "  rafare import --state-dict latest_net_G.pth --map pix2pixhd --module normal_back --out nb.pt",
               argv[0]);
  std::string pth, map, module, out;
  rafare::ImportOptions options;
  app.add_option("--state-dict", pth, "torch.save'd file (zip format)")->required();
  app.add_option("--map", map, "key map: rafare | pix2pixhd | bisenet | vgg19")->required();
  app.add_option("--module", module,
                 "our module: base | fine (rafare; default base), normal_front | normal_back (pix2pixhd; default "
                 "normal_front)");
  app.add_option("--config", options.config_path, "config YAML the network is built from (default: the schema's)");
  app.add_option("--out", out, "checkpoint to write")->required();
  app.add_option("overrides", options.overrides, "config overrides key.path=value");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  const rafare::ImportReport r = rafare::import_state_dict(pth, map, module, out, options);
  std::printf("%s: module %s from %s (%s)\n", r.checkpoint.c_str(), r.module.c_str(), pth.c_str(), r.source.c_str());
  std::printf("mapped: %zu\n", r.mapped.size());
  list("missing (left at their initial values)", r.missing);
  list("unexpected (ignored)", r.unexpected);
  if (!r.ignored.empty()) list("released-only, unused (ignored)", r.ignored);
  return 0;
}

}  // namespace

RAFARE_COMMAND(import, "map a released PyTorch state dict onto our networks (a weights-only checkpoint)", run_import);

// `rafare export`: a training checkpoint -> a deployment bundle of
// PyTorch-readable state dicts (rafare/engine/model_bundle.h).
#include <CLI/CLI.hpp>

#include <cstdio>
#include <filesystem>

#include "rafare/cli/command.h"
#include "rafare/engine/checkpoint.h"
#include "rafare/engine/model_bundle.h"

namespace {

int run_export(int argc, char** argv) {
  CLI::App app("Write a deployment bundle of a checkpoint: DIR/<module>.pth (our keys; torch.load opens them),\n"
               "DIR/base.released.pth / fine.released.pth (the released RAFaRe model_state_dict keys),\n"
               "DIR/model.yaml (the resolved config) and DIR/bundle.json. Discriminators are left out.\n"
               "  rafare export --checkpoint experiments/quick/checkpoints/ckpt_0000001000_normals.pt --out bundle/",
               argv[0]);
  std::string checkpoint, out;
  app.add_option("--checkpoint", checkpoint,
                 "training checkpoint (.pt), a checkpoints/last pointer, or a run folder (its newest checkpoint)")
      ->required();
  app.add_option("--out", out, "bundle folder (created)")->required();
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  checkpoint = rafare::resolve_checkpoint_path(checkpoint);
  const rafare::ExportReport r = rafare::export_bundle(checkpoint, out);
  for (const auto& m : r.modules) {
    std::printf("%s: %lld tensors, %lld values", m.file.c_str(), static_cast<long long>(m.tensors),
                static_cast<long long>(m.elements));
    if (!m.released_file.empty())
      std::printf("; %s: %lld tensors", m.released_file.c_str(), static_cast<long long>(m.released_tensors));
    else if (!m.released_note.empty())
      std::printf("; %s", m.released_note.c_str());
    std::printf("\n");
  }
  for (const auto& s : r.skipped) std::printf("skipped %s (training only)\n", s.c_str());
  std::printf("%s\n", r.bundle_json.c_str());
  return 0;
}

}  // namespace

RAFARE_COMMAND(export, "write a deployment bundle (PyTorch state dicts + config) of a checkpoint", run_export);

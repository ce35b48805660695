#pragma once
// Deployment bundles and released-weights import (`rafare export`, `rafare import`).
//
// export_bundle(checkpoint, dir) reads a training checkpoint
// (rafare/engine/checkpoint.h) and writes, each file atomically:
//   dir/<module>.pth           every module but the discriminators (disc_*): a
//                              torch::pickle_save'd dict {state-dict key: tensor}
//                              in our names; Python: torch.load(f) -> the same tensors
//   dir/<module>.released.pth  base / fine only: the same weights in the released
//                              RAFaRe model_state_dict names (rafare/models/released_keys.h,
//                              aliases duplicated, released-only bn4 at their defaults),
//                              so the released PIFUNet's load_state_dict(strict=True)
//                              takes it. Needs the network built (ModuleFactory): skipped,
//                              with the reason in bundle.json, when it cannot be built
//                              or does not match the checkpoint exactly. normal_* need
//                              none: pix2pixHD's keys are ours (rafare/nn/pix2pixhd.h),
//                              so <module>.pth is also a latest_net_G.pth state dict.
//   dir/model.yaml             the checkpoint's resolved config (the whole of it)
//   dir/bundle.json            {format "rafare.bundle", version 1, source_checkpoint,
//                               stage, stage_index, epoch, iteration, modules: [{name,
//                               file, tensors, elements, released_file | null,
//                               released_tensors, released_note}], skipped: [...]}
// Our .pth files need no network: they come straight from the checkpoint's
// "modules" dict.
//
// import_state_dict(pth, map, module, out) reads a PyTorch state dict with
// read_torch_state_dict (a torch.save'd file in the zip format, torch >= 1.6's
// default; a legacy non-zip file is an error naming the file and how to
// re-save it): a bare {key: tensor} dict (pix2pixHD's latest_net_G.pth), or
// RAFaRe's checkpoint dict whose "model_state_dict" (else "state_dict") holds
// it; a "module." prefix on every key (DataParallel) is stripped. It maps the
// keys onto the network `module` built by the factory (map "rafare": through
// released_keys.h's table; "pix2pixhd": identity) and writes a weights-only
// checkpoint (CheckpointManager's format: stage "import", iteration 0, the
// config used as config_yaml) that `train --load-from` / load_weights_only
// reads. Our keys without a released tensor keep the factory's initial values
// and are reported missing.
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <ATen/core/Tensor.h>

namespace torch::nn {
class Module;
}

namespace rafare {

class Config;

// Builds the untrained network registered under `module_name` ("base", "fine",
// "normal_front", "normal_back") for `config`; nullptr if it has none.
using ModuleFactory =
    std::function<std::shared_ptr<torch::nn::Module>(const std::string& module_name, const Config& config)>;

// The trainer's networks for the config (rafare/engine/model_config.h,
// model_config_from): base -> BaseSdfNet (OccupancyNet when model.type =
// occupancy), fine -> FineSdfNet, normal_* -> LocalEnhancer; nullptr for other
// names. Export still checks the result against the checkpoint's keys and
// shapes and skips the released file if they differ.
std::shared_ptr<torch::nn::Module> default_module_factory(const std::string& module_name, const Config& config);

// A Config from a resolved YAML text (a checkpoint's config_yaml) under
// rafare_schema(); throws rafare::Error naming `what` if it does not load.
Config config_from_yaml_text(const std::string& yaml, const std::string& what);

struct ExportOptions {
  ModuleFactory factory;  // empty: default_module_factory
};

struct ExportedModule {
  std::string name;
  std::string file;           // out_dir/<name>.pth
  int64_t tensors = 0;
  int64_t elements = 0;       // numel, all tensors together
  std::string released_file;  // "" when not written
  int64_t released_tensors = 0;
  std::string released_note;  // why there is no released file, or what it holds
};

struct ExportReport {
  std::vector<ExportedModule> modules;
  std::vector<std::string> skipped;  // modules not exported (discriminators)
  std::string bundle_json;           // out_dir/bundle.json
};

// Writes the bundle (out_dir is created). Throws rafare::Error naming the
// checkpoint (missing, corrupt, not a rafare checkpoint, no module to export)
// or the output file that cannot be written.
ExportReport export_bundle(const std::string& checkpoint, const std::string& out_dir,
                           const ExportOptions& options = {});

struct ImportOptions {
  // The config the network is built from: a YAML file and key.path=value
  // overrides; "" = the schema's defaults (the paper's networks, which the
  // released checkpoints are).
  std::string config_path;
  std::vector<std::string> overrides;
  ModuleFactory factory;  // empty: default_module_factory
};

struct ImportReport {
  std::string module;
  std::string source;                // "bare state dict" or "model_state_dict of a checkpoint dict", ...
  std::string checkpoint;            // the file written
  std::vector<std::string> mapped;   // our keys that got a tensor
  std::vector<std::string> missing;  // our keys without one (left at their initial values)
  std::vector<std::string> unexpected;  // file keys in no row of the table (ignored)
  std::vector<std::string> ignored;     // released-only keys (unused bn4), skipped
};

// The tensors of a torch.save'd state dict file, in file order (CPU, whatever
// device they were saved from): a bare {key: tensor} dict or OrderedDict, or
// the "model_state_dict" (else "state_dict") of a checkpoint dict; a "module."
// prefix on every key is stripped. LibTorch's own pickle_load cannot do this
// (it reads every collections.OrderedDict, so every module.state_dict(), as
// None), so this is a small unpickler of what torch.save writes (zip format);
// other objects next to the state dict (optimizer state, epoch) are skipped.
// `source` (optional) says where the dict was found. Throws rafare::Error
// naming the file: missing, legacy (non-zip) format, no state dict, a value
// that is not a tensor.
std::vector<std::pair<std::string, at::Tensor>> read_torch_state_dict(const std::string& pth,
                                                                      std::string* source = nullptr);

// The maps import_state_dict knows.
const std::vector<std::string>& import_maps();

// Throws rafare::Error: an unknown map (naming the valid ones), a module the
// map does not apply to (rafare: base, fine; pix2pixhd: normal_front,
// normal_back), an unreadable file or one without a state dict (naming it), a
// tensor whose shape differs from ours (naming the file's key, our key and both
// shapes), or an output that cannot be written. Nothing is written on error.
ImportReport import_state_dict(const std::string& pth, const std::string& map, const std::string& module_name,
                               const std::string& out_checkpoint, const ImportOptions& options = {});

}  // namespace rafare

#pragma once
// Model bundles made inside tests (rafare/engine/model_bundle.h): an
// untrained tiny one, for plumbing, and one trained here as the demo trains
// f_base, for checks that need a surface.
#include <torch/types.h>

#include <map>
#include <memory>
#include <string>

#include "rafare/core/config.h"
#include "rafare/core/rafare_schema.h"
#include "rafare/dataset/generator.h"
#include "rafare/engine/checkpoint.h"
#include "rafare/engine/model_bundle.h"
#include "rafare/engine/rafare_trainer.h"
#include "tests/temp_dir.h"

namespace rafare::testing {

inline const char* kTinyModelYaml =
    "data: {resolution: 128}\n"
    "model:\n"
    "  base: {num_stacks: 1, hg_depth: 1, stem_channels: 8, mid_channels: 16, features: 16, norm_groups: 4,\n"
    "         mlp: [16, 8, 8, 8]}\n"
    "  fine: {stem_channels: 8, mid_channels: 16, features: 16, norm_groups: 4, mlp: [16, 8, 8, 8]}\n"
    "  normals: {resolution: 128, ngf: 4, n_downsample_global: 1, n_blocks_global: 1, n_blocks_local: 1}\n";

// All four networks of kTinyModelYaml, untrained (seeded), exported to dir/bundle.
inline std::string untrained_tiny_bundle(const TempDir& dir) {
  const Config config = load_config(dir.write("tiny.yaml", kTinyModelYaml), {}, rafare_schema());
  std::map<std::string, std::shared_ptr<torch::nn::Module>> nets;
  torch::manual_seed(0);  // the untrained weights do not depend on what ran before
  Checkpoint ck;
  for (const char* name : {"base", "fine", "normal_front", "normal_back"}) {
    nets[name] = default_module_factory(name, config);
    ck.modules[name] = nets[name].get();
  }
  ck.state.stage = "normals";
  ck.state.config_yaml = config.to_yaml();
  const std::string ckpt = CheckpointManager(dir.path("ckpts"), 0).save(ck);
  const std::string bundle = dir.path("bundle");
  export_bundle(ckpt, bundle);
  return bundle;
}

// 12 embedded samples at 128 px (seed 4, |yaw| < max_yaw) in dir/data, and
// f_base trained on them as configs/demo.yaml trains it (L1 on an SDF
// truncated at 0.04, face columns, a tenth clamped uniform points; 600
// iterations, about a minute here), exported to dir/bundle.
inline std::string trained_base_bundle(const TempDir& dir, double max_yaw = 90) {
  dataset::GeneratorOptions g;
  g.out = dir.path("data");
  g.count = 12;
  g.resolution = 128;
  g.grid = 128;
  g.band = 0.04;
  g.points = 20000;
  g.seed = 4;
  g.subdivision = 1;
  g.max_yaw = max_yaw;
  dataset::make_dataset(g);
  const Config c = load_config(
      std::string(RAFARE_SOURCE_DIR) + "/configs/quick.yaml",
      {"data.root=" + g.out, "data.resolution=128", "data.num_workers=0", "train.work_dir=" + dir.path("run"),
       "train.fine.enabled=false", "train.normals.enabled=false", "train.val_period=0",
       "train.checkpoint_period=0", "train.base.max_iters=600", "train.base.lr_steps=[200]",
       "train.base.face_columns=true", "train.base.uniform_fraction=0.1", "train.base.uniform_clamp=0.04",
       "train.base.truncation=0.04", "train.base.loss=l1", "model.base.hg_depth=3"},
      rafare_schema());
  RafareTrainerExtras quiet;
  quiet.progress = false;
  quiet.val_mesh_count = 0;
  RafareTrainer trainer(c, quiet);
  trainer.train();
  const std::string bundle = dir.path("bundle");
  export_bundle(CheckpointManager(dir.path("run/checkpoints")).resolve("last"), bundle);
  return bundle;
}

}  // namespace rafare::testing

// The `train` program as a user runs it: overrides in any position (after a
// bare --resume too), --resume and --load-from taking a checkpoint file, its
// `last` pointer or a run folder alike, and clear errors with exit status 1
// for a missing checkpoint, another architecture, an unknown key or a bad value.
#include <gtest/gtest.h>

#include <filesystem>

#include "rafare/dataset/generator.h"
#include "tests/subprocess.h"
#include "tests/temp_dir.h"

namespace fs = std::filesystem;
using rafare::testing::run_command;

namespace {

const std::string& dataset_root() {
  static rafare::testing::TempDir dir("rafare_train_program_data");
  static const std::string root = [] {
    rafare::dataset::GeneratorOptions o;
    o.out = dir.path("ds");
    o.count = 6;
    o.resolution = 64;
    o.grid = 32;
    o.band = 0.08;
    o.points = 1000;
    o.seed = 4;
    o.subdivision = 0;
    rafare::dataset::make_dataset(o);
    return o.out;
  }();
  return root;
}

struct Result {
  int status = -1;
  std::string out;
  int exit_code() const { return WIFEXITED(status) ? WEXITSTATUS(status) : -1; }
  bool has(const std::string& s) const { return out.find(s) != std::string::npos; }
};

// train with quick.yaml, the base stage only, from a folder where the
// default datasets/embedded does not exist (so a lost data.root shows).
Result train(const std::string& args) {
  const char* bin = std::getenv("RAFARE_BIN");
  Result r;
  r.out = run_command("cd " + fs::temp_directory_path().string() + " && " +
                          std::string(bin ? bin : RAFARE_BINARY_DIR "/bin") + "/train --config " RAFARE_SOURCE_DIR
                          "/configs/quick.yaml " + args,
                      &r.status);
  return r;
}

const std::string kBase =
    " data.resolution=64 data.num_workers=0 train.fine.enabled=false train.normals.enabled=false"
    " train.base.max_iters=4 train.checkpoint_period=2 train.keep_checkpoints=0 train.val_period=0";

}  // namespace

TEST(TrainProgram, OverridesWorkAfterABareResume) {
  rafare::testing::TempDir dir("rafare_train_program_resume");
  const std::string w = dir.path("run");
  // No checkpoint yet: the override after --resume is applied (the dataset
  // is found) and the missing checkpoint is named.
  Result r = train("--work-dir " + w + " --resume data.root=" + dataset_root() + kBase);
  EXPECT_EQ(r.exit_code(), 1) << r.out;
  EXPECT_TRUE(r.has("no checkpoint to resume from: '" + w + "/checkpoints/last' does not exist")) << r.out;
  EXPECT_FALSE(r.has("dataset directory not found")) << r.out;
  r = train("--work-dir " + w + " data.root=" + dataset_root() + kBase);
  ASSERT_EQ(r.exit_code(), 0) << r.out;
  // From the checkpoint at iteration 2, given as a file, with overrides after it.
  r = train("--work-dir " + w + " --resume " + w + "/checkpoints/ckpt_0000000002_base.pt data.root=" + dataset_root() +
            kBase);
  EXPECT_EQ(r.exit_code(), 0) << r.out;
  EXPECT_TRUE(r.has("resuming from " + w + "/checkpoints/ckpt_0000000002_base.pt")) << r.out;
  // --resume=override and --resume RUN_FOLDER.
  r = train("--work-dir " + w + " --resume=data.root=" + dataset_root() + kBase);
  EXPECT_TRUE(r.has("resuming from " + w + "/checkpoints/ckpt_0000000004_base.pt")) << r.out;
  r = train("--work-dir " + w + " --resume " + w + " data.root=" + dataset_root() + kBase);
  EXPECT_TRUE(r.has("resuming from " + w + "/checkpoints/ckpt_0000000004_base.pt")) << r.out;
  // A checkpoint path that does not exist is named as such.
  r = train("--work-dir " + w + " --resume " + w + "/nope.pt data.root=" + dataset_root() + kBase);
  EXPECT_EQ(r.exit_code(), 1) << r.out;
  EXPECT_TRUE(r.has("checkpoint '" + w + "/nope.pt' does not exist")) << r.out;
}

TEST(TrainProgram, LoadFromTakesAFileItsLastPointerOrARunFolder) {
  rafare::testing::TempDir dir("rafare_train_program_load");
  const std::string a = dir.path("a");
  ASSERT_EQ(train("--work-dir " + a + " data.root=" + dataset_root() + kBase).exit_code(), 0);
  for (const std::string& from : {a + "/checkpoints/last", a, a + "/checkpoints", a + "/checkpoints/ckpt_0000000002_base.pt"}) {
    const Result r = train("--work-dir " + dir.path("b") + " --load-from " + from + " data.root=" + dataset_root() +
                           kBase + " train.base.max_iters=1 train.keep_checkpoints=1");
    EXPECT_EQ(r.exit_code(), 0) << from << "\n" << r.out;
    EXPECT_TRUE(r.has("missing 0, unexpected 0")) << from << "\n" << r.out;
  }
  Result r = train("--work-dir " + dir.path("c") + " --load-from " + dir.path("none.pt") + " data.root=" +
                   dataset_root() + kBase);
  EXPECT_EQ(r.exit_code(), 1) << r.out;
  EXPECT_TRUE(r.has("checkpoint '" + dir.path("none.pt") + "' does not exist")) << r.out;
  // Another architecture: the key and both shapes are named.
  r = train("--work-dir " + dir.path("c") + " --load-from " + a + " data.root=" + dataset_root() + kBase +
            " model.base.stem_channels=8");
  EXPECT_EQ(r.exit_code(), 1) << r.out;
  EXPECT_TRUE(r.has("shape")) << r.out;
  EXPECT_TRUE(r.has("backbone.conv1.weight")) << r.out;
}

TEST(TrainProgram, BadKeysValuesAndHelp) {
  Result r = train("data.root=" + dataset_root() + " train.base.max_iterz=3");
  EXPECT_EQ(r.exit_code(), 1) << r.out;
  EXPECT_TRUE(r.has("train.base.max_iterz")) << r.out;
  r = train("data.root=" + dataset_root() + " train.base.batch_size=-2");
  EXPECT_EQ(r.exit_code(), 1) << r.out;
  EXPECT_TRUE(r.has("train.base.batch_size")) << r.out;
  r = train("--help");
  EXPECT_EQ(r.exit_code(), 0) << r.out;
  for (const char* flag : {"--resume", "--load-from", "--nproc-per-node", "--threads", "overrides"})
    EXPECT_TRUE(r.has(flag)) << flag;
  EXPECT_FALSE(r.has("Exception raised from")) << "no backtrace";
}

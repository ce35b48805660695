// The `train` program as a user runs it: overrides in any position (after a
// bare --resume too), --resume and --load-from taking a checkpoint file, its
// `last` pointer or a run folder alike, and clear errors with exit status 1
// for a missing checkpoint, another architecture, an unknown key or a bad value;
// one run per work dir (a lock a killed run does not leave stuck).
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>
#include <thread>

#include "rafare/core/atomic_file.h"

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

std::string train_command(const std::string& args) {
  const char* bin = std::getenv("RAFARE_BIN");
  return std::string(bin ? bin : RAFARE_BINARY_DIR "/bin") + "/train --config " RAFARE_SOURCE_DIR
         "/configs/quick.yaml " + args;
}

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

// A write that fails midway (the file size limit of `prlimit --fsize` gives
// EFBIG, as a full disk gives ENOSPC) stops the run with a message naming the
// checkpoint; the previous checkpoint, `last` and the folder stay as they
// were. A temporary file a killed run left is removed at the next start.
TEST(TrainProgram, AFailedCheckpointWriteKeepsThePreviousOneAndLast) {
  rafare::testing::TempDir dir("rafare_train_program_full");
  const std::string w = dir.path("run");
  ASSERT_EQ(train("--work-dir " + w + " data.root=" + dataset_root() + kBase).exit_code(), 0);
  const std::string ck = w + "/checkpoints/ckpt_0000000004_base.pt";
  const std::string bytes = rafare::read_file(ck);
  std::ofstream(w + "/checkpoints/ckpt_0000000006_base.pt.tmp.99999.0") << "left by a killed run";
  const char* bin = std::getenv("RAFARE_BIN");
  Result r;
  r.out = run_command("cd " + fs::temp_directory_path().string() + " && prlimit --fsize=" +
                          std::to_string(bytes.size() / 2) + " " + std::string(bin ? bin : RAFARE_BINARY_DIR "/bin") +
                          "/train --config " RAFARE_SOURCE_DIR "/configs/quick.yaml --work-dir " + w +
                          " --resume data.root=" + dataset_root() + kBase + " train.base.max_iters=6",
                      &r.status);
  EXPECT_EQ(r.exit_code(), 1) << r.out;
  EXPECT_TRUE(r.has("removed 1 temporary file(s) a killed run left")) << r.out;
  EXPECT_TRUE(r.has("cannot write checkpoint '" + w + "/checkpoints/ckpt_0000000006_base.pt': File too large")) << r.out;
  EXPECT_TRUE(r.has("the previous checkpoints and 'last' are unchanged")) << r.out;
  EXPECT_FALSE(r.has("terminate called")) << r.out;
  EXPECT_EQ(rafare::read_file(w + "/checkpoints/last"), "ckpt_0000000004_base.pt\n");
  EXPECT_EQ(rafare::read_file(ck), bytes);
  std::vector<std::string> files;
  for (const auto& e : fs::directory_iterator(w + "/checkpoints")) files.push_back(e.path().filename().string());
  std::sort(files.begin(), files.end());
  EXPECT_EQ(files, (std::vector<std::string>{"ckpt_0000000002_base.pt", "ckpt_0000000004_base.pt", "last"}));
  // With room again the run resumes from the last good checkpoint and finishes.
  r = train("--work-dir " + w + " --resume data.root=" + dataset_root() + kBase + " train.base.max_iters=6");
  EXPECT_EQ(r.exit_code(), 0) << r.out;
  EXPECT_TRUE(r.has("resuming from " + ck)) << r.out;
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

TEST(TrainProgram, ASecondRunOnABusyWorkDirRefusesAndAKilledRunLeavesNoStuckLock) {
  rafare::testing::TempDir dir("rafare_train_program_lock");
  const std::string w = dir.path("run");
  const std::string args = "--work-dir " + w + " data.root=" + dataset_root() + kBase + " train.base.max_iters=400";
  const pid_t first = rafare::testing::spawn_logged(train_command(args), dir.path("first.log"));
  ASSERT_GT(first, 0);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (!fs::exists(w + "/checkpoints/ckpt_0000000002_base.pt") && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  ASSERT_TRUE(fs::exists(w + "/checkpoints/ckpt_0000000002_base.pt")) << rafare::read_file(dir.path("first.log"));
  Result second = train(args);
  EXPECT_EQ(second.exit_code(), 1) << second.out;
  EXPECT_TRUE(second.has("work dir '" + w + "' is in use by another train process (pid " + std::to_string(first)))
      << second.out;
  ::kill(first, SIGKILL);
  rafare::testing::wait_for(first, std::chrono::seconds(20));
  // The kernel dropped the killed run's lock: a resume takes the work dir
  // (and trains two iterations past the killed run's last checkpoint, not
  // to its 400, which took minutes beside the rest of the suite).
  long last = 0;
  for (const auto& e : fs::directory_iterator(w + "/checkpoints")) {
    const std::string name = e.path().filename().string();
    if (name.rfind("ckpt_", 0) == 0 && name.size() > 15) last = std::max(last, std::stol(name.substr(5, 10)));
  }
  ASSERT_GE(last, 2);
  const Result resumed = train(args + " train.base.max_iters=" + std::to_string(last + 2) + " --resume");
  EXPECT_EQ(resumed.exit_code(), 0) << resumed.out;
  EXPECT_NE(resumed.out.find("resuming from"), std::string::npos) << resumed.out;
  EXPECT_FALSE(resumed.has("in use by another train process")) << resumed.out;
}

TEST(TrainProgram, ARunThatCannotFitInMemoryIsRefusedBeforeItsFirstStepNamingTheKeys) {
  rafare::testing::TempDir dir("rafare_train_program_memory");
  const std::string w = dir.path("run");
  // 1 MiB: less than the process holds, so nothing more fits.
  Result r = train("--work-dir " + w + " data.root=" + dataset_root() + kBase + " train.memory_limit_gib=0.001");
  EXPECT_EQ(r.exit_code(), 1) << r.out;
  EXPECT_TRUE(r.has("train: memory estimate, base: about ")) << r.out;
  EXPECT_TRUE(r.has("error: stage 'base' needs about ")) << r.out;
  EXPECT_TRUE(r.has("but 0 KiB is available (train.memory_limit_gib = 0.001 less the ")) << r.out;
  EXPECT_TRUE(r.has("lower train.base.batch_size, train.base.points or data.resolution")) << r.out;
  EXPECT_FALSE(r.has("base: first iteration")) << r.out;
  EXPECT_FALSE(fs::exists(w)) << "the refused run left its work dir";
  // The same run with room, or with the check off, trains; the estimate is in its log.
  r = train("--work-dir " + w + " data.root=" + dataset_root() + kBase + " train.memory_limit_gib=64");
  ASSERT_EQ(r.exit_code(), 0) << r.out;
  std::ifstream log(w + "/logs/train.log");
  const std::string text((std::istreambuf_iterator<char>(log)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("memory estimate, base: about "), std::string::npos) << text;
  r = train("--work-dir " + dir.path("unchecked") + " data.root=" + dataset_root() + kBase +
            " train.memory_limit_gib=0.001 train.memory_check=false");
  EXPECT_EQ(r.exit_code(), 0) << r.out;
  EXPECT_FALSE(r.has("memory estimate")) << r.out;
}

// `rafare export` over an earlier bundle that fails midway (a file size limit,
// as a full disk) names the bundle and leaves the earlier one byte for byte,
// with no scratch folder beside it.
TEST(TrainProgram, AnExportThatFailsMidwayLeavesTheEarlierBundleIntact) {
  rafare::testing::TempDir dir("rafare_train_program_export_full");
  const std::string w = dir.path("run");
  ASSERT_EQ(train("--work-dir " + w + " data.root=" + dataset_root() + kBase).exit_code(), 0);
  const char* bin = std::getenv("RAFARE_BIN");
  const std::string rafare = std::string(bin ? bin : RAFARE_BINARY_DIR "/bin") + "/rafare";
  const std::string bundle = dir.path("bundle");
  const std::string export_cmd = rafare + " export --checkpoint " + w + "/checkpoints/last --out " + bundle;
  int status = 0;
  std::string out = run_command(export_cmd, &status);
  ASSERT_EQ(status, 0) << out;
  std::map<std::string, std::string> before;
  for (const auto& e : fs::directory_iterator(bundle)) before[e.path().filename().string()] = rafare::read_file(e.path().string());
  ASSERT_TRUE(before.count("base.pth") && before.count("bundle.json")) << out;
  // Export the earlier checkpoint over it with room for the small files only.
  out = run_command("prlimit --fsize=" + std::to_string(before.at("base.pth").size() / 2) + " " + rafare +
                        " export --checkpoint " + w + "/checkpoints/ckpt_0000000002_base.pt --out " + bundle,
                    &status);
  EXPECT_EQ(WIFEXITED(status) ? WEXITSTATUS(status) : -1, 1) << out;
  EXPECT_NE(out.find("writing bundle '" + bundle + "' failed (the bundle there is unchanged)"), std::string::npos) << out;
  EXPECT_NE(out.find("File too large"), std::string::npos) << out;
  std::map<std::string, std::string> after;
  for (const auto& e : fs::directory_iterator(bundle)) after[e.path().filename().string()] = rafare::read_file(e.path().string());
  EXPECT_TRUE(after == before) << "the earlier bundle changed";
  for (const auto& e : fs::directory_iterator(dir.path("")))
    EXPECT_NE(e.path().filename().string().rfind(".rafare_tmp_", 0), 0u) << "left " << e.path();
}

// Fine-tuning one stage from a full checkpoint (`--load-from` with the other
// stages switched off) keeps the loaded modules: they are carried, frozen,
// into every checkpoint of the run, through a resume, and into its export,
// whose base.pth is the loaded one byte for byte.
TEST(TrainProgram, AOneStageRunCarriesTheLoadedModulesOfTheOthersThroughResumeAndExport) {
  rafare::testing::TempDir dir("rafare_train_program_carry");
  const char* bin = std::getenv("RAFARE_BIN");
  const std::string rafare = std::string(bin ? bin : RAFARE_BINARY_DIR "/bin") + "/rafare";
  auto export_bundle = [&](const std::string& checkpoint, const std::string& out_dir) {
    int status = 0;
    const std::string out = run_command(rafare + " export --checkpoint " + checkpoint + " --out " + out_dir, &status);
    EXPECT_EQ(status, 0) << out;
    std::map<std::string, std::string> files;
    for (const auto& e : fs::directory_iterator(out_dir))
      files[e.path().filename().string()] = rafare::read_file(e.path().string());
    return files;
  };
  const std::string a = dir.path("a");
  ASSERT_EQ(train("--work-dir " + a + " data.root=" + dataset_root() + kBase).exit_code(), 0);
  const auto from = export_bundle(a + "/checkpoints/last", dir.path("bundle_a"));
  ASSERT_TRUE(from.count("base.pth")) << "the base run's export has no base.pth";

  const std::string normals_only =
      " data.resolution=64 data.num_workers=0 train.base.enabled=false train.fine.enabled=false"
      " model.normals.resolution=64 train.normals.max_iters=2"
      " train.checkpoint_period=1 train.keep_checkpoints=0 train.val_period=0";
  const std::string b = dir.path("b");
  Result r = train("--work-dir " + b + " --load-from " + a + " data.root=" + dataset_root() + normals_only);
  ASSERT_EQ(r.exit_code(), 0) << r.out;
  EXPECT_TRUE(r.has("train: carrying base from " + a + ", frozen")) << r.out;
  EXPECT_TRUE(r.has("unexpected 0")) << r.out;
  auto got = export_bundle(b + "/checkpoints/last", dir.path("bundle_b"));
  ASSERT_TRUE(got.count("base.pth") && got.count("normal_front.pth") && got.count("normal_back.pth"))
      << "the normals run's export lacks a module";
  EXPECT_TRUE(got.at("base.pth") == from.at("base.pth")) << "the carried base changed";

  // Resumed from its first checkpoint, the run still carries the base.
  r = train("--work-dir " + b + " --resume " + b + "/checkpoints/ckpt_0000000001_normals.pt data.root=" +
            dataset_root() + normals_only);
  ASSERT_EQ(r.exit_code(), 0) << r.out;
  EXPECT_TRUE(r.has("resuming from " + b + "/checkpoints/ckpt_0000000001_normals.pt")) << r.out;
  got = export_bundle(b + "/checkpoints/last", dir.path("bundle_c"));
  ASSERT_TRUE(got.count("base.pth")) << "the resumed run's export has no base.pth";
  EXPECT_TRUE(got.at("base.pth") == from.at("base.pth")) << "the carried base changed through the resume";
}

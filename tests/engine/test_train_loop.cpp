#include <gtest/gtest.h>

#include <ATen/Parallel.h>

#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <sstream>

#include "rafare/core/atomic_file.h"
#include "tests/engine/tensorboard_decoder.h"
#include "tests/engine/toy_trainer.h"
#include "tests/expect_error.h"
#include "tests/temp_dir.h"

namespace {

using namespace rafare;
using rafare::testing::ToyOptions;
using rafare::testing::ToyRun;
using rafare::testing::ToyTrainer;
namespace fs = std::filesystem;
namespace tb = rafare::testing::tb;

class TrainLoop : public ::testing::Test {
 protected:
  void SetUp() override { at::set_num_threads(1); }  // one reduction order: bit-identical reruns
  rafare::testing::TempDir tmp_{"rafare_engine"};
  ToyOptions options(const std::string& dir) {
    ToyOptions o;
    o.work_dir = tmp_.path(dir);
    return o;
  }
};

ToyRun run_to_end(const ToyOptions& o) {
  ToyRun run;
  ToyTrainer t(o, &run);
  t.train();
  return run;
}

TEST_F(TrainLoop, RunsBothStagesAndLearns) {
  const ToyRun run = run_to_end(options("a"));
  ASSERT_EQ(run.losses.size(), 30u);
  EXPECT_EQ(run.losses.begin()->first, 1);
  EXPECT_EQ(run.losses.rbegin()->first, 30);
  double first = 0, last = 0;
  for (int64_t i = 1; i <= 5; ++i) first += run.losses.at(i).at("mse");
  for (int64_t i = 26; i <= 30; ++i) last += run.losses.at(i).at("mse");
  EXPECT_LT(last, first);
  // Same construction, same seed: the same run, bit for bit.
  EXPECT_EQ(run_to_end(options("b")).losses, run.losses);
}

TEST_F(TrainLoop, KillAndResumeRepeatsTheUninterruptedLossesExactly) {
  const ToyRun full = run_to_end(options("full"));

  ToyOptions o = options("killed");
  o.kill_at = 25;  // checkpoints at 10, 15 (stage end), 20; dies 5 iterations later
  ToyRun first;
  {
    ToyTrainer t(o, &first);
    EXPECT_THROW(t.train(), std::runtime_error);
  }  // the trainer is gone, as after a kill
  EXPECT_EQ(first.losses.size(), 25u);

  o.kill_at = 0;
  ToyRun second;
  ToyTrainer t(o, &second);
  const int64_t reads = rafare::CheckpointFile::files_read();
  const std::string path = t.resume("last");
  EXPECT_EQ(rafare::CheckpointFile::files_read() - reads, 1);  // state, checks and weights from one read
  EXPECT_EQ(fs::path(path).filename(), "ckpt_0000000020_tune.pt");
  EXPECT_EQ(t.iter(), 20);
  EXPECT_EQ(t.stage_index(), 1);
  EXPECT_EQ(second.restored_data.epoch, 1);     // tune's iteration 5 of 15 ends epoch 0
  EXPECT_EQ(second.restored_data.position, 0);
  t.train();
  ASSERT_EQ(second.losses.size(), 10u);
  for (int64_t i = 21; i <= 30; ++i) {
    EXPECT_EQ(second.losses.at(i).at("mse"), full.losses.at(i).at("mse")) << "iteration " << i;
    EXPECT_EQ(second.losses.at(i).at("l1"), full.losses.at(i).at("l1")) << "iteration " << i;
  }
  for (int64_t i = 1; i <= 25; ++i) EXPECT_EQ(first.losses.at(i), full.losses.at(i));

  // metrics.jsonl reads as one run: 1..30 once each, matching the losses.
  std::istringstream lines(read_file(o.work_dir + "/logs/metrics.jsonl"));
  std::string line;
  std::vector<int64_t> iters;
  while (std::getline(lines, line)) {
    const auto j = nlohmann::json::parse(line);
    if (j["kind"] != "train") continue;
    iters.push_back(j["iter"].get<int64_t>());
    EXPECT_EQ(j["losses"]["mse"].get<double>(), full.losses.at(iters.back()).at("mse"));
  }
  std::vector<int64_t> expected(30);
  for (int64_t i = 0; i < 30; ++i) expected[static_cast<size_t>(i)] = i + 1;
  EXPECT_EQ(iters, expected);
}

TEST_F(TrainLoop, AResumedRunShowsEachTensorBoardStepOnce) {
  ToyOptions full_options = options("full");
  full_options.tensorboard = true;
  const ToyRun full = run_to_end(full_options);

  ToyOptions o = options("killed");
  o.tensorboard = true;
  o.kill_at = 25;  // the last checkpoint is at 20: 21..25 are logged twice
  ToyRun first, second;
  {
    ToyTrainer t(o, &first);
    EXPECT_THROW(t.train(), std::runtime_error);
  }
  o.kill_at = 0;
  ToyTrainer t(o, &second);
  t.resume("last");
  t.train();

  size_t raw = 0;  // without the marker TensorBoard would show these
  for (const auto& e : fs::directory_iterator(o.work_dir + "/tb"))
    for (const auto& ev : tb::read_events(e.path().string()))
      for (const auto& v : ev.values) raw += v.first.find("/mse") != std::string::npos;
  EXPECT_EQ(raw, 35u);
  std::vector<int64_t> steps;
  for (const auto& s : tb::shown_scalars(o.work_dir + "/tb")) {
    if (s.tag.find("/mse") == std::string::npos) continue;
    steps.push_back(s.step);
    EXPECT_EQ(s.value, static_cast<float>(full.losses.at(s.step).at("mse"))) << "step " << s.step;
  }
  std::vector<int64_t> expected(30);
  for (int64_t i = 0; i < 30; ++i) expected[static_cast<size_t>(i)] = i + 1;
  EXPECT_EQ(steps, expected);
}

TEST_F(TrainLoop, ResumeFromAStageEndCheckpointStartsTheNextStage) {
  const ToyRun full = run_to_end(options("full"));
  ToyOptions o = options("s");
  o.kill_at = 17;
  o.checkpoint_period = 0;  // stage ends only: the last good one is warm's end at 15
  {
    ToyRun first;
    ToyTrainer t(o, &first);
    EXPECT_THROW(t.train(), std::runtime_error);
  }
  o.kill_at = 0;
  ToyRun second;
  ToyTrainer t(o, &second);
  EXPECT_EQ(fs::path(t.resume()).filename(), "ckpt_0000000015_warm.pt");
  EXPECT_EQ(t.stage_index(), 1);
  EXPECT_EQ(t.stage_iter(), 0);
  t.train();
  ASSERT_EQ(second.losses.size(), 15u);
  for (int64_t i = 16; i <= 30; ++i) EXPECT_EQ(second.losses.at(i), full.losses.at(i)) << i;
}

TEST_F(TrainLoop, RequestStopEndsAfterTheStepAndCanBeResumed) {
  const ToyRun full = run_to_end(options("full"));
  ToyOptions o = options("stop");
  struct StopAt : Hook {
    int priority() const override { return 200; }
    void after_step(TrainerBase& t) override {
      if (t.completed_iters() == 10) t.request_stop();
    }
  };
  {
    ToyRun first;
    ToyTrainer t(o, &first);
    t.register_hook(std::make_shared<StopAt>());
    t.train();
    EXPECT_TRUE(t.stopped());
    EXPECT_EQ(t.iter(), 10);
    EXPECT_EQ(first.losses.size(), 10u);
  }
  ToyRun second;
  ToyTrainer t(o, &second);
  t.resume();
  t.train();
  for (int64_t i = 11; i <= 30; ++i) EXPECT_EQ(second.losses.at(i), full.losses.at(i)) << i;
}

TEST_F(TrainLoop, NonFiniteLossStopsWithoutWritingACheckpoint) {
  ToyOptions o = options("nan");
  o.checkpoint_period = 5;
  o.nan_at = 10;  // a checkpoint iteration: its save must not happen
  ToyRun run;
  ToyTrainer t(o, &run);
  std::string message;
  try {
    t.train();
  } catch (const NonFiniteLossError& e) {
    message = e.what();
  }
  rafare::testing::expect_mentions(message, {"non-finite", "'mse'", "nan", "stage 'warm'", "iteration 10",
                                             "ckpt_0000000005_warm.pt"});
  std::vector<std::string> names;
  for (const auto& f : t.checkpoints().list()) names.push_back(fs::path(f).filename().string());
  EXPECT_EQ(names, std::vector<std::string>{"ckpt_0000000005_warm.pt"});
  EXPECT_EQ(fs::path(*t.checkpoints().last()).filename(), "ckpt_0000000005_warm.pt");
  EXPECT_EQ(run.losses.size(), 9u);  // no hook saw iteration 10
  // The text log says why the run stopped.
  const std::string log = read_file(o.work_dir + "/logs/train.log");
  EXPECT_NE(log.find("ERROR: non-finite loss 'l1' = "), std::string::npos) << log;  // nan or -nan
  EXPECT_NE(log.find(", 'mse' = "), std::string::npos) << log;
}

TEST_F(TrainLoop, CheckpointRunsBeforeValidationAndValidationLeavesTrainingUnchanged) {
  const ToyRun plain = run_to_end(options("plain"));
  ToyOptions o = options("val");
  o.val_period = 10;
  const ToyRun run = run_to_end(o);
  EXPECT_EQ(run.events, (std::vector<std::string>{"validate@10 after checkpoint", "validate@15 after checkpoint",
                                                  "validate@20 after checkpoint", "validate@30 after checkpoint"}));
  EXPECT_EQ(run.losses, plain.losses);  // validate() drew from the torch RNG; the hook restored it
  // Validation metrics are logged as kind "val".
  std::istringstream lines(read_file(o.work_dir + "/logs/metrics.jsonl"));
  std::string line;
  int vals = 0;
  while (std::getline(lines, line)) {
    const auto j = nlohmann::json::parse(line);
    if (j["kind"] == "val") {
      ++vals;
      EXPECT_TRUE(j["metrics"].contains("l1"));
    }
  }
  EXPECT_EQ(vals, 4);
}

TEST_F(TrainLoop, MetricsJsonlMatchesLossesLrAndCounters) {
  ToyOptions o = options("m");
  o.log_period = 4;
  ToyRun run;
  ToyTrainer t(o, &run);
  t.train();
  std::istringstream lines(read_file(o.work_dir + "/logs/metrics.jsonl"));
  std::string line;
  std::vector<int64_t> iters;
  while (std::getline(lines, line)) {
    const auto j = nlohmann::json::parse(line);
    ASSERT_EQ(j["kind"], "train");
    const int64_t it = j["iter"].get<int64_t>();
    iters.push_back(it);
    const bool warm = it <= 15;
    EXPECT_EQ(j["stage"], warm ? "warm" : "tune");
    EXPECT_EQ(j["stage_iter"].get<int64_t>(), warm ? it : it - 15);
    EXPECT_EQ(j["epoch"].get<int64_t>(), (j["stage_iter"].get<int64_t>() - 1) / 5);
    EXPECT_EQ(j["losses"]["mse"].get<double>(), run.losses.at(it).at("mse"));
    EXPECT_EQ(j["losses"]["l1"].get<double>(), run.losses.at(it).at("l1"));
    EXPECT_GE(j["time"].get<double>(), 0.0);
    const int64_t si = j["stage_iter"].get<int64_t>() - 1;  // the schedules' 0-based iteration
    const double lr = warm ? (si < 5 ? 1e-3 + 9e-3 * si / 5.0 : si < 10 ? 1e-2 : 5e-3)
                           : 5e-3 * (1.0 - std::max<int64_t>(0, si / 5 - 1) / 3.0);
    EXPECT_DOUBLE_EQ(j["lr"].get<double>(), lr) << line;
  }
  EXPECT_EQ(iters, (std::vector<int64_t>{4, 8, 12, 15, 16, 20, 24, 28, 30}));  // period and stage ends
  const std::string log = read_file(o.work_dir + "/logs/train.log");
  EXPECT_NE(log.find("stage 'tune' (2/2)"), std::string::npos) << log;
  EXPECT_NE(log.find("training done at iteration 30"), std::string::npos) << log;
}

TEST_F(TrainLoop, KeepsTheNewestCheckpointsAndTheLastPointer) {
  ToyOptions o = options("k");
  o.checkpoint_period = 4;
  o.keep = 2;
  ToyRun run;
  ToyTrainer t(o, &run);
  t.train();
  std::vector<std::string> names;
  for (const auto& f : t.checkpoints().list()) names.push_back(fs::path(f).filename().string());
  EXPECT_EQ(names, (std::vector<std::string>{"ckpt_0000000028_tune.pt", "ckpt_0000000030_tune.pt"}));
  EXPECT_EQ(read_file(o.work_dir + "/checkpoints/last"), "ckpt_0000000030_tune.pt\n");
  const CheckpointState s = read_checkpoint_state(o.work_dir + "/checkpoints/ckpt_0000000030_tune.pt");
  EXPECT_EQ(s.stage, "tune");
  EXPECT_EQ(s.iteration, 30);
  EXPECT_EQ(s.stage_iteration, 15);
  EXPECT_EQ(s.epoch, 3);
  EXPECT_EQ(s.seed, 7u);
  EXPECT_EQ(s.config_yaml, "toy: {}\n");
  EXPECT_EQ(std::get<std::string>(s.metadata.at("toy")), "yes");
  EXPECT_FALSE(s.rng.mt19937_64.empty());
  EXPECT_GT(s.rng.torch_cpu.numel(), 0);
  EXPECT_TRUE(s.schedules.count("tune.opt"));
}

TEST_F(TrainLoop, ResumeRefusesAnEditedScheduleOrMissingCheckpoint) {
  ToyOptions o = options("e");
  ToyRun run;
  {
    ToyTrainer t(o, &run);
    rafare::testing::expect_mentions(rafare::testing::error_of([&] { t.resume(); }),
                                     {"no checkpoint to resume from", "last"});
    t.train();
  }
  ToyTrainer t(o, &run);
  t.stages()[1].optimizers[0].schedule = LrSchedule(LrScheduleOptions{});  // constant 1e-3
  rafare::testing::expect_mentions(rafare::testing::error_of([&] { t.resume(); }),
                                   {"ckpt_0000000030_tune.pt", "LR schedule", "tune.opt"});
}

TEST_F(TrainLoop, TensorBoardAndProgressOutput) {
  ToyOptions o = options("tb");
  o.tensorboard = true;
  o.log_period = 5;
  std::ostringstream progress;
  o.progress = &progress;
  run_to_end(o);
  std::vector<fs::path> events;
  for (const auto& e : fs::directory_iterator(o.work_dir + "/tb")) events.push_back(e.path());
  ASSERT_EQ(events.size(), 1u);
  EXPECT_EQ(events[0].filename().string().rfind("events.out.tfevents.", 0), 0u);
  EXPECT_GT(fs::file_size(events[0]), 200u);
  const std::string out = progress.str();
  // Plain lines (no terminal): every 5 iterations per stage, with it/s, loss and ETA.
  EXPECT_NE(out.find("warm 5/15 "), std::string::npos) << out;
  EXPECT_NE(out.find("tune 15/15 "), std::string::npos) << out;
  EXPECT_NE(out.find(" it/s"), std::string::npos);
  EXPECT_NE(out.find(" mse "), std::string::npos);
  EXPECT_NE(out.find(" ETA "), std::string::npos);
  EXPECT_EQ(out.find('\r'), std::string::npos);
  // And the first iteration of each stage at once, with its time and memory.
  for (const char* stage : {"warm", "tune"}) {
    const size_t at = out.find(std::string(stage) + ": first iteration ");
    ASSERT_NE(at, std::string::npos) << out;
    const std::string line = out.substr(at, out.find('\n', at) - at);
    EXPECT_NE(line.find(" s, peak memory "), std::string::npos) << line;
    EXPECT_NE(line.find("iB ("), std::string::npos) << line;
    EXPECT_NE(line.find(" more available); 14 more at that rate: about 00:00"), std::string::npos) << line;
  }
  int n = 0;
  for (char c : out) n += c == '\n';
  EXPECT_EQ(n, 8);
}

TEST_F(TrainLoop, StageValidation) {
  ToyRun run;
  ToyTrainer t(options("v"), &run);
  Stage dup;
  dup.name = "warm";
  dup.max_iters = 1;
  rafare::testing::expect_mentions(rafare::testing::error_of([&] { t.add_stage(std::move(dup)); }),
                                   {"'warm'", "twice"});
  Stage empty;
  empty.name = "x";
  rafare::testing::expect_mentions(rafare::testing::error_of([&] { t.add_stage(std::move(empty)); }),
                                   {"'x'", "max_iters", ">= 1"});
  Stage bad;
  bad.name = "a b";
  bad.max_iters = 1;
  rafare::testing::expect_mentions(rafare::testing::error_of([&] { t.add_stage(std::move(bad)); }), {"'a b'"});
}

}  // namespace

// The RAFaRe trainer on real embedded data: it learns (overfitting four
// samples cuts the SDF loss 10x), a killed run resumes bit for bit, and all
// three stages run end to end with checkpoints, logs and validation meshes.
#include "rafare/engine/rafare_trainer.h"

#include <ATen/Parallel.h>
#include <gtest/gtest.h>

#include <torch/csrc/jit/serialization/pickle.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <fstream>
#include <numeric>

#include "rafare/core/atomic_file.h"
#include "rafare/core/config.h"
#include "rafare/core/rafare_schema.h"
#include "rafare/dataset/generator.h"
#include "rafare/engine/tensor_memory.h"
#include "rafare/nn/mixed_precision.h"
#include "tests/temp_dir.h"

namespace fs = std::filesystem;
using namespace rafare;

namespace {

// A small embedded dataset shared by the tests of this program (4 train samples).
const std::string& dataset_root() {
  static rafare::testing::TempDir dir("rafare_trainer_data");
  static const std::string root = [] {
    dataset::GeneratorOptions o;
    o.out = dir.path("ds");
    o.count = 6;
    o.resolution = 96;
    o.grid = 64;
    o.band = 0.06;
    o.points = 4000;
    o.seed = 3;
    o.subdivision = 1;
    dataset::make_dataset(o);
    return o.out;
  }();
  return root;
}

Config quick(const std::string& work_dir, std::vector<std::string> extra) {
  std::vector<std::string> o{"data.root=" + dataset_root(), "data.resolution=96", "data.num_workers=0",
                             "train.work_dir=" + work_dir, "model.normals.resolution=64"};
  o.insert(o.end(), extra.begin(), extra.end());
  return load_config(std::string(RAFARE_SOURCE_DIR) + "/configs/quick.yaml", o, rafare_schema());
}

// Records every step's losses.
struct LossRecorder : Hook {
  std::vector<std::map<std::string, double>> losses;
  int64_t stop_at = -1;
  void after_step(TrainerBase& t) override {
    losses.push_back(t.last_losses());
    if (t.completed_iters() == stop_at) t.request_stop();
  }
};

RafareTrainerExtras quiet(int64_t mesh_resolution = 32) {
  RafareTrainerExtras e;
  e.val_mesh_resolution = mesh_resolution;
  e.val_mesh_count = 1;
  e.progress = false;
  return e;
}

double mean_loss(const std::vector<std::map<std::string, double>>& l, size_t from, size_t to) {
  double s = 0;
  for (size_t i = from; i < to; ++i) s += l[i].at("loss");
  return s / static_cast<double>(to - from);
}

}  // namespace

namespace {

// 400 steps of f_base on the four training samples cut its loss tenfold.
void expect_overfits_four_samples(const std::string& tag, std::vector<std::string> extra) {
  rafare::testing::TempDir work("rafare_trainer_overfit" + tag);
  std::vector<std::string> o{"data.augment.enabled=false", "train.fine.enabled=false",
                             "train.normals.enabled=false", "train.base.max_iters=400",
                             "train.base.lr_steps=[10000]", "train.val_period=0", "train.checkpoint_period=0"};
  o.insert(o.end(), extra.begin(), extra.end());
  RafareTrainer t(quick(work.path("run"), o), quiet());
  auto rec = std::make_shared<LossRecorder>();
  t.register_hook(rec);
  t.train();
  ASSERT_EQ(rec->losses.size(), 400u);
  const double first = mean_loss(rec->losses, 0, 10), last = mean_loss(rec->losses, 390, 400);
  EXPECT_LT(last, first / 10) << "first 10 iterations " << first << ", last 10 " << last;
  EXPECT_TRUE(fs::exists(work.path("run/checkpoints/last")));
}

// A run killed in the fine stage and resumed from its last checkpoint takes
// the uninterrupted run's losses, bit for bit; returns those losses.
std::vector<double> expect_resumes_bit_for_bit(const std::string& tag, std::vector<std::string> extra) {
  at::set_num_threads(1);
  rafare::testing::TempDir work("rafare_trainer_resume" + tag);
  std::vector<std::string> o{"train.normals.enabled=false", "train.base.max_iters=8",
                             "train.fine.max_iters=6", "train.checkpoint_period=5", "train.val_period=0",
                             "runtime.deterministic=true"};
  o.insert(o.end(), extra.begin(), extra.end());
  std::vector<std::map<std::string, double>> straight;
  {
    RafareTrainer t(quick(work.path("a"), o), quiet());
    auto rec = std::make_shared<LossRecorder>();
    t.register_hook(rec);
    t.train();
    straight = rec->losses;
  }
  EXPECT_EQ(straight.size(), 14u);
  {
    RafareTrainer t(quick(work.path("b"), o), quiet());
    auto rec = std::make_shared<LossRecorder>();
    rec->stop_at = 12;  // killed in the fine stage, after the checkpoint at 10
    t.register_hook(rec);
    t.train();
  }
  RafareTrainer t(quick(work.path("b"), o), quiet());
  auto rec = std::make_shared<LossRecorder>();
  t.register_hook(rec);
  const int64_t reads = CheckpointFile::files_read();
  const std::string from = t.resume("last");
  EXPECT_EQ(CheckpointFile::files_read() - reads, 1);  // the carried modules' names too, from the same read
  EXPECT_NE(from.find("0000000010"), std::string::npos) << from;
  t.train();
  EXPECT_EQ(rec->losses.size(), 4u);
  for (size_t i = 0; i < 4 && i < rec->losses.size() && 10 + i < straight.size(); ++i)
    EXPECT_EQ(rec->losses[i].at("loss"), straight[10 + i].at("loss")) << "iteration " << 11 + i;
  at::set_num_threads(2);
  std::vector<double> losses;
  for (const auto& l : straight) losses.push_back(l.at("loss"));
  return losses;
}

}  // namespace

TEST(RafareTrainer, OverfittingFourSamplesCutsTheSdfLossTenfold) { expect_overfits_four_samples("", {}); }

TEST(RafareTrainer, AKilledRunResumesBitForBit) { expect_resumes_bit_for_bit("", {}); }

// train.<stage>.precision: bf16 (bfloat16 autocast of f_base's and f_fine's
// convolutions and matrix products) learns as float32 does and resumes bit for
// bit; its losses are not float32's, so the setting took effect. Where the CPU
// has no AVX512-BF16 the setting is refused (tests/engine/test_train_config.cpp).
TEST(RafareTrainer, Bf16AutocastLearnsAndResumesBitForBit) {
  if (!nn::cpu_has_bf16()) GTEST_SKIP() << "this CPU has no AVX512-BF16: train.*.precision=bf16 is refused here";
  expect_overfits_four_samples("_bf16", {"train.base.precision=bf16"});
  const std::vector<double> fp32 = expect_resumes_bit_for_bit("_fp32", {});
  const std::vector<double> bf16 =
      expect_resumes_bit_for_bit("_bf16", {"train.base.precision=bf16", "train.fine.precision=bf16"});
  ASSERT_EQ(fp32.size(), bf16.size());
  for (size_t i = 0; i < fp32.size(); ++i) {
    EXPECT_NE(fp32[i], bf16[i]) << "iteration " << i + 1 << ": bf16 took no effect";
    EXPECT_NEAR(bf16[i], fp32[i], 0.05 * std::abs(fp32[i])) << "iteration " << i + 1;
  }
}

TEST(RafareTrainer, AllThreeStagesRunWithCheckpointsLogsAndMeshes) {
  rafare::testing::TempDir work("rafare_trainer_stages");
  const Config c = quick(work.path("run"), {"train.base.max_iters=3", "train.fine.max_iters=2",
                                            "train.normals.max_iters=2", "train.val_period=0",
                                            "train.checkpoint_period=0"});
  RafareTrainer t(c, quiet());
  const auto modules = t.checkpoint_modules();
  for (const char* m : {"base", "fine", "normal_front", "normal_back", "disc_front", "disc_back"})
    EXPECT_TRUE(modules.count(m)) << m;
  t.train();
  for (const auto& [k, v] : t.last_losses()) EXPECT_TRUE(std::isfinite(v)) << k;
  EXPECT_TRUE(t.last_losses().count("g_l1"));
  EXPECT_TRUE(fs::exists(work.path("run/logs/metrics.jsonl")));
  EXPECT_TRUE(fs::exists(work.path("run/logs/train.log")));
  int meshes = 0, events = 0;
  for (auto& e : fs::directory_iterator(work.path("run/meshes"))) meshes += e.path().extension() == ".ply";
  for (auto& e : fs::directory_iterator(work.path("run/tb"))) events += 1;
  EXPECT_EQ(meshes, 2) << "one val mesh at the end of base and one of fine";
  EXPECT_EQ(events, 1);
}

// train.<stage>.accumulate: a batch of 4 as 2 x 2 (2 as 2 x 1 in the
// normals stage) makes the update of the whole batch in every stage; float64,
// so that only summation order can differ.
TEST(RafareTrainer, GradientAccumulationMakesTheWholeBatchsUpdate) {
  at::set_num_threads(1);
  rafare::testing::TempDir work("rafare_trainer_accumulate");
  const std::vector<std::string> o{"train.base.max_iters=4", "train.fine.max_iters=3", "train.normals.max_iters=3",
                                   "train.normals.batch_size=2", "train.checkpoint_period=0", "train.val_period=0",
                                   "runtime.deterministic=true", "runtime.dtype=float64"};
  std::vector<std::string> acc = o;
  for (const char* k : {"train.base.accumulate=2", "train.fine.accumulate=2", "train.normals.accumulate=2"})
    acc.push_back(k);
  RafareTrainer whole(quick(work.path("whole"), o), quiet()), parts(quick(work.path("parts"), acc), quiet());
  EXPECT_EQ(parts.stages()[0].notes.back(), "gradient accumulation: 2 micro-batches of 2 image(s) per step");
  EXPECT_EQ(parts.stages()[2].notes.back(), "gradient accumulation: 2 micro-batches of 1 image(s) per step");
  auto rw = std::make_shared<LossRecorder>(), rp = std::make_shared<LossRecorder>();
  whole.register_hook(rw);
  parts.register_hook(rp);
  whole.train();
  parts.train();
  ASSERT_EQ(rw->losses.size(), 10u);
  ASSERT_EQ(rp->losses.size(), 10u);
  for (size_t i = 0; i < 10; ++i)
    for (const auto& [k, v] : rw->losses[i])
      EXPECT_NEAR(rp->losses[i].at(k), v, 1e-9 * std::max(1.0, std::abs(v))) << k << " at iteration " << i + 1;
  const auto mw = whole.checkpoint_modules(), mp = parts.checkpoint_modules();
  for (const auto& [name, m] : mw) {
    double d2 = 0, n2 = 0;
    const auto pw = m->named_parameters(), pp = mp.at(name)->named_parameters();
    for (const auto& item : pw) {
      d2 += (item.value() - pp[item.key()]).pow(2).sum().item<double>();
      n2 += item.value().pow(2).sum().item<double>();
    }
    EXPECT_LT(std::sqrt(d2 / n2), 1e-9) << name;
  }
  at::set_num_threads(2);
}

TEST(RafareTrainer, AnAccumulationThatDoesNotDivideTheBatchIsAnErrorNamingTheKeys) {
  rafare::testing::TempDir work("rafare_trainer_accumulate_bad");
  try {
    RafareTrainer t(quick(work.path("w"), {"train.base.batch_size=4", "train.base.accumulate=3"}), quiet());
    FAIL() << "expected an error";
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("train.base.accumulate = 3 does not divide the 4 images"), std::string::npos) << m;
    EXPECT_NE(m.find("train.base.batch_size = 4"), std::string::npos) << m;
  }
}

// train.normals.max_iters past niter + niter_decay epochs of the training
// split would train its last iterations at LR 0: refused before any step,
// naming the keys and the largest useful count.
TEST(RafareTrainer, NormalsIterationsPastTheLinearDecayAreAnErrorNamingTheKeys) {
  rafare::testing::TempDir work("rafare_trainer_lr_zero");
  // 4 training samples at batch 1: 4 iterations per epoch, LR 0 after 3 + 2 epochs
  const std::vector<std::string> o{"train.base.enabled=false", "train.fine.enabled=false", "train.normals.niter=3",
                                   "train.normals.niter_decay=2"};
  auto with = [&](std::vector<std::string> extra) {
    extra.insert(extra.begin(), o.begin(), o.end());
    return quick(work.path("w"), extra);
  };
  try {
    RafareTrainer t(with({"train.normals.max_iters=21"}), quiet());
    FAIL() << "expected an error";
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("train.normals.niter + train.normals.niter_decay = 3 + 2 = 5 epochs"), std::string::npos) << m;
    EXPECT_NE(m.find("6 epochs (21 iterations of 4 per epoch)"), std::string::npos) << m;
    EXPECT_NE(m.find("at most 5 epochs (20 iterations)"), std::string::npos) << m;
  }
  EXPECT_FALSE(fs::exists(work.path("w/checkpoints")));
  EXPECT_NO_THROW(RafareTrainer(with({"train.normals.max_iters=20"}), quiet()));
}

// A NaN or Inf loss in any stage of the real trainer stops the run at once,
// naming stage, iteration and loss; the last good checkpoint and `last` stay.
TEST(RafareTrainer, ANonFiniteLossInAnyStageStopsAndKeepsTheLastGoodCheckpoint) {
  rafare::testing::TempDir work("rafare_trainer_nonfinite");
  struct Case {
    const char* stage;
    double value;
    const char* printed;
    const char* last_good;  // checkpoints every 2 iterations; 4 per stage
  };
  const double inf = std::numeric_limits<double>::infinity();
  for (const Case& c : {Case{"base", std::nan(""), "nan", "ckpt_0000000002_base.pt"},
                        Case{"fine", inf, "inf", "ckpt_0000000006_fine.pt"},
                        Case{"normals", -inf, "-inf", "ckpt_0000000010_normals.pt"}}) {
    SCOPED_TRACE(c.stage);
    const std::string dir = work.path(c.stage);
    RafareTrainerExtras extras = quiet();
    extras.inject_nonfinite = RafareTrainerExtras::NonFiniteInjection{c.stage, 3, c.value};
    RafareTrainer t(quick(dir, {"train.base.max_iters=4", "train.fine.max_iters=4", "train.normals.max_iters=4",
                                "train.checkpoint_period=2", "train.val_period=0"}),
                    extras);
    std::string message;
    try {
      t.train();
      ADD_FAILURE() << "expected a NonFiniteLossError";
    } catch (const NonFiniteLossError& e) {
      message = e.what();
    }
    for (const std::string& part : {std::string("'loss' = ") + c.printed, std::string("stage '") + c.stage + "'",
                                    std::string("iteration 3 of 4"), std::string(c.last_good)})
      EXPECT_NE(message.find(part), std::string::npos) << part << " not in: " << message;
    EXPECT_EQ(read_file(dir + "/checkpoints/last"), std::string(c.last_good) + "\n");
    std::vector<std::string> files;
    for (const auto& e : fs::directory_iterator(dir + "/checkpoints"))
      if (e.path().extension() == ".pt") files.push_back(e.path().filename().string());
    std::sort(files.begin(), files.end());
    ASSERT_FALSE(files.empty());
    EXPECT_EQ(files.back(), c.last_good) << "nothing is saved after the bad step";
    EXPECT_EQ(read_checkpoint_state(dir + "/checkpoints/" + c.last_good).stage, c.stage);
    EXPECT_NE(read_file(dir + "/logs/train.log").find("ERROR: non-finite loss"), std::string::npos);
  }
}

// The normals stage with model.normals.lambda_vgg: the perceptual loss is
// built from the given torchvision weights, reported in the losses and the
// log, and changes what the generators learn; without it the log says it is off.
TEST(RafareTrainer, VggPerceptualLossChangesTheNormalGenerators) {
  rafare::testing::TempDir work("rafare_trainer_vgg");
  c10::Dict<std::string, at::Tensor> vgg;
  {
    nn::VGGLoss shapes;
    at::manual_seed(11);
    for (const auto& p : shapes->named_parameters()) vgg.insert(p.key(), at::randn(p.value().sizes()) * 0.05);
  }
  const std::vector<char> bytes = torch::jit::pickle_save(c10::IValue(vgg));
  std::ofstream(work.path("vgg19.pth"), std::ios::binary).write(bytes.data(), std::streamsize(bytes.size()));
  auto run = [&](const std::string& name, std::vector<std::string> extra) {
    extra.insert(extra.end(), {"train.base.enabled=false", "train.fine.enabled=false", "train.normals.max_iters=1",
                               "train.val_period=0", "train.checkpoint_period=0", "runtime.deterministic=true"});
    RafareTrainer t(quick(work.path(name), extra), quiet());
    t.train();
    std::map<std::string, at::Tensor> w;
    for (const auto& p : t.checkpoint_modules().at("normal_front")->named_parameters()) w[p.key()] = p.value().clone();
    return std::make_pair(t.last_losses(), w);
  };
  const auto [off_losses, off] = run("off", {});
  const auto [on_losses, on] =
      run("on", {"model.normals.lambda_vgg=10", "model.normals.vgg_weights=" + work.path("vgg19.pth")});
  EXPECT_FALSE(off_losses.count("g_vgg"));
  ASSERT_TRUE(on_losses.count("g_vgg"));
  EXPECT_GT(on_losses.at("g_vgg"), 0.0);
  EXPECT_NEAR(on_losses.at("loss"), off_losses.at("loss") + on_losses.at("g_vgg"), 1e-4 * on_losses.at("loss"));
  double changed = 0;
  for (const auto& [k, t] : on) changed = std::max(changed, (t - off.at(k)).abs().max().item<double>());
  EXPECT_GT(changed, 0.0) << "the VGG term must reach the generator's gradient";
  const std::string log_on = rafare::read_file(work.path("on/logs/train.log"));
  const std::string log_off = rafare::read_file(work.path("off/logs/train.log"));
  EXPECT_NE(log_on.find("VGG19 perceptual loss on: lambda 10"), std::string::npos) << log_on;
  EXPECT_NE(log_off.find("VGG19 perceptual loss off"), std::string::npos) << log_off;
  // A file that is not a VGG19 state dict is named.
  c10::Dict<std::string, at::Tensor> other;
  other.insert("x", at::zeros({2}));
  const std::vector<char> b2 = torch::jit::pickle_save(c10::IValue(other));
  std::ofstream(work.path("other.pth"), std::ios::binary).write(b2.data(), std::streamsize(b2.size()));
  try {
    RafareTrainer t(quick(work.path("bad"), {"model.normals.lambda_vgg=10", "model.normals.vgg_weights=" +
                                                                                 work.path("other.pth")}),
                    quiet());
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("other.pth"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("features.0.weight"), std::string::npos) << e.what();
  }
}

// model.normals.gan = false: no discriminators, the generators learn the L1
// regression alone, and the log says so.
TEST(RafareTrainer, NormalsWithoutGanHaveNoDiscriminators) {
  rafare::testing::TempDir work("rafare_trainer_nogan");
  RafareTrainer t(quick(work.path("run"), {"train.base.enabled=false", "train.fine.enabled=false",
                                           "train.normals.max_iters=2", "train.val_period=0",
                                           "train.checkpoint_period=0", "model.normals.gan=false"}),
                  quiet());
  const auto modules = t.checkpoint_modules();
  EXPECT_TRUE(modules.count("normal_front") && modules.count("normal_back"));
  EXPECT_FALSE(modules.count("disc_front") || modules.count("disc_back"));
  t.train();
  EXPECT_TRUE(t.last_losses().count("g_l1"));
  EXPECT_FALSE(t.last_losses().count("g_gan") || t.last_losses().count("d"));
  // float32 sums: equal to rounding.
  EXPECT_NEAR(t.last_losses().at("loss"), t.last_losses().at("g_l1"), 1e-6 * t.last_losses().at("g_l1"));
  const std::string log = rafare::read_file(work.path("run/logs/train.log"));
  EXPECT_NE(log.find("no discriminators (model.normals.gan = false)"), std::string::npos) << log;
}

TEST(RafareTrainer, AFineStageWithoutSdfModelIsAnError) {
  rafare::testing::TempDir work("rafare_trainer_err");
  try {
    RafareTrainer t(quick(work.path("run"), {"model.type=occupancy"}));
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("model.type"), std::string::npos) << e.what();
  }
}

namespace {

// The tensor bytes each stage's first step took beyond what was held before it.
struct FirstStepPeak : Hook {
  std::map<std::string, int64_t> extra;
  int64_t before = 0;
  void before_step(TrainerBase& t) override {
    if (t.stage_iter() != 0) return;
    before = TensorMemoryMeter::current_bytes();
    TensorMemoryMeter::reset_peak();
  }
  void after_step(TrainerBase& t) override {
    if (t.stage_iter() == 0) extra[t.stage().name] = TensorMemoryMeter::peak_bytes() - before;
  }
};

}  // namespace

TEST(RafareTrainer, TheMemoryEstimateMatchesEachStagesFirstStepAndChangesNothing) {
  at::set_num_threads(1);
  rafare::testing::TempDir work("rafare_trainer_memory");
  for (const char* accumulate : {"1", "2"}) {
    SCOPED_TRACE(std::string("accumulate ") + accumulate);
    std::vector<std::string> o{"train.base.max_iters=3", "train.fine.max_iters=2", "train.normals.max_iters=2",
                               "train.normals.batch_size=2", "train.checkpoint_period=0", "train.val_period=0",
                               "runtime.deterministic=true"};
    for (const char* s : {"base", "fine", "normals"}) o.push_back(std::string("train.") + s + ".accumulate=" + accumulate);
    RafareTrainerExtras extras = quiet();
    extras.hooks = false;
    RafareTrainer probed(quick(work.path(std::string("probed") + accumulate), o), extras);
    RafareTrainer plain(quick(work.path(std::string("plain") + accumulate), o), extras);
    const auto estimates = probed.estimate_memory();
    ASSERT_EQ(estimates.size(), 3u);
    auto peaks = std::make_shared<FirstStepPeak>();
    probed.register_hook(peaks);
    probed.train();
    plain.train();
    for (const auto& e : estimates) {
      const double measured = static_cast<double>(peaks->extra.at(e.stage));
      std::printf("%s (accumulate %s): estimated %lld, first step %lld bytes (%.3f)\n", e.stage.c_str(), accumulate,
                  static_cast<long long>(e.tensor_bytes()), static_cast<long long>(measured),
                  static_cast<double>(e.tensor_bytes()) / measured);
      EXPECT_GT(e.per_image_bytes, 0) << e.stage;
      // Tensor bytes: what the meter counts (resident memory adds the
      // allocator's share, kResidentPerTensorByte).
      EXPECT_GE(static_cast<double>(e.tensor_bytes()), 0.95 * measured) << e.stage;
      EXPECT_LE(static_cast<double>(e.tensor_bytes()), 1.10 * measured) << e.stage;
    }
    // The probes left weights, buffers and RNGs as they were: the same run.
    const auto mp = probed.checkpoint_modules(), mq = plain.checkpoint_modules();
    for (const auto& [name, m] : mp) {
      const auto a = m->named_parameters(), b = mq.at(name)->named_parameters();
      for (const auto& item : a) EXPECT_TRUE(at::equal(item.value(), b[item.key()])) << name << "." << item.key();
    }
  }
  at::set_num_threads(2);
}

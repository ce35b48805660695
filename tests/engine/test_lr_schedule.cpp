#include <gtest/gtest.h>

#include <torch/optim/adam.h>
#include <torch/optim/adamw.h>
#include <torch/optim/rmsprop.h>
#include <torch/optim/sgd.h>

#include <cmath>

#include "rafare/core/config.h"
#include "rafare/core/rafare_schema.h"
#include "rafare/engine/lr_schedule.h"
#include "rafare/engine/train_config.h"
#include "tests/expect_error.h"
#include "tests/temp_dir.h"

namespace {

using namespace rafare;
using rafare::testing::error_of;
using rafare::testing::expect_mentions;

LrSchedule paper_base() {  // FACTS: 1e-4 -> 1e-3 over epoch 0, x0.1 at epoch 10
  LrScheduleOptions o;
  o.kind = LrScheduleKind::kWarmupStep;
  o.lr = 1e-3;
  o.warmup_lr = 1e-4;
  o.warmup_epochs = 1;
  o.lr_steps = {10};
  o.gamma = 0.1;
  return LrSchedule(o);
}

LrSchedule pix2pixhd(int64_t niter, int64_t niter_decay) {  // Adam 2e-4, constant then linear to 0
  LrScheduleOptions o;
  o.kind = LrScheduleKind::kLinearDecay;
  o.lr = 2e-4;
  o.niter = niter;
  o.niter_decay = niter_decay;
  return LrSchedule(o);
}

TEST(LrSchedule, WarmupIsLinearByIteration) {
  const LrSchedule s = paper_base();
  const int64_t ipe = 100;
  EXPECT_DOUBLE_EQ(s.lr_at(0, ipe), 1e-4);
  EXPECT_DOUBLE_EQ(s.lr_at(50, ipe), 1e-4 + 0.5 * 9e-4);
  EXPECT_DOUBLE_EQ(s.lr_at(99, ipe), 1e-4 + 0.99 * 9e-4);
  for (int64_t i = 1; i < ipe; ++i) EXPECT_GT(s.lr_at(i, ipe), s.lr_at(i - 1, ipe));
  EXPECT_DOUBLE_EQ(s.lr_at(100, ipe), 1e-3);  // warm-up over: the base LR
}

TEST(LrSchedule, StepsAtListedEpochs) {
  const LrSchedule s = paper_base();
  const int64_t ipe = 7;
  EXPECT_DOUBLE_EQ(s.lr_at(10 * ipe - 1, ipe), 1e-3);  // last iteration of epoch 9
  EXPECT_DOUBLE_EQ(s.lr_at(10 * ipe, ipe), 1e-4);      // first of epoch 10
  EXPECT_DOUBLE_EQ(s.lr_at(29 * ipe + 6, ipe), 1e-4);

  LrScheduleOptions o;
  o.kind = LrScheduleKind::kWarmupStep;
  o.lr = 1.0;
  o.lr_steps = {2, 5};
  o.gamma = 0.5;
  const LrSchedule two(o);  // no warm-up
  EXPECT_DOUBLE_EQ(two.lr_at(0, 3), 1.0);
  EXPECT_DOUBLE_EQ(two.lr_at(6, 3), 0.5);
  EXPECT_DOUBLE_EQ(two.lr_at(14, 3), 0.5);
  EXPECT_DOUBLE_EQ(two.lr_at(15, 3), 0.25);
}

TEST(LrSchedule, FractionalWarmup) {
  LrScheduleOptions o;
  o.kind = LrScheduleKind::kWarmupStep;
  o.lr = 1.0;
  o.warmup_lr = 0.0;
  o.warmup_epochs = 0.5;
  const LrSchedule s(o);
  EXPECT_DOUBLE_EQ(s.lr_at(5, 20), 0.5);  // 5 of 10 warm-up iterations
  EXPECT_DOUBLE_EQ(s.lr_at(10, 20), 1.0);
}

TEST(LrSchedule, Pix2PixHDLinearDecay) {
  const LrSchedule s = pix2pixhd(100, 100);
  const int64_t ipe = 3;
  EXPECT_DOUBLE_EQ(s.lr_at(0, ipe), 2e-4);
  EXPECT_DOUBLE_EQ(s.lr_at(100 * ipe + 2, ipe), 2e-4);  // epoch 100 (0-based) still the base LR
  // pix2pixHD lowers the LR by lr/niter_decay after every epoch past niter.
  for (int64_t e = 101; e < 200; ++e)
    EXPECT_NEAR(s.lr_at(e * ipe, ipe), 2e-4 * (1.0 - double(e - 100) / 100.0), 1e-18) << e;
  EXPECT_NEAR(s.lr_at(199 * ipe, ipe), 2e-6, 1e-18);
  EXPECT_EQ(s.lr_at(200 * ipe, ipe), 0.0);
  EXPECT_EQ(s.lr_at(500 * ipe, ipe), 0.0);  // clamped, never negative
  EXPECT_EQ(s.lr_at(100 * ipe + 1, ipe), s.lr_at(100 * ipe + 2, ipe));  // constant within an epoch
}

// A stage that runs past niter + niter_decay would train at LR 0 (the
// weights never change), so it is refused: exactly the first iteration past
// the last epoch with a non-zero LR is too many.
TEST(LrSchedule, ALinearDecayStagePastItsLastEpochIsRefused) {
  const LrSchedule s = pix2pixhd(3, 2);
  const int64_t ipe = 576;
  EXPECT_EQ(s.epochs_with_lr(), 5);
  EXPECT_GT(s.lr_at(5 * ipe - 1, ipe), 0.0);  // the last iteration allowed still learns
  EXPECT_EQ(s.lr_at(5 * ipe, ipe), 0.0);      // the first refused one would not
  EXPECT_NO_THROW(s.check_covers(5 * ipe, ipe, "train.normals."));
  expect_mentions(error_of([&] { s.check_covers(5 * ipe + 1, ipe, "train.normals."); }),
                  {"train.normals.niter + train.normals.niter_decay = 3 + 2 = 5 epochs", "6 epochs",
                   "2881 iterations of 576", "last 1 iterations", "at most 5 epochs (2880 iterations)"});
  expect_mentions(error_of([&] { s.check_covers(7 * ipe, ipe, "train.normals."); }), {"7 epochs", "last 1152"});
  // the other kinds have no end
  EXPECT_EQ(paper_base().epochs_with_lr(), -1);
  EXPECT_NO_THROW(paper_base().check_covers(1000000, 1, "train.base."));
}

TEST(LrSchedule, ConstantAndBadParameters) {
  LrScheduleOptions o;
  o.lr = 0.3;
  EXPECT_EQ(LrSchedule(o).lr_at(12345, 10), 0.3);
  o.lr = 0;
  expect_mentions(error_of([&] { LrSchedule{o}; }), {"lr", "0", "> 0"});
  o.lr = 1;
  o.kind = LrScheduleKind::kWarmupStep;
  o.lr_steps = {5, 3};
  expect_mentions(error_of([&] { LrSchedule{o}; }), {"lr_steps", "[5, 3]", "increasing"});
  o.kind = LrScheduleKind::kLinearDecay;
  o.niter_decay = 0;
  expect_mentions(error_of([&] { LrSchedule{o}; }), {"niter_decay", ">= 1"});
  expect_mentions(error_of([&] { parse_lr_schedule_kind("cosine"); }), {"cosine", "warmup_step", "linear_decay"});
}

TEST(LrSchedule, StateRoundTripsAndDetectsEditedSchedules) {
  const LrSchedule s = paper_base();
  EXPECT_NO_THROW(s.check_state(s.state(), "ckpt"));
  auto edited = s.state();
  edited["gamma"] = 0.5;
  expect_mentions(error_of([&] { s.check_state(edited, "ckpt.pt"); }), {"ckpt.pt", "gamma", "0.5", "0.1"});
  LrScheduleOptions o;
  o.kind = LrScheduleKind::kLinearDecay;
  o.niter_decay = 10;
  expect_mentions(error_of([&] { s.check_state(LrSchedule(o).state(), "x"); }), {"x"});
}

TEST(LrSchedule, SetsEveryParamGroupOfRmspropAdamAndSgd) {
  auto w = torch::zeros({3}, torch::requires_grad());
  auto b = torch::zeros({1}, torch::requires_grad());
  std::vector<torch::optim::OptimizerParamGroup> groups{torch::optim::OptimizerParamGroup({w}),
                                                        torch::optim::OptimizerParamGroup({b})};
  torch::optim::RMSprop rms(groups, torch::optim::RMSpropOptions(1e-3));
  torch::optim::Adam adam(groups, torch::optim::AdamOptions(2e-4));
  torch::optim::SGD sgd(groups, torch::optim::SGDOptions(0.1));
  for (torch::optim::Optimizer* opt : std::vector<torch::optim::Optimizer*>{&rms, &adam, &sgd}) {
    set_learning_rate(*opt, 0.0123);
    ASSERT_EQ(opt->param_groups().size(), 2u);
    for (auto& g : opt->param_groups()) EXPECT_EQ(g.options().get_lr(), 0.0123);
    EXPECT_EQ(get_learning_rate(*opt), 0.0123);
  }
  EXPECT_EQ(static_cast<torch::optim::RMSpropOptions&>(rms.param_groups()[1].options()).lr(), 0.0123);
  EXPECT_EQ(static_cast<torch::optim::AdamOptions&>(adam.param_groups()[0].options()).lr(), 0.0123);
}

// The train.* keys carry the paper's settings (FACTS.md) by default.
TEST(TrainConfig, DefaultsAreThePapers) {
  const Config c = Config::defaults(rafare_schema(), "base");
  const TrainConfig t = train_config_from(c);
  EXPECT_EQ(t.work_dir, "experiments/base");
  EXPECT_EQ(t.checkpoint_period, 1000);
  EXPECT_EQ(t.keep_checkpoints, 3);
  EXPECT_EQ(t.log_period, 20);
  EXPECT_EQ(t.val_period, 1000);
  ASSERT_EQ(t.stages.size(), 3u);
  const StageConfig& base = t.stages[0];
  EXPECT_EQ(base.name, "base");
  EXPECT_EQ(base.optimizer, "rmsprop");
  EXPECT_EQ(base.batch_size, 12);
  EXPECT_EQ(base.epochs, 30);
  EXPECT_EQ(base.points, 5000);
  EXPECT_EQ(base.iterations(100), 3000);
  const LrSchedule s(base.schedule);
  EXPECT_DOUBLE_EQ(s.lr_at(0, 100), 1e-4);
  EXPECT_DOUBLE_EQ(s.lr_at(100, 100), 1e-3);
  EXPECT_DOUBLE_EQ(s.lr_at(1000, 100), 1e-4);
  EXPECT_EQ(t.stages[1].batch_size, 24);
  EXPECT_EQ(t.stages[1].optimizer, "rmsprop");
  const StageConfig& normals = t.stages[2];
  EXPECT_EQ(normals.optimizer, "adam");
  EXPECT_EQ(normals.betas, (std::vector<double>{0.5, 0.999}));
  EXPECT_EQ(normals.schedule.kind, LrScheduleKind::kLinearDecay);
  EXPECT_DOUBLE_EQ(normals.schedule.lr, 2e-4);

  auto params = std::vector<at::Tensor>{torch::zeros({2}, torch::requires_grad())};
  auto adam = make_optimizer(normals, params);
  auto& ao = static_cast<torch::optim::AdamOptions&>(adam->param_groups()[0].options());
  EXPECT_EQ(std::get<0>(ao.betas()), 0.5);
  EXPECT_EQ(std::get<1>(ao.betas()), 0.999);
  EXPECT_EQ(ao.lr(), 2e-4);
  auto rms = make_optimizer(base, params);
  EXPECT_NE(dynamic_cast<torch::optim::RMSprop*>(rms.get()), nullptr);
  EXPECT_EQ(get_learning_rate(*rms), 1e-3);
  EXPECT_EQ(ao.weight_decay(), 0.0);  // none unless asked
}

// weight_decay: decoupled for adamw (a zero gradient still shrinks every
// weight by exactly lr x wd), an L2 gradient for adam (its first step then
// moves each weight by lr toward 0) and for rmsprop.
TEST(TrainConfig, WeightDecayIsDecoupledForAdamWAndL2ForTheOthers) {
  rafare::testing::TempDir tmp;
  const std::string f = tmp.write("c.yaml", "train:\n  base:\n    optimizer: adamw\n    weight_decay: 0.05\n"
                                            "    lr: 0.01\n    betas: [0.8, 0.99]\n");
  const Config c = load_config(f, rafare_schema());
  const StageConfig base = train_config_from(c).stages[0];
  EXPECT_EQ(base.optimizer, "adamw");
  EXPECT_DOUBLE_EQ(base.weight_decay, 0.05);
  auto step_with_zero_gradient = [](const StageConfig& s) {
    at::Tensor w = torch::full({3}, 2.0, torch::requires_grad());
    auto opt = make_optimizer(s, {w});
    w.mutable_grad() = torch::zeros({3});
    opt->step();
    return w.detach();
  };
  auto adamw = make_optimizer(base, {torch::zeros({1}, torch::requires_grad())});
  ASSERT_NE(dynamic_cast<torch::optim::AdamW*>(adamw.get()), nullptr);
  const auto& wo = static_cast<torch::optim::AdamWOptions&>(adamw->param_groups()[0].options());
  EXPECT_EQ(wo.weight_decay(), 0.05);
  EXPECT_EQ(std::get<0>(wo.betas()), 0.8);
  EXPECT_EQ(std::get<1>(wo.betas()), 0.99);
  EXPECT_TRUE(torch::allclose(step_with_zero_gradient(base), torch::full({3}, 2.0 * (1 - 0.01 * 0.05)), 0, 1e-7));
  StageConfig plain = base;
  plain.weight_decay = 0;  // AdamW without decay: a zero gradient leaves the weights
  EXPECT_TRUE(torch::equal(step_with_zero_gradient(plain), torch::full({3}, 2.0)));
  StageConfig adam = base;
  adam.optimizer = "adam";
  EXPECT_TRUE(torch::allclose(step_with_zero_gradient(adam), torch::full({3}, 2.0 - 0.01), 0, 1e-6));
  StageConfig rms = base;
  rms.optimizer = "rmsprop";
  auto r = make_optimizer(rms, {torch::zeros({1}, torch::requires_grad())});
  EXPECT_EQ(static_cast<torch::optim::RMSpropOptions&>(r->param_groups()[0].options()).weight_decay(), 0.05);
  expect_mentions(error_of([&] { load_config(f, {"train.base.weight_decay=-1"}, rafare_schema()); }),
                  {"train.base.weight_decay"});
}

TEST(TrainConfig, OverridesAndErrors) {
  rafare::testing::TempDir tmp;
  const std::string f = tmp.write("quick.yaml", "train:\n  work_dir: runs/q\n  fine:\n    enabled: false\n");
  const Config c = load_config(f, {"train.normals.max_iters=7", "train.base.lr_steps=[2,4]"}, rafare_schema());
  const TrainConfig t = train_config_from(c);
  EXPECT_EQ(t.work_dir, "runs/q");
  ASSERT_EQ(t.stages.size(), 2u);
  EXPECT_EQ(t.stages[1].name, "normals");
  EXPECT_EQ(t.stages[1].iterations(1000), 7);
  EXPECT_EQ(t.stages[0].schedule.lr_steps, (std::vector<int64_t>{2, 4}));

  expect_mentions(error_of([&] { load_config(f, {"train.base.optimizer=sgd"}, rafare_schema()); }),
                  {"train.base.optimizer", "sgd", "rmsprop", "adam", "adamw"});
  expect_mentions(error_of([&] { load_config(f, {"train.base.lr_steps=[4,2]"}, rafare_schema()); }),
                  {"train.base.lr_steps", "increasing"});
  expect_mentions(error_of([&] { load_config(f, {"train.normals.betas=[0.5]"}, rafare_schema()); }),
                  {"train.normals.betas", "exactly 2"});
  // epochs past pix2pixHD's niter + niter_decay: refused when the config is
  // read (a max_iters stage by the trainer, which knows its epochs' length)
  expect_mentions(error_of([&] {
                    load_config(f, {"train.normals.epochs=7", "train.normals.niter=3", "train.normals.niter_decay=2"},
                                rafare_schema());
                  }),
                  {"train.normals.epochs' = 7", "'train.normals.niter' + 'train.normals.niter_decay' = 3 + 2 = 5",
                   "from epoch 6 on", "last 2 epoch(s)"});
  EXPECT_NO_THROW(load_config(
      f, {"train.normals.epochs=5", "train.normals.niter=3", "train.normals.niter_decay=2"}, rafare_schema()));
  EXPECT_NO_THROW(load_config(f, {"train.normals.epochs=7", "train.normals.niter=3", "train.normals.niter_decay=2",
                                  "train.normals.enabled=false"},
                              rafare_schema()));
  expect_mentions(error_of([&] {
                    train_config_from(load_config(f, {"train.base.enabled=false", "train.normals.enabled=false"},
                                                  rafare_schema()));
                  }),
                  {"no stage", "train.base.enabled"});
}

}  // namespace

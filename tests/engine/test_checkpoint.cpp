#include <gtest/gtest.h>

#include <ATen/CPUGeneratorImpl.h>
#include <ATen/Parallel.h>
#include <torch/serialize.h>

#include <cstdio>
#include <filesystem>
#include <fstream>

#include "rafare/core/atomic_file.h"
#include "rafare/engine/checkpoint.h"
#include "tests/engine/toy_trainer.h"
#include "tests/expect_error.h"
#include "tests/temp_dir.h"

namespace {

using namespace rafare;
using rafare::testing::error_of;
using rafare::testing::expect_mentions;
using rafare::testing::TempDir;
using rafare::testing::ToyMlp;
namespace fs = std::filesystem;

// One training step of `model` with `opt` on a toy batch; returns the loss.
double step(ToyMlp& model, torch::optim::Optimizer& opt, std::mt19937_64& rng) {
  auto [x, y] = rafare::testing::toy_batch(rng);
  opt.zero_grad();
  torch::Tensor loss = (model->forward(x) - y).pow(2).mean();
  loss.backward();
  opt.step();
  return loss.item<double>();
}

std::string mt_text(const std::mt19937_64& rng) {
  std::ostringstream os;
  os << rng;
  return os.str();
}

template <class State>
State& param_state(torch::optim::Optimizer& opt, const torch::Tensor& p) {
  return static_cast<State&>(*opt.state().at(c10::guts::to_string(p.unsafeGetTensorImpl())));
}

std::vector<std::string> names(const std::vector<std::string>& paths) {
  std::vector<std::string> n;
  for (const auto& p : paths) n.push_back(fs::path(p).filename().string());
  return n;
}

CheckpointState state_at(int64_t iteration, const std::string& stage = "base") {
  CheckpointState s;
  s.stage = stage;
  s.iteration = iteration;
  s.stage_iteration = iteration;
  return s;
}

class CheckpointTest : public ::testing::Test {
 protected:
  void SetUp() override { at::set_num_threads(1); }
  TempDir tmp_{"rafare_ckpt"};
};

// Saves after 5 steps, takes step 6; a fresh model/optimizer/RNG loaded from
// the file takes the same step 6, to the bit. Covers RMSprop and Adam.
template <class Opt, class Options>
void round_trip(const std::string& dir, Options options) {
  torch::manual_seed(1);
  ToyMlp model(8);
  Opt opt(model->parameters(), options);
  std::mt19937_64 rng = make_rng({3});
  for (int i = 0; i < 5; ++i) step(model, opt, rng);

  CheckpointManager mgr(dir, 3);
  Checkpoint ck;
  ck.state = state_at(5);
  ck.state.stage_index = 1;
  ck.state.epoch = 2;
  ck.state.seed = 99;
  ck.state.config_yaml = "a: 1\n";
  ck.state.rng = capture_torch_rng();
  ck.state.rng.mt19937_64 = mt_text(rng);
  ck.state.data = {2, 1};
  ck.state.schedules["base.opt"] = {{"lr", 1e-3}, {"kind", 1}};
  ck.state.metadata = {{"flag", true}, {"count", int64_t(3)}, {"ratio", 0.25}, {"note", std::string("hi")}};
  ck.modules = {{"model", model.get()}};
  ck.optimizers = {{"base.opt", &opt}};
  const std::string path = mgr.save(ck);
  const double expected = step(model, opt, rng);

  torch::manual_seed(12345);  // another init and generator position
  ToyMlp fresh(8);
  Opt fresh_opt(fresh->parameters(), options);
  torch::rand({17});
  Checkpoint target;
  target.modules = {{"model", fresh.get()}};
  target.optimizers = {{"base.opt", &fresh_opt}};
  EXPECT_EQ(mgr.load("last", target), path);
  const CheckpointState& s = target.state;
  EXPECT_EQ(s.stage, "base");
  EXPECT_EQ(s.stage_index, 1);
  EXPECT_EQ(s.epoch, 2);
  EXPECT_EQ(s.iteration, 5);
  EXPECT_EQ(s.seed, 99u);
  EXPECT_EQ(s.config_yaml, "a: 1\n");
  EXPECT_EQ(s.data.epoch, 2);
  EXPECT_EQ(s.data.position, 1);
  EXPECT_EQ(s.schedules.at("base.opt").at("lr"), 1e-3);
  EXPECT_EQ(std::get<bool>(s.metadata.at("flag")), true);
  EXPECT_EQ(std::get<int64_t>(s.metadata.at("count")), 3);
  EXPECT_EQ(std::get<double>(s.metadata.at("ratio")), 0.25);
  EXPECT_EQ(std::get<std::string>(s.metadata.at("note")), "hi");
  restore_torch_rng(s.rng);
  std::mt19937_64 fresh_rng;
  std::istringstream(s.rng.mt19937_64) >> fresh_rng;
  // Loaded with the saved values (the step above changed the originals since).
  EXPECT_EQ(step(fresh, fresh_opt, fresh_rng), expected);
  for (size_t i = 0; i < model->parameters().size(); ++i)
    EXPECT_TRUE(torch::equal(model->parameters()[i], fresh->parameters()[i]));
}

TEST_F(CheckpointTest, RmspropRoundTripGivesTheSameNextStep) {
  round_trip<torch::optim::RMSprop>(tmp_.path("rms"), torch::optim::RMSpropOptions(1e-2));
}

TEST_F(CheckpointTest, AdamRoundTripGivesTheSameNextStep) {
  round_trip<torch::optim::Adam>(tmp_.path("adam"), torch::optim::AdamOptions(1e-2).betas({0.5, 0.999}));
}

TEST_F(CheckpointTest, OptimizerMomentsAreRestored) {
  torch::manual_seed(1);
  ToyMlp model(8);
  torch::optim::RMSprop rms(model->parameters(), torch::optim::RMSpropOptions(1e-2));
  torch::optim::Adam adam(model->parameters(), torch::optim::AdamOptions(1e-3));
  std::mt19937_64 rng = make_rng({1});
  for (int i = 0; i < 3; ++i) {
    step(model, rms, rng);
    step(model, adam, rng);
  }
  CheckpointManager mgr(tmp_.path("m"));
  Checkpoint ck;
  ck.state = state_at(6);
  ck.modules = {{"model", model.get()}};
  ck.optimizers = {{"rms", &rms}, {"adam", &adam}};
  mgr.save(ck);
  ToyMlp other(8);
  torch::optim::RMSprop rms2(other->parameters(), torch::optim::RMSpropOptions(1e-2));
  torch::optim::Adam adam2(other->parameters(), torch::optim::AdamOptions(1e-3));
  Checkpoint target;
  target.modules = {{"model", other.get()}};
  target.optimizers = {{"rms", &rms2}, {"adam", &adam2}};
  mgr.load("", target);
  const auto p = model->parameters(), q = other->parameters();
  for (size_t i = 0; i < p.size(); ++i) {
    using RS = torch::optim::RMSpropParamState;
    using AS = torch::optim::AdamParamState;
    EXPECT_TRUE(torch::equal(param_state<RS>(rms, p[i]).square_avg(), param_state<RS>(rms2, q[i]).square_avg()));
    EXPECT_TRUE(torch::equal(param_state<AS>(adam, p[i]).exp_avg(), param_state<AS>(adam2, q[i]).exp_avg()));
    EXPECT_TRUE(torch::equal(param_state<AS>(adam, p[i]).exp_avg_sq(), param_state<AS>(adam2, q[i]).exp_avg_sq()));
    EXPECT_EQ(param_state<AS>(adam, p[i]).step(), param_state<AS>(adam2, q[i]).step());
  }
}

TEST_F(CheckpointTest, KeepsNewestKAndUpdatesLast) {
  ToyMlp model(4);
  CheckpointManager mgr(tmp_.path("k"), 2);
  EXPECT_FALSE(mgr.last().has_value());
  for (int64_t it : {10, 20, 30, 40}) {
    Checkpoint ck;
    ck.state = state_at(it, it < 30 ? "base" : "fine");
    ck.modules = {{"model", model.get()}};
    const std::string path = mgr.save(ck);
    EXPECT_EQ(*mgr.last(), path);
  }
  EXPECT_EQ(names(mgr.list()), (std::vector<std::string>{"ckpt_0000000030_fine.pt", "ckpt_0000000040_fine.pt"}));
  EXPECT_EQ(read_file(tmp_.path("k/last")), "ckpt_0000000040_fine.pt\n");
  // Unrelated files in the folder are never touched.
  tmp_.write("k/notes.txt", "mine");
  Checkpoint ck;
  ck.state = state_at(50);
  ck.modules = {{"model", model.get()}};
  mgr.save(ck);
  EXPECT_TRUE(fs::exists(tmp_.path("k/notes.txt")));
  EXPECT_EQ(names(mgr.list()), (std::vector<std::string>{"ckpt_0000000040_fine.pt", "ckpt_0000000050_base.pt"}));
}

TEST_F(CheckpointTest, AFailedSaveLeavesTheLastCheckpointAndNoTemporaryFiles) {
  ToyMlp model(4);
  CheckpointManager mgr(tmp_.path("a"), 2);
  Checkpoint ck;
  ck.state = state_at(10);
  ck.modules = {{"model", model.get()}};
  const std::string good = mgr.save(ck);
  const std::string good_bytes = read_file(good);
  for (const std::string point : {"temp_written", "renamed"}) {
    mgr.set_fault_injection([&](const std::string& at) {
      if (at == point) throw Error("disk full (injected at " + at + ")");
    });
    ck.state = state_at(point == "temp_written" ? 20 : 30);
    EXPECT_THROW(mgr.save(ck), Error);
    EXPECT_EQ(*mgr.last(), good) << point;
    EXPECT_EQ(read_file(good), good_bytes);
    EXPECT_EQ(read_checkpoint_state(*mgr.last()).iteration, 10);
    for (const auto& e : fs::directory_iterator(tmp_.path("a")))
      EXPECT_EQ(e.path().filename().string().find(".tmp"), std::string::npos) << e.path();
  }
  mgr.set_fault_injection(nullptr);
  // A failure while serialising (an optimizer that cannot save) writes nothing.
  struct Broken : torch::optim::RMSprop {
    using RMSprop::RMSprop;
    void save(torch::serialize::OutputArchive&) const override { throw Error("cannot serialise"); }
  } broken(model->parameters(), torch::optim::RMSpropOptions(1e-3));
  ck.state = state_at(40);
  ck.optimizers = {{"opt", &broken}};
  EXPECT_THROW(mgr.save(ck), Error);
  EXPECT_EQ(*mgr.last(), good);
  EXPECT_FALSE(fs::exists(tmp_.path("a/ckpt_0000000040_base.pt")));
}

TEST_F(CheckpointTest, WeightsOnlyReportsMissingAndUnexpectedKeys) {
  struct Small : torch::nn::Module {
    Small() {
      a = register_module("a", torch::nn::Linear(2, 3));
      b = register_module("b", torch::nn::Linear(3, 1));
    }
    torch::nn::Linear a{nullptr}, b{nullptr};
  };
  struct Other : torch::nn::Module {
    Other() {
      a = register_module("a", torch::nn::Linear(2, 3));
      c = register_module("c", torch::nn::Linear(3, 4));
    }
    torch::nn::Linear a{nullptr}, c{nullptr};
  };
  Small small;
  ToyMlp extra(4);
  CheckpointManager mgr(tmp_.path("w"));
  Checkpoint ck;
  ck.state = state_at(1);
  ck.modules = {{"net", &small}, {"head", extra.get()}};
  const std::string path = mgr.save(ck);

  Other other;
  const WeightsLoadReport r = load_weights_only(path, {{"net", &other}});
  EXPECT_EQ(r.missing, (std::vector<std::string>{"net.c.weight", "net.c.bias"}));
  std::vector<std::string> unexpected = r.unexpected;
  std::sort(unexpected.begin(), unexpected.end());
  EXPECT_EQ(unexpected.size(), 2u + 6u);  // net.b.* and head's 3 linears
  EXPECT_TRUE(std::count(unexpected.begin(), unexpected.end(), "net.b.weight"));
  EXPECT_TRUE(std::count(unexpected.begin(), unexpected.end(), "head.fc1.weight"));
  EXPECT_EQ(r.loaded, (std::vector<std::string>{"net.a.weight", "net.a.bias"}));
  EXPECT_TRUE(torch::equal(other.a->weight, small.a->weight));

  // Strict load refuses the same mismatch, naming the key.
  Checkpoint target;
  target.modules = {{"net", &other}, {"head", extra.get()}};
  expect_mentions(error_of([&] { mgr.load(path, target); }), {path, "net.c.weight"});
}

TEST_F(CheckpointTest, ShapeMismatchNamesKeyAndBothShapes) {
  ToyMlp narrow(4), wide(6);
  CheckpointManager mgr(tmp_.path("s"));
  Checkpoint ck;
  ck.state = state_at(1);
  ck.modules = {{"model", narrow.get()}};
  const std::string path = mgr.save(ck);
  const torch::Tensor before = wide->fc1->weight.clone();
  expect_mentions(error_of([&] { load_weights_only(path, {{"model", wide.get()}}); }),
                  {path, "'model.fc1.weight'", "[4, 1]", "[6, 1]", "another architecture"});
  EXPECT_TRUE(torch::equal(wide->fc1->weight, before));  // nothing half-loaded
}

TEST_F(CheckpointTest, CorruptTruncatedOrForeignFilesAreErrorsNamingTheFile) {
  ToyMlp model(4);
  CheckpointManager mgr(tmp_.path("c"));
  Checkpoint ck;
  ck.state = state_at(1);
  ck.modules = {{"model", model.get()}};
  const std::string path = mgr.save(ck);
  const std::string bytes = read_file(path);
  const std::string cut = tmp_.path("cut.pt");
  write_file_atomically(cut, bytes.substr(0, bytes.size() / 2));
  expect_mentions(error_of([&] { read_checkpoint_state(cut); }), {cut, "corrupt or truncated"});
  expect_mentions(error_of([&] { load_weights_only(cut, {{"model", model.get()}}); }), {cut});
  const std::string junk = tmp_.write("junk.pt", "not a checkpoint at all");
  expect_mentions(error_of([&] { read_checkpoint_state(junk); }), {junk});
  const std::string missing = tmp_.path("nope.pt");
  expect_mentions(error_of([&] { read_checkpoint_state(missing); }), {missing, "does not exist"});
  // A torch file that is not ours.
  const std::vector<char> plain = torch::pickle_save(c10::IValue(torch::ones({2})));
  const std::string foreign = tmp_.path("foreign.pt");
  write_file_atomically(foreign, std::string(plain.begin(), plain.end()));
  expect_mentions(error_of([&] { read_checkpoint_state(foreign); }), {foreign, "not a rafare checkpoint"});
  // `last` naming a deleted file.
  fs::remove(path);
  expect_mentions(error_of([&] { mgr.last(); }), {"last", fs::path(path).filename().string()});
}

// A resume needs the state, the module names and every tensor: one
// CheckpointFile reads the file once for all of them, and what it gives is
// what the file-path functions give.
TEST_F(CheckpointTest, OneFileReadGivesStateModuleNamesWeightsAndAStrictLoad) {
  torch::manual_seed(4);
  ToyMlp model(6), head(3);
  torch::optim::Adam opt(model->parameters(), torch::optim::AdamOptions(1e-3));
  std::mt19937_64 rng = make_rng({5});
  step(model, opt, rng);
  CheckpointManager mgr(tmp_.path("once"));
  Checkpoint ck;
  ck.state = state_at(7, "fine");
  ck.state.config_yaml = "b: 2\n";
  ck.modules = {{"model", model.get()}, {"head", head.get()}};
  ck.optimizers = {{"fine.opt", &opt}};
  const std::string path = mgr.save(ck);

  const int64_t before = CheckpointFile::files_read();
  CheckpointFile file(path);
  EXPECT_EQ(file.path(), path);
  const CheckpointState s = file.state();
  EXPECT_EQ(s.stage, "fine");
  EXPECT_EQ(s.iteration, 7);
  EXPECT_EQ(s.config_yaml, "b: 2\n");
  std::vector<std::string> modules = file.module_names();
  std::sort(modules.begin(), modules.end());
  EXPECT_EQ(modules, (std::vector<std::string>{"head", "model"}));
  const auto saved = file.module_state("model");
  const auto params = model->named_parameters();
  ASSERT_EQ(saved.size(), params.size());
  for (size_t i = 0; i < saved.size(); ++i) {
    EXPECT_EQ(saved[i].first, params[i].key());
    EXPECT_TRUE(torch::equal(saved[i].second, params[i].value()));
  }
  expect_mentions(error_of([&] { file.module_state("tail"); }), {path, "tail"});

  torch::manual_seed(99);
  ToyMlp loose(6);
  const WeightsLoadReport w = file.load_weights_only({{"model", loose.get()}});
  EXPECT_TRUE(w.missing.empty());
  EXPECT_EQ(w.unexpected.size(), 6u);  // head's three linears
  EXPECT_TRUE(torch::equal(loose->fc1->weight, model->fc1->weight));

  ToyMlp fresh(6), fresh_head(3);
  torch::optim::Adam fresh_opt(fresh->parameters(), torch::optim::AdamOptions(1e-3));
  Checkpoint target;
  target.modules = {{"model", fresh.get()}, {"head", fresh_head.get()}};
  target.optimizers = {{"fine.opt", &fresh_opt}};
  mgr.load(file, target);
  EXPECT_EQ(target.state.iteration, 7);
  EXPECT_TRUE(torch::equal(fresh->fc2->weight, model->fc2->weight));
  EXPECT_TRUE(torch::equal(fresh_head->fc1->weight, head->fc1->weight));
  EXPECT_EQ(CheckpointFile::files_read() - before, 1);

  EXPECT_EQ(checkpoint_module_names(path), (std::vector<std::string>{"head", "model"}));
  EXPECT_EQ(CheckpointFile::files_read() - before, 2);
}

TEST_F(CheckpointTest, PythonTorchLoadReadsTheFile) {
  if (!fs::exists("/usr/bin/python3")) GTEST_SKIP() << "no /usr/bin/python3";
  if (std::system("/usr/bin/python3 -c 'import torch' >/dev/null 2>&1") != 0) GTEST_SKIP() << "no python3-torch";
  ToyMlp model(4);
  CheckpointManager mgr(tmp_.path("py"));
  Checkpoint ck;
  ck.state = state_at(42, "fine");
  ck.modules = {{"model", model.get()}};
  const std::string path = mgr.save(ck);
  const std::string script = tmp_.write("read.py",
                                        "import sys, torch\n"
                                        "c = torch.load(sys.argv[1])\n"
                                        "w = c['modules']['model']['fc1.weight']\n"
                                        "print(c['format'], c['stage'], c['iteration'], list(w.shape), '%.9g' % float(w.sum()))\n");
  FILE* p = popen(("/usr/bin/python3 '" + script + "' '" + path + "' 2>&1").c_str(), "r");
  ASSERT_NE(p, nullptr);
  char buf[1024] = {0};
  const size_t n = fread(buf, 1, sizeof buf - 1, p);
  ASSERT_EQ(pclose(p), 0) << std::string(buf, n);
  char sum[64];
  std::snprintf(sum, sizeof sum, "%.9g", model->fc1->weight.sum().item<double>());
  EXPECT_EQ(std::string(buf, n), std::string("rafare.checkpoint fine 42 [4, 1] ") + sum + "\n");
}

}  // namespace

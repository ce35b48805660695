// The synthesis networks: training (train-synth), checkpoints as chain
// stages, the face-parsing.PyTorch import, and synthesized pairs feeding the
// SDF trainer.
#include "rafare/engine/synth_nets.h"

#include <gtest/gtest.h>

#include <ATen/ATen.h>

#include <cmath>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "rafare/core/config.h"
#include "rafare/core/error.h"
#include "rafare/core/rafare_schema.h"
#include "rafare/dataset/generator.h"
#include "rafare/engine/checkpoint.h"
#include "rafare/engine/rafare_trainer.h"
#include "rafare/synth/face_render.h"
#include "rafare/synth/host_set.h"
#include "rafare/synth/synthesize.h"
#include "tests/subprocess.h"
#include "tests/temp_dir.h"

namespace fs = std::filesystem;

namespace rafare {
namespace {

const std::string& dataset_root() {
  static rafare::testing::TempDir dir("rafare_synth_nets_data");
  static const std::string root = [] {
    dataset::GeneratorOptions o;
    o.out = dir.path("ds");
    o.count = 6;
    o.resolution = 96;
    o.grid = 32;
    o.points = 500;
    o.subdivision = 1;
    o.seed = 5;
    dataset::make_dataset(o);
    return o.out;
  }();
  return root;
}

// Records every step's losses.
struct Losses : Hook {
  std::vector<std::map<std::string, double>> steps;
  void after_step(TrainerBase& t) override { steps.push_back(t.last_losses()); }
};

double mean_of(const std::vector<std::map<std::string, double>>& s, size_t from, size_t to, const char* key) {
  double m = 0;
  for (size_t i = from; i < to; ++i) m += s[i].at(key);
  return m / static_cast<double>(to - from);
}

SynthNetOptions small(SynthTask task, const std::string& work) {
  SynthNetOptions o;
  o.task = task;
  o.data = dataset_root();
  o.work_dir = work;
  o.resolution = 64;
  o.batch = 2;
  o.iters = 40;
  o.ngf = 8;
  o.n_blocks = 1;
  o.lr = 2e-3;
  o.log_period = 100;
  return o;
}

// The complementing net learns (its loss falls), and as a chain stage it
// changes only the holes it was given.
TEST(SynthNets, ComplementTrainsAndChangesOnlyTheHoles) {
  rafare::testing::TempDir work("rafare_synth_complement");
  SynthNetTrainer t(small(SynthTask::kComplement, work.path("run")), false);
  auto rec = std::make_shared<Losses>();
  t.register_hook(rec);
  t.train();
  ASSERT_EQ(rec->steps.size(), 40u);
  EXPECT_LT(mean_of(rec->steps, 35, 40, "loss"), 0.6 * mean_of(rec->steps, 0, 5, "loss"));

  const synth::SynthesisStages stages = synthesis_stages("", work.path("run"), "");
  ASSERT_TRUE(stages.complement && !stages.parse && !stages.inpaint);
  const std::string sample = dataset_root() + "/samples/000001/";
  const cv::Mat image = cv::imread(sample + "image.png"), labels = cv::imread(sample + "parsing.png", cv::IMREAD_UNCHANGED);
  cv::Mat holes;
  const cv::Mat scan = synth::blank_eyes_and_mouth(image, labels, &holes);
  ASSERT_GT(cv::countNonZero(holes), 0);
  const cv::Mat out = stages.complement(scan, holes);
  ASSERT_EQ(out.size(), scan.size());
  cv::Mat diff, gray;
  cv::absdiff(out, scan, diff);
  cv::cvtColor(diff, gray, cv::COLOR_BGR2GRAY);
  EXPECT_EQ(cv::countNonZero(gray & (holes == 0)), 0);
  EXPECT_GT(cv::countNonZero(gray), 0);
  // A checkpoint of another task is refused, naming the flag.
  try {
    synthesis_stages(work.path("run"), "", "");
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("--parser"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("complement network"), std::string::npos) << e.what();
  }
}

// Parsing learns on the dataset; inpainting overfits a two-image host set
// (the generator's 8x8 bottleneck at 64 px learns slowly on more).
TEST(SynthNets, ParsingAndInpaintingTrain) {
  rafare::testing::TempDir hosts("rafare_synth_hosts");
  synth::HostSetOptions h;
  h.out = hosts.path("hosts");
  h.count = 2;
  h.resolution = 128;
  h.textures = 1;
  synth::make_host_set(h);
  for (SynthTask task : {SynthTask::kParsing, SynthTask::kInpaint}) {
    rafare::testing::TempDir work("rafare_synth_train");
    SynthNetOptions o = small(task, work.path("run"));
    o.iters = task == SynthTask::kParsing ? 30 : 100;
    if (task == SynthTask::kInpaint) o.data = h.out;
    SynthNetTrainer t(o, false);
    auto rec = std::make_shared<Losses>();
    t.register_hook(rec);
    t.train();
    EXPECT_LT(mean_of(rec->steps, rec->steps.size() - 10, rec->steps.size(), "loss"), 0.7 * mean_of(rec->steps, 0, 10, "loss"))
        << to_string(task);
    const int64_t reads = rafare::CheckpointFile::files_read();
    const SynthNet net = SynthNet::load(work.path("run/checkpoints/last"));
    EXPECT_EQ(rafare::CheckpointFile::files_read() - reads, 1);  // config and weights from one read
    EXPECT_EQ(net.task(), task);
    const cv::Mat image = cv::imread(dataset_root() + "/samples/000002/image.png");
    if (task == SynthTask::kParsing) {
      const cv::Mat l = net.parse(image);
      EXPECT_EQ(l.size(), image.size());
      EXPECT_EQ(l.type(), CV_8U);
      double lo, hi;
      cv::minMaxLoc(l, &lo, &hi);
      EXPECT_LE(hi, 18);
    } else {
      cv::Mat region = cv::Mat::zeros(image.size(), CV_8U);
      cv::circle(region, {48, 48}, 20, cv::Scalar(255), cv::FILLED);
      const cv::Mat out = net.inpaint(image, region);
      cv::Mat diff, gray;
      cv::absdiff(out, image, diff);
      cv::cvtColor(diff, gray, cv::COLOR_BGR2GRAY);
      EXPECT_EQ(cv::countNonZero(gray & (region == 0)), 0);  // only M changes
    }
  }
}

TEST(SynthNets, BadOptionsAndData) {
  rafare::testing::TempDir work("rafare_synth_bad");
  SynthNetOptions o = small(SynthTask::kParsing, work.path("run"));
  o.resolution = 70;
  EXPECT_THROW(SynthNetTrainer(o, false), Error);
  o = small(SynthTask::kParsing, work.path("run"));
  o.data = work.path("nothing");
  try {
    SynthNetTrainer t(o, false);
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("neither a dataset.yaml"), std::string::npos) << e.what();
  }
  EXPECT_THROW(parse_synth_task("segment"), Error);
  EXPECT_THROW(SynthNet::load(work.path("missing.pt")), Error);
}

// face-parsing.PyTorch's state dict (made by the independent reference
// network, torch.save'd) imports strictly and its weights arrive unchanged.
TEST(SynthNets, ImportsAFaceParsingPyTorchStateDict) {
  if (!rafare::testing::python_has_torch()) GTEST_SKIP() << "/usr/bin/python3 cannot import torch";
  rafare::testing::TempDir dir("rafare_bisenet_import");
  const std::string pth = dir.path("79999_iter.pth");
  int status = 0;
  const std::string out = rafare::testing::run_command(
      std::string(rafare::testing::kPython) + " -c \"import sys, torch; sys.path.insert(0, '" RAFARE_SOURCE_DIR
      "/tools/reference'); from bisenet_reference import BiSeNet; torch.manual_seed(0); n = BiSeNet(19); "
      "torch.save(n.state_dict(), '" + pth + "'); print('sum=%.8e' % n.state_dict()['cp.resnet.conv1.weight'].double().sum())\"",
      &status);
  ASSERT_EQ(status, 0) << out;
  const double expected = std::stod(out.substr(out.find("sum=") + 4));
  const std::vector<std::string> keys = import_bisenet_state_dict(pth, dir.path("parser.pt"));
  EXPECT_EQ(keys.size(), 191u);
  const SynthNet net = SynthNet::load(dir.path("parser.pt"));
  EXPECT_EQ(net.task(), SynthTask::kParsing);
  EXPECT_EQ(net.options().resolution, 512);
  std::map<std::string, torch::nn::Module*> none;
  auto check = make_synth_net(net.options());
  load_weights_only(dir.path("parser.pt"), {{"net", check.get()}});
  EXPECT_NEAR(check->named_parameters()["cp.resnet.conv1.weight"].to(at::kDouble).sum().item<double>(), expected,
              1e-9 * std::max(1.0, std::abs(expected)));
  // Another network's state dict names the key and writes nothing.
  const std::string other = dir.path("other.pth");
  rafare::testing::run_command(std::string(rafare::testing::kPython) +
                                   " -c \"import torch; torch.save({'conv.weight': torch.zeros(3, 3)}, '" + other + "')\"",
                               &status);
  try {
    import_bisenet_state_dict(other, dir.path("other.pt"));
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("conv.weight"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(dir.path("other.pt")));
}

// Synthesized pairs are a dataset the SDF trainer reads unchanged.
TEST(SynthNets, SynthesizedPairsFeedTheTrainer) {
  rafare::testing::TempDir dir("rafare_synth_e2e");
  synth::HostSetOptions h;
  h.out = dir.path("hosts");
  h.count = 8;
  h.resolution = 128;
  h.textures = 2;
  synth::make_host_set(h);
  synth::SynthesizeOptions s;
  s.hosts = dir.path("hosts/images");
  s.landmarks = dir.path("hosts/landmarks");
  s.host_parsing = dir.path("hosts/parsing");
  s.textures = dir.path("hosts/textures");
  s.out = dir.path("pairs");
  s.pair.resolution = 96;
  s.sampling = {32, 0.08, 1000};
  s.subdivision = 1;
  const synth::SynthesizeSummary sum = synth::synthesize_dataset(s, {});
  ASSERT_EQ(sum.made, 8);
  const Config c = load_config(std::string(RAFARE_SOURCE_DIR) + "/configs/quick.yaml",
                               {"data.root=" + s.out, "data.resolution=96", "data.num_workers=0",
                                "train.work_dir=" + dir.path("run"), "train.base.max_iters=3", "train.fine.max_iters=1",
                                "train.normals.max_iters=1", "model.normals.resolution=64", "train.val_period=0",
                                "train.checkpoint_period=0"},
                               rafare_schema());
  RafareTrainerExtras e;
  e.val_mesh_resolution = 32;
  e.val_mesh_count = 1;
  e.progress = false;
  RafareTrainer t(c, e);
  t.train();
  for (const auto& [k, v] : t.last_losses()) EXPECT_TRUE(std::isfinite(v)) << k;
  EXPECT_EQ(t.completed_iters(), 5);
}

}  // namespace
}  // namespace rafare

// The shipped configs: they load, the ablations hold only their difference
// from configs/base.yaml (the rows of the paper's Table 4), and every config
// gets its own default run folder.
#include <gtest/gtest.h>

#include <filesystem>
#include <set>

#include "rafare/core/config.h"
#include "rafare/core/rafare_schema.h"
#include "rafare/dataset/sample_folders.h"
#include "rafare/engine/lr_schedule.h"
#include "rafare/engine/model_config.h"
#include "rafare/engine/train_config.h"
#include "tests/expect_error.h"

namespace fs = std::filesystem;
using namespace rafare;

namespace {

Config load(const std::string& rel) {
  return load_config(std::string(RAFARE_SOURCE_DIR) + "/configs/" + rel, {}, rafare_schema());
}

std::set<std::string> differing_keys(const Config& a, const Config& b) {
  std::set<std::string> d;
  for (const auto& k : a.keys())
    if (value_to_string(a.get(k)) != value_to_string(b.get(k))) d.insert(k);
  return d;
}

std::vector<std::string> stages(const Config& c) {
  std::vector<std::string> s;
  for (const auto& st : train_config_from(c).stages) s.push_back(st.name);
  return s;
}

// The base's LR steps, in epochs of `images` / batch, fall at the same
// fractions of its run in `config` as in `reference` (within half a percent).
void expect_base_lr_steps_at_the_fractions_of(const Config& config, int64_t images, const Config& reference,
                                              int64_t reference_images) {
  const StageConfig c = stage_config_from(config, "base"), r = stage_config_from(reference, "base");
  const std::vector<int64_t>& steps = config.get_int_list("train.base.lr_steps");
  const std::vector<int64_t>& ref = reference.get_int_list("train.base.lr_steps");
  ASSERT_EQ(steps.size(), ref.size());
  for (size_t i = 0; i < steps.size(); ++i)
    EXPECT_NEAR(double(steps[i] * (images / c.batch_size)) / c.max_iters,
                double(ref[i] * (reference_images / r.batch_size)) / r.max_iters, 0.005)
        << "LR step " << i;
}

}  // namespace

TEST(Configs, EveryShippedConfigLoadsAndBuildsItsModelOptions) {
  int n = 0;
  for (auto& e : fs::recursive_directory_iterator(std::string(RAFARE_SOURCE_DIR) + "/configs")) {
    if (e.path().extension() != ".yaml") continue;
    const Config c = load_config(e.path().string(), {}, rafare_schema());
    EXPECT_NO_THROW(model_config_from(c)) << e.path();
    ++n;
  }
  EXPECT_GE(n, 7);
}

TEST(Configs, BaseIsThePapersSettings) {
  const Config c = load("base.yaml");
  EXPECT_EQ(c.get_int("data.resolution"), 512);
  EXPECT_EQ(c.get_int("model.base.num_stacks"), 4);
  EXPECT_EQ(c.get_int("train.base.points"), 5000);
  EXPECT_EQ(c.get_string("train.base.optimizer"), "rmsprop");
  EXPECT_DOUBLE_EQ(c.get_float("train.base.lr"), 1e-3);
  EXPECT_EQ(c.get_int("train.base.epochs"), 30);
  EXPECT_EQ(c.get_int_list("train.base.lr_steps"), std::vector<int64_t>{10});
  EXPECT_EQ(c.get_string("train.normals.optimizer"), "adam");
  EXPECT_EQ(stages(c), (std::vector<std::string>{"base", "fine", "normals"}));
}

TEST(Configs, AblationsHoldOnlyTheirDifference) {
  const Config base = load("base.yaml");
  EXPECT_EQ(differing_keys(load("ablations/pifu_occupancy.yaml"), base),
            (std::set<std::string>{"model.type", "train.base.surface_fraction", "train.base.uniform_clamp",
                                   "train.base.uniform_fraction", "train.fine.enabled", "train.normals.enabled"}));
  EXPECT_EQ(differing_keys(load("ablations/base.yaml"), base),
            (std::set<std::string>{"train.fine.enabled", "train.normals.enabled"}));
  EXPECT_EQ(differing_keys(load("ablations/base_fine.yaml"), base), (std::set<std::string>{"train.normals.enabled"}));
  EXPECT_TRUE(differing_keys(load("ablations/base_fine_norm.yaml"), base).empty());
  EXPECT_EQ(stages(load("ablations/base.yaml")), std::vector<std::string>{"base"});
  EXPECT_EQ(stages(load("ablations/base_fine.yaml")), (std::vector<std::string>{"base", "fine"}));
}

// The embedded-scale ablation rows differ from configs/quick.yaml exactly as
// the paper-scale rows differ from configs/base.yaml.
TEST(Configs, EmbeddedAblationsHoldTheSameDifferenceFromQuick) {
  const Config base = load("base.yaml"), quick = load("quick.yaml");
  for (const char* row : {"pifu_occupancy.yaml", "base.yaml", "base_fine.yaml", "base_fine_norm.yaml"})
    EXPECT_EQ(differing_keys(load(std::string("ablations/embedded/") + row), quick),
              differing_keys(load(std::string("ablations/") + row), base))
        << row;
  EXPECT_EQ(resolve_work_dir(load("ablations/embedded/base.yaml")), "experiments/ablations/embedded/base");
}

// The previous demo's config is quick.yaml with a wider f_base with a
// global code, trained longer on more images and fewer points a step, on its
// own 480-sample dataset, nothing else.
TEST(Configs, Demo480IsQuickWithADeeperWiderCodedLongerTruncatedBaseAndTheResidualCarving) {
  EXPECT_EQ(differing_keys(load("demo_480.yaml"), load("quick.yaml")),
            (std::set<std::string>{"data.root", "data.cache_mb", "model.base.hg_depth", "model.base.input_downsample",
                                   "model.base.global_code",
                                   "model.base.down", "model.base.stem_channels", "model.base.mid_channels",
                                   "model.base.features", "model.base.mlp", "train.base.batch_size", "train.base.points",
                                   "train.base.max_iters", "train.base.loss",
                                   "train.base.truncation", "train.base.face_columns", "train.base.uniform_fraction",
                                   "train.base.uniform_clamp", "train.base.lr_steps", "model.normals.gan",
                                   "train.fine.max_iters", "train.fine.loss", "train.normals.max_iters",
                                   "train.normals.epochs", "train.normals.niter_decay", "model.carving.residual"}));
  EXPECT_EQ(load("demo_480.yaml").get_string("data.root"), "datasets/embedded_480");
  EXPECT_EQ(resolve_work_dir(load("demo_480.yaml")), "experiments/demo_480");
}

// The previous demo is demo_480.yaml on a 720-sample embedded dataset (1.5
// times the training images) in the same training time: f_base reads a quarter of
// the image and takes 16 images a step for the same iterations, its LR steps
// at the same fractions of the run; f_fine's LR step falls within its run,
// and the normal nets' 7 epochs are pix2pixHD's whole schedule (4 at the LR,
// 3 decaying; none at LR 0).
TEST(Configs, Demo720IsDemo480AtAQuarterImageOnMoreImages) {
  const Config old_demo = load("demo_480.yaml"), demo = load("demo_720.yaml");
  EXPECT_EQ(differing_keys(demo, old_demo),
            (std::set<std::string>{"data.root", "data.cache_mb", "model.base.input_downsample", "train.base.batch_size",
                                   "train.base.lr_steps", "train.fine.lr_steps", "train.normals.niter",
                                   "train.normals.niter_decay"}));
  EXPECT_EQ(demo.get_string("data.root"), "datasets/embedded_720");
  EXPECT_EQ(demo.get_int("model.base.input_downsample"), 2 * old_demo.get_int("model.base.input_downsample"));
  const int64_t old_images = dataset::split_sizes(480)[0], demo_images = dataset::split_sizes(720)[0];
  ASSERT_EQ(demo_images, 576);
  // every decoded training sample fits the cache (about 1.7 MiB each at 256 px)
  EXPECT_GE(demo.get_int("data.cache_mb"), demo_images * 17 / 10);
  const TrainConfig o = train_config_from(old_demo), d = train_config_from(demo);
  ASSERT_EQ(d.stages.size(), 3u);
  const StageConfig &ob = o.stages[0], &db = d.stages[0];
  ASSERT_EQ(db.name, "base");
  EXPECT_EQ(db.batch_size, 2 * ob.batch_size);
  EXPECT_EQ(db.max_iters, ob.max_iters);
  ASSERT_EQ(demo_images % db.batch_size, 0);
  expect_base_lr_steps_at_the_fractions_of(demo, demo_images, old_demo, old_images);
  const StageConfig& f = d.stages[1];
  ASSERT_EQ(f.name, "fine");
  EXPECT_EQ(f.max_iters, o.stages[1].max_iters);
  const std::vector<int64_t>& fine_steps = demo.get_int_list("train.fine.lr_steps");
  ASSERT_EQ(fine_steps.size(), 1u);
  const int64_t fine_drop = fine_steps[0] * (demo_images / f.batch_size);
  EXPECT_LT(fine_drop, f.max_iters);
  EXPECT_GE(fine_drop, f.max_iters * 8 / 10);
  const StageConfig& n = d.stages[2];
  ASSERT_EQ(n.name, "normals");
  EXPECT_EQ(n.max_iters, 0);
  const int64_t per_epoch = demo_images / n.batch_size, last = n.iterations(per_epoch) - 1;
  const LrSchedule schedule(n.schedule);
  EXPECT_LT(schedule.lr_at(last, per_epoch), schedule.lr_at(0, per_epoch));
  EXPECT_GT(schedule.lr_at(last, per_epoch), 0.0);
  EXPECT_EQ(n.epochs, 7);
  EXPECT_EQ(schedule.epochs_with_lr(), n.epochs);
  EXPECT_EQ(demo.get_int("train.normals.niter"), 4);
  EXPECT_EQ(resolve_work_dir(demo), "experiments/demo_720");
}

// The demo is demo_720.yaml on 960 samples split 864 / 48 / 48 (1.5 times the
// training images), the SDF stages under bfloat16 autocast where the CPU has
// it: f_base 6000 iterations, its LR steps at demo_720's fractions of the
// run, f_fine's at its iteration 864, the nets 4 epochs (the last at half
// the LR), as session 39's 864-image run was measured.
TEST(Configs, DemoIsDemo720On864ImagesUnderBfloat16) {
  const Config old_demo = load("demo_720.yaml"), demo = load("demo.yaml");
  EXPECT_EQ(differing_keys(demo, old_demo),
            (std::set<std::string>{"data.root", "data.cache_mb", "train.base.precision", "train.base.max_iters",
                                   "train.base.lr_steps", "train.fine.precision", "train.fine.lr_steps",
                                   "train.normals.epochs", "train.normals.niter", "train.normals.niter_decay"}));
  // the schema's default root: the embedded dataset tools/demo.sh makes
  EXPECT_EQ(demo.get_string("data.root"), load("quick.yaml").get_string("data.root"));
  EXPECT_EQ(demo.get_string("train.base.precision"), "auto");
  EXPECT_EQ(demo.get_string("train.fine.precision"), "auto");
  const int64_t old_images = dataset::split_sizes(720)[0], demo_images = dataset::split_sizes(960, 0.05)[0];
  ASSERT_EQ(demo_images, 864);
  EXPECT_EQ(dataset::split_sizes(960, 0.05)[2], 48);
  // every decoded training sample fits the cache (at most 1.7 MiB each at 256 px)
  EXPECT_GE(demo.get_int("data.cache_mb"), demo_images * 17 / 10);
  const TrainConfig o = train_config_from(old_demo), d = train_config_from(demo);
  ASSERT_EQ(d.stages.size(), 3u);
  const StageConfig &ob = o.stages[0], &db = d.stages[0];
  ASSERT_EQ(db.name, "base");
  EXPECT_EQ(db.batch_size, ob.batch_size);
  EXPECT_EQ(db.max_iters, 6000);
  ASSERT_EQ(demo_images % db.batch_size, 0);
  expect_base_lr_steps_at_the_fractions_of(demo, demo_images, old_demo, old_images);
  const StageConfig& f = d.stages[1];
  ASSERT_EQ(f.name, "fine");
  EXPECT_EQ(f.max_iters, o.stages[1].max_iters);
  EXPECT_EQ(demo.get_int_list("train.fine.lr_steps")[0] * (demo_images / f.batch_size), 864);
  const StageConfig& n = d.stages[2];
  ASSERT_EQ(n.name, "normals");
  const int64_t per_epoch = demo_images / n.batch_size, last = n.iterations(per_epoch) - 1;
  EXPECT_EQ(last + 1, 4 * per_epoch);
  const LrSchedule schedule(n.schedule);
  EXPECT_DOUBLE_EQ(schedule.lr_at(last, per_epoch), 0.5 * schedule.lr_at(0, per_epoch));
  EXPECT_EQ(schedule.epochs_with_lr(), n.epochs);
  EXPECT_EQ(resolve_work_dir(demo), "experiments/demo");
}

// The long config is demo_480 with f_base's run twice as long and its LR
// steps at the same fractions of it (72% and 91%), nothing else.
TEST(Configs, DemoLongIsDemo480WithTheBaseTwiceAsLong) {
  const Config demo = load("demo_480.yaml"), long_run = load("demo_long.yaml");
  EXPECT_EQ(differing_keys(long_run, demo), (std::set<std::string>{"train.base.max_iters", "train.base.lr_steps"}));
  const TrainConfig d = train_config_from(demo), l = train_config_from(long_run);
  ASSERT_EQ(d.stages.front().name, "base");
  ASSERT_EQ(l.stages.front().name, "base");
  EXPECT_EQ(l.stages.front().max_iters, 2 * d.stages.front().max_iters);
  const int64_t epoch = 384 / 8;  // demo_480's training split, 8 images a step
  const std::vector<int64_t>& demo_steps = demo.get_int_list("train.base.lr_steps");
  const std::vector<int64_t>& long_steps = long_run.get_int_list("train.base.lr_steps");
  ASSERT_EQ(long_steps.size(), demo_steps.size());
  for (size_t i = 0; i < long_steps.size(); ++i)
    EXPECT_NEAR(double(long_steps[i] * epoch) / l.stages.front().max_iters,
                double(demo_steps[i] * epoch) / d.stages.front().max_iters, 0.005);
  EXPECT_EQ(resolve_work_dir(long_run), "experiments/demo_long");
}

// embedded_full.yaml is demo_long.yaml on a 960-sample dataset (768 training
// images, twice the demo's): every stage's LR steps fall at the same
// iterations as demo_long's, which count epochs of twice the batches.
TEST(Configs, EmbeddedFullIsDemoLongOnTwiceTheImages) {
  const Config demo_long = load("demo_long.yaml"), full = load("embedded_full.yaml");
  EXPECT_EQ(differing_keys(full, demo_long), (std::set<std::string>{"data.root", "data.cache_mb", "train.base.lr_steps",
                                                                     "train.fine.lr_steps"}));
  EXPECT_EQ(full.get_string("data.root"), "datasets/embedded_full");
  const int64_t demo_images = dataset::split_sizes(480)[0], full_images = dataset::split_sizes(960)[0];
  ASSERT_EQ(demo_images, 384);
  ASSERT_EQ(full_images, 768);
  const TrainConfig l = train_config_from(demo_long), f = train_config_from(full);
  ASSERT_EQ(l.stages.size(), f.stages.size());
  for (size_t s = 0; s < f.stages.size(); ++s) {
    const std::string& name = f.stages[s].name;
    EXPECT_EQ(f.stages[s].max_iters, l.stages[s].max_iters) << name;
    if (name == "normals") continue;  // trained by epochs: its 7 on twice the images
    const std::vector<int64_t>& long_steps = demo_long.get_int_list("train." + name + ".lr_steps");
    const std::vector<int64_t>& full_steps = full.get_int_list("train." + name + ".lr_steps");
    ASSERT_EQ(full_steps.size(), long_steps.size()) << name;
    const int64_t batch = f.stages[s].batch_size;
    ASSERT_EQ(demo_images % batch, 0) << name;
    for (size_t i = 0; i < full_steps.size(); ++i)
      EXPECT_EQ(full_steps[i] * (full_images / batch), long_steps[i] * (demo_images / batch)) << name;
  }
  EXPECT_EQ(f.stages.back().name, "normals");
  EXPECT_EQ(f.stages.back().max_iters, 0);
  EXPECT_EQ(f.stages.back().epochs, l.stages.back().epochs);
  EXPECT_EQ(resolve_work_dir(full), "experiments/embedded_full");
}

// embedded_fast.yaml is demo_720 (the demo of 2026-12-24) on embedded_full's data (seed 7, 768
// training images) with its base trained 6250 iterations instead of 5328,
// its LR steps at the demo's (demo_480's) fractions of the run, f_fine's at
// embedded_full's iteration.
TEST(Configs, EmbeddedFastIsTheDemoOnSeed7sDataTrainedLonger) {
  const Config demo = load("demo_720.yaml"), fast = load("embedded_fast.yaml"), full = load("embedded_full.yaml");
  EXPECT_EQ(differing_keys(fast, demo),
            (std::set<std::string>{"data.root", "data.cache_mb", "train.base.max_iters", "train.base.lr_steps",
                                   "train.fine.lr_steps", "train.normals.epochs", "train.normals.niter",
                                   "train.normals.niter_decay"}));
  EXPECT_EQ(fast.get_string("data.root"), full.get_string("data.root"));
  // the nets' schedule it was measured with (2026-12-24): 4 epochs, 3 at the
  // LR and the last at half of it, whatever the demo's own becomes
  EXPECT_EQ(fast.get_int("train.normals.epochs"), 4);
  EXPECT_EQ(fast.get_int("train.normals.niter"), 2);
  EXPECT_EQ(fast.get_int("train.normals.niter_decay"), 2);
  {
    const StageConfig& n = train_config_from(fast).stages.back();
    ASSERT_EQ(n.name, "normals");
    const int64_t per_epoch = dataset::split_sizes(960)[0] / n.batch_size, last = n.iterations(per_epoch) - 1;
    EXPECT_EQ(last + 1, 3072);
    const LrSchedule schedule(n.schedule);
    EXPECT_DOUBLE_EQ(schedule.lr_at(last, per_epoch), 0.5 * schedule.lr_at(0, per_epoch));
    EXPECT_DOUBLE_EQ(schedule.lr_at(3 * per_epoch - 1, per_epoch), schedule.lr_at(0, per_epoch));
  }
  EXPECT_EQ(fast.get_int_list("train.fine.lr_steps"), full.get_int_list("train.fine.lr_steps"));
  // the LR steps at demo_480's fractions of the run (72% and 91%), as the demo's
  const Config old_demo = load("demo_480.yaml");
  const TrainConfig d = train_config_from(old_demo), f = train_config_from(fast);
  const StageConfig &db = d.stages[0], &fb = f.stages[0];
  ASSERT_EQ(fb.name, "base");
  EXPECT_EQ(fb.max_iters, 6250);
  const int64_t demo_epoch = dataset::split_sizes(480)[0] / db.batch_size;
  const int64_t fast_epoch = dataset::split_sizes(960)[0] / fb.batch_size;
  const std::vector<int64_t>& demo_steps = old_demo.get_int_list("train.base.lr_steps");
  const std::vector<int64_t>& fast_steps = fast.get_int_list("train.base.lr_steps");
  ASSERT_EQ(fast_steps.size(), demo_steps.size());
  for (size_t i = 0; i < fast_steps.size(); ++i)
    EXPECT_NEAR(double(fast_steps[i] * fast_epoch) / fb.max_iters, double(demo_steps[i] * demo_epoch) / db.max_iters,
                0.005);
  EXPECT_EQ(resolve_work_dir(fast), "experiments/embedded_fast");
}

TEST(Configs, EachConfigHasItsOwnRunFolder) {
  std::set<std::string> dirs;
  for (const char* f : {"base.yaml", "quick.yaml", "ablations/base.yaml", "ablations/base_fine.yaml",
                        "ablations/base_fine_norm.yaml", "ablations/pifu_occupancy.yaml"})
    EXPECT_TRUE(dirs.insert(resolve_work_dir(load(f))).second) << f;
  EXPECT_EQ(resolve_work_dir(load("ablations/base.yaml")), "experiments/ablations/base");
  EXPECT_EQ(resolve_work_dir(load("quick.yaml")), "experiments/quick");
}

// model.base.blend and model.base.feature_blur reach f_base and the
// occupancy net (not f_fine); the blend refuses bicubic interpolation,
// naming both keys.
TEST(Configs, BaseBlendAndBlurReachTheBaseAndOccupancyNets) {
  const std::string demo = std::string(RAFARE_SOURCE_DIR) + "/configs/demo.yaml";
  const ModelConfig features = model_config_from(load_config(demo, {}, rafare_schema()));
  EXPECT_EQ(features.base.query().blend(), nn::QueryBlend::kFeatures);
  const ModelConfig m = model_config_from(load_config(demo, {"model.base.blend=predictions"}, rafare_schema()));
  EXPECT_EQ(m.base.query().blend(), nn::QueryBlend::kPredictions);
  EXPECT_EQ(m.occupancy.query().blend(), nn::QueryBlend::kPredictions);
  EXPECT_EQ(m.fine.query().blend(), nn::QueryBlend::kFeatures);
  EXPECT_EQ(features.base.feature_blur(), 0);
  const ModelConfig blur = model_config_from(load_config(demo, {"model.base.feature_blur=1"}, rafare_schema()));
  EXPECT_EQ(blur.base.feature_blur(), 1);
  EXPECT_EQ(blur.occupancy.feature_blur(), 1);
  // model.base.global_code widens the base and occupancy heads by its
  // channels (the demo's 32, or 16, against none).
  const ModelConfig plain = model_config_from(load_config(demo, {"model.base.global_code=0"}, rafare_schema()));
  EXPECT_EQ(plain.base.global_code(), 0);
  EXPECT_EQ(features.base.global_code(), 32);
  EXPECT_EQ(features.base.head().filter_channels().front(), plain.base.head().filter_channels().front() + 32);
  const ModelConfig coded = model_config_from(load_config(demo, {"model.base.global_code=16"}, rafare_schema()));
  EXPECT_EQ(coded.base.global_code(), 16);
  EXPECT_EQ(coded.occupancy.global_code(), 16);
  EXPECT_EQ(coded.base.head().filter_channels().front(), plain.base.head().filter_channels().front() + 16);
  EXPECT_EQ(coded.occupancy.head().filter_channels().front(), plain.base.head().filter_channels().front() + 16);
  EXPECT_EQ(coded.fine.head().filter_channels(), plain.fine.head().filter_channels());
  const Config bicubic =
      load_config(demo, {"model.base.blend=predictions", "model.interpolation=bicubic"}, rafare_schema());
  rafare::testing::expect_mentions(rafare::testing::error_of([&] { model_config_from(bicubic); }),
                           {"model.base.blend", "model.interpolation", "bilinear", "bicubic"});
}

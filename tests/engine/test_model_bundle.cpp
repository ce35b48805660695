// `rafare export` / `rafare import` (rafare/engine/model_bundle.h): bundles read
// back by Python's torch.load (tools/reference/check_export.py) and state dicts
// made by Python (tools/reference/make_state_dict.py) mapped onto ours.
#include <gtest/gtest.h>

#include <ATen/CPUGeneratorImpl.h>
#include <ATen/core/Dict.h>
#include <ATen/ops/empty.h>
#include <ATen/ops/from_blob.h>
#include <ATen/ops/randn.h>
#include <torch/csrc/jit/serialization/pickle.h>
#include <torch/types.h>

#include <nlohmann/json.hpp>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include "rafare/core/atomic_file.h"
#include "rafare/core/config.h"
#include "rafare/core/npy.h"
#include "rafare/core/rafare_schema.h"
#include "rafare/engine/checkpoint.h"
#include "rafare/engine/model_bundle.h"
#include "rafare/models/released_keys.h"
#include "rafare/models/sdf_nets.h"
#include "rafare/nn/pix2pixhd.h"
#include "rafare/nn/vgg19.h"
#include "tests/expect_error.h"
#include "tests/temp_dir.h"
#include "tests/python_reference.h"
#include "tests/subprocess.h"

namespace {

using rafare::testing::kPython;
using rafare::testing::python_has_torch;
using rafare::testing::run_command;

namespace fs = std::filesystem;
namespace rm = rafare::models;
namespace rn = rafare::nn;
using rafare::testing::error_of;
using rafare::testing::expect_mentions;
using rafare::testing::TempDir;
using Entries = std::vector<std::pair<std::string, at::Tensor>>;
using Dict = c10::impl::GenericDict;




std::string tool(const std::string& name) { return std::string(RAFARE_SOURCE_DIR) + "/tools/reference/" + name; }

// The tiny networks, in config keys (what default_module_factory reads) and by hand.
const char* kTinyYaml =
    "model:\n"
    "  base: {num_stacks: 1, hg_depth: 1, stem_channels: 8, mid_channels: 16, features: 16, norm_groups: 4,\n"
    "         mlp: [16, 8, 8, 8]}\n"
    "  normals: {ngf: 4, n_downsample_global: 1, n_blocks_global: 1, n_blocks_local: 1}\n";

rm::BaseSdfNet tiny_base() {
  return rm::BaseSdfNet(
      rm::BaseSdfNetOptions()
          .backbone(rn::HGFilterOptions().num_stacks(1).hg_depth(1).stem_channels(8).mid_channels(16).features(16)
                        .hourglass_dim(16).norm_groups(4))
          .head(rn::SdfMlpOptions().filter_channels({17, 16, 8, 8, 8, 1})));
}

rn::LocalEnhancer tiny_normal() {
  return rn::LocalEnhancer(rn::LocalEnhancerOptions().ngf(4).n_downsample_global(1).n_blocks_global(1).n_blocks_local(1));
}

Entries entries(const torch::nn::Module& m) {
  Entries out;
  for (const auto& p : m.named_parameters(true)) out.emplace_back(p.key(), p.value());
  for (const auto& b : m.named_buffers(true)) out.emplace_back(b.key(), b.value());
  return out;
}

// Every parameter random (biases and norm affines too), so a swapped key shows.
void randomise(torch::nn::Module& m, uint64_t seed) {
  at::Generator gen = at::make_generator<at::CPUGeneratorImpl>(seed);
  torch::NoGradGuard g;
  for (auto& p : m.named_parameters(true)) p.value().copy_(at::empty(p.value().sizes()).normal_(0, 1, gen));
}

c10::Dict<std::string, at::Tensor> dict_of(const Entries& e) {
  c10::Dict<std::string, at::Tensor> d;
  for (const auto& [k, t] : e) d.insert(k, t.detach().clone());
  return d;
}

std::map<std::string, at::Tensor> load_tensors(const std::string& path) {
  const std::string s = rafare::read_file(path);
  const c10::IValue v = torch::jit::pickle_load(std::vector<char>(s.begin(), s.end()));
  std::map<std::string, at::Tensor> out;
  for (const auto& e : v.toGenericDict()) out[e.key().toStringRef()] = e.value().toTensor();
  return out;
}

std::string tiny_config_yaml(const TempDir& dir) {
  return rafare::load_config(dir.write("tiny.yaml", kTinyYaml), {}, rafare::rafare_schema()).to_yaml();
}

// Names file for make_state_dict.py: key, group, dtype, shape.
void write_names(const std::string& path, const std::vector<std::pair<std::string, std::string>>& key_group,
                 const std::vector<at::Tensor>& like) {
  std::ofstream f(path);
  for (size_t i = 0; i < key_group.size(); ++i) {
    std::string shape;
    for (int64_t s : like[i].sizes()) shape += (shape.empty() ? "" : ",") + std::to_string(s);
    f << key_group[i].first << '\t' << key_group[i].second << '\t'
      << (like[i].scalar_type() == at::kLong ? "int64" : "float32") << '\t' << shape << '\n';
  }
}

std::string make_state_dict(const std::string& names, const std::string& prefix) {
  int status = 0;
  const std::string out = run_command(std::string(kPython) + " " + tool("make_state_dict.py") + " " + names + " " + prefix, &status);
  EXPECT_EQ(status, 0) << out;
  return out;
}

std::string save_checkpoint(const std::string& dir, const std::string& config_yaml,
                            const std::map<std::string, torch::nn::Module*>& modules) {
  rafare::CheckpointManager manager(dir, 0);
  rafare::Checkpoint ck;
  ck.state.stage = "normals";
  ck.state.stage_index = 2;
  ck.state.epoch = 1;
  ck.state.iteration = 7;
  ck.state.config_yaml = config_yaml;
  ck.modules = modules;
  return manager.save(ck);
}

TEST(ModelBundle, ExportWritesTorchLoadableStateDicts) {
  TempDir dir("rafare_bundle");
  rm::BaseSdfNet base = tiny_base();
  rn::LocalEnhancer normal = tiny_normal();
  rn::MultiscaleDiscriminator disc(rn::MultiscaleDiscriminatorOptions().ndf(4).num_D(1).n_layers(1));
  randomise(*base, 1);
  randomise(*normal, 2);
  const std::string ckpt = save_checkpoint(dir.path("ckpts"), tiny_config_yaml(dir),
                                           {{"base", base.get()}, {"normal_front", normal.get()}, {"disc_front", disc.get()}});

  const std::string out = dir.path("bundle");
  const int64_t reads = rafare::CheckpointFile::files_read();
  const rafare::ExportReport r = rafare::export_bundle(ckpt, out);
  EXPECT_EQ(rafare::CheckpointFile::files_read() - reads, 1);  // the state and every module from one read
  ASSERT_EQ(r.modules.size(), 2u);
  EXPECT_EQ(r.skipped, std::vector<std::string>{"disc_front"});
  EXPECT_EQ(r.modules[0].name, "base");
  EXPECT_FALSE(r.modules[0].released_file.empty()) << r.modules[0].released_note;
  EXPECT_TRUE(r.modules[1].released_file.empty());
  EXPECT_FALSE(fs::exists(dir.path("bundle/disc_front.pth")));

  // The bundle read back here...
  std::map<std::string, Entries> expected{
      {"base.pth", entries(*base)},
      {"base.released.pth", rm::to_released_state_dict(*base, rm::ReleasedCode::kRafare)},
      {"normal_front.pth", entries(*normal)}};
  for (const auto& [file, want] : expected) {
    const auto got = load_tensors(out + "/" + file);
    ASSERT_EQ(got.size(), want.size()) << file;
    for (const auto& [k, t] : want) {
      ASSERT_TRUE(got.count(k)) << file << ": " << k;
      EXPECT_TRUE(got.at(k).equal(t)) << file << ": " << k;
    }
  }
  const auto meta = nlohmann::json::parse(rafare::read_file(out + "/bundle.json"));
  EXPECT_EQ(meta["stage"], "normals");
  EXPECT_EQ(meta["iteration"], 7);
  EXPECT_EQ(meta["modules"].size(), 2u);
  EXPECT_EQ(meta["modules"][0]["tensors"], static_cast<int64_t>(entries(*base).size()));
  EXPECT_EQ(meta["skipped"][0], "disc_front");
  EXPECT_EQ(rafare::read_file(out + "/model.yaml"), rafare::read_checkpoint_state(ckpt).config_yaml);

  // ... and by Python's torch.load.
  if (!python_has_torch()) GTEST_SKIP() << kPython << " cannot import torch (Debian's python3-torch)";
  Dict d(c10::StringType::get(), c10::AnyType::get());
  for (const auto& [file, want] : expected) d.insert(file, dict_of(want));
  rafare::testing::write_pickle(dir.path("expected.pt"), d);
  int status = 0;
  const std::string py = run_command(std::string(kPython) + " " + tool("check_export.py") + " " + out + " " +
                                 dir.path("expected.pt"), &status);
  EXPECT_EQ(status, 0) << py;
  EXPECT_NE(py.find("OK"), std::string::npos) << py;
}

TEST(ModelBundle, ExportSkipsReleasedFileWhenTheNetworkCannotBeBuilt) {
  TempDir dir("rafare_bundle");
  rm::BaseSdfNet base = tiny_base();
  const std::string no_config = save_checkpoint(dir.path("a"), "", {{"base", base.get()}});
  rafare::ExportReport r = rafare::export_bundle(no_config, dir.path("bundle_a"));
  ASSERT_EQ(r.modules.size(), 1u);
  EXPECT_TRUE(r.modules[0].released_file.empty());
  expect_mentions(r.modules[0].released_note, {"no resolved config"});
  EXPECT_TRUE(fs::exists(dir.path("bundle_a/base.pth")));
  EXPECT_FALSE(fs::exists(dir.path("bundle_a/base.released.pth")));

  // The schema's default (paper-size) network does not fit the tiny weights.
  const std::string defaults = save_checkpoint(dir.path("b"), rafare::Config::defaults(rafare::rafare_schema()).to_yaml(),
                                               {{"base", base.get()}});
  r = rafare::export_bundle(defaults, dir.path("bundle_b"));
  EXPECT_TRUE(r.modules[0].released_file.empty());
  expect_mentions(r.modules[0].released_note, {"does not match", "shape"});

  // A caller's builder is used instead of the default one.
  rafare::ExportOptions o;
  o.factory = [](const std::string& name, const rafare::Config&) -> std::shared_ptr<torch::nn::Module> {
    return name == "base" ? tiny_base().ptr() : nullptr;
  };
  r = rafare::export_bundle(defaults, dir.path("bundle_c"), o);
  EXPECT_FALSE(r.modules[0].released_file.empty()) << r.modules[0].released_note;

  // A global code has no released counterpart: the bundle keeps base.pth and says why there is no released file.
  const auto coded = [] {
    return rm::BaseSdfNet(rm::BaseSdfNetOptions()
                              .backbone(rn::HGFilterOptions().num_stacks(1).hg_depth(1).stem_channels(8)
                                            .mid_channels(16).features(16).hourglass_dim(16).norm_groups(4))
                              .head(rn::SdfMlpOptions().filter_channels({21, 16, 8, 8, 8, 1}))
                              .global_code(4));
  };
  rm::BaseSdfNet with_code = coded();
  const std::string coded_ckpt = save_checkpoint(dir.path("d"), rafare::Config::defaults(rafare::rafare_schema()).to_yaml(),
                                                 {{"base", with_code.get()}});
  o.factory = [&](const std::string& name, const rafare::Config&) -> std::shared_ptr<torch::nn::Module> {
    return name == "base" ? coded().ptr() : nullptr;
  };
  r = rafare::export_bundle(coded_ckpt, dir.path("bundle_d"), o);
  EXPECT_TRUE(r.modules[0].released_file.empty());
  expect_mentions(r.modules[0].released_note, {"model.base.global_code", "released"});
  EXPECT_TRUE(fs::exists(dir.path("bundle_d/base.pth")));
  EXPECT_FALSE(fs::exists(dir.path("bundle_d/base.released.pth")));
}

TEST(ModelBundle, ExportErrorsNameTheFile) {
  TempDir dir("rafare_bundle");
  expect_mentions(error_of([&] { rafare::export_bundle(dir.path("nope.pt"), dir.path("b")); }), {"nope.pt"});
  const std::string junk = dir.write("junk.pt", "not a checkpoint");
  expect_mentions(error_of([&] { rafare::export_bundle(junk, dir.path("b")); }), {"junk.pt"});
  rn::MultiscaleDiscriminator disc(rn::MultiscaleDiscriminatorOptions().ndf(4).num_D(1).n_layers(1));
  const std::string only_disc = save_checkpoint(dir.path("c"), "", {{"disc_back", disc.get()}});
  expect_mentions(error_of([&] { rafare::export_bundle(only_disc, dir.path("b")); }),
                  {only_disc, "no module to export"});
}

TEST(ModelBundle, ImportRafareStateDictMadeByPython) {
  if (!python_has_torch()) GTEST_SKIP() << kPython << " cannot import torch (Debian's python3-torch)";
  TempDir dir("rafare_import");
  rm::BaseSdfNet base = tiny_base();
  const auto rows = rm::released_key_table(*base, rm::ReleasedCode::kRafare);
  const auto released = rm::to_released_state_dict(*base, rm::ReleasedCode::kRafare);
  ASSERT_EQ(rows.size(), released.size());
  std::vector<std::pair<std::string, std::string>> key_group;
  std::vector<at::Tensor> like;
  size_t released_only = 0;
  for (size_t i = 0; i < rows.size(); ++i) {
    key_group.emplace_back(rows[i].released, rows[i].ours.empty() ? rows[i].released : rows[i].ours);
    like.push_back(released[i].second);
    released_only += rows[i].ours.empty();
  }
  write_names(dir.path("names.txt"), key_group, like);
  make_state_dict(dir.path("names.txt"), dir.path("sd"));
  // The same tensors in a plain dict, read by LibTorch's own pickle_load.
  const auto python = load_tensors(dir.path("sd.plain.pth"));
  ASSERT_EQ(python.size(), rows.size());

  rafare::ImportOptions o;
  o.config_path = dir.write("tiny.yaml", kTinyYaml);
  for (const char* which : {"bare", "wrapped", "dp", "plain"}) {
    SCOPED_TRACE(which);
    const std::string out = dir.path(std::string("import_") + which + ".pt");
    const rafare::ImportReport r =
        rafare::import_state_dict(dir.path(std::string("sd.") + which + ".pth"), "rafare", "base", out, o);
    EXPECT_TRUE(r.missing.empty()) << r.missing.front();
    EXPECT_TRUE(r.unexpected.empty()) << r.unexpected.front();
    EXPECT_EQ(r.ignored.size(), released_only);
    EXPECT_EQ(r.mapped.size(), entries(*base).size());

    rm::BaseSdfNet fresh = tiny_base();
    const rafare::WeightsLoadReport w = rafare::load_weights_only(out, {{"base", fresh.get()}});
    EXPECT_TRUE(w.missing.empty());
    EXPECT_TRUE(w.unexpected.empty());
    std::map<std::string, at::Tensor> ours;
    for (const auto& [k, t] : entries(*fresh)) ours[k] = t;
    for (const auto& row : rows) {
      if (row.ours.empty()) continue;
      EXPECT_TRUE(ours.at(row.ours).equal(python.at(row.released))) << row.ours << " <- " << row.released;
    }
    EXPECT_EQ(rafare::read_checkpoint_state(out).stage, "import");
  }
  EXPECT_EQ(rafare::import_state_dict(dir.path("sd.wrapped.pth"), "rafare", "base", dir.path("w.pt"), o).source,
            "model_state_dict of a checkpoint dict");

  // LibTorch cannot read the legacy (non-zip) torch.save format: an error naming the file.
  expect_mentions(error_of([&] {
                    rafare::import_state_dict(dir.path("sd.legacy.pth"), "rafare", "base", dir.path("l.pt"), o);
                  }),
                  {"sd.legacy.pth", "_use_new_zipfile_serialization=True"});
  EXPECT_FALSE(fs::exists(dir.path("l.pt")));
}

TEST(ModelBundle, ImportPix2PixHDRoundTrip) {
  if (!python_has_torch()) GTEST_SKIP() << kPython << " cannot import torch (Debian's python3-torch)";
  TempDir dir("rafare_import");
  rn::LocalEnhancer normal = tiny_normal();
  std::vector<std::pair<std::string, std::string>> key_group;
  std::vector<at::Tensor> like;
  for (const auto& [k, t] : entries(*normal)) {
    key_group.emplace_back(k, k);
    like.push_back(t);
  }
  write_names(dir.path("names.txt"), key_group, like);
  make_state_dict(dir.path("names.txt"), dir.path("g"));
  const auto python = load_tensors(dir.path("g.plain.pth"));

  rafare::ImportOptions o;
  o.config_path = dir.write("tiny.yaml", kTinyYaml);
  const std::string ckpt = dir.path("normal_back.pt");
  const rafare::ImportReport r = rafare::import_state_dict(dir.path("g.bare.pth"), "pix2pixhd", "normal_back", ckpt, o);
  EXPECT_EQ(r.mapped.size(), key_group.size());
  EXPECT_TRUE(r.missing.empty());
  EXPECT_TRUE(r.unexpected.empty());

  rn::LocalEnhancer fresh = tiny_normal();
  rafare::load_weights_only(ckpt, {{"normal_back", fresh.get()}});
  for (const auto& [k, t] : entries(*fresh)) EXPECT_TRUE(t.equal(python.at(k))) << k;

  // Back out through export: Python gets its own tensors again.
  rafare::export_bundle(ckpt, dir.path("bundle"));
  Dict d(c10::StringType::get(), c10::AnyType::get());
  c10::Dict<std::string, at::Tensor> want;
  for (const auto& [k, t] : key_group) want.insert(k, python.at(k));
  d.insert("normal_back.pth", want);
  rafare::testing::write_pickle(dir.path("expected.pt"), d);
  int status = 0;
  const std::string py = run_command(std::string(kPython) + " " + tool("check_export.py") + " " + dir.path("bundle") + " " +
                                 dir.path("expected.pt"), &status);
  EXPECT_EQ(status, 0) << py;
  EXPECT_NE(py.find("OK"), std::string::npos) << py;
}

// torchvision's VGG19 (seeded random weights, made by Python) through
// `import --map vgg19`: the perceptual loss and its gradient match
// pix2pixHD's VGGLoss computed by torchvision (tools/reference/vgg_reference.py).
TEST(ModelBundle, ImportVgg19LossMatchesTorchvision) {
  if (!python_has_torch()) GTEST_SKIP() << kPython << " cannot import torch (Debian's python3-torch)";
  TempDir dir("rafare_import_vgg");
  int status = 0;
  const std::string py = run_command(std::string(kPython) + " " + tool("vgg_reference.py") + " " + dir.path("ref"), &status);
  ASSERT_EQ(status, 0) << py << " (torchvision is Debian's python3-torchvision, installed by tools/setup.sh)";
  const size_t at = py.find("loss=");
  ASSERT_NE(at, std::string::npos) << py;
  const double want = std::stod(py.substr(at + 5));
  const rafare::ImportReport r = rafare::import_state_dict(dir.path("ref/vgg19.pth"), "vgg19", "", dir.path("vgg.pth"));
  EXPECT_EQ(r.module, "vgg19");
  EXPECT_EQ(r.mapped.size(), 26u);
  EXPECT_EQ(r.ignored.size(), 6u);  // conv5_2 .. conv5_4: past relu5_1
  rn::VGGLoss loss(rn::VGGLossOptions().enabled(true).lambda(10));
  const auto weights = rafare::read_torch_state_dict(dir.path("vgg.pth"));
  EXPECT_EQ(weights.size(), 26u);
  loss->load_torchvision_state_dict(std::map<std::string, at::Tensor>(weights.begin(), weights.end()));
  auto npy = [&](const std::string& name) {
    std::vector<int64_t> shape;
    std::vector<float> v = rafare::read_npy_as<float>(dir.path("ref/" + name), &shape);
    return at::from_blob(v.data(), shape, at::TensorOptions().dtype(at::kFloat)).clone();
  };
  const at::Tensor pred = npy("pred.npy").requires_grad_(true), target = npy("target.npy");
  const at::Tensor l = loss->forward(pred, target);
  EXPECT_NEAR(l.item<double>(), want, 1e-5 * want);
  l.backward();
  const at::Tensor grad = npy("grad.npy");
  EXPECT_LT((pred.grad() - grad).abs().max().item<double>(), 1e-4 * grad.abs().max().item<double>());
  // Not a vgg19 file: named, nothing written.
  rn::LocalEnhancer normal = tiny_normal();
  rafare::testing::write_pickle(dir.path("g.pth"), dict_of(entries(*normal)));
  expect_mentions(error_of([&] { rafare::import_state_dict(dir.path("g.pth"), "vgg19", "", dir.path("o.pth")); }),
                  {"g.pth", "not a torchvision vgg19 state dict", "features.0.weight"});
  EXPECT_FALSE(fs::exists(dir.path("o.pth")));
}

TEST(ModelBundle, ImportRejectsUnknownMapsAndModules) {
  TempDir dir("rafare_import");
  rn::LocalEnhancer normal = tiny_normal();
  rafare::testing::write_pickle(dir.path("g.pth"), dict_of(entries(*normal)));
  expect_mentions(error_of([&] { rafare::import_state_dict(dir.path("g.pth"), "pifu", "", dir.path("o.pt")); }),
                  {"'pifu'", "rafare", "pix2pixhd"});
  expect_mentions(
      error_of([&] { rafare::import_state_dict(dir.path("g.pth"), "rafare", "normal_front", dir.path("o.pt")); }),
      {"normal_front", "base", "fine"});
  expect_mentions(error_of([&] { rafare::import_state_dict(dir.path("none.pth"), "pix2pixhd", "", dir.path("o.pt")); }),
                  {"none.pth"});
  // Nothing in common (a pix2pixHD generator given as f_base): an error, not an empty checkpoint.
  rafare::ImportOptions o;
  o.config_path = dir.write("tiny.yaml", kTinyYaml);
  expect_mentions(error_of([&] { rafare::import_state_dict(dir.path("g.pth"), "rafare", "base", dir.path("o.pt"), o); }),
                  {"g.pth", "no tensor", "model.1.weight", "backbone."});
  rafare::testing::write_pickle(dir.path("list.pth"), c10::IValue(c10::List<int64_t>({1, 2})));
  expect_mentions(error_of([&] { rafare::import_state_dict(dir.path("list.pth"), "pix2pixhd", "", dir.path("o.pt")); }),
                  {"list.pth", "not a state dict"});
  EXPECT_FALSE(fs::exists(dir.path("o.pt")));
}

TEST(ModelBundle, ImportShapeMismatchNamesKeyAndShapes) {
  TempDir dir("rafare_import");
  rafare::ImportOptions o;
  o.config_path = dir.write("tiny.yaml", kTinyYaml);

  rm::BaseSdfNet base = tiny_base();
  auto released = rm::to_released_state_dict(*base, rm::ReleasedCode::kRafare);
  for (auto& [k, t] : released)
    if (k == "head.filters.0.weight") t = at::randn({16, 18, 1});
  c10::Dict<std::string, at::Tensor> wrapped_sd = dict_of(released);
  Dict wrapped(c10::StringType::get(), c10::AnyType::get());
  wrapped.insert("model_state_dict", wrapped_sd);
  wrapped.insert("epoch", int64_t{3});
  rafare::testing::write_pickle(dir.path("bad_base.pth"), wrapped);
  expect_mentions(
      error_of([&] { rafare::import_state_dict(dir.path("bad_base.pth"), "rafare", "base", dir.path("o.pt"), o); }),
      {"bad_base.pth", "head.filters.0.weight", "[16, 18, 1]", "[16, 17, 1]"});

  rn::LocalEnhancer normal = tiny_normal();
  Entries e = entries(*normal);
  for (auto& [k, t] : e)
    if (k == "model1_1.1.weight") t = at::randn({5, 3, 7, 7});
  rafare::testing::write_pickle(dir.path("bad_g.pth"), dict_of(e));
  expect_mentions(
      error_of([&] { rafare::import_state_dict(dir.path("bad_g.pth"), "pix2pixhd", "", dir.path("o.pt"), o); }),
      {"bad_g.pth", "model1_1.1.weight", "[5, 3, 7, 7]", "[4, 3, 7, 7]"});
  EXPECT_FALSE(fs::exists(dir.path("o.pt")));
}

}  // namespace

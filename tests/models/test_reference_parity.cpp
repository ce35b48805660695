// Parity of f_base, f_fine, the PIFu baseline and the paper-size MLP head
// against tools/reference/rafare_reference.py, an independent PyTorch
// re-implementation from FACTS.md: the C++ weights go through the released
// key table (to_released_state_dict) and the Python side loads them with
// strict=True, so the table is checked as well. Criterion: max |ours - ref| /
// max |ref| < 1e-5 in float32.
#include <gtest/gtest.h>

#include <ATen/CPUGeneratorImpl.h>
#include <ATen/ops/empty.h>
#include <ATen/ops/eye.h>
#include <ATen/ops/rand.h>
#include <ATen/ops/randn.h>
#include <ATen/ops/stack.h>
#include <ATen/core/Dict.h>
#include <torch/csrc/jit/serialization/pickle.h>
#include <torch/types.h>

#include <cstdio>
#include <fstream>
#include <regex>
#include <string>

#include "rafare/models/released_keys.h"
#include "rafare/models/sdf_nets.h"
#include "rafare/nn/init_weights.h"
#include "tests/temp_dir.h"
#include "tests/subprocess.h"

namespace rm = rafare::models;
namespace rn = rafare::nn;

namespace {

using rafare::testing::kPython;
using rafare::testing::python_has_torch;
using rafare::testing::run_command;




// Biases and norm affines random too, so a swapped or dropped key would show.
void randomise(torch::nn::Module& m, uint64_t seed) {
  rn::init_weights(m, seed);
  torch::NoGradGuard g;
  at::Generator gen = at::make_generator<at::CPUGeneratorImpl>(seed + 1000);
  for (auto& p : m.named_parameters()) {
    const std::string& k = p.key();
    const bool bias = k.size() > 5 && k.compare(k.size() - 5, 5, ".bias") == 0;
    const bool norm = k.find("bn") != std::string::npos || k.find("downsample.0") != std::string::npos;
    if (bias) p.value().copy_(at::empty(p.value().sizes()).normal_(0, 0.05, gen));
    else if (norm) p.value().copy_(at::empty(p.value().sizes()).normal_(1, 0.1, gen));
  }
}

c10::impl::GenericDict state_dict(const rm::NamedTensors& t) {
  c10::Dict<std::string, at::Tensor> d;
  for (const auto& kv : t) d.insert(kv.first, kv.second.contiguous());
  return c10::impl::toGenericDict(d);
}

using Dict = c10::impl::GenericDict;
Dict make_dict() { return Dict(c10::StringType::get(), c10::AnyType::get()); }

c10::List<int64_t> list(const std::vector<int64_t>& v) { return c10::List<int64_t>(v); }

at::Tensor plain_calib(int64_t b) {
  at::Tensor c = at::eye(4).unsqueeze(0).repeat({b, 1, 1});
  c.select(1, 1).select(1, 1).fill_(-1.0);
  return c;
}

// Writes `d`, runs the reference, returns {model diff, mlp diff} (-1 if absent).
std::pair<double, double> check(const Dict& d, const std::string& name) {
  rafare::testing::TempDir dir("rafare_parity");
  const std::string file = dir.path(name + ".pt");
  const std::vector<char> bytes = torch::jit::pickle_save(c10::IValue(d));
  std::ofstream(file, std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  int status = 0;
  const std::string out = run_command(std::string(kPython) + " " + RAFARE_SOURCE_DIR +
                                  "/tools/reference/rafare_reference.py --check " + file, &status);
  EXPECT_EQ(status, 0) << out;
  std::pair<double, double> r{-1, -1};
  std::smatch m;
  if (std::regex_search(out, m, std::regex("model max_rel_diff ([0-9.eE+-]+)"))) r.first = std::stod(m[1]);
  if (std::regex_search(out, m, std::regex("mlp max_rel_diff ([0-9.eE+-]+)"))) r.second = std::stod(m[1]);
  std::printf("[%s] %s", name.c_str(), out.c_str());
  return r;
}

Dict net_config(const std::string& kind, const rn::SdfMlpOptions& head,
                                               int64_t stacks, int64_t stem, int64_t mid, int64_t feat, int64_t dim) {
  Dict c = make_dict();
  c.insert("kind", kind);
  c.insert("in_channels", int64_t{4});
  c.insert("num_stacks", stacks);
  c.insert("hg_depth", int64_t{2});
  c.insert("stem_channels", stem);
  c.insert("mid_channels", mid);
  c.insert("features", feat);
  c.insert("hourglass_dim", dim);
  c.insert("norm", std::string("group"));
  c.insert("norm_groups", int64_t{8});
  c.insert("filter_channels", list(head.filter_channels()));
  c.insert("res_layers", list(head.res_layers()));
  c.insert("last_op", std::string(head.last_op() == rn::MlpLastOp::kSigmoid ? "sigmoid" : "none"));
  c.insert("head_names", std::string(head.names() == rn::MlpNames::kFilters ? "filters" : "conv"));
  c.insert("input_size", int64_t{512});
  c.insert("z_size", 200.0);
  return c;
}

void add_net(Dict& d, rm::PixelAlignedNetImpl& net, uint64_t seed) {
  randomise(net, seed);
  net.train();
  torch::manual_seed(seed);
  const at::Tensor images = at::randn({2, 4, 64, 64});
  at::Tensor points = at::rand({2, 500, 3}) * 2.2 - 1.1;  // some outside [-1, 1]
  const at::Tensor calib = plain_calib(2);
  torch::NoGradGuard g;
  const auto preds = net.forward(images, points, calib);
  d.insert("state_dict", state_dict(rm::to_released_state_dict(net, rm::ReleasedCode::kRafare)));
  d.insert("images", images);
  d.insert("points", points);
  d.insert("calib", calib);
  d.insert("preds", at::stack(preds));
}

const rn::SdfMlpOptions kSmallHead = rn::SdfMlpOptions().filter_channels({33, 64, 32, 16, 8, 1});

}  // namespace

TEST(ReferenceParity, BaseSdfNetAndPaperSizeHead) {
  if (!python_has_torch()) GTEST_SKIP() << kPython << " cannot import torch (Debian's python3-torch)";
  rm::BaseSdfNet net(rm::BaseSdfNetOptions()
                         .backbone(rn::HGFilterOptions().num_stacks(2).stem_channels(16).mid_channels(32)
                                       .features(64).hourglass_dim(32).norm_groups(8))
                         .head(kSmallHead));
  Dict d = make_dict();
  d.insert("config", net_config("base", kSmallHead, 2, 16, 32, 64, 32));
  add_net(d, *net, 31);
  // The paper-size head on its own: 257 -> 1024 -> 512 -> 256 -> 128 -> 1.
  rn::SdfMlp mlp;
  randomise(*mlp, 32);
  const at::Tensor rows = at::randn({2000, 257});
  {
    torch::NoGradGuard g;
    d.insert("mlp_out", mlp->forward(rows));
  }
  d.insert("mlp_rows", rows);
  rm::NamedTensors head;
  for (const auto& p : mlp->named_parameters()) head.emplace_back(p.key(), p.value().detach());
  d.insert("mlp_state_dict", state_dict(head));
  auto config = d.at("config").toGenericDict();
  config.insert("mlp_filter_channels", list(mlp->options.filter_channels()));
  config.insert("mlp_res_layers", list(mlp->options.res_layers()));
  const auto [model, mlp_diff] = check(d, "base");
  ASSERT_GE(model, 0);
  ASSERT_GE(mlp_diff, 0);
  EXPECT_LT(model, 1e-5);
  EXPECT_LT(mlp_diff, 1e-5);
}

TEST(ReferenceParity, FineSdfNet) {
  if (!python_has_torch()) GTEST_SKIP() << kPython << " cannot import torch (Debian's python3-torch)";
  rm::FineSdfNet net(rm::FineSdfNetOptions()
                         .backbone(rn::EqualConvOptions().stem_channels(16).mid_channels(32).features(32).norm_groups(8))
                         .head(kSmallHead));
  Dict d = make_dict();
  d.insert("config", net_config("fine", kSmallHead, 1, 16, 32, 32, 32));
  add_net(d, *net, 41);
  const double diff = check(d, "fine").first;
  ASSERT_GE(diff, 0);
  EXPECT_LT(diff, 1e-5);
}

TEST(ReferenceParity, PifuOccupancyNet) {
  if (!python_has_torch()) GTEST_SKIP() << kPython << " cannot import torch (Debian's python3-torch)";
  const auto head = rn::SdfMlpOptions::pifu_occupancy({33, 64, 32, 16, 8, 1});
  rm::OccupancyNet net(rm::OccupancyNetOptions()
                           .backbone(rn::HGFilterOptions().num_stacks(2).stem_channels(16).mid_channels(32)
                                         .features(64).hourglass_dim(32).norm_groups(8))
                           .head(head));
  Dict d = make_dict();
  d.insert("config", net_config("occupancy", head, 2, 16, 32, 64, 32));
  add_net(d, *net, 51);
  const double diff = check(d, "occupancy").first;
  ASSERT_GE(diff, 0);
  EXPECT_LT(diff, 1e-5);
}

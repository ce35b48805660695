// BiSeNet: shapes, the face-parsing.PyTorch state-dict names, parity with an
// independent PyTorch reference (tools/reference/bisenet_reference.py), and
// that it learns (overfits two images).
#include "rafare/nn/bisenet.h"

#include <gtest/gtest.h>

#include <ATen/ATen.h>
#include <torch/optim/adam.h>

#include <iostream>

#include "rafare/core/error.h"
#include "tests/python_reference.h"
#include "tests/subprocess.h"

namespace rafare::nn {
namespace {

TEST(BiSeNet, ShapesAndErrors) {
  BiSeNet net;
  net->eval();
  at::NoGradGuard ng;
  const auto out = net->forward(at::randn({2, 3, 64, 96}));
  ASSERT_EQ(out.size(), 3u);
  for (const auto& o : out) EXPECT_EQ(o.sizes(), at::IntArrayRef({2, 19, 64, 96}));
  EXPECT_THROW(net->forward(at::randn({1, 3, 48, 64})), Error);
  EXPECT_THROW(BiSeNet(BiSeNetOptions().num_classes(1)), Error);
}

// The names and shapes of face-parsing.PyTorch's 79999_iter.pth, and
// ResNet-18's trunk (torchvision's resnet18 without its 513k-parameter fc).
TEST(BiSeNet, StateDictNamesAreFaceParsingPyTorchs) {
  BiSeNet net;
  std::map<std::string, at::IntArrayRef> shapes;
  for (const auto& p : net->named_parameters()) shapes.emplace(p.key(), p.value().sizes());
  for (const auto& b : net->named_buffers()) shapes.emplace(b.key(), b.value().sizes());
  const std::vector<std::pair<std::string, std::vector<int64_t>>> expected = {
      {"cp.resnet.conv1.weight", {64, 3, 7, 7}},
      {"cp.resnet.bn1.running_mean", {64}},
      {"cp.resnet.layer1.0.conv1.weight", {64, 64, 3, 3}},
      {"cp.resnet.layer2.0.downsample.0.weight", {128, 64, 1, 1}},
      {"cp.resnet.layer2.0.downsample.1.running_var", {128}},
      {"cp.resnet.layer4.1.bn2.weight", {512}},
      {"cp.arm16.conv.conv.weight", {128, 256, 3, 3}},
      {"cp.arm32.conv_atten.weight", {128, 128, 1, 1}},
      {"cp.arm32.bn_atten.bias", {128}},
      {"cp.conv_head32.conv.weight", {128, 128, 3, 3}},
      {"cp.conv_avg.conv.weight", {128, 512, 1, 1}},
      {"ffm.convblk.conv.weight", {256, 256, 1, 1}},
      {"ffm.conv1.weight", {64, 256, 1, 1}},
      {"ffm.conv2.weight", {256, 64, 1, 1}},
      {"conv_out.conv.conv.weight", {256, 256, 3, 3}},
      {"conv_out.conv_out.weight", {19, 256, 1, 1}},
      {"conv_out16.conv.bn.num_batches_tracked", {}},
      {"conv_out32.conv_out.weight", {19, 64, 1, 1}},
  };
  for (const auto& [k, s] : expected) {
    ASSERT_TRUE(shapes.count(k)) << k;
    EXPECT_EQ(shapes.at(k), at::IntArrayRef(s)) << k;
  }
  EXPECT_FALSE(shapes.count("cp.resnet.layer1.0.downsample.0.weight"));
  int64_t trunk = 0;
  for (const auto& p : net->cp->resnet->parameters()) trunk += p.numel();
  EXPECT_EQ(trunk, 11689512 - 513000);
}

TEST(BiSeNetParity, MatchesTheIndependentPyTorchReference) {
  if (!rafare::testing::python_has_torch()) GTEST_SKIP() << "/usr/bin/python3 cannot import torch";
  BiSeNet net(BiSeNetOptions().num_classes(5).seed(3));
  {
    at::NoGradGuard ng;
    at::manual_seed(4);
    for (auto& b : net->named_buffers())
      if (b.key().find("running_mean") != std::string::npos) b.value().copy_(at::randn(b.value().sizes()) * 0.1);
      else if (b.key().find("running_var") != std::string::npos) b.value().copy_(at::rand(b.value().sizes()) + 0.5);
  }
  net->eval();
  const at::Tensor x = at::randn({1, 3, 64, 64});
  std::vector<at::Tensor> out;
  {
    at::NoGradGuard ng;
    out = net->forward(x);
  }
  c10::Dict<std::string, at::Tensor> state;
  for (const auto& p : net->named_parameters()) state.insert(p.key(), p.value().detach());
  for (const auto& b : net->named_buffers()) state.insert(b.key(), b.value().detach());
  c10::List<at::Tensor> outs;
  for (const auto& o : out) outs.push_back(o);
  c10::impl::GenericDict cas(c10::StringType::get(), c10::AnyType::get());
  cas.insert(c10::IValue("state"), c10::IValue(state));
  cas.insert(c10::IValue("input"), c10::IValue(x));
  cas.insert(c10::IValue("outputs"), c10::IValue(outs));
  cas.insert(c10::IValue("classes"), c10::IValue(int64_t{5}));
  const auto ref = rafare::testing::run_python_reference("bisenet_reference.py", c10::IValue(cas), "max_rel_diff");
  std::cout << ref.output;
  ASSERT_EQ(ref.status, 0) << ref.output;
  ASSERT_TRUE(ref.value) << ref.output;
  EXPECT_LT(*ref.value, 1e-5);
}

// Two images of disc and square labels are learnt to 97% pixel accuracy.
TEST(BiSeNet, OverfitsTwoImages) {
  at::manual_seed(0);
  BiSeNet net(BiSeNetOptions().num_classes(3).seed(1));
  const int64_t n = 64;
  at::Tensor labels = at::zeros({2, n, n}, at::kLong);
  auto acc = labels.accessor<int64_t, 3>();
  for (int64_t y = 0; y < n; ++y)
    for (int64_t x = 0; x < n; ++x) {
      if ((x - 24) * (x - 24) + (y - 30) * (y - 30) < 200) acc[0][y][x] = 1;
      if (x > 36 && x < 56 && y > 10 && y < 40) acc[0][y][x] = 2;
      if ((x - 40) * (x - 40) + (y - 40) * (y - 40) < 300) acc[1][y][x] = 2;
      if (x > 8 && x < 24 && y > 8 && y < 50) acc[1][y][x] = 1;
    }
  // Colours tell the classes apart, with noise.
  const at::Tensor palette = at::tensor({-1.0f, 0.0f, 1.0f});
  const at::Tensor image = palette.index_select(0, labels.flatten()).view({2, 1, n, n}).repeat({1, 3, 1, 1}) +
                           0.3 * at::randn({2, 3, n, n});
  torch::optim::Adam opt(net->parameters(), torch::optim::AdamOptions(1e-3));
  for (int it = 0; it < 60; ++it) {
    opt.zero_grad();
    const auto out = net->forward(image);
    at::Tensor loss = at::nll_loss2d(at::log_softmax(out[0], 1), labels);
    for (int k = 1; k < 3; ++k) loss = loss + at::nll_loss2d(at::log_softmax(out[k], 1), labels);
    loss.backward();
    opt.step();
  }
  net->eval();
  at::NoGradGuard ng;
  const double accuracy = net->forward(image)[0].argmax(1).eq(labels).to(at::kFloat).mean().item<double>();
  EXPECT_GT(accuracy, 0.97);
}

}  // namespace
}  // namespace rafare::nn

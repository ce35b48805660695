// bfloat16 autocast (rafare/nn/mixed_precision.h): the scope turns LibTorch's
// CPU autocast on and restores it, nests, casts the weights afresh after an
// update, and refuses other devices. (The nets under it:
// tests/models/test_sdf_nets.cpp.)
#include "rafare/nn/mixed_precision.h"

#include <gtest/gtest.h>

#include <ATen/autocast_mode.h>
#include <ATen/ops/arange.h>
#include <ATen/ops/conv2d.h>
#include <ATen/ops/randn.h>
#include <torch/autograd.h>
#include <torch/types.h>

#include <fstream>
#include <sstream>
#include <string>


namespace rn = rafare::nn;

namespace {

double rel_diff(const at::Tensor& a, const at::Tensor& b) {
  return ((a - b).norm() / b.norm()).item<double>();
}

}  // namespace

TEST(AutocastScope, TurnsCpuAutocastOnForItsLifetimeAndRestoresIt) {
  ASSERT_FALSE(at::autocast::is_cpu_enabled());
  const at::Tensor x = at::randn({1, 4, 8, 8}), w = at::randn({6, 4, 3, 3});
  {
    rn::AutocastScope amp(rn::Precision::kBFloat16, c10::DeviceType::CPU);
    EXPECT_TRUE(at::autocast::is_cpu_enabled());
    EXPECT_EQ(at::conv2d(x, w).scalar_type(), at::kBFloat16);
    {
      rn::AutocastScope inner(rn::Precision::kBFloat16, c10::DeviceType::CPU);
      EXPECT_EQ(at::conv2d(x, w).scalar_type(), at::kBFloat16);
    }
    EXPECT_TRUE(at::autocast::is_cpu_enabled()) << "the inner scope's exit must leave the outer one on";
  }
  EXPECT_FALSE(at::autocast::is_cpu_enabled());
  EXPECT_EQ(at::conv2d(x, w).scalar_type(), at::kFloat);
  {
    rn::AutocastScope fp32(rn::Precision::kFloat32, c10::DeviceType::CPU);
    EXPECT_FALSE(at::autocast::is_cpu_enabled());
    EXPECT_EQ(at::conv2d(x, w).scalar_type(), at::kFloat);
  }
}

TEST(AutocastScope, AScopeAfterAnUpdateCastsTheNewWeights) {
  // Autocast caches the bfloat16 copy of a leaf weight; the outermost exit
  // clears it, so the step after an optimizer update does not read the old one.
  const at::Tensor x = at::randn({1, 4, 8, 8});
  at::Tensor w = at::randn({6, 4, 3, 3}).requires_grad_(true);
  {
    rn::AutocastScope amp(rn::Precision::kBFloat16, c10::DeviceType::CPU);
    (void)at::conv2d(x, w);
  }
  {
    torch::NoGradGuard no_grad;
    w.mul_(-1);
  }
  at::Tensor y;
  {
    rn::AutocastScope amp(rn::Precision::kBFloat16, c10::DeviceType::CPU);
    y = at::conv2d(x, w).to(at::kFloat);
  }
  EXPECT_LT(rel_diff(y, at::conv2d(x, w.detach())), 0.02);
}

TEST(AutocastScope, OtherDevicesAreRefusedNamingThem) {
  try {
    rn::AutocastScope amp(rn::Precision::kBFloat16, c10::DeviceType::Meta);
    FAIL() << "expected rafare::Error";
  } catch (const std::exception& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("cpu or cuda"), std::string::npos) << m;
  }
}

TEST(MixedPrecision, ToFullPrecisionWidensBfloat16AndHalfOnly) {
  const at::Tensor f = at::randn({3});
  EXPECT_TRUE(rn::to_full_precision(f).is_same(f));
  const at::Tensor d = f.to(at::kDouble), i = at::arange(3);
  EXPECT_TRUE(rn::to_full_precision(d).is_same(d)) << "a float64 run stays float64";
  EXPECT_TRUE(rn::to_full_precision(i).is_same(i));
  EXPECT_EQ(rn::to_full_precision(f.to(at::kHalf)).scalar_type(), at::kFloat);
  const at::Tensor b = f.to(at::kBFloat16);
  EXPECT_EQ(rn::to_full_precision(b).scalar_type(), at::kFloat);
  EXPECT_TRUE(rn::to_full_precision(b).equal(b.to(at::kFloat)));
  EXPECT_FALSE(rn::to_full_precision(at::Tensor()).defined());
}

TEST(MixedPrecision, CpuHasBf16IsWhatTheKernelReports) {
  std::ifstream f("/proc/cpuinfo");
  if (!f) GTEST_SKIP() << "no /proc/cpuinfo";
  std::string line;
  bool flag = false;
  while (std::getline(f, line))
    if (line.rfind("flags", 0) == 0) {
      std::istringstream words(line);
      std::string w;
      while (words >> w) flag = flag || w == "avx512_bf16";
      break;
    }
  EXPECT_EQ(rn::cpu_has_bf16(), flag);
  EXPECT_EQ(rn::to_string(rn::Precision::kBFloat16), "bf16");
  EXPECT_EQ(rn::to_string(rn::Precision::kFloat32), "fp32");
}

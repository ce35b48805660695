// The SDF stages' training step in float32 and under bfloat16 autocast
// (train.<stage>.precision), side by side: the nets, batch, points, loss and
// optimizer of a config (default configs/demo.yaml), the step as
// RafareTrainer::step_base / step_fine take it (filter + query under the
// scope, the loss in float32, backward, optimizer step), on random inputs.
//
//   bench_precision [--config PATH] [--rounds R] [--steps S] [--stage base|fine|both]
//
// Each round times S steps in fp32 then S in bf16 (after 2 warm-up steps
// each, same net and inputs), so the two share the machine's state; prints
//   <stage>_step_fp32 <median> s, <stage>_step_bf16 <median> s (medians over rounds of per-round medians)
//   <stage>_bf16_speedup <median>x (range <min>-<max>x over R rounds)
// and whether the CPU has AVX512-BF16 (without it oneDNN emulates bfloat16:
// the figure is then a slowdown, which is why `auto` keeps fp32 there).
// Threads: $RAFARE_THREADS or all cores (tools/bench.sh sets 2).
#include <ATen/CPUGeneratorImpl.h>
#include <ATen/Parallel.h>
#include <ATen/ops/diag.h>
#include <ATen/ops/rand.h>
#include <ATen/ops/randn.h>
#include <ATen/ops/tensor.h>
#include <torch/autograd.h>
#include <torch/optim/optimizer.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <memory>
#include <string>
#include <vector>

#include "rafare/core/config.h"
#include "rafare/core/rafare_schema.h"
#include "rafare/core/threads.h"
#include "rafare/engine/model_config.h"
#include "rafare/engine/train_config.h"
#include "rafare/models/hierarchical_sdf.h"
#include "rafare/models/sdf_nets.h"
#include "rafare/nn/init_weights.h"
#include "rafare/nn/mixed_precision.h"
#include "benchmarks/bench_median.h"

namespace rm = rafare::models;
namespace rn = rafare::nn;

namespace {

using Clock = std::chrono::steady_clock;

struct Inputs {
  at::Tensor images, points, calib, target;
};

Inputs make_inputs(int64_t batch, int64_t channels, int64_t resolution, int64_t points, uint64_t seed) {
  at::Generator gen = at::make_generator<at::CPUGeneratorImpl>(seed);
  Inputs in;
  in.images = at::rand({batch, channels, resolution, resolution}, gen) * 2 - 1;
  in.points = at::rand({batch, points, 3}, gen) * 2 - 1;
  in.calib = at::diag(at::tensor({1.0f, -1.0f, 1.0f, 1.0f})).unsqueeze(0).repeat({batch, 1, 1}).contiguous();
  in.target = at::randn({batch, points}, gen) * 0.02;
  return in;
}

// Seconds per step, median of `steps` after 2 warm-up steps.
double time_steps(rm::PixelAlignedNetImpl& net, torch::optim::Optimizer& opt, const Inputs& in,
                  const rm::SdfLossOptions& loss, rn::Precision precision, int steps) {
  std::vector<double> t;
  for (int s = -2; s < steps; ++s) {
    const auto t0 = Clock::now();
    opt.zero_grad();
    std::vector<at::Tensor> preds;
    {
      rn::AutocastScope amp(precision, c10::DeviceType::CPU);
      net.filter(in.images);
      preds = net.query(in.points, in.calib);
    }
    for (auto& p : preds) p = rn::to_full_precision(p);
    rm::sdf_loss(preds, in.target, loss).backward();
    opt.step();
    net.clear_features();
    if (s >= 0) t.push_back(std::chrono::duration<double>(Clock::now() - t0).count());
  }
  return bench::median(t);
}

void bench_stage(const rafare::Config& config, const rafare::ModelConfig& model, const std::string& stage,
                 int rounds, int steps) {
  const rafare::StageConfig sc = rafare::stage_config_from(config, stage);
  const int64_t resolution = config.get_int("data.resolution");
  std::shared_ptr<rm::PixelAlignedNetImpl> net;
  int64_t channels = 0;
  if (stage == "base") {
    auto b = std::make_shared<rm::BaseSdfNetImpl>(model.base);
    channels = model.base.backbone().in_channels();
    net = b;
  } else {
    auto f = std::make_shared<rm::FineSdfNetImpl>(model.fine);
    channels = model.fine.backbone().in_channels();
    net = f;
  }
  rn::init_weights(*net, 1);
  net->train();
  const std::unique_ptr<torch::optim::Optimizer> opt = rafare::make_optimizer(sc, net->parameters());
  const Inputs in = make_inputs(sc.batch_size, channels, resolution, sc.points, 7);
  const rm::SdfLossOptions loss =
      rm::SdfLossOptions().kind(rm::parse_sdf_loss(sc.loss)).truncation(stage == "base" ? sc.truncation : 0.0);
  std::printf("%s: %lld images x %lld points, %lld px input, optimizer %s\n", stage.c_str(),
              static_cast<long long>(sc.batch_size), static_cast<long long>(sc.points),
              static_cast<long long>(resolution), sc.optimizer.c_str());
  std::vector<double> fp, bf, ratio;
  for (int r = 0; r < rounds; ++r) {
    fp.push_back(time_steps(*net, *opt, in, loss, rn::Precision::kFloat32, steps));
    bf.push_back(time_steps(*net, *opt, in, loss, rn::Precision::kBFloat16, steps));
    ratio.push_back(fp.back() / bf.back());
    std::printf("  round %d: fp32 %.4f s, bf16 %.4f s (%.2fx)\n", r + 1, fp.back(), bf.back(), ratio.back());
  }
  std::printf("%s_step_fp32 %.4f s\n%s_step_bf16 %.4f s\n", stage.c_str(), bench::median(fp), stage.c_str(),
              bench::median(bf));
  std::printf("%s_bf16_speedup %.2fx (range %.2f-%.2fx over %d rounds)\n", stage.c_str(), bench::median(ratio),
              *std::min_element(ratio.begin(), ratio.end()), *std::max_element(ratio.begin(), ratio.end()), rounds);
}

int usage(const char* argv0) {
  std::fprintf(stderr, "usage: %s [--config PATH] [--rounds R] [--steps S] [--stage base|fine|both]\n", argv0);
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  std::string config_path = "configs/demo.yaml", stage = "both";
  int rounds = 5, steps = 10;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--config" && i + 1 < argc) config_path = argv[++i];
    else if (a == "--rounds" && i + 1 < argc) rounds = std::atoi(argv[++i]);
    else if (a == "--steps" && i + 1 < argc) steps = std::atoi(argv[++i]);
    else if (a == "--stage" && i + 1 < argc) stage = argv[++i];
    else return usage(argv[0]);
  }
  if (rounds < 1 || steps < 1 || (stage != "base" && stage != "fine" && stage != "both")) return usage(argv[0]);
  try {
    const int threads = rafare::set_thread_count(0);
    at::set_num_threads(threads);
    const char* coretype = std::getenv("OPENBLAS_CORETYPE");
    std::printf("threads %d, OPENBLAS_CORETYPE=%s, AVX512-BF16 %s, config %s\n", threads,
                coretype ? coretype : "unset", rn::cpu_has_bf16() ? "yes" : "no (bf16 emulated)",
                config_path.c_str());
    const rafare::Config config = rafare::load_config(config_path, rafare::rafare_schema());
    const rafare::ModelConfig model = rafare::model_config_from(config);
    for (const std::string s : {"base", "fine"})
      if (stage == "both" || stage == s) bench_stage(config, model, s, rounds, steps);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_precision: %s\n", e.what());
    return 1;
  }
  return 0;
}

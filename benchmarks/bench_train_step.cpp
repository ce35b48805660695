// One training step of f_base at the paper's size (4 stacks, 512x512 4-channel
// input, 5000 points per image, RMSprop lr 1e-3): filter + query of all stacks,
// MSE averaged over stacks, backward, optimizer step. tools/bench_train_step.py
// times the same step with the PyTorch reference (tools/bench.sh runs both).
//
//   bench_train_step [--batch 1|2|both|none] [--steps N] [--iters K] [--profile] [DATASET]
//
// Prints `metric value unit` lines:
//   train_step_b<B> <best> s (median <m> s, N steps after 1 warm-up step)
//   peak_rss_b<B> <MiB> MiB  (VmHWM of that batch's steps; reset in between)
//   peak_rss <MiB> MiB       (the largest of the step phases)
// --profile adds, per batch, one step split into filter forward, query
// forward (grid sample + MLP of all stacks), query backward (MLP + grid sample,
// down to the feature maps), filter backward and optimizer step.
// With DATASET (a rafare dataset folder, e.g. datasets/embedded) it also times
// the whole training loop on its train split: make_data_loader with 2 workers,
// batch 2, 5000 points, K iterations (default 3) after 1 warm-up:
//   train_loop_b2 <s> s/iter
//   peak_rss_loop <MiB> MiB
// --batch none runs the loop only.
// Inputs of the step: random images and targets from a fixed seed, points
// uniform in [-1, 1]^3, calib diag(1, -1, 1, 1). Threads: $RAFARE_THREADS or all
// cores (tools/bench.sh sets 2).
#include <ATen/CPUGeneratorImpl.h>
#include <ATen/Parallel.h>
#include <ATen/ops/diag.h>
#include <ATen/ops/rand.h>
#include <ATen/ops/randn.h>
#include <ATen/ops/tensor.h>
#include <torch/autograd.h>
#include <torch/optim/rmsprop.h>
#include <torch/types.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include "rafare/core/threads.h"
#include "rafare/data/pair_dataset.h"
#include "rafare/data/pair_loader.h"
#include "rafare/models/hierarchical_sdf.h"
#include "rafare/models/sdf_nets.h"
#include "rafare/nn/init_weights.h"

namespace rm = rafare::models;
namespace rn = rafare::nn;

namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

constexpr int64_t kResolution = 512;
constexpr int64_t kPoints = 5000;
constexpr double kLr = 1e-3;

// VmHWM of this process, MiB (0 if /proc is not there).
double peak_rss_mib() {
  std::ifstream f("/proc/self/status");
  std::string line;
  while (std::getline(f, line))
    if (line.rfind("VmHWM:", 0) == 0) return std::atof(line.c_str() + 6) / 1024.0;
  return 0.0;
}

// Resets VmHWM to the current RSS (Linux >= 4.0); false if not allowed.
bool reset_peak_rss() {
  std::ofstream f("/proc/self/clear_refs");
  if (!f) return false;
  f << "5";
  return static_cast<bool>(f);
}

struct Inputs {
  at::Tensor images, points, calib, target;
};

Inputs make_inputs(int64_t batch, uint64_t seed) {
  at::Generator gen = at::make_generator<at::CPUGeneratorImpl>(seed);
  Inputs in;
  in.images = at::rand({batch, 4, kResolution, kResolution}, gen) * 2 - 1;
  in.points = at::rand({batch, kPoints, 3}, gen) * 2 - 1;
  in.calib = at::diag(at::tensor({1.0f, -1.0f, 1.0f, 1.0f})).unsqueeze(0).repeat({batch, 1, 1}).contiguous();
  in.target = at::randn({batch, kPoints}, gen) * 0.05;
  return in;
}

// The trainer's step_base (rafare/engine/rafare_trainer.cpp).
double train_step(rm::BaseSdfNetImpl& net, torch::optim::Optimizer& opt, const at::Tensor& images,
                  const at::Tensor& points, const at::Tensor& calib, const at::Tensor& target) {
  net.filter(images);
  const auto preds = net.query(points, calib);
  const at::Tensor loss = rm::sdf_loss(preds, target);
  opt.zero_grad();
  loss.backward();
  opt.step();
  net.clear_features();
  return loss.item<double>();
}

// One step in parts: the query runs on detached copies of the feature maps, so
// the MLP + grid-sample backward and the filter backward are timed apart.
void profile_step(rm::BaseSdfNetImpl& net, torch::optim::Optimizer& opt, const Inputs& in, int64_t batch) {
  auto t = Clock::now();
  opt.zero_grad();
  const std::vector<at::Tensor> feats = net.backbone->forward(in.images);
  const double filter_fwd = seconds_since(t);
  t = Clock::now();
  std::vector<at::Tensor> leaves;
  std::vector<at::Tensor> preds;
  const at::Tensor uvz = rn::project_points(in.points, in.calib);
  for (const auto& f : feats) {
    leaves.push_back(f.detach().requires_grad_(true));
    preds.push_back(rn::query_head(*net.mlp(), leaves.back(), uvz, net.query_options().depth_scale()));
  }
  const at::Tensor loss = rm::sdf_loss(preds, in.target);
  const double query_fwd = seconds_since(t);
  t = Clock::now();
  loss.backward();
  const double query_bwd = seconds_since(t);
  t = Clock::now();
  std::vector<at::Tensor> grads;
  for (const auto& l : leaves) grads.push_back(l.grad());
  torch::autograd::backward(feats, grads);
  const double filter_bwd = seconds_since(t);
  t = Clock::now();
  opt.step();
  const double step = seconds_since(t);
  const double total = filter_fwd + query_fwd + query_bwd + filter_bwd + step;
  std::printf("profile_b%lld filter_fwd %.3f s, query_fwd %.3f s, query_bwd %.3f s, filter_bwd %.3f s, "
              "optimizer %.3f s (sum %.3f s)\n",
              static_cast<long long>(batch), filter_fwd, query_fwd, query_bwd, filter_bwd, step, total);
}

struct Stats {
  double best, median;
};

Stats summarize(std::vector<double> t) {
  std::sort(t.begin(), t.end());
  const size_t n = t.size();
  const double median = n % 2 ? t[n / 2] : 0.5 * (t[n / 2 - 1] + t[n / 2]);
  return {t.front(), median};
}

rm::BaseSdfNet make_net() {
  rm::BaseSdfNet net(rm::BaseSdfNetOptions{});  // paper defaults: 4 stacks, 256 features, 257-1024-512-256-128-1
  rn::init_weights(*net, 1);
  net->train();
  return net;
}

int usage(const char* argv0) {
  std::fprintf(stderr, "usage: %s [--batch 1|2|both|none] [--steps N] [--iters K] [--profile] [DATASET]\n", argv0);
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  std::string batch_arg = "both", dataset;
  int steps = 3, iters = 3;
  bool profile = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--batch" && i + 1 < argc) batch_arg = argv[++i];
    else if (a == "--steps" && i + 1 < argc) steps = std::atoi(argv[++i]);
    else if (a == "--iters" && i + 1 < argc) iters = std::atoi(argv[++i]);
    else if (a == "--profile") profile = true;
    else if (!a.empty() && a[0] != '-' && dataset.empty()) dataset = a;
    else return usage(argv[0]);
  }
  std::vector<int64_t> batches;
  if (batch_arg == "both") batches = {1, 2};
  else if (batch_arg == "none") batches = {};  // the loop only
  else if (batch_arg == "1" || batch_arg == "2") batches = {std::atoll(batch_arg.c_str())};
  else return usage(argv[0]);
  if (steps < 1 || iters < 1) return usage(argv[0]);

  const int threads = rafare::set_thread_count(0);
  at::set_num_threads(threads);
  const char* coretype = std::getenv("OPENBLAS_CORETYPE");
  std::printf("threads %d, OPENBLAS_CORETYPE=%s, MALLOC_CONF=%s\n", threads, coretype ? coretype : "unset",
              std::getenv("MALLOC_CONF") ? std::getenv("MALLOC_CONF") : "(built-in dirty_decay_ms:-1,muzzy_decay_ms:-1)");

  double peak_steps = 0.0;
  for (const int64_t b : batches) {
    rm::BaseSdfNet net = make_net();
    torch::optim::RMSprop opt(net->parameters(), torch::optim::RMSpropOptions(kLr));
    const Inputs in = make_inputs(b, 7);
    const bool reset = reset_peak_rss();
    train_step(*net, opt, in.images, in.points, in.calib, in.target);  // warm-up
    std::vector<double> t;
    for (int s = 0; s < steps; ++s) {
      const auto t0 = Clock::now();
      train_step(*net, opt, in.images, in.points, in.calib, in.target);
      t.push_back(seconds_since(t0));
    }
    const Stats st = summarize(t);
    const double rss = peak_rss_mib();
    peak_steps = std::max(peak_steps, rss);
    std::printf("train_step_b%lld %.3f s (median %.3f s, %d steps after 1 warm-up)\n", static_cast<long long>(b),
                st.best, st.median, steps);
    std::printf("peak_rss_b%lld %.0f MiB%s\n", static_cast<long long>(b), rss,
                reset ? "" : " (VmHWM not resettable: peak of the process so far)");
    if (profile) profile_step(*net, opt, in, b);
    std::fflush(stdout);
  }
  if (!batches.empty()) std::printf("peak_rss %.0f MiB\n", peak_steps);
  std::fflush(stdout);

  if (!dataset.empty()) {
    rafare::PairDataset ds(rafare::PairDatasetOptions(dataset, "train").resolution(kResolution).points_per_item(kPoints));
    const size_t batch = 2;
    rafare::PairDataLoader loader = rafare::make_data_loader(ds, batch, 2, true, 0, true);
    if (loader.batches_per_epoch() < 1) {
      std::fprintf(stderr, "%s: the train split has fewer than %zu samples\n", dataset.c_str(), batch);
      return 1;
    }
    rm::BaseSdfNet net = make_net();
    torch::optim::RMSprop opt(net->parameters(), torch::optim::RMSpropOptions(kLr));
    int64_t epoch = 0;
    loader.start_epoch(epoch);
    auto next = [&]() {
      auto b = loader.next();
      if (!b) {
        loader.start_epoch(++epoch);
        b = loader.next();
      }
      return std::move(*b);
    };
    reset_peak_rss();
    {
      const rafare::PairBatch b = next();  // warm-up (starts the workers' first loads)
      train_step(*net, opt, b.input, b.points, b.calib, b.sdf);
    }
    const auto t0 = Clock::now();
    for (int i = 0; i < iters; ++i) {
      const rafare::PairBatch b = next();
      train_step(*net, opt, b.input, b.points, b.calib, b.sdf);
    }
    const double per_iter = seconds_since(t0) / iters;
    std::printf("train_loop_b2 %.3f s/iter (%d iterations after 1 warm-up, %s train split, %zu samples, 2 workers)\n",
                per_iter, iters, dataset.c_str(), static_cast<size_t>(ds.size().value()));
    std::printf("peak_rss_loop %.0f MiB\n", peak_rss_mib());
  }
  return 0;
}

// Network queries against the machine's matrix-multiply rate (evaluation
// issue, "Speed"): the paper-size SDF head (257 -> 1024 -> 512 -> 256 -> 128
// -> 1, input re-concatenated before layers 2, 3 and 4) is 2.1 MFLOP per
// point, so sgemm GFLOP/s / 2.1 MFLOP is the ceiling of points per second.
// This measures, in one run: sgemm at the head's own shapes (the ceiling),
// the head's forward (rafare's SdfMlp, addmm over [N, C] rows, no grad) and,
// for reference, the same head run as 1x1 Conv1d layers (PIFu's way), and
// the factored form reconstruction uses (models/column_query.h): the pixel
// feature's part of every input-reading layer once per column, `per_column`
// points per column (a grid column near the surface holds about 20).
//   bench_mlp_query [threads] [points] [per_column]
#include <ATen/ops/cat.h>
#include <ATen/ops/conv1d.h>
#include <ATen/ops/leaky_relu.h>
#include <ATen/ops/mm.h>
#include <ATen/ops/randint.h>
#include <ATen/ops/randn.h>
#include <torch/autograd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <vector>

#include "rafare/core/threads.h"
#include "rafare/nn/init_weights.h"
#include "rafare/nn/sdf_mlp.h"

namespace {

using Clock = std::chrono::steady_clock;

// Best of `reps` timings of f, after one warm-up call.
double best_seconds(const std::function<void()>& f, int reps = 5) {
  f();
  double best = 1e30;
  for (int r = 0; r < reps; ++r) {
    const auto t0 = Clock::now();
    f();
    best = std::min(best, std::chrono::duration<double>(Clock::now() - t0).count());
  }
  return best;
}

}  // namespace

int main(int argc, char** argv) {
  const int threads = rafare::set_thread_count(argc > 1 ? std::atoi(argv[1]) : 0);
  const int64_t n = argc > 2 ? std::atoll(argv[2]) : 65536;
  const int64_t per_column = std::max<int64_t>(1, argc > 3 ? std::atoll(argv[3]) : 20);
  torch::NoGradGuard no_grad;
  rafare::nn::SdfMlp mlp;  // the paper's head
  rafare::nn::init_weights(*mlp, /*seed=*/1);
  const std::vector<int64_t>& ch = mlp->options.filter_channels();
  const std::vector<int64_t> res = {2, 3, 4};

  // FLOPs per point: 2 * in * out per layer (biases and activations are noise).
  double flop = 0;
  std::vector<std::pair<int64_t, int64_t>> shapes;  // (in, out) per layer
  for (size_t l = 0; l + 1 < ch.size(); ++l) {
    const bool cat = std::find(res.begin(), res.end(), static_cast<int64_t>(l)) != res.end();
    const int64_t in = ch[l] + (cat ? ch[0] : 0);
    shapes.emplace_back(in, ch[l + 1]);
    flop += 2.0 * in * ch[l + 1];
  }
  const at::Tensor rows = at::randn({n, ch[0]});

  // The ceiling: plain sgemm over the head's layer shapes, summed.
  std::vector<at::Tensor> a, w;
  for (auto [in, out] : shapes) {
    a.push_back(at::randn({n, in}));
    w.push_back(at::randn({in, out}));
  }
  const double t_gemm = best_seconds([&] {
    for (size_t l = 0; l < shapes.size(); ++l) (void)at::mm(a[l], w[l]);
  });
  const double gflops = flop * static_cast<double>(n) / t_gemm / 1e9;

  const double t_mlp = best_seconds([&] { (void)mlp->forward(rows); });
  // PIFu's Conv1d form over [1, C, N].
  const at::Tensor cols = rows.t().unsqueeze(0).contiguous();
  const double t_conv = best_seconds([&] {
    at::Tensor y = cols;
    for (size_t l = 0; l < mlp->layers.size(); ++l) {
      const bool cat = std::find(res.begin(), res.end(), static_cast<int64_t>(l)) != res.end();
      if (cat) y = at::cat({y, cols}, 1);
      y = at::conv1d(y, mlp->layers[l]->weight, mlp->layers[l]->bias);
      if (l + 1 < mlp->layers.size()) y = at::leaky_relu(y, 0.01);
    }
  });
  // Factored: n / per_column distinct columns, their projections counted in the time.
  const int64_t columns = std::max<int64_t>(1, n / per_column);
  const at::Tensor shared = at::randn({columns, ch[0] - 1});
  const at::Tensor index = at::randint(0, columns, {n}, at::TensorOptions().dtype(at::kLong));
  const at::Tensor depth = at::randn({n});
  const double t_factored = best_seconds([&] { (void)mlp->forward_projected(mlp->project_shared(shared), index, depth); });
  const double factored = static_cast<double>(n) / t_factored;
  const double ceiling = static_cast<double>(n) / t_gemm, rate = static_cast<double>(n) / t_mlp,
               conv = static_cast<double>(n) / t_conv;
  std::printf("threads %d, %lld points per call, %.2f MFLOP per point\n", threads, static_cast<long long>(n),
              flop / 1e6);
  std::printf("sgemm at the head's shapes: %.1f GFLOP/s -> ceiling %.0f points/s\n", gflops, ceiling);
  std::printf("SdfMlp (addmm over rows):   %.0f points/s = %.0f%% of the ceiling\n", rate, 100 * rate / ceiling);
  std::printf("Conv1d head (PIFu's form):  %.0f points/s = %.0f%% of the ceiling\n", conv, 100 * conv / ceiling);
  std::printf("factored by column (%lld points per column, reconstruction's form): %.0f points/s = %.2fx SdfMlp\n",
              static_cast<long long>(per_column), factored, factored / rate);
  return 0;
}

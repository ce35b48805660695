// The gradient allreduce of a distributed run, Gloo on loopback: the
// parameters of f_base and of the normals stage's nets (generators and
// discriminators) of a config, allreduced as the trainer does (flat 25 MB
// buckets, mean), timed over repetitions; also the bandwidth it reaches.
//
//   bench_allreduce CONFIG [NPROC] [REPS]   (launches NPROC local ranks itself; default 2, 10)
//
// Prints, from rank 0, one line per network set:
//   allreduce <name> params <P> bytes <B> median_ms <t> min_ms <t> algbw_GBps <B / t>
#include <ATen/Parallel.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <vector>

#include "rafare/core/config.h"
#include "rafare/core/rafare_schema.h"
#include "rafare/dist/dist_env.h"
#include "rafare/dist/dist_group.h"
#include "rafare/dist/launcher.h"
#include "rafare/engine/model_config.h"

using namespace rafare;

namespace {

std::vector<at::Tensor> grads_like(torch::nn::Module& m) {
  std::vector<at::Tensor> g;
  for (auto& p : m.parameters()) g.push_back(at::randn_like(p.detach()));
  return g;
}

void time_allreduce(dist::DistGroup& group, const std::string& name, const std::vector<at::Tensor>& grads, int reps) {
  int64_t params = 0;
  for (const auto& g : grads) params += g.numel();
  group.allreduce_mean(grads, "warm-up");
  std::vector<double> ms;
  for (int i = 0; i < reps; ++i) {
    group.barrier("bench");
    const auto t0 = std::chrono::steady_clock::now();
    group.allreduce_mean(grads, "bench");
    ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  std::sort(ms.begin(), ms.end());
  const double median = ms[ms.size() / 2];
  const double bytes = 4.0 * static_cast<double>(params);
  if (group.rank() == 0)
    std::printf("allreduce %s params %lld bytes %.0f median_ms %.1f min_ms %.1f algbw_GBps %.2f\n", name.c_str(),
                static_cast<long long>(params), bytes, median, ms.front(), bytes / (median * 1e-3) / 1e9);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: bench_allreduce CONFIG [NPROC] [REPS]\n");
    return 2;
  }
  try {
    const dist::DistEnv env = dist::dist_env_from_environment();
    if (!env.distributed()) {
      dist::LaunchOptions o;
      o.nproc_per_node = argc > 2 ? std::atoi(argv[2]) : 2;
      o.master_port = 29700;
      o.program_name = "bench_allreduce";
      return dist::launch_local_workers(std::vector<std::string>(argv, argv + argc), o);
    }
    at::set_num_threads(1);
    const int reps = argc > 3 ? std::atoi(argv[3]) : 10;
    const Config config = load_config(argv[1], {}, rafare_schema());
    const ModelConfig mc = model_config_from(config);
    auto group = dist::DistGroup::connect(env);
    models::BaseSdfNet base(mc.base);
    time_allreduce(*group, "f_base", grads_like(*base), reps);
    nn::LocalEnhancer front(mc.normal_net), back(mc.normal_net);
    std::vector<at::Tensor> g = grads_like(*front), b = grads_like(*back);
    g.insert(g.end(), b.begin(), b.end());
    time_allreduce(*group, "normal_generators", g, reps);
    nn::MultiscaleDiscriminator df(mc.discriminator), db(mc.discriminator);
    std::vector<at::Tensor> d = grads_like(*df), e = grads_like(*db);
    d.insert(d.end(), e.begin(), e.end());
    time_allreduce(*group, "normal_discriminators", d, reps);
    group->finish();
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_allreduce: error: %s\n", e.what());
    return 1;
  }
}

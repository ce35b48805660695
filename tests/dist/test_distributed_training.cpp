// The `train` program across processes on 127.0.0.1 (Gloo), as a user runs it:
// 2 processes at a global batch train what 1 process trains (float64, so that
// rounding noise cannot hide a difference), under both launchers; checkpoints
// resume at either world size; a killed rank stops the other, which names it,
// and a 1-process --resume finishes the run; ranks that disagree, a world that
// never fills, an unreachable master and a busy port are clear errors.
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <ATen/ATen.h>
#include <torch/csrc/jit/serialization/pickle.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "rafare/core/atomic_file.h"
#include "rafare/dataset/generator.h"
#include "tests/subprocess.h"
#include "tests/temp_dir.h"

namespace fs = std::filesystem;
using rafare::testing::run_command;
using rafare::testing::spawn_logged;
using rafare::testing::wait_for;
using Clock = std::chrono::steady_clock;

namespace {

const std::string& dataset_root() {
  static rafare::testing::TempDir dir("rafare_dist_data");
  static const std::string root = [] {
    rafare::dataset::GeneratorOptions o;
    o.out = dir.path("ds");
    o.count = 10;
    o.resolution = 96;
    o.grid = 64;
    o.band = 0.06;
    o.points = 4000;
    o.seed = 5;
    o.subdivision = 1;
    rafare::dataset::make_dataset(o);
    return o.out;
  }();
  return root;
}

std::string train_bin() {
  const char* bin = std::getenv("RAFARE_BIN");
  return std::string(bin ? bin : RAFARE_BINARY_DIR "/bin") + "/train";
}

// Ports of this test process: distinct from a parallel ctest's.
int port(int k) { return 21000 + static_cast<int>(::getpid() % 800) * 10 + k; }

// The parity recipe: all three stages, small, float64, deterministic kernels.
std::string recipe(const std::string& work_dir, const std::string& extra = "") {
  return "--config " RAFARE_SOURCE_DIR "/configs/quick.yaml --work-dir " + work_dir + " data.root=" + dataset_root() +
         " data.resolution=96 data.num_workers=1 model.normals.resolution=64 train.base.max_iters=20"
         " train.fine.max_iters=10 train.normals.max_iters=10 train.normals.batch_size=2 train.checkpoint_period=10"
         " train.val_period=10 train.keep_checkpoints=0 train.log_period=1 train.dist_timeout=20"
         " runtime.deterministic=true runtime.dtype=float64 " +
         extra;
}

struct Result {
  int status = -1;
  std::string out;
  bool ok() const { return status == 0; }
};

Result run(const std::string& args) {
  Result r;
  r.out = run_command(args, &r.status);
  return r;
}

// Modules of a checkpoint: module -> tensor name -> tensor.
std::map<std::string, std::map<std::string, at::Tensor>> weights(const std::string& path) {
  const std::string bytes = rafare::read_file(path);
  const c10::IValue v = torch::jit::pickle_load(std::vector<char>(bytes.begin(), bytes.end()));
  std::map<std::string, std::map<std::string, at::Tensor>> out;
  for (const auto& m : v.toGenericDict().at("modules").toGenericDict())
    for (const auto& t : m.value().toGenericDict()) out[m.key().toStringRef()][t.key().toStringRef()] = t.value().toTensor();
  return out;
}

// max over modules of |a - b| / |a| (norms over all of a module's float tensors).
double weight_difference(const std::string& a, const std::string& b, std::string* worst = nullptr) {
  const auto wa = weights(a), wb = weights(b);
  double max_rel = 0;
  EXPECT_EQ(wa.size(), wb.size());
  for (const auto& [m, tensors] : wa) {
    double d2 = 0, n2 = 0;
    for (const auto& [k, t] : tensors) {
      if (!t.is_floating_point()) continue;
      const at::Tensor o = wb.at(m).at(k);
      d2 += (t.to(at::kDouble) - o.to(at::kDouble)).pow(2).sum().item<double>();
      n2 += t.to(at::kDouble).pow(2).sum().item<double>();
    }
    const double rel = n2 > 0 ? std::sqrt(d2 / n2) : std::sqrt(d2);
    if (rel >= max_rel) {
      max_rel = rel;
      if (worst) *worst = m;
    }
  }
  return max_rel;
}

// (stage, iteration) -> losses of the "train" lines of logs/metrics.jsonl.
std::map<int64_t, std::map<std::string, double>> losses(const std::string& work_dir) {
  std::map<int64_t, std::map<std::string, double>> out;
  std::ifstream in(work_dir + "/logs/metrics.jsonl");
  std::string line;
  while (std::getline(in, line)) {
    const auto j = nlohmann::json::parse(line);
    if (j.value("kind", "") != "train") continue;
    const int64_t it = j.at("iter").get<int64_t>();
    EXPECT_FALSE(out.count(it)) << "iteration " << it << " is logged twice in " << work_dir;
    for (const auto& [k, v] : j.at("losses").items()) out[it][k] = v.get<double>();
  }
  return out;
}

std::string ckpt(const std::string& work_dir, int64_t iter, const std::string& stage) {
  char name[64];
  std::snprintf(name, sizeof name, "ckpt_%010lld_%s.pt", static_cast<long long>(iter), stage.c_str());
  return work_dir + "/checkpoints/" + name;
}

// The runs the parity tests share: 1 process and 2 (--nproc-per-node).
struct ParityRuns {
  rafare::testing::TempDir dir{"rafare_dist_parity"};
  Result one, two;
  ParityRuns() {
    one = run(train_bin() + " " + recipe(dir.path("one")) + " --threads 1");
    two = run(train_bin() + " " + recipe(dir.path("two")) + " --nproc-per-node 2 --master-port " +
              std::to_string(port(0)));
  }
};

ParityRuns& parity() {
  static ParityRuns r;
  return r;
}

std::vector<pid_t> children(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/task/" + std::to_string(pid) + "/children");
  std::vector<pid_t> out;
  pid_t c;
  while (in >> c) out.push_back(c);
  return out;
}

std::string environment_of(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/environ", std::ios::binary);
  std::string s((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  for (char& c : s)
    if (c == '\0') c = '\n';
  return "\n" + s;
}

bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

// Whether something listens on TCP `port` (the kernel's table, IPv4 and IPv6).
bool listening(int port) {
  char hex[8];
  std::snprintf(hex, sizeof hex, ":%04X", port);
  for (const char* table : {"/proc/net/tcp", "/proc/net/tcp6"}) {
    std::ifstream in(table);
    std::string line;
    while (std::getline(in, line)) {
      std::istringstream f(line);
      std::string sl, local, remote, state;
      f >> sl >> local >> remote >> state;
      if (state == "0A" && local.size() > 5 && local.compare(local.size() - 5, 5, hex) == 0) return true;
    }
  }
  return false;
}

}  // namespace

TEST(DistributedTraining, TwoProcessesTrainWhatOneTrainsAtTheSameGlobalBatch) {
  const ParityRuns& p = parity();
  ASSERT_TRUE(p.one.ok()) << p.one.out;
  ASSERT_TRUE(p.two.ok()) << p.two.out;
  EXPECT_TRUE(contains(p.two.out, "2 processes, gloo")) << p.two.out;
  const auto l1 = losses(p.dir.path("one")), l2 = losses(p.dir.path("two"));
  ASSERT_EQ(l1.size(), 40u);
  ASSERT_EQ(l2.size(), 40u) << "rank 0 alone logs, each iteration once";
  double worst = 0;
  int64_t worst_iter = 0;
  for (const auto& [it, m] : l1)
    for (const auto& [k, v] : m) {
      const double rel = std::abs(v - l2.at(it).at(k)) / std::max(std::abs(v), 1e-12);
      if (rel > worst) worst = rel, worst_iter = it;
    }
  EXPECT_LT(worst, 1e-5) << "losses differ most at iteration " << worst_iter;
  for (const auto& [it, stage] : std::vector<std::pair<int64_t, std::string>>{{20, "base"}, {30, "fine"}, {40, "normals"}}) {
    std::string module;
    const double d = weight_difference(ckpt(p.dir.path("one"), it, stage), ckpt(p.dir.path("two"), it, stage), &module);
    EXPECT_LT(d, 1e-5) << stage << ": module " << module;
    std::printf("[ parity ] %s stage, iteration %lld: weights differ by %.2e (module %s); losses so far by %.2e\n",
                stage.c_str(), static_cast<long long>(it), d, module.c_str(), worst);
  }
  int events = 0;
  for (auto& e : fs::directory_iterator(p.dir.path("two/tb"))) events += e.is_regular_file();
  EXPECT_EQ(events, 1) << "one TensorBoard file: rank 0's";
}

TEST(DistributedTraining, TorchrunRunsTheSameProgram) {
  if (!rafare::testing::python_has_torch()) GTEST_SKIP() << "/usr/bin/python3 has no torch (python3-torch)";
  const ParityRuns& p = parity();
  ASSERT_TRUE(p.two.ok()) << p.two.out;
  rafare::testing::TempDir dir("rafare_dist_torchrun");
  // Debian's torch 1.13 spells its flags with underscores, and its default
  // output settings fail on Python 3.11: --redirects 1 --tee 2 avoid them.
  const Result t = run(std::string(rafare::testing::kPython) +
                    " -m torch.distributed.run --no_python --redirects 1 --tee 2 --log_dir " + dir.path("logs") +
                    " --nproc_per_node 2 --master_port " + std::to_string(port(1)) + " " + train_bin() + " " +
                    recipe(dir.path("run")));
  ASSERT_TRUE(t.ok()) << t.out;
  EXPECT_EQ(weight_difference(ckpt(p.dir.path("two"), 40, "normals"), ckpt(dir.path("run"), 40, "normals")), 0.0)
      << "the same 2-process run under either launcher";
}

TEST(DistributedTraining, CheckpointsResumeAtEitherWorldSize) {
  const ParityRuns& p = parity();
  ASSERT_TRUE(p.one.ok() && p.two.ok());
  rafare::testing::TempDir dir("rafare_dist_resume");
  // 1 -> 2: the 1-process run's checkpoint at iteration 10, continued by 2.
  const Result a = run(train_bin() + " " + recipe(dir.path("a")) + " --resume " + ckpt(p.dir.path("one"), 10, "base") +
                    " --nproc-per-node 2 --master-port " + std::to_string(port(2)));
  ASSERT_TRUE(a.ok()) << a.out;
  // 2 -> 1.
  const Result b = run(train_bin() + " " + recipe(dir.path("b")) + " --threads 1 --resume " +
                    ckpt(p.dir.path("two"), 10, "base"));
  ASSERT_TRUE(b.ok()) << b.out;
  const std::string reference = ckpt(p.dir.path("one"), 40, "normals");
  EXPECT_LT(weight_difference(reference, ckpt(dir.path("a"), 40, "normals")), 1e-5);
  EXPECT_LT(weight_difference(reference, ckpt(dir.path("b"), 40, "normals")), 1e-5);
  EXPECT_EQ(losses(dir.path("a")).begin()->first, 11) << "resumed at iteration 11";
}

TEST(DistributedTraining, AKilledRankStopsTheOtherWhichNamesItAndOneProcessFinishes) {
  rafare::testing::TempDir dir("rafare_dist_kill");
  const std::string work = dir.path("run");
  const std::string args = "--config " RAFARE_SOURCE_DIR "/configs/quick.yaml --work-dir " + work + " data.root=" +
                           dataset_root() +
                           " data.resolution=96 data.num_workers=1 train.fine.enabled=false train.normals.enabled=false"
                           " train.base.max_iters=60 train.checkpoint_period=5 train.val_period=0 train.log_period=1"
                           " train.dist_timeout=10";
  const pid_t launcher = spawn_logged(train_bin() + " " + args + " --nproc-per-node 2 --master-port " +
                                          std::to_string(port(3)),
                                      dir.path("launcher.log"));
  ASSERT_GT(launcher, 0);
  // Wait for the first checkpoint, then kill rank 1.
  const auto deadline = Clock::now() + std::chrono::seconds(120);
  while (!fs::exists(ckpt(work, 5, "base")) && Clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  ASSERT_TRUE(fs::exists(ckpt(work, 5, "base"))) << rafare::read_file(dir.path("launcher.log"));
  pid_t rank1 = -1;
  for (pid_t c : children(launcher))
    if (contains(environment_of(c), "\nRANK=1\n")) rank1 = c;
  ASSERT_GT(rank1, 0) << "rank 1 among the launcher's children";
  const auto killed = Clock::now();
  ::kill(rank1, SIGKILL);
  const auto status = wait_for(launcher, std::chrono::seconds(40));
  const double seconds = std::chrono::duration<double>(Clock::now() - killed).count();
  if (!status) ::kill(launcher, SIGKILL);
  ASSERT_TRUE(status.has_value()) << "the launcher still runs 40 s after the kill";
  const std::string log = rafare::read_file(dir.path("launcher.log"));
  EXPECT_TRUE(WIFEXITED(*status) && WEXITSTATUS(*status) != 0) << log;
  EXPECT_LT(seconds, 10.0 + 5.0) << "within train.dist_timeout (10 s)";
  EXPECT_TRUE(contains(log, "rank 1 (pid " + std::to_string(rank1) + ") was killed by signal 9")) << log;
  EXPECT_TRUE(contains(log, "rank 1 of 2 is lost")) << "rank 0 names the lost rank:\n" << log;
  std::printf("[ kill ] rank 1 killed; the launcher exited %.1f s later\n", seconds);
  // One process finishes the run from the last checkpoint.
  const Result resumed = run(train_bin() + " " + args + " --resume");
  ASSERT_TRUE(resumed.ok()) << resumed.out;
  EXPECT_TRUE(fs::exists(ckpt(work, 60, "base"))) << resumed.out;
  const auto l = losses(work);
  EXPECT_EQ(l.size(), 60u) << "each iteration once after the resume";
}

TEST(DistributedTraining, RanksThatDisagreeAreRefusedNamingTheDifference) {
  rafare::testing::TempDir dir("rafare_dist_mismatch");
  const std::string env = "MASTER_ADDR=127.0.0.1 MASTER_PORT=" + std::to_string(port(4)) + " WORLD_SIZE=2 ";
  const std::string base = train_bin() + " " + recipe(dir.path("run")) + " train.dist_timeout=15";
  const pid_t r0 = spawn_logged(env + "RANK=0 " + base, dir.path("r0.log"));
  const pid_t r1 = spawn_logged(env + "RANK=1 " + base + " train.log_period=7", dir.path("r1.log"));
  const auto s0 = wait_for(r0, std::chrono::seconds(60)), s1 = wait_for(r1, std::chrono::seconds(60));
  ASSERT_TRUE(s0 && s1);
  for (const auto& [s, log] : {std::pair{*s0, dir.path("r0.log")}, std::pair{*s1, dir.path("r1.log")}}) {
    const std::string out = rafare::read_file(log);
    EXPECT_TRUE(WIFEXITED(s) && WEXITSTATUS(s) == 1) << out;
    EXPECT_TRUE(contains(out, "rank 1 differs from rank 0 in its config")) << out;
  }
  EXPECT_FALSE(fs::exists(dir.path("run/checkpoints"))) << "nothing trained";
}

TEST(DistributedTraining, RendezvousFaultsAreClearErrorsWithinTheTimeout) {
  rafare::testing::TempDir dir("rafare_dist_faults");
  const std::string cmd = train_bin() + " " + recipe(dir.path("run")) + " train.dist_timeout=3";
  auto env = [&](int rank, int p) {
    return "MASTER_ADDR=127.0.0.1 MASTER_PORT=" + std::to_string(p) + " WORLD_SIZE=2 RANK=" + std::to_string(rank) +
           " ";
  };
  auto timed = [&](const std::string& c, double* seconds) {
    const auto t0 = Clock::now();
    Result r = run(c);
    *seconds = std::chrono::duration<double>(Clock::now() - t0).count();
    return r;
  };
  double s = 0;
  // A world that never fills: rank 0 alone.
  const Result alone = timed(env(0, port(5)) + cmd, &s);
  EXPECT_EQ(WEXITSTATUS(alone.status), 1) << alone.out;
  EXPECT_TRUE(contains(alone.out, "only 1 of 2 ranks joined")) << alone.out;
  EXPECT_LT(s, 3 + 15.0);
  // No master: rank 1 alone.
  const Result lost = timed(env(1, port(6)) + cmd, &s);
  EXPECT_EQ(WEXITSTATUS(lost.status), 1) << lost.out;
  EXPECT_TRUE(contains(lost.out, "could not reach the rendezvous store of rank 0 at 127.0.0.1:" +
                                     std::to_string(port(6))))
      << lost.out;
  EXPECT_LT(s, 3 + 15.0);
  // A busy port: a rank 0 waiting for its world holds it.
  const pid_t holder = spawn_logged(env(0, port(7)) + train_bin() + " " + recipe(dir.path("hold")) +
                                        " train.dist_timeout=30",
                                    dir.path("hold.log"));
  const auto bound_by = Clock::now() + std::chrono::seconds(25);
  while (!listening(port(7)) && Clock::now() < bound_by) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  ASSERT_TRUE(listening(port(7))) << rafare::read_file(dir.path("hold.log"));
  const Result busy = timed(env(0, port(7)) + cmd, &s);
  ::kill(holder, SIGKILL);
  wait_for(holder, std::chrono::seconds(10));
  EXPECT_EQ(WEXITSTATUS(busy.status), 1) << busy.out;
  EXPECT_TRUE(contains(busy.out, "is MASTER_PORT " + std::to_string(port(7)) + " in use")) << busy.out;
  EXPECT_FALSE(contains(alone.out + lost.out + busy.out, "Exception raised from")) << "no c10d backtrace";
}

TEST(DistributedTraining, TheGlobalBatchMustDivideByTheWorld) {
  rafare::testing::TempDir dir("rafare_dist_batch");
  const Result r = run(train_bin() + " " + recipe(dir.path("run")) + " train.base.batch_size=3 --nproc-per-node 2" +
                    " --master-port " + std::to_string(port(8)));
  EXPECT_NE(r.status, 0);
  EXPECT_TRUE(contains(r.out, "train.base.batch_size = 3 is the global batch and must divide by the world size 2"))
      << r.out;
}

// Where a process sits in a distributed run, as torchrun, `train
// --nproc-per-node` and Slurm's srun describe it, and the launcher's handling
// of its own options.
#include "rafare/dist/dist_env.h"

#include <gtest/gtest.h>

#include <map>

#include "rafare/dist/dist_group.h"
#include "rafare/dist/launcher.h"
#include "tests/expect_error.h"

#define EXPECT_RAFARE_ERROR(expr, part) \
  rafare::testing::expect_mentions(rafare::testing::error_of([&] { (void)(expr); }), {part})

using namespace rafare::dist;

namespace {

DistEnv from(const std::map<std::string, std::string>& vars) {
  return dist_env_from_environment([&](const char* name) -> const char* {
    auto it = vars.find(name);
    return it == vars.end() ? nullptr : it->second.c_str();
  });
}

}  // namespace

TEST(DistEnv, NoVariablesIsAWorldOfOne) {
  const DistEnv e = from({});
  EXPECT_EQ(e.rank, 0);
  EXPECT_EQ(e.world_size, 1);
  EXPECT_FALSE(e.distributed());
  EXPECT_EQ(e.source, "none");
}

TEST(DistEnv, TorchrunVariables) {
  const DistEnv e = from({{"RANK", "5"}, {"WORLD_SIZE", "8"}, {"LOCAL_RANK", "1"}, {"LOCAL_WORLD_SIZE", "4"},
                          {"MASTER_ADDR", "node07"}, {"MASTER_PORT", "29400"}});
  EXPECT_EQ(e.rank, 5);
  EXPECT_EQ(e.world_size, 8);
  EXPECT_EQ(e.local_rank, 1);
  EXPECT_EQ(e.local_world_size, 4);
  EXPECT_EQ(e.master_addr, "node07");
  EXPECT_EQ(e.master_port, 29400);
  EXPECT_EQ(e.source, "torchrun");
  EXPECT_TRUE(e.distributed());
  EXPECT_EQ(e.describe(), "rank 5 of 8 (local 1 of 4, torchrun, master node07:29400)");
}

TEST(DistEnv, RankWithoutLocalVariablesIsOneMachine) {
  const DistEnv e = from({{"RANK", "1"}, {"WORLD_SIZE", "2"}});
  EXPECT_EQ(e.local_rank, 1);
  EXPECT_EQ(e.local_world_size, 2);
  EXPECT_EQ(e.master_addr, "127.0.0.1");
  EXPECT_EQ(e.master_port, 29500);
}

TEST(DistEnv, SlurmVariables) {
  const DistEnv e = from({{"SLURM_PROCID", "6"}, {"SLURM_NTASKS", "8"}, {"SLURM_LOCALID", "2"},
                          {"SLURM_NTASKS_PER_NODE", "4(x2)"}, {"MASTER_ADDR", "gpu01"}, {"MASTER_PORT", "29501"}});
  EXPECT_EQ(e.rank, 6);
  EXPECT_EQ(e.world_size, 8);
  EXPECT_EQ(e.local_rank, 2);
  EXPECT_EQ(e.local_world_size, 4);
  EXPECT_EQ(e.master_addr, "gpu01");
  EXPECT_EQ(e.source, "slurm");
  // A step's own count when the job's is not exported.
  EXPECT_EQ(from({{"SLURM_PROCID", "0"}, {"SLURM_NTASKS", "2"}, {"SLURM_STEP_TASKS_PER_NODE", "2"},
                  {"MASTER_ADDR", "a"}, {"MASTER_PORT", "1"}})
                .local_world_size,
            2);
  // torchrun inside an allocation: RANK wins.
  EXPECT_EQ(from({{"RANK", "1"}, {"WORLD_SIZE", "2"}, {"SLURM_PROCID", "0"}, {"SLURM_NTASKS", "1"}}).source,
            "torchrun");
  // One task needs no master.
  EXPECT_FALSE(from({{"SLURM_PROCID", "0"}, {"SLURM_NTASKS", "1"}}).distributed());
}

TEST(DistEnv, BadValuesNameTheVariable) {
  EXPECT_RAFARE_ERROR(from({{"RANK", "x"}, {"WORLD_SIZE", "2"}}), "RANK = 'x'");
  EXPECT_RAFARE_ERROR(from({{"RANK", "2"}, {"WORLD_SIZE", "2"}}), "RANK = 2 is not below WORLD_SIZE = 2");
  EXPECT_RAFARE_ERROR(from({{"RANK", "0"}}), "WORLD_SIZE is not");
  EXPECT_RAFARE_ERROR(from({{"RANK", "0"}, {"WORLD_SIZE", "2"}, {"MASTER_PORT", "70000"}}), "MASTER_PORT = '70000'");
  EXPECT_RAFARE_ERROR(from({{"RANK", "0"}, {"WORLD_SIZE", "4"}, {"LOCAL_RANK", "2"}, {"LOCAL_WORLD_SIZE", "2"}}),
                      "local rank 2 is not below the local world size 2");
  EXPECT_RAFARE_ERROR(from({{"SLURM_PROCID", "0"}, {"SLURM_NTASKS", "2"}}), "MASTER_ADDR and MASTER_PORT must be");
  EXPECT_RAFARE_ERROR(from({{"SLURM_PROCID", "3"}, {"SLURM_NTASKS", "2"}}), "SLURM_PROCID = 3 is not below");
}

TEST(DistBackend, ResolvesAndNamesTheChoices) {
  EXPECT_EQ(resolve_backend("auto", "cpu"), "gloo");
  EXPECT_EQ(resolve_backend("gloo", "cpu"), "gloo");
  EXPECT_RAFARE_ERROR(resolve_backend("mpi", "cpu"), "expected one of auto, gloo, nccl");
  if (nccl_available()) {
    EXPECT_EQ(resolve_backend("auto", "cuda:0"), "nccl");
  } else {
    EXPECT_EQ(resolve_backend("auto", "cuda:0"), "gloo");
    EXPECT_RAFARE_ERROR(resolve_backend("nccl", "cuda:0"), "built without NCCL");
  }
}

TEST(Launcher, StripsItsOwnOptionsInBothForms) {
  const std::vector<std::string> args{"train",          "--config", "c.yaml",         "--nproc-per-node", "2",
                                      "--master-port=29600", "--nnodes", "1", "--node-rank=0", "--master-addr",
                                      "h",              "a.b=1",    "--resume"};
  const std::vector<std::string> want{"train", "--config", "c.yaml", "a.b=1", "--resume"};
  EXPECT_EQ(strip_launcher_options(args), want);
}

TEST(Launcher, RefusesBadOptions) {
  LaunchOptions o;
  o.nproc_per_node = 0;
  EXPECT_RAFARE_ERROR(launch_local_workers({"/bin/true"}, o), "--nproc-per-node = 0");
  o.nproc_per_node = 1;
  o.nnodes = 2;
  o.node_rank = 2;
  EXPECT_RAFARE_ERROR(launch_local_workers({"/bin/true"}, o), "--node-rank = 2, expected 0 .. 1");
}

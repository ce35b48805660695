#pragma once
// Where this process sits in a distributed run, read from the environment the
// way PyTorch's launchers describe it:
//
//   torchrun / python -m torch.distributed.run, and `train --nproc-per-node`:
//     RANK, WORLD_SIZE, LOCAL_RANK, LOCAL_WORLD_SIZE, MASTER_ADDR, MASTER_PORT
//   Slurm's srun (when RANK is not set):
//     SLURM_PROCID, SLURM_NTASKS, SLURM_LOCALID, SLURM_NTASKS_PER_NODE
//     (or SLURM_STEP_TASKS_PER_NODE); MASTER_ADDR and MASTER_PORT from the
//     environment (an sbatch script exports them)
//
// Without either, the process is a world of one. No torch here.
#include <cstdint>
#include <functional>
#include <string>

namespace rafare::dist {

struct DistEnv {
  int rank = 0;                // 0 .. world_size-1
  int world_size = 1;
  int local_rank = 0;          // index on this machine, 0 .. local_world_size-1
  int local_world_size = 1;    // processes on this machine
  std::string master_addr = "127.0.0.1";  // host of rank 0's rendezvous store (TCPStore)
  int master_port = 29500;
  std::string source = "none";  // "none" | "torchrun" (RANK, ...) | "slurm"

  bool distributed() const { return world_size > 1; }
  // "rank 1 of 4 (local 1 of 2, torchrun, master 10.0.0.1:29500)".
  std::string describe() const;
};

// Reads the variables through `getenv` (std::getenv by default; tests pass
// their own). Throws rafare::Error naming the variable and its value when one
// is not an integer in range, RANK >= WORLD_SIZE, LOCAL_RANK >=
// LOCAL_WORLD_SIZE, or a distributed world has no MASTER_ADDR / MASTER_PORT
// from the Slurm side (torchrun always sets them; their defaults 127.0.0.1 and
// 29500 apply to a RANK/WORLD_SIZE environment set by hand).
DistEnv dist_env_from_environment(const std::function<const char*(const char*)>& getenv = nullptr);

}  // namespace rafare::dist

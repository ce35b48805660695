#pragma once
// `train --nproc-per-node N`: a local launcher in the manner of torchrun. It
// starts N copies of the same program on this machine with the environment
// torchrun gives its workers (RANK, WORLD_SIZE, LOCAL_RANK, LOCAL_WORLD_SIZE,
// MASTER_ADDR, MASTER_PORT), forwards SIGINT / SIGTERM / SIGHUP / SIGUSR1 /
// SIGUSR2 to them, and when one fails gives the others `grace` to stop on
// their own (they see the lost peer and say which it is), then SIGTERM, then
// SIGKILL. The workers die with the launcher (PR_SET_PDEATHSIG). No torch.
#include <chrono>
#include <string>
#include <vector>

namespace rafare::dist {

struct LaunchOptions {
  int nproc_per_node = 1;
  int nnodes = 1;
  int node_rank = 0;  // 0 .. nnodes-1; ranks of this node: node_rank * nproc_per_node + local
  std::string master_addr = "127.0.0.1";
  int master_port = 29500;
  std::chrono::milliseconds grace{70000};
  std::string program_name = "train";  // in the launcher's messages
};

// The launcher's own options, removed from a command line (both "--opt V" and
// "--opt=V" forms): --nproc-per-node, --nnodes, --node-rank, --master-addr,
// --master-port.
std::vector<std::string> strip_launcher_options(const std::vector<std::string>& args);

// Runs `args` (args[0] is the program; it is started as /proc/self/exe where
// that exists, else args[0]) as nproc_per_node workers and waits for them.
// Returns 0 when every worker exits 0; 1 when one fails (the message names its
// rank, pid and exit status or signal); 128 + signal when the launcher itself
// was interrupted. Throws rafare::Error on invalid options or when a worker
// cannot be started.
int launch_local_workers(const std::vector<std::string>& args, const LaunchOptions& options);

}  // namespace rafare::dist

#pragma once
// The processes of one distributed training run, joined through PyTorch's
// c10d: a TCPStore at MASTER_ADDR:MASTER_PORT for the rendezvous (hosted by
// rank 0, or by torchrun's agent when it says so with
// TORCHELASTIC_USE_AGENT_STORE), ProcessGroupGloo for CPU tensors and
// ProcessGroupNCCL for CUDA tensors where this LibTorch has it.
//
// Besides the collectives, every rank keeps a heartbeat counter in the store
// (a thread adds to it twice a second). When a collective fails or a wait runs
// out, the heartbeats tell which rank is gone, and the error names it:
//   "rank 1 of 2 is lost (no heartbeat for 2 s) during the gradient allreduce
//    of stage 'base', iteration 12: <c10d's message>"
// Every call is collective: all ranks make the same calls in the same order.
// Errors are DistError (a rafare::Error).
#include <ATen/core/Tensor.h>

#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "rafare/core/error.h"
#include "rafare/dist/dist_env.h"

namespace rafare::dist {

class DistError : public Error {
 public:
  using Error::Error;
};

struct DistGroupOptions {
  std::chrono::milliseconds timeout{60000};  // rendezvous, each collective, a lost peer
  std::string backend = "auto";   // "auto" (nccl for a cuda device where built, else gloo) | "gloo" | "nccl"
  std::string device = "cpu";     // where the tensors of the collectives live (torch::Device syntax)
  int64_t bucket_bytes = 25 << 20;  // gradients are allreduced in flat buckets of about this size
};

// "auto" | "gloo" | "nccl"; throws naming the valid choices (and saying when
// this build has no NCCL).
std::string resolve_backend(const std::string& backend, const std::string& device);
// Whether this build has ProcessGroupNCCL (a LibTorch with CUDA and NCCL).
bool nccl_available();

class DistGroup {
 public:
  // Joins the run `env` describes: creates or connects to the store, waits
  // until all env.world_size ranks have joined, starts the heartbeat and builds
  // the process group. Throws DistError within options.timeout when the port
  // is in use, the master cannot be reached or the world never fills (naming
  // how many ranks joined).
  static std::shared_ptr<DistGroup> connect(const DistEnv& env, const DistGroupOptions& options = {});
  ~DistGroup();
  DistGroup(const DistGroup&) = delete;
  DistGroup& operator=(const DistGroup&) = delete;

  int rank() const { return env_.rank; }
  int world_size() const { return env_.world_size; }
  const DistEnv& env() const { return env_; }
  const std::string& backend() const { return backend_; }

  // In place, from rank 0 to all (tensors of any dtype, same list on every rank).
  void broadcast(const std::vector<at::Tensor>& tensors, const std::string& what);
  // In place: every tensor becomes the mean over ranks (sum / world). Flat
  // buckets of options.bucket_bytes per dtype; float tensors only.
  void allreduce_mean(const std::vector<at::Tensor>& tensors, const std::string& what);
  // The mean (or sum) over ranks of each value, in float64.
  std::vector<double> allreduce_mean(const std::vector<double>& values, const std::string& what);
  std::vector<double> allreduce_sum(const std::vector<double>& values, const std::string& what);
  void barrier(const std::string& what);

  // Rank 0 calls it when it has done `tag` (a checkpoint, a validation); the
  // others wait for it as long as it takes, while rank 0's heartbeat goes on
  // (an error naming rank 0 once it has stopped for options.timeout).
  void wait_for_rank0(const std::string& tag, const std::string& what);

  // Every rank gives the same field names; throws on every rank, naming the
  // first rank and field that differ from rank 0's and both values.
  void check_same(const std::map<std::string, std::string>& fields, const std::string& what);

  // A clean end: a barrier, then the heartbeats stop, and rank 0 keeps the
  // store up until every rank has said it is done. Called by the destructor
  // if not called before (errors then are swallowed).
  void finish();

 private:
  struct Impl;
  explicit DistGroup(DistEnv env, DistGroupOptions options);
  [[noreturn]] void fail(const std::string& what, const std::exception& e);
  std::vector<double> allreduce_values(const std::vector<double>& values, bool mean, const std::string& what);

  DistEnv env_;
  DistGroupOptions options_;
  std::string backend_;
  std::unique_ptr<Impl> impl_;
  bool connected_ = false;  // the process group is built (finish() has something to finish)
  bool finished_ = false;
};

}  // namespace rafare::dist

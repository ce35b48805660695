#include "rafare/dist/dist_env.h"

#include <cstdlib>
#include <sstream>

#include "rafare/core/error.h"

namespace rafare::dist {

std::string DistEnv::describe() const {
  std::ostringstream s;
  s << "rank " << rank << " of " << world_size << " (local " << local_rank << " of " << local_world_size << ", "
    << source << ", master " << master_addr << ":" << master_port << ")";
  return s.str();
}

namespace {

int parse_int(const char* name, const char* value, long lo, long hi) {
  const std::string v = value;
  char* end = nullptr;
  errno = 0;
  const long n = std::strtol(v.c_str(), &end, 10);
  if (v.empty() || *end != '\0' || errno != 0 || n < lo || n > hi)
    throw Error("environment variable " + std::string(name) + " = '" + v + "': expected an integer in [" +
                std::to_string(lo) + ", " + std::to_string(hi) + "]");
  return static_cast<int>(n);
}

// Slurm's per-node task counts: "4", "4(x2)", "4(x2),3" -> the first node's count.
int slurm_tasks_per_node(const char* name, const char* value) {
  std::string v = value;
  const size_t cut = v.find_first_of("(,");
  if (cut != std::string::npos) v = v.substr(0, cut);
  return parse_int(name, v.c_str(), 1, 1 << 20);
}

}  // namespace

DistEnv dist_env_from_environment(const std::function<const char*(const char*)>& getenv_fn) {
  auto get = [&](const char* name) -> const char* {
    const char* v = getenv_fn ? getenv_fn(name) : std::getenv(name);
    return v && *v ? v : nullptr;
  };
  DistEnv e;
  const int kMax = 1 << 20;
  if (const char* rank = get("RANK")) {
    e.source = "torchrun";
    const char* world = get("WORLD_SIZE");
    if (!world) throw Error("environment variable RANK = '" + std::string(rank) + "' is set but WORLD_SIZE is not");
    e.world_size = parse_int("WORLD_SIZE", world, 1, kMax);
    e.rank = parse_int("RANK", rank, 0, kMax);
    if (e.rank >= e.world_size)
      throw Error("environment variable RANK = " + std::to_string(e.rank) + " is not below WORLD_SIZE = " +
                  std::to_string(e.world_size));
    e.local_rank = get("LOCAL_RANK") ? parse_int("LOCAL_RANK", get("LOCAL_RANK"), 0, kMax) : e.rank;
    e.local_world_size =
        get("LOCAL_WORLD_SIZE") ? parse_int("LOCAL_WORLD_SIZE", get("LOCAL_WORLD_SIZE"), 1, kMax) : e.world_size;
    if (const char* a = get("MASTER_ADDR")) e.master_addr = a;
    if (const char* p = get("MASTER_PORT")) e.master_port = parse_int("MASTER_PORT", p, 1, 65535);
  } else if (const char* procid = get("SLURM_PROCID")) {
    e.source = "slurm";
    const char* ntasks = get("SLURM_NTASKS");
    if (!ntasks) throw Error("environment variable SLURM_PROCID is set but SLURM_NTASKS is not");
    e.world_size = parse_int("SLURM_NTASKS", ntasks, 1, kMax);
    e.rank = parse_int("SLURM_PROCID", procid, 0, kMax);
    if (e.rank >= e.world_size)
      throw Error("environment variable SLURM_PROCID = " + std::to_string(e.rank) + " is not below SLURM_NTASKS = " +
                  std::to_string(e.world_size));
    e.local_rank = get("SLURM_LOCALID") ? parse_int("SLURM_LOCALID", get("SLURM_LOCALID"), 0, kMax) : 0;
    if (const char* t = get("SLURM_NTASKS_PER_NODE"))
      e.local_world_size = slurm_tasks_per_node("SLURM_NTASKS_PER_NODE", t);
    else if (const char* t = get("SLURM_STEP_TASKS_PER_NODE"))
      e.local_world_size = slurm_tasks_per_node("SLURM_STEP_TASKS_PER_NODE", t);
    else
      e.local_world_size = 1;
    if (e.world_size > 1) {
      const char* a = get("MASTER_ADDR");
      const char* p = get("MASTER_PORT");
      if (!a || !p)
        throw Error(std::string("under Slurm (SLURM_NTASKS = ") + ntasks + ") MASTER_ADDR and MASTER_PORT must be " +
                    "exported (for example MASTER_ADDR=$(scontrol show hostnames $SLURM_JOB_NODELIST | head -n 1) " +
                    "and MASTER_PORT=29500); missing: " + (!a ? "MASTER_ADDR" : "MASTER_PORT"));
      e.master_addr = a;
      e.master_port = parse_int("MASTER_PORT", p, 1, 65535);
    }
  } else {
    return e;
  }
  if (e.local_rank >= e.local_world_size)
    throw Error("local rank " + std::to_string(e.local_rank) + " is not below the local world size " +
                std::to_string(e.local_world_size) + " (" + e.source + " environment)");
  return e;
}

}  // namespace rafare::dist

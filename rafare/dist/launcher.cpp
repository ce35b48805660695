#include "rafare/dist/launcher.h"

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>
#ifdef __linux__
#include <sys/prctl.h>
#endif

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <map>
#include <set>

#include "rafare/core/error.h"

namespace rafare::dist {

namespace {

const std::set<std::string> kLauncherOptions{"--nproc-per-node", "--nnodes", "--node-rank", "--master-addr",
                                             "--master-port"};

std::string describe_status(int status) {
  if (WIFEXITED(status)) return "exited with status " + std::to_string(WEXITSTATUS(status));
  if (WIFSIGNALED(status)) {
    const int s = WTERMSIG(status);
    return "was killed by signal " + std::to_string(s) + " (" + std::string(strsignal(s)) + ")";
  }
  return "stopped with wait status " + std::to_string(status);
}

bool failed(int status) { return !(WIFEXITED(status) && WEXITSTATUS(status) == 0); }

}  // namespace

std::vector<std::string> strip_launcher_options(const std::vector<std::string>& args) {
  std::vector<std::string> out;
  for (size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    const size_t eq = a.find('=');
    const std::string name = a.substr(0, eq);
    if (i > 0 && kLauncherOptions.count(name)) {
      if (eq == std::string::npos) ++i;  // its value follows
      continue;
    }
    out.push_back(a);
  }
  return out;
}

int launch_local_workers(const std::vector<std::string>& args, const LaunchOptions& o) {
  if (args.empty()) throw Error("launch_local_workers: no program");
  if (o.nproc_per_node < 1) throw Error("--nproc-per-node = " + std::to_string(o.nproc_per_node) + ", expected >= 1");
  if (o.nnodes < 1) throw Error("--nnodes = " + std::to_string(o.nnodes) + ", expected >= 1");
  if (o.node_rank < 0 || o.node_rank >= o.nnodes)
    throw Error("--node-rank = " + std::to_string(o.node_rank) + ", expected 0 .. " + std::to_string(o.nnodes - 1));
  if (o.master_port < 1 || o.master_port > 65535)
    throw Error("--master-port = " + std::to_string(o.master_port) + ", expected 1 .. 65535");
  const int world = o.nproc_per_node * o.nnodes;
  const std::string exe = ::access("/proc/self/exe", X_OK) == 0 ? "/proc/self/exe" : args[0];

  sigset_t handled, old;
  sigemptyset(&handled);
  for (int s : {SIGINT, SIGTERM, SIGHUP, SIGUSR1, SIGUSR2, SIGCHLD}) sigaddset(&handled, s);
  sigprocmask(SIG_BLOCK, &handled, &old);
  std::fflush(nullptr);

  std::map<pid_t, int> alive;  // pid -> local rank
  const pid_t launcher = ::getpid();
  for (int local = 0; local < o.nproc_per_node; ++local) {
    const int rank = o.node_rank * o.nproc_per_node + local;
    const pid_t pid = ::fork();
    if (pid < 0) {
      for (auto& [p, r] : alive) ::kill(p, SIGKILL);
      sigprocmask(SIG_SETMASK, &old, nullptr);
      throw Error(std::string("could not start worker processes: fork: ") + std::strerror(errno));
    }
    if (pid == 0) {
#ifdef __linux__
      ::prctl(PR_SET_PDEATHSIG, SIGKILL);
      if (::getppid() != launcher) ::_exit(1);
#endif
      sigprocmask(SIG_SETMASK, &old, nullptr);
      ::setenv("RANK", std::to_string(rank).c_str(), 1);
      ::setenv("WORLD_SIZE", std::to_string(world).c_str(), 1);
      ::setenv("LOCAL_RANK", std::to_string(local).c_str(), 1);
      ::setenv("LOCAL_WORLD_SIZE", std::to_string(o.nproc_per_node).c_str(), 1);
      ::setenv("GROUP_RANK", std::to_string(o.node_rank).c_str(), 1);
      ::setenv("MASTER_ADDR", o.master_addr.c_str(), 1);
      ::setenv("MASTER_PORT", std::to_string(o.master_port).c_str(), 1);
      std::vector<char*> argv;
      for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
      argv.push_back(nullptr);
      ::execv(exe.c_str(), argv.data());
      std::fprintf(stderr, "%s: could not start worker %d: %s: %s\n", o.program_name.c_str(), rank, exe.c_str(),
                   std::strerror(errno));
      ::_exit(127);
    }
    alive[pid] = rank;
  }
  std::fprintf(stderr, "%s: started %d workers (ranks %d..%d of %d), master %s:%d\n", o.program_name.c_str(),
               o.nproc_per_node, o.node_rank * o.nproc_per_node, (o.node_rank + 1) * o.nproc_per_node - 1, world,
               o.master_addr.c_str(), o.master_port);

  using Clock = std::chrono::steady_clock;
  bool any_failed = false;
  int interrupted = 0;
  Clock::time_point term_at = Clock::time_point::max(), kill_at = Clock::time_point::max();
  while (!alive.empty()) {
    timespec wait{0, 100 * 1000 * 1000};
    siginfo_t info;
    const int sig = ::sigtimedwait(&handled, &info, &wait);
    if (sig > 0 && sig != SIGCHLD) {
      if (!interrupted) interrupted = sig;
      for (auto& [p, r] : alive) ::kill(p, sig);
      if (term_at == Clock::time_point::max()) {
        term_at = Clock::now() + o.grace;
      }
    }
    int status = 0;
    pid_t pid;
    while ((pid = ::waitpid(-1, &status, WNOHANG)) > 0) {
      auto it = alive.find(pid);
      if (it == alive.end()) continue;
      const int rank = it->second;
      alive.erase(it);
      if (failed(status)) {
        std::fprintf(stderr, "%s: rank %d (pid %d) %s\n", o.program_name.c_str(), rank, static_cast<int>(pid),
                     describe_status(status).c_str());
        if (!any_failed && !alive.empty())
          std::fprintf(stderr, "%s: waiting up to %.0f s for the other ranks to stop\n", o.program_name.c_str(),
                       static_cast<double>(o.grace.count()) / 1000.0);
        if (!any_failed) term_at = std::min(term_at, Clock::now() + o.grace);
        any_failed = true;
      }
    }
    const auto now = Clock::now();
    if (!alive.empty() && now >= term_at) {
      for (auto& [p, r] : alive) {
        std::fprintf(stderr, "%s: stopping rank %d (pid %d) with SIGTERM\n", o.program_name.c_str(), r,
                     static_cast<int>(p));
        ::kill(p, SIGTERM);
      }
      term_at = Clock::time_point::max();
      kill_at = now + std::chrono::seconds(10);
    }
    if (!alive.empty() && now >= kill_at) {
      for (auto& [p, r] : alive) ::kill(p, SIGKILL);
      kill_at = Clock::time_point::max();
    }
  }
  sigprocmask(SIG_SETMASK, &old, nullptr);
  if (interrupted) return 128 + interrupted;
  return any_failed ? 1 : 0;
}

}  // namespace rafare::dist

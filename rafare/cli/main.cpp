// `rafare COMMAND ...`: the project's command-line tool. Only main catches.
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>
#include <vector>

#include "rafare/cli/command.h"
#include "rafare/core/error.h"
#include "rafare/core/threads.h"
#ifdef RAFARE_WITH_TORCH
#include <ATen/Parallel.h>
#endif

namespace rafare::cli {
std::map<std::string, Command>& commands() {
  static std::map<std::string, Command> table;
  return table;
}
}  // namespace rafare::cli

static void usage() {
  std::fprintf(stderr, "usage: rafare [--threads N] COMMAND [args...]\n\ncommands:\n");
  for (auto& [name, c] : rafare::cli::commands()) std::fprintf(stderr, "  %-14s %s\n", name.c_str(), c.help.c_str());
  std::fprintf(stderr, "\n`rafare COMMAND --help` describes one.\n");
}

int main(int argc, char** argv) {
  // Past a file size limit (ulimit -f) a write then fails with EFBIG and a
  // message naming the file, as on a full disk, instead of killing the program.
  std::signal(SIGXFSZ, SIG_IGN);
  try {
    std::vector<char*> args(argv, argv + argc);
    int threads = 0;
    if (args.size() > 2 && std::string(args[1]) == "--threads") {
      const std::string t = args[2];
      size_t used = 0;
      try {
        threads = std::stoi(t, &used);
      } catch (const std::exception&) {
        used = 0;
      }
      if (used != t.size() || threads < 0)
        throw rafare::Error("--threads '" + t + "': expected a count >= 0 (0: all cores)");
      args.erase(args.begin() + 1, args.begin() + 3);
    }
    threads = rafare::set_thread_count(threads);
#ifdef RAFARE_WITH_TORCH
    at::set_num_threads(threads);  // LibTorch starts with one thread on our machines
#endif
    if (args.size() < 2 || std::string(args[1]) == "--help" || std::string(args[1]) == "-h") {
      usage();
      return args.size() < 2 ? 2 : 0;
    }
    auto& table = rafare::cli::commands();
    auto it = table.find(args[1]);
    if (it == table.end()) {
      std::string valid;
      for (auto& [name, c] : table) valid += (valid.empty() ? "" : ", ") + name;
      std::fprintf(stderr, "rafare: unknown command '%s' (valid: %s)\n", args[1], valid.c_str());
      return 2;
    }
    std::string prog = std::string("rafare ") + args[1];
    std::vector<char*> sub;
    sub.push_back(prog.data());
    for (size_t i = 2; i < args.size(); ++i) sub.push_back(args[i]);
    return it->second.run(static_cast<int>(sub.size()), sub.data());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "rafare: error: %s\n", e.what());
    return 1;
  }
}

#pragma once
// Sub-commands of the `rafare` program register themselves here:
//   RAFARE_COMMAND(sdf, "signed distance of a mesh at points or on a grid", run_sdf);
// main() dispatches `rafare NAME args...` to run(argc, argv) with argv[0] = "rafare NAME".
#include <functional>
#include <map>
#include <string>

namespace rafare::cli {

struct Command {
  std::string help;
  std::function<int(int, char**)> run;
};

std::map<std::string, Command>& commands();

struct Registrar {
  Registrar(const std::string& name, const std::string& help, std::function<int(int, char**)> run) {
    commands()[name] = Command{help, std::move(run)};
  }
};

}  // namespace rafare::cli

#define RAFARE_COMMAND(name, help, fn) \
  static ::rafare::cli::Registrar rafare_command_##name(#name, help, fn)
// For command names that are not identifiers (e.g. "make-dataset").
#define RAFARE_COMMAND_NAMED(ident, name, help, fn) \
  static ::rafare::cli::Registrar rafare_command_##ident(name, help, fn)

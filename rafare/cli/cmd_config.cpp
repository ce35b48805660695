// `rafare config`: shows what a config file resolves to, and the schema.
//   rafare config --print configs/X.yaml [key.path=value ...] [--docs]
//   rafare config --schema
#include <CLI/CLI.hpp>

#include <cstdio>
#include <string>
#include <vector>

#include "rafare/cli/command.h"
#include "rafare/core/config.h"
#include "rafare/core/error.h"
#include "rafare/core/rafare_schema.h"

namespace {

int run_config(int argc, char** argv) {
  CLI::App app{"Print a resolved config (bases merged, overrides applied, defaults filled) or the schema", argv[0]};
  std::string file;
  bool schema = false, docs = false;
  auto* print = app.add_option("--print", file, "config file to resolve; extra key.path=value arguments override it");
  auto* schema_flag = app.add_flag("--schema", schema, "print every key with its type, default, constraints and doc (Markdown)");
  app.add_flag("--docs", docs, "with --print: precede each key by its doc as a comment");
  print->excludes(schema_flag);
  // Overrides are free-form key=value words, collected as extras.
  app.allow_extras();
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  const std::vector<std::string> overrides = app.remaining();
  if (schema) {
    if (!overrides.empty()) throw rafare::Error("rafare config --schema takes no other arguments");
    std::fputs(rafare::rafare_schema().markdown_table().c_str(), stdout);
    return 0;
  }
  for (const auto& o : overrides)
    if (o.rfind("-", 0) == 0) throw rafare::Error("unknown option '" + o + "' (see rafare config --help)");
  if (file.empty()) {
    std::fputs(app.help().c_str(), stderr);
    return 2;
  }
  const rafare::Config config = rafare::load_config(file, overrides, rafare::rafare_schema());
  std::fputs(config.to_yaml(docs).c_str(), stdout);
  return 0;
}

}  // namespace

RAFARE_COMMAND(config, "print a resolved config file (--print FILE [k=v ...]) or the config schema (--schema)",
               run_config);

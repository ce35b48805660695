#pragma once
// Parity with an independent PyTorch reference (tools/reference/*.py): the
// test's case (a dict of tensors, lists and settings) is pickled to a file
// that torch.load reads, the script runs on it under kPython, and the figure
// it prints as `name=value` comes back.
#include <ATen/core/ivalue.h>
#include <torch/csrc/jit/serialization/pickle.h>

#include <fstream>
#include <optional>
#include <string>
#include <vector>

#include "tests/subprocess.h"
#include "tests/temp_dir.h"

namespace rafare::testing {

// Writes v in torch's pickle format (torch.load(path) reads it).
inline void write_pickle(const std::string& path, const c10::IValue& v) {
  const std::vector<char> bytes = torch::jit::pickle_save(v);
  std::ofstream(path, std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

struct ReferenceRun {
  int status = -1;              // the script's exit status (0: it ran)
  std::string output;           // what it printed, stderr included
  std::optional<double> value;  // the number after `name=`, if printed
};

// Runs `kPython RAFARE_SOURCE_DIR/tools/reference/<script> <case file>` on
// the pickled case and reads the figure `name` from its output.
inline ReferenceRun run_python_reference(const std::string& script, const c10::IValue& case_dict,
                                         const std::string& name) {
  TempDir dir("rafare_reference");
  const std::string file = dir.path("case.pt");
  write_pickle(file, case_dict);
  ReferenceRun run;
  run.output = run_command(std::string(kPython) + " " RAFARE_SOURCE_DIR "/tools/reference/" + script + " " + file,
                           &run.status);
  const std::string key = name + "=";
  const auto pos = run.output.find(key);
  if (pos != std::string::npos) run.value = std::stod(run.output.substr(pos + key.size()));
  return run;
}

}  // namespace rafare::testing

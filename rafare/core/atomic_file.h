#pragma once
// Write-then-rename so a crash or a bad input never leaves a half-written file.
#include <functional>
#include <string>

namespace rafare {

// Calls write(tmp_path) with a temporary path next to `path`, flushes it to disk
// and renames it onto `path`. If write throws, the temporary file is removed and
// the exception propagates; `path` is untouched.
void write_atomically(const std::string& path,
                      const std::function<void(const std::string& tmp_path)>& write);

// Writes `bytes` to `path` atomically.
void write_file_atomically(const std::string& path, const std::string& bytes);

// Reads a whole file; throws rafare::Error naming the path if it cannot.
std::string read_file(const std::string& path);

}  // namespace rafare

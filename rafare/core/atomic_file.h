#pragma once
// Write-then-rename so a crash or a bad input never leaves a half-written file.
#include <functional>
#include <string>

namespace rafare {

// Calls write(tmp_path) with a temporary path next to `path`
// (`path`.tmp.<pid>.<n>), flushes it to disk, renames it onto `path` and
// fsyncs the folder, so that the rename itself survives a power cut. If write
// throws, the temporary file is removed and the exception propagates; `path`
// is untouched. A failing fsync (a full disk, an I/O error) is an error
// naming the file, and leaves `path` as it was.
void write_atomically(const std::string& path,
                      const std::function<void(const std::string& tmp_path)>& write);

// Writes `bytes` to `path` atomically.
void write_file_atomically(const std::string& path, const std::string& bytes);

// Removes the temporary files write_atomically leaves in `dir` when its
// process is killed mid-write (names ending in .tmp.<digits>.<digits>); only
// for a folder no other process writes (the trainer holds the work dir's
// lock). Returns how many it removed; a missing folder has none.
int remove_stale_temporaries(const std::string& dir);

// Reads a whole file; throws rafare::Error naming the path if it cannot.
std::string read_file(const std::string& path);

}  // namespace rafare

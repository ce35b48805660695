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

// A whole folder written at once: a new empty folder next to `target` (same
// file system, named .rafare_tmp_<name>_XXXXXX) to write into, then put in
// place with commit(). Until then `target` is untouched; a ScratchDir that is
// never committed (an error, a full disk) is removed with its contents.
//
//   ScratchDir scratch("datasets/mine");
//   write_everything(scratch.path());
//   scratch.commit();  // datasets/mine is now the new folder, whole
class ScratchDir {
 public:
  explicit ScratchDir(const std::string& target);  // throws rafare::Error naming the parent
  ~ScratchDir();
  ScratchDir(const ScratchDir&) = delete;
  ScratchDir& operator=(const ScratchDir&) = delete;

  const std::string& path() const { return path_; }
  // Renames the scratch folder onto `target` (an existing `target` is moved
  // aside first and removed after), with the umask's permissions, and fsyncs
  // the parent. Throws rafare::Error naming `target`; the old folder is put
  // back if the new one cannot take its place.
  void commit();

 private:
  std::string target_, path_;
  bool committed_ = false;
};

// Reads a whole file; throws rafare::Error naming the path if it cannot.
std::string read_file(const std::string& path);

}  // namespace rafare

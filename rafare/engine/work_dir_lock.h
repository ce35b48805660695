#pragma once
// One training run per work dir: `train` holds an advisory lock (flock) on
// <work dir>/.lock while it runs, with its pid written inside. A second run
// on the same work dir refuses at once, naming that pid. The kernel releases
// the lock when the holder exits, however it exits (SIGKILL and OOM kills
// included), so a killed run never leaves it stuck; the file itself stays.
#include <string>

namespace rafare {

class WorkDirLock {
 public:
  // Creates the work dir if needed and takes the lock; throws rafare::Error
  // naming the work dir and the holder's pid when another process has it.
  explicit WorkDirLock(const std::string& work_dir);
  ~WorkDirLock();
  WorkDirLock(const WorkDirLock&) = delete;
  WorkDirLock& operator=(const WorkDirLock&) = delete;

 private:
  int fd_ = -1;
};

}  // namespace rafare

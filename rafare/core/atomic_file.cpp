#include "rafare/core/atomic_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <stdlib.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <regex>
#include <fstream>
#include <sstream>

#include "rafare/core/error.h"

namespace rafare {
namespace {

std::string temporary_path_for(const std::string& path) {
  static std::atomic<unsigned> counter{0};
  return path + ".tmp." + std::to_string(::getpid()) + "." + std::to_string(counter++);
}

// fsync of a file or folder; false (errno set) when it fails.
bool fsync_path(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return false;
  const bool ok = ::fsync(fd) == 0;
  const int err = errno;
  ::close(fd);
  errno = err;
  return ok;
}

}  // namespace

void write_atomically(const std::string& path,
                      const std::function<void(const std::string&)>& write) {
  const std::string tmp = temporary_path_for(path);
  try {
    write(tmp);
  } catch (...) {
    std::error_code ec;
    std::filesystem::remove(tmp, ec);
    throw;
  }
  if (!std::filesystem::exists(tmp)) throw Error("internal: writer of '" + path + "' wrote nothing");
  if (!fsync_path(tmp)) {
    const std::string why = std::strerror(errno);
    std::error_code ec;
    std::filesystem::remove(tmp, ec);
    throw Error("cannot write '" + path + "': flushing '" + tmp + "' to disk failed: " + why);
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    const std::string why = std::strerror(errno);
    std::error_code ec;
    std::filesystem::remove(tmp, ec);
    throw Error("cannot write '" + path + "': " + why);
  }
  std::string dir = std::filesystem::path(path).parent_path().string();
  if (dir.empty()) dir = ".";
  // Folders that refuse fsync (some network file systems: EINVAL) keep the
  // rename without the guarantee; other failures are real.
  if (!fsync_path(dir) && errno != EINVAL && errno != EACCES && errno != EBADF)
    throw Error("cannot write '" + path + "': fsync of its folder failed: " + std::strerror(errno));
}

int remove_stale_temporaries(const std::string& dir) {
  static const std::regex temporary(".*\\.tmp\\.[0-9]+\\.[0-9]+");
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec)) return 0;
  int removed = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir, ec))
    if (std::regex_match(e.path().filename().string(), temporary) && std::filesystem::remove_all(e.path(), ec) > 0)
      ++removed;
  return removed;
}

void write_file_atomically(const std::string& path, const std::string& bytes) {
  write_atomically(path, [&](const std::string& tmp) {
    std::ofstream out(tmp, std::ios::binary);
    if (!out) throw Error("cannot open '" + tmp + "' for writing: " + std::strerror(errno));
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    out.flush();
    if (!out) throw Error("cannot write '" + tmp + "': " + std::strerror(errno));
  });
}

std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error("cannot open '" + path + "': " + std::strerror(errno));
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

namespace {

std::string make_scratch_next_to(const std::filesystem::path& target) {
  const std::filesystem::path parent = target.parent_path().empty() ? std::filesystem::path(".") : target.parent_path();
  std::error_code ec;
  std::filesystem::create_directories(parent, ec);
  std::string templ = (parent / (".rafare_tmp_" + target.filename().string() + "_XXXXXX")).string();
  if (!::mkdtemp(templ.data()))
    throw Error("cannot create a temporary folder in '" + parent.string() + "' for '" + target.string() +
                "': " + std::strerror(errno));
  return templ;
}

}  // namespace

ScratchDir::ScratchDir(const std::string& target) : target_(target) {
  // "out/" names the folder "out".
  const std::filesystem::path t = std::filesystem::path(target).lexically_normal();
  target_ = (t.has_filename() ? t : t.parent_path()).string();
  path_ = make_scratch_next_to(target_);
}

ScratchDir::~ScratchDir() {
  if (committed_) return;
  std::error_code ec;
  std::filesystem::remove_all(path_, ec);
}

void ScratchDir::commit() {
  namespace fs = std::filesystem;
  // mkdtemp made it 0700; a folder the user makes has the umask's bits.
  const mode_t mask = ::umask(0);
  ::umask(mask);
  std::error_code ec;
  fs::permissions(path_, static_cast<fs::perms>(0777 & ~mask), ec);
  std::string aside;
  if (fs::exists(target_)) {
    aside = make_scratch_next_to(target_);  // an empty folder: rename(2) replaces it
    if (::rename(target_.c_str(), aside.c_str()) != 0) {
      const int err = errno;
      fs::remove(aside, ec);
      throw Error("cannot replace '" + target_ + "': " + std::strerror(err));
    }
  }
  if (::rename(path_.c_str(), target_.c_str()) != 0) {
    const int err = errno;
    if (!aside.empty()) ::rename(aside.c_str(), target_.c_str());
    throw Error("cannot move the new '" + target_ + "' into place: " + std::strerror(err));
  }
  committed_ = true;
  const fs::path parent = fs::path(target_).parent_path().empty() ? fs::path(".") : fs::path(target_).parent_path();
  fsync_path(parent.string());
  if (!aside.empty()) fs::remove_all(aside, ec);
}

}  // namespace rafare

#pragma once
// Comparing two folders file by file (a sharded-and-merged dataset against a
// single run's).
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>

namespace rafare::testing {

// Relative path -> bytes of every regular file under `root`.
inline std::map<std::string, std::string> file_tree(const std::string& root) {
  std::map<std::string, std::string> files;
  for (const auto& e : std::filesystem::recursive_directory_iterator(root)) {
    if (!e.is_regular_file()) continue;
    std::ifstream in(e.path(), std::ios::binary);
    std::stringstream s;
    s << in.rdbuf();
    files[std::filesystem::relative(e.path(), root).string()] = s.str();
  }
  return files;
}

// Adds a failure for every file that one folder has and the other lacks or
// holds with other bytes; returns the number of files compared.
inline size_t expect_same_files(const std::string& a, const std::string& b) {
  const auto fa = file_tree(a), fb = file_tree(b);
  for (const auto& [path, bytes] : fa) {
    auto it = fb.find(path);
    if (it == fb.end())
      ADD_FAILURE() << path << " is in " << a << " but not in " << b;
    else if (it->second != bytes)
      ADD_FAILURE() << path << " differs between " << a << " and " << b;
  }
  for (const auto& [path, bytes] : fb)
    if (!fa.count(path)) ADD_FAILURE() << path << " is in " << b << " but not in " << a;
  return fa.size();
}

}  // namespace rafare::testing

#include "rafare/dataset/split_file.h"

#include <filesystem>
#include <fstream>
#include <map>

#include "rafare/core/error.h"

namespace rafare::dataset {

namespace {

std::string trim(const std::string& s) {
  const char* ws = " \t\r\n";
  const size_t b = s.find_first_not_of(ws);
  if (b == std::string::npos) return "";
  return s.substr(b, s.find_last_not_of(ws) - b + 1);
}

}  // namespace

std::vector<std::string> read_split_file(const std::string& path) {
  std::ifstream in(path);
  if (!std::filesystem::is_regular_file(path) || !in) throw Error(path + ": split file not found");
  std::vector<std::string> ids;
  std::map<std::string, size_t> line_of;
  std::string line;
  for (size_t no = 1; std::getline(in, line); ++no) {
    const std::string id = trim(line);
    if (id.empty() || id[0] == '#') continue;
    if (id.find('/') != std::string::npos || id == "." || id == "..")
      throw Error(path + ": line " + std::to_string(no) + ": '" + id +
                  "' is not a sample folder name");
    const auto [it, fresh] = line_of.emplace(id, no);
    if (!fresh)
      throw Error(path + ": line " + std::to_string(no) + ": duplicate id '" + id + "' (first on line " +
                  std::to_string(it->second) + ")");
    ids.push_back(id);
  }
  return ids;
}

}  // namespace rafare::dataset

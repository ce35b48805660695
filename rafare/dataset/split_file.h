#pragma once
// Split files of the dataset layout (datasets/README.md): splits/<name>.txt,
// one sample id (a folder name under samples/) per line; blank lines and
// lines starting with '#' are skipped.
#include <string>
#include <vector>

namespace rafare::dataset {

// The ids in file order. Throws rafare::Error naming the file (and line) if
// it is missing, an id is a path rather than a folder name, or an id repeats.
std::vector<std::string> read_split_file(const std::string& path);

}  // namespace rafare::dataset

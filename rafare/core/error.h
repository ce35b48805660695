#pragma once
// The one exception type of the library. Messages name the file, key or value
// at fault and what was expected (and the valid choices where there are any);
// only a program's main() catches.
#include <stdexcept>
#include <string>

namespace rafare {

class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& what) : std::runtime_error(what) {}
};

}  // namespace rafare

#pragma once
// "[2, 3, 64, 64]" (or "undefined") for error messages that name shapes.
#include <ATen/core/Tensor.h>

#include <sstream>
#include <string>

namespace rafare::nn {

inline std::string shape_of(const at::Tensor& x) {
  std::ostringstream s;
  if (x.defined()) {
    s << x.sizes();
  } else {
    s << "undefined";
  }
  return s.str();
}

}  // namespace rafare::nn

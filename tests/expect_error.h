#pragma once
// Asserting on rafare::Error messages: the library's errors must name the
// file, key or value at fault, so tests check the words, not just the throw.
#include <gtest/gtest.h>

#include <functional>
#include <string>
#include <vector>

#include "rafare/core/error.h"

namespace rafare::testing {

// The message of the rafare::Error `f` throws ("" and a test failure if none).
inline std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  ADD_FAILURE() << "expected a rafare::Error";
  return "";
}

inline void expect_mentions(const std::string& message, const std::vector<std::string>& parts) {
  for (const auto& p : parts) EXPECT_NE(message.find(p), std::string::npos) << "'" << p << "' not in: " << message;
}

}  // namespace rafare::testing

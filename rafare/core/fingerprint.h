#pragma once
// A short, machine-independent fingerprint of bytes (std::hash need not be
// the same on every machine): FNV-1a, 64 bit, as 16 lowercase hex digits.
// For telling apart configs, id lists or files, not for security.
#include <string>

namespace rafare {

std::string fingerprint(const std::string& bytes);

}  // namespace rafare

#pragma once
// NumPy .npz archives (np.savez and np.savez_compressed): a zip of .npy
// members, stored or deflated, with zip64 records as numpy writes them.
#include <map>
#include <string>

#include "rafare/core/npy.h"

namespace rafare {

struct NpzFile {
  std::string path;
  std::map<std::string, NpyArray> arrays;        // by member name without ".npy"
  std::map<std::string, std::string> unreadable; // members that are no plain array (object arrays need pickle): why
  // The member; throws rafare::Error naming the file and the key when it is
  // missing (listing the members) or unreadable.
  const NpyArray& at(const std::string& key) const;
  bool has(const std::string& key) const { return arrays.count(key) > 0; }
};

// Throws rafare::Error naming the file (and the member) when it is missing,
// not a zip, or uses another compression than stored / deflate.
NpzFile read_npz(const std::string& path);

}  // namespace rafare

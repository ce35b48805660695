#include "rafare/core/npz.h"

#include <zlib.h>

#include <cstring>
#include <fstream>
#include <sstream>

#include "rafare/core/error.h"

namespace rafare {

namespace {

uint64_t le(const std::string& b, size_t at, int bytes, const std::string& path) {
  if (at + static_cast<size_t>(bytes) > b.size()) throw Error(path + ": truncated zip archive");
  uint64_t v = 0;
  for (int i = bytes - 1; i >= 0; --i) v = (v << 8) | static_cast<unsigned char>(b[at + static_cast<size_t>(i)]);
  return v;
}

std::string inflate_raw(const char* data, size_t size, size_t expected, const std::string& what) {
  std::string out(expected, '\0');
  z_stream s;
  std::memset(&s, 0, sizeof s);
  if (inflateInit2(&s, -MAX_WBITS) != Z_OK) throw Error(what + ": zlib inflateInit failed");
  s.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(data));
  s.avail_in = static_cast<uInt>(size);
  s.next_out = reinterpret_cast<Bytef*>(out.data());
  s.avail_out = static_cast<uInt>(expected);
  const int rc = inflate(&s, Z_FINISH);
  inflateEnd(&s);
  if (rc != Z_STREAM_END || s.total_out != expected) throw Error(what + ": corrupt deflate data");
  return out;
}

}  // namespace

const NpyArray& NpzFile::at(const std::string& key) const {
  if (auto it = arrays.find(key); it != arrays.end()) return it->second;
  if (auto it = unreadable.find(key); it != unreadable.end())
    throw Error(path + ": member '" + key + "' is not a plain array: " + it->second);
  std::string names;
  for (const auto& [k, v] : arrays) names += (names.empty() ? "" : ", ") + k;
  throw Error(path + ": no member '" + key + "' (it has: " + names + ")");
}

NpzFile read_npz(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw Error(path + ": cannot open the .npz file");
  std::stringstream ss;
  ss << f.rdbuf();
  const std::string b = ss.str();
  // End of central directory: the last "PK\5\6" within the final 64 KiB + 22 bytes.
  size_t eocd = std::string::npos;
  if (b.size() >= 22) {
    const size_t lo = b.size() > 65557 ? b.size() - 65557 : 0;
    for (size_t i = b.size() - 21; i-- > lo;)
      if (b.compare(i, 4, "PK\x05\x06") == 0) {
        eocd = i;
        break;
      }
  }
  if (eocd == std::string::npos) throw Error(path + ": not a zip archive (an .npz is one)");
  uint64_t entries = le(b, eocd + 10, 2, path), cd_offset = le(b, eocd + 16, 4, path);
  if ((entries == 0xFFFF || cd_offset == 0xFFFFFFFF) && eocd >= 20 && b.compare(eocd - 20, 4, "PK\x06\x07") == 0) {
    const uint64_t z64 = le(b, eocd - 20 + 8, 8, path);  // zip64 end of central directory record
    if (b.compare(z64, 4, "PK\x06\x06") != 0) throw Error(path + ": bad zip64 end record");
    entries = le(b, z64 + 32, 8, path);
    cd_offset = le(b, z64 + 48, 8, path);
  }
  NpzFile out;
  out.path = path;
  size_t at = cd_offset;
  for (uint64_t e = 0; e < entries; ++e) {
    if (b.compare(at, 4, "PK\x01\x02") != 0) throw Error(path + ": bad zip central directory");
    const int method = static_cast<int>(le(b, at + 10, 2, path));
    uint64_t csize = le(b, at + 20, 4, path), usize = le(b, at + 24, 4, path);
    const size_t name_len = le(b, at + 28, 2, path), extra_len = le(b, at + 30, 2, path),
                 comment_len = le(b, at + 32, 2, path);
    uint64_t local = le(b, at + 42, 4, path);
    const std::string name = b.substr(at + 46, name_len);
    // zip64 extra field: the 0xFFFFFFFF values, in order usize, csize, offset.
    for (size_t x = at + 46 + name_len; x + 4 <= at + 46 + name_len + extra_len;) {
      const uint64_t id = le(b, x, 2, path), len = le(b, x + 2, 2, path);
      if (id == 0x0001) {
        size_t p = x + 4;
        if (usize == 0xFFFFFFFF) usize = le(b, p, 8, path), p += 8;
        if (csize == 0xFFFFFFFF) csize = le(b, p, 8, path), p += 8;
        if (local == 0xFFFFFFFF) local = le(b, p, 8, path), p += 8;
      }
      x += 4 + len;
    }
    at += 46 + name_len + extra_len + comment_len;
    const std::string what = path + ", member '" + name + "'";
    if (b.compare(local, 4, "PK\x03\x04") != 0) throw Error(what + ": bad local header");
    const size_t data = local + 30 + le(b, local + 26, 2, path) + le(b, local + 28, 2, path);
    if (data + csize > b.size()) throw Error(what + ": truncated");
    std::string bytes;
    if (method == 0)
      bytes = b.substr(data, usize);
    else if (method == 8)
      bytes = inflate_raw(b.data() + data, csize, usize, what);
    else
      throw Error(what + ": zip compression method " + std::to_string(method) + ", expected 0 (stored) or 8 (deflate)");
    std::string key = name;
    if (key.size() > 4 && key.compare(key.size() - 4, 4, ".npy") == 0) key.resize(key.size() - 4);
    try {
      out.arrays.emplace(key, parse_npy(bytes, what));
    } catch (const Error& e) {
      out.unreadable.emplace(key, e.what());
    }
  }
  return out;
}

}  // namespace rafare

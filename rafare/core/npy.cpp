#include "rafare/core/npy.h"

#include <cstring>
#include <regex>

#include "rafare/core/atomic_file.h"
#include "rafare/core/error.h"

namespace rafare {

int64_t NpyArray::numel() const {
  int64_t n = 1;
  for (int64_t s : shape) n *= s;
  return n;
}

std::string shape_string(const std::vector<int64_t>& shape) {
  std::string s = "[";
  for (size_t i = 0; i < shape.size(); ++i) s += (i ? ", " : "") + std::to_string(shape[i]);
  return s + "]";
}

static size_t itemsize_of(const std::string& descr, const std::string& name) {
  if (descr.size() < 3) throw Error(name + ": unsupported NPY dtype '" + descr + "'");
  if (descr[0] == '>') throw Error(name + ": big-endian NPY dtype '" + descr + "' is not supported");
  return static_cast<size_t>(std::stoul(descr.substr(2)));
}

NpyArray parse_npy(const std::string& bytes, const std::string& name) {
  static const char magic[] = "\x93NUMPY";
  if (bytes.size() < 10 || std::memcmp(bytes.data(), magic, 6) != 0)
    throw Error(name + ": not an NPY file (bad magic)");
  const int major = static_cast<unsigned char>(bytes[6]);
  size_t header_len, offset;
  if (major == 1) {
    header_len = static_cast<unsigned char>(bytes[8]) | (static_cast<unsigned char>(bytes[9]) << 8);
    offset = 10;
  } else if (major == 2 || major == 3) {
    if (bytes.size() < 12) throw Error(name + ": truncated NPY header");
    header_len = 0;
    for (int i = 0; i < 4; ++i) header_len |= static_cast<size_t>(static_cast<unsigned char>(bytes[8 + i])) << (8 * i);
    offset = 12;
  } else {
    throw Error(name + ": unsupported NPY version " + std::to_string(major));
  }
  if (bytes.size() < offset + header_len) throw Error(name + ": truncated NPY header");
  const std::string header = bytes.substr(offset, header_len);
  std::smatch m;
  NpyArray a;
  if (!std::regex_search(header, m, std::regex("'descr'\\s*:\\s*'([^']+)'")))
    throw Error(name + ": NPY header has no descr: " + header);
  a.descr = m[1];
  if (std::regex_search(header, m, std::regex("'fortran_order'\\s*:\\s*True")))
    throw Error(name + ": Fortran-order NPY arrays are not supported (save with np.ascontiguousarray)");
  if (!std::regex_search(header, m, std::regex("'shape'\\s*:\\s*\\(([^)]*)\\)")))
    throw Error(name + ": NPY header has no shape: " + header);
  const std::string dims = m[1];
  std::regex num("\\d+");
  for (auto it = std::sregex_iterator(dims.begin(), dims.end(), num); it != std::sregex_iterator(); ++it)
    a.shape.push_back(std::stoll(it->str()));
  const size_t item = itemsize_of(a.descr, name);
  const size_t payload = static_cast<size_t>(a.numel()) * item;
  const size_t start = offset + header_len;
  if (bytes.size() < start + payload)
    throw Error(name + ": truncated NPY payload (shape " + shape_string(a.shape) + " needs " +
                std::to_string(payload) + " bytes, file has " + std::to_string(bytes.size() - start) + ")");
  a.bytes.assign(bytes.begin() + static_cast<std::ptrdiff_t>(start),
                 bytes.begin() + static_cast<std::ptrdiff_t>(start + payload));
  return a;
}

NpyArray read_npy(const std::string& path) { return parse_npy(read_file(path), path); }

namespace {
void check_shape(const NpyArray& a, const std::string& path, const std::vector<int64_t>& expected) {
  if (expected.empty()) return;
  bool ok = expected.size() == a.shape.size();
  for (size_t i = 0; ok && i < expected.size(); ++i) ok = expected[i] < 0 || expected[i] == a.shape[i];
  if (ok) return;
  std::string e = "[";
  for (size_t i = 0; i < expected.size(); ++i)
    e += (i ? ", " : "") + (expected[i] < 0 ? std::string("N") : std::to_string(expected[i]));
  throw Error(path + ": NPY shape is " + shape_string(a.shape) + ", expected " + e + "]");
}
}  // namespace

template <class T>
std::vector<T> read_npy_as(const std::string& path, std::vector<int64_t>* shape_out,
                           const std::vector<int64_t>& expected) {
  NpyArray a = read_npy(path);
  if (a.descr != NpyDtype<T>::descr)
    throw Error(path + ": NPY dtype is '" + a.descr + "', expected '" + NpyDtype<T>::descr + "'");
  check_shape(a, path, expected);
  std::vector<T> out(static_cast<size_t>(a.numel()));
  if (!out.empty()) std::memcpy(out.data(), a.bytes.data(), a.bytes.size());
  if (shape_out) *shape_out = a.shape;
  return out;
}

std::vector<double> read_npy_as_double(const std::string& path, std::vector<int64_t>* shape_out,
                                       const std::vector<int64_t>& expected) {
  NpyArray a = read_npy(path);
  if (a.descr != "<f8" && a.descr != "<f4")
    throw Error(path + ": NPY dtype is '" + a.descr + "', expected '<f4' or '<f8'");
  check_shape(a, path, expected);
  std::vector<double> out(static_cast<size_t>(a.numel()));
  for (size_t i = 0; i < out.size(); ++i) {
    if (a.descr == "<f8") {
      std::memcpy(&out[i], a.bytes.data() + 8 * i, 8);
    } else {
      float f;
      std::memcpy(&f, a.bytes.data() + 4 * i, 4);
      out[i] = f;
    }
  }
  if (shape_out) *shape_out = a.shape;
  return out;
}

std::string npy_bytes(const char* descr, size_t itemsize, const void* data,
                      const std::vector<int64_t>& shape) {
  // numpy writes "(3,)" for 1-d and "(2, 3)" for n-d; both parse the same.
  std::string shape_txt = "(";
  for (size_t i = 0; i < shape.size(); ++i) shape_txt += (i ? ", " : "") + std::to_string(shape[i]);
  if (shape.size() == 1) shape_txt += ",";
  shape_txt += ")";
  std::string header = "{'descr': '" + std::string(descr) + "', 'fortran_order': False, 'shape': " + shape_txt + ", }";
  const size_t total = 10 + header.size() + 1;
  header.append((64 - total % 64) % 64, ' ');
  header.push_back('\n');
  std::string out = std::string("\x93NUMPY\x01\x00", 8);
  out.push_back(static_cast<char>(header.size() & 0xff));
  out.push_back(static_cast<char>((header.size() >> 8) & 0xff));
  out += header;
  int64_t n = 1;
  for (int64_t s : shape) n *= s;
  out.append(static_cast<const char*>(data), static_cast<size_t>(n) * itemsize);
  return out;
}

template <class T>
void write_npy(const std::string& path, const T* data, const std::vector<int64_t>& shape) {
  write_file_atomically(path, npy_bytes(NpyDtype<T>::descr, sizeof(T), data, shape));
}

#define RAFARE_NPY_INSTANTIATE(T)                                                                   \
  template std::vector<T> read_npy_as<T>(const std::string&, std::vector<int64_t>*,                 \
                                         const std::vector<int64_t>&);                              \
  template void write_npy<T>(const std::string&, const T*, const std::vector<int64_t>&);
RAFARE_NPY_INSTANTIATE(float)
RAFARE_NPY_INSTANTIATE(double)
RAFARE_NPY_INSTANTIATE(int32_t)
RAFARE_NPY_INSTANTIATE(int64_t)
RAFARE_NPY_INSTANTIATE(uint8_t)

}  // namespace rafare

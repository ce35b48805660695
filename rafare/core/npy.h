#pragma once
// NumPy .npy files (format 1.0/2.0/3.0 read, 1.0 written), C order, little endian.
// Every grid and sample array of the project is an NPY so users open it with numpy.
#include <cstdint>
#include <string>
#include <vector>

namespace rafare {

// dtype descriptors as numpy writes them.
template <class T> struct NpyDtype;
template <> struct NpyDtype<float> { static constexpr const char* descr = "<f4"; };
template <> struct NpyDtype<double> { static constexpr const char* descr = "<f8"; };
template <> struct NpyDtype<int32_t> { static constexpr const char* descr = "<i4"; };
template <> struct NpyDtype<int64_t> { static constexpr const char* descr = "<i8"; };
template <> struct NpyDtype<uint8_t> { static constexpr const char* descr = "|u1"; };

struct NpyArray {
  std::string descr;            // e.g. "<f4"
  std::vector<int64_t> shape;   // empty for a scalar
  std::vector<char> bytes;      // C-order payload
  int64_t numel() const;
};

// Parses an .npy file. Throws rafare::Error naming the file on a bad magic,
// header, Fortran order, big-endian dtype or truncated payload.
NpyArray read_npy(const std::string& path);
NpyArray parse_npy(const std::string& bytes, const std::string& name_for_errors);

// Reads an array whose dtype must be T exactly; if `expected_shape` is given,
// -1 entries match any extent. Errors name the file, the found and expected
// dtype/shape.
template <class T>
std::vector<T> read_npy_as(const std::string& path, std::vector<int64_t>* shape_out = nullptr,
                           const std::vector<int64_t>& expected_shape = {});

// A float32 or float64 array as doubles (arrays made by others: numpy's
// default is float64, many tools write float32); shape check as above.
std::vector<double> read_npy_as_double(const std::string& path, std::vector<int64_t>* shape_out = nullptr,
                                       const std::vector<int64_t>& expected_shape = {});

// Writes data (numel = product of shape) atomically.
template <class T>
void write_npy(const std::string& path, const T* data, const std::vector<int64_t>& shape);
template <class T>
void write_npy(const std::string& path, const std::vector<T>& data, const std::vector<int64_t>& shape) {
  write_npy<T>(path, data.data(), shape);
}
// Serialises to bytes (used by write_npy and by tests).
std::string npy_bytes(const char* descr, size_t itemsize, const void* data,
                      const std::vector<int64_t>& shape);

std::string shape_string(const std::vector<int64_t>& shape);  // "[256, 256, 256]"

}  // namespace rafare

// NPY files: round trips, byte-level compatibility with numpy in both
// directions (when /usr/bin/python3 has numpy), and errors naming the file.
#include "rafare/core/npy.h"

#include <gtest/gtest.h>
#include <stdlib.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>

#include "rafare/core/atomic_file.h"
#include "rafare/core/error.h"
#include "tests/expect_error.h"
#include "tests/temp_dir.h"

namespace fs = std::filesystem;
using namespace rafare;

namespace {

using rafare::testing::TempDir;

using rafare::testing::error_of;
using rafare::testing::expect_mentions;

bool have_numpy() {
  static const bool ok = fs::exists("/usr/bin/python3") &&
                         std::system("/usr/bin/python3 -c 'import numpy' >/dev/null 2>&1") == 0;
  return ok;
}

// Runs a Python snippet (numpy imported as np); true if it exits 0.
bool python(const std::string& code, const TempDir& d) {
  const std::string script = d.path("snippet.py");
  std::ofstream(script) << "import numpy as np\nimport sys\n" << code << "\n";
  return std::system(("/usr/bin/python3 " + script).c_str()) == 0;
}

template <class T>
void expect_round_trip(const std::vector<T>& data, const std::vector<int64_t>& shape, const TempDir& d) {
  const std::string p = d.path("rt.npy");
  write_npy(p, data, shape);
  std::vector<int64_t> shape_back;
  EXPECT_EQ(read_npy_as<T>(p, &shape_back), data);
  EXPECT_EQ(shape_back, shape);
  const NpyArray raw = read_npy(p);
  EXPECT_EQ(raw.descr, NpyDtype<T>::descr);
  EXPECT_EQ(raw.numel(), static_cast<int64_t>(data.size()));
}

}  // namespace

TEST(Npy, RoundTripsFloatUint8Int64InOneAndThreeDimensions) {
  TempDir d;
  std::vector<float> f1 = {0.f, -1.5f, 3.25f, 1e-30f, 3.4e38f};
  expect_round_trip(f1, {5}, d);
  std::vector<float> f3(2 * 3 * 4);
  for (size_t i = 0; i < f3.size(); ++i) f3[i] = 0.5f * static_cast<float>(i) - 3.f;
  expect_round_trip(f3, {2, 3, 4}, d);
  std::vector<uint8_t> u1 = {0, 1, 127, 128, 255};
  expect_round_trip(u1, {5}, d);
  std::vector<uint8_t> u3(4 * 2 * 3);
  for (size_t i = 0; i < u3.size(); ++i) u3[i] = static_cast<uint8_t>(i * 11);
  expect_round_trip(u3, {4, 2, 3}, d);
  std::vector<int64_t> i1 = {0, -1, INT64_MAX, INT64_MIN, 1234567890123};
  expect_round_trip(i1, {5}, d);
  std::vector<int64_t> i3(3 * 1 * 2);
  for (size_t i = 0; i < i3.size(); ++i) i3[i] = -static_cast<int64_t>(i) * 1000000007LL;
  expect_round_trip(i3, {3, 1, 2}, d);
  expect_round_trip(std::vector<float>{}, {0}, d);  // empty arrays too
  expect_round_trip(std::vector<float>{}, {2, 0, 3}, d);
}

TEST(Npy, HeaderIsNumpyVersion1AlignedTo64Bytes) {
  for (const auto& shape : {std::vector<int64_t>{7}, std::vector<int64_t>{2, 3, 4}, std::vector<int64_t>{}}) {
    int64_t n = 1;
    for (auto s : shape) n *= s;
    std::vector<float> data(static_cast<size_t>(n), 1.f);
    const std::string b = npy_bytes("<f4", 4, data.data(), shape);
    ASSERT_GE(b.size(), 10u);
    EXPECT_EQ(b.substr(0, 8), std::string("\x93NUMPY\x01\x00", 8));
    const size_t header_len = static_cast<unsigned char>(b[8]) | (static_cast<unsigned char>(b[9]) << 8);
    EXPECT_EQ((10 + header_len) % 64, 0u);
    EXPECT_EQ(b[10 + header_len - 1], '\n');
    EXPECT_EQ(b.size(), 10 + header_len + data.size() * 4);
    const std::string header = b.substr(10, header_len);
    expect_mentions(header, {"'descr': '<f4'", "'fortran_order': False", "'shape': (" });
    if (shape.size() == 1) expect_mentions(header, {"(7,)"});  // numpy's 1-tuple spelling
    const NpyArray a = parse_npy(b, "mem");
    EXPECT_EQ(a.shape, shape);
  }
}

TEST(Npy, NumpyReadsWhatWeWrite) {
  if (!have_numpy()) GTEST_SKIP() << "/usr/bin/python3 with numpy not available";
  TempDir d;
  std::vector<float> f(2 * 3 * 4);
  for (size_t i = 0; i < f.size(); ++i) f[i] = 0.5f * static_cast<float>(i) - 3.f;
  write_npy(d.path("f.npy"), f, {2, 3, 4});
  std::vector<uint8_t> u = {0, 7, 255};
  write_npy(d.path("u.npy"), u, {3});
  std::vector<int64_t> i64 = {INT64_MIN, -1, 0, INT64_MAX};
  write_npy(d.path("i.npy"), i64, {2, 2});
  EXPECT_TRUE(python(
      "f = np.load(sys.argv[0].replace('snippet.py', 'f.npy'))\n"
      "assert f.dtype == np.float32 and f.shape == (2, 3, 4), (f.dtype, f.shape)\n"
      "assert (f.ravel() == np.arange(24, dtype=np.float32) * 0.5 - 3).all()\n"
      "u = np.load(sys.argv[0].replace('snippet.py', 'u.npy'))\n"
      "assert u.dtype == np.uint8 and u.shape == (3,) and u.tolist() == [0, 7, 255]\n"
      "i = np.load(sys.argv[0].replace('snippet.py', 'i.npy'))\n"
      "assert i.dtype == np.int64 and i.shape == (2, 2)\n"
      "assert i.ravel().tolist() == [-2**63, -1, 0, 2**63 - 1]\n",
      d));
}

TEST(Npy, WeReadWhatNumpyWrites) {
  if (!have_numpy()) GTEST_SKIP() << "/usr/bin/python3 with numpy not available";
  TempDir d;
  ASSERT_TRUE(python(
      "base = sys.argv[0].replace('snippet.py', '')\n"
      "np.save(base + 'f.npy', (np.arange(60, dtype=np.float32) * 0.25 - 1).reshape(3, 4, 5))\n"
      "np.save(base + 'u.npy', np.arange(10, dtype=np.uint8) * 25)\n"
      "np.save(base + 'i.npy', np.arange(6, dtype=np.int64).reshape(2, 3) * -(10**12))\n"
      "np.save(base + 's.npy', np.float32(2.5))\n"
      "with open(base + 'v2.npy', 'wb') as fh:\n"
      "    np.lib.format.write_array(fh, np.arange(4, dtype=np.float32), version=(2, 0))\n"
      "np.save(base + 'fortran.npy', np.asfortranarray(np.ones((2, 3), dtype=np.float32)))\n"
      "np.save(base + 'big.npy', np.ones(3, dtype='>f4'))\n",
      d));
  std::vector<int64_t> shape;
  const auto f = read_npy_as<float>(d.path("f.npy"), &shape);
  EXPECT_EQ(shape, (std::vector<int64_t>{3, 4, 5}));
  ASSERT_EQ(f.size(), 60u);
  for (size_t i = 0; i < f.size(); ++i) EXPECT_EQ(f[i], 0.25f * static_cast<float>(i) - 1.f);
  const auto u = read_npy_as<uint8_t>(d.path("u.npy"), &shape, {-1});
  EXPECT_EQ(shape, (std::vector<int64_t>{10}));
  for (size_t i = 0; i < u.size(); ++i) EXPECT_EQ(u[i], i * 25);
  const auto i64 = read_npy_as<int64_t>(d.path("i.npy"), &shape, {2, 3});
  for (size_t i = 0; i < i64.size(); ++i) EXPECT_EQ(i64[i], -static_cast<int64_t>(i) * 1000000000000LL);
  const auto s = read_npy_as<float>(d.path("s.npy"), &shape);
  EXPECT_TRUE(shape.empty());
  EXPECT_EQ(s, std::vector<float>{2.5f});
  EXPECT_EQ(read_npy_as<float>(d.path("v2.npy")), (std::vector<float>{0, 1, 2, 3}));
  expect_mentions(error_of([&] { read_npy(d.path("fortran.npy")); }), {d.path("fortran.npy"), "Fortran"});
  expect_mentions(error_of([&] { read_npy(d.path("big.npy")); }), {d.path("big.npy"), "big-endian", ">f4"});
}

TEST(Npy, WrongDtypeOrShapeNamesTheFile) {
  TempDir d;
  const std::string p = d.path("grid.npy");
  write_npy(p, std::vector<int64_t>(6, 1), {2, 3});
  expect_mentions(error_of([&] { read_npy_as<float>(p); }), {p, "'<i8'", "expected '<f4'"});
  expect_mentions(error_of([&] { read_npy_as<uint8_t>(p); }), {p, "'<i8'", "'|u1'"});
  expect_mentions(error_of([&] { read_npy_as<int64_t>(p, nullptr, {-1, 4}); }), {p, "[2, 3]", "expected [N, 4]"});
  expect_mentions(error_of([&] { read_npy_as<int64_t>(p, nullptr, {2, 3, 1}); }), {p, "[2, 3]", "expected [2, 3, 1]"});
  EXPECT_EQ(read_npy_as<int64_t>(p, nullptr, {-1, 3}).size(), 6u);
}

TEST(Npy, ReadAsDoubleTakesFloat32AndFloat64) {
  TempDir d;
  const std::string f4 = d.path("a.npy"), f8 = d.path("b.npy"), i8 = d.path("c.npy");
  write_npy(f4, std::vector<float>{0.5f, -2.25f, 3.f, 1e-3f}, {2, 2});
  write_npy(f8, std::vector<double>{0.1, -2.25, 3.0, 1e-300}, {2, 2});
  write_npy(i8, std::vector<int64_t>{1, 2}, {2});
  std::vector<int64_t> shape;
  EXPECT_EQ(read_npy_as_double(f4, &shape, {-1, 2}), (std::vector<double>{0.5, -2.25, 3.0, static_cast<double>(1e-3f)}));
  EXPECT_EQ(shape, (std::vector<int64_t>{2, 2}));
  EXPECT_EQ(read_npy_as_double(f8), (std::vector<double>{0.1, -2.25, 3.0, 1e-300}));
  expect_mentions(error_of([&] { read_npy_as_double(i8); }), {i8, "'<i8'", "expected '<f4' or '<f8'"});
  expect_mentions(error_of([&] { read_npy_as_double(f4, nullptr, {4}); }), {f4, "[2, 2]", "expected [4]"});
}

TEST(Npy, CorruptFilesNameTheFile) {
  TempDir d;
  const std::string not_npy = d.path("not.npy");
  write_file_atomically(not_npy, "hello, this is not an npy file");
  expect_mentions(error_of([&] { read_npy(not_npy); }), {not_npy, "bad magic"});

  std::vector<float> data(100, 1.f);
  const std::string full = npy_bytes("<f4", 4, data.data(), {10, 10});
  const std::string truncated = d.path("trunc.npy");
  write_file_atomically(truncated, full.substr(0, full.size() - 4));
  expect_mentions(error_of([&] { read_npy(truncated); }), {truncated, "truncated", "[10, 10]"});

  const std::string short_header = d.path("short.npy");
  write_file_atomically(short_header, full.substr(0, 40));
  expect_mentions(error_of([&] { read_npy(short_header); }), {short_header, "truncated"});

  const std::string missing = d.path("missing.npy");
  expect_mentions(error_of([&] { read_npy(missing); }), {missing});
}

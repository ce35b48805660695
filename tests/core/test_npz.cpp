// NumPy .npz archives as numpy writes them (np.savez: stored, np.savez_compressed: deflated).
#include "rafare/core/npz.h"

#include <gtest/gtest.h>

#include <cstring>
#include <fstream>

#include "rafare/core/error.h"
#include "tests/subprocess.h"
#include "tests/temp_dir.h"

namespace rafare {
namespace {

TEST(Npz, ReadsStoredAndDeflatedArchivesFromNumpy) {
  if (!testing::python_has_torch()) GTEST_SKIP() << "/usr/bin/python3 with numpy is needed";
  testing::TempDir dir("rafare_npz");
  for (const char* fn : {"savez", "savez_compressed"}) {
    const std::string path = dir.path(std::string(fn) + ".npz");
    int status = 0;
    const std::string out = testing::run_command(
        std::string(testing::kPython) + " -c \"import numpy as np; np." + fn + "('" + path +
            "', a=np.arange(12, dtype=np.float32).reshape(3, 4), b=np.array([7, -2], dtype=np.int64), "
            "o=np.array({'k': 1}, dtype=object))\"",
        &status);
    ASSERT_EQ(status, 0) << out;
    const NpzFile f = read_npz(path);
    const NpyArray& a = f.at("a");
    EXPECT_EQ(a.descr, "<f4");
    EXPECT_EQ(a.shape, (std::vector<int64_t>{3, 4}));
    float v[12];
    std::memcpy(v, a.bytes.data(), sizeof v);
    for (int i = 0; i < 12; ++i) EXPECT_EQ(v[i], static_cast<float>(i));
    int64_t b[2];
    std::memcpy(b, f.at("b").bytes.data(), sizeof b);
    EXPECT_EQ(b[0], 7);
    EXPECT_EQ(b[1], -2);
    EXPECT_TRUE(f.unreadable.count("o"));
    try {
      f.at("missing");
      ADD_FAILURE();
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("it has: a, b"), std::string::npos) << e.what();
    }
    EXPECT_THROW(f.at("o"), Error);
  }
  std::ofstream(dir.path("junk.npz")) << "PK but not a zip";
  EXPECT_THROW(read_npz(dir.path("junk.npz")), Error);
  EXPECT_THROW(read_npz(dir.path("none.npz")), Error);
}

}  // namespace
}  // namespace rafare

// torch.save-format files streamed both ways: a round trip keeps every value,
// torch.load reads what we write, and a truncated file, a file that is not a
// zip and a write past the file size limit (as on a full disk) are errors
// naming the file that leave nothing behind.
#include "rafare/engine/pickle_file.h"

#include <gtest/gtest.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <ATen/ATen.h>

#include <csignal>
#include <filesystem>
#include <fstream>

#include "rafare/core/atomic_file.h"
#include "rafare/core/error.h"
#include "tests/expect_error.h"
#include "tests/subprocess.h"
#include "tests/temp_dir.h"

namespace fs = std::filesystem;
using namespace rafare;
using rafare::testing::error_of;

namespace {

c10::IValue sample() {
  c10::Dict<std::string, at::Tensor> weights;
  weights.insert("w", at::arange(12, at::kFloat).view({3, 4}));
  weights.insert("b", at::tensor({1.5, -2.0}, at::kDouble));
  weights.insert("steps", at::tensor({int64_t{7}}, at::kLong));
  c10::impl::GenericDict root(c10::StringType::get(), c10::AnyType::get());
  root.insert("modules", weights);
  root.insert("name", std::string("rafare"));
  root.insert("iteration", int64_t{1234});
  return root;
}

}  // namespace

TEST(PickleFile, RoundTripKeepsEveryValue) {
  rafare::testing::TempDir tmp;
  const std::string path = tmp.path("a.pt");
  write_pickle_file(path, sample());
  const auto root = read_pickle_file(path).toGenericDict();
  EXPECT_EQ(root.at("name").toStringRef(), "rafare");
  EXPECT_EQ(root.at("iteration").toInt(), 1234);
  const auto m = root.at("modules").toGenericDict();
  EXPECT_TRUE(at::equal(m.at("w").toTensor(), at::arange(12, at::kFloat).view({3, 4})));
  EXPECT_TRUE(at::equal(m.at("b").toTensor(), at::tensor({1.5, -2.0}, at::kDouble)));
  EXPECT_EQ(m.at("steps").toTensor().item<int64_t>(), 7);
}

TEST(PickleFile, TorchLoadReadsIt) {
  if (!rafare::testing::python_has_torch()) GTEST_SKIP() << "/usr/bin/python3 has no torch (python3-torch)";
  rafare::testing::TempDir tmp;
  const std::string path = tmp.path("a.pt");
  write_pickle_file(path, sample());
  int status = -1;
  const std::string out = rafare::testing::run_command(
      std::string(rafare::testing::kPython) + " -c \"import torch; d = torch.load('" + path +
          "'); print(d['name'], d['iteration'], d['modules']['w'].sum().item(), d['modules']['b'].dtype)\"",
      &status);
  EXPECT_EQ(status, 0) << out;
  EXPECT_NE(out.find("rafare 1234 66.0 torch.float64"), std::string::npos) << out;
}

TEST(PickleFile, TruncatedOrForeignFilesAreErrorsNamingThem) {
  rafare::testing::TempDir tmp;
  const std::string path = tmp.path("a.pt");
  write_pickle_file(path, sample());
  const std::string bytes = read_file(path);
  const std::string cut = tmp.write("cut.pt", bytes.substr(0, bytes.size() / 2));
  std::string m = error_of([&] { read_pickle_file(cut); });
  EXPECT_NE(m.find("'" + cut + "' is corrupt or truncated (" + std::to_string(bytes.size() / 2) + " bytes)"),
            std::string::npos) << m;
  EXPECT_EQ(m.find("frame #"), std::string::npos) << "no backtrace: " << m;
  const std::string text = tmp.write("text.pt", "not a zip at all\n");
  m = error_of([&] { read_pickle_file(text); });
  EXPECT_NE(m.find("'" + text + "' is corrupt or truncated (17 bytes)"), std::string::npos) << m;
  m = error_of([&] { read_pickle_file(tmp.path("none.pt")); });
  EXPECT_NE(m.find(tmp.path("none.pt")), std::string::npos) << m;
}

// In a child process: the file size limit makes the write fail midway, as a
// full disk does (SIGXFSZ ignored, so write() returns EFBIG).
TEST(PickleFile, AWriteThatFailsMidwayIsAnErrorAndKeepsTheOldFile) {
  rafare::testing::TempDir tmp;
  const std::string path = tmp.path("big.pt");
  write_file_atomically(path, "the previous file\n");
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    std::signal(SIGXFSZ, SIG_IGN);
    rlimit lim{1 << 20, RLIM_INFINITY};
    ::setrlimit(RLIMIT_FSIZE, &lim);
    c10::Dict<std::string, at::Tensor> d;
    d.insert("x", at::zeros({4 << 20}));  // 16 MiB
    const std::string m = error_of([&] { write_pickle_file(path, d); });
    const bool named = m.find("cannot write '" + path + "': File too large") != std::string::npos;
    ::_exit(named ? 0 : 1);
  }
  int status = 0;
  ASSERT_EQ(::waitpid(pid, &status, 0), pid);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "the child's error did not name the file and EFBIG";
  EXPECT_EQ(read_file(path), "the previous file\n");
  int files = 0;
  for (const auto& e : fs::directory_iterator(tmp.path(""))) files += e.is_regular_file();
  EXPECT_EQ(files, 1) << "no temporary left behind";
}

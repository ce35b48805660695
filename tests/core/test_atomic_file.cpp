// write_atomically: a failed write leaves neither the target nor a temporary
// file; a successful one replaces the target whole.
#include "rafare/core/atomic_file.h"

#include <gtest/gtest.h>
#include <stdlib.h>

#include <algorithm>
#include <atomic>
#include <filesystem>
#include <fstream>
#include <thread>

#include "rafare/core/error.h"
#include "tests/temp_dir.h"

namespace fs = std::filesystem;
using namespace rafare;

namespace {

using rafare::testing::TempDir;

struct WriterFailed : std::runtime_error {
  WriterFailed() : std::runtime_error("writer failed") {}
};

}  // namespace

TEST(AtomicFile, WritesAndReplacesTheTarget) {
  TempDir d;
  const std::string target = d.path("out.bin");
  const std::string first("first\0with nul", 14);
  write_file_atomically(target, first);
  EXPECT_EQ(read_file(target), first);
  write_file_atomically(target, "second, longer than the first one");
  EXPECT_EQ(read_file(target), "second, longer than the first one");
  write_file_atomically(target, "");
  EXPECT_EQ(read_file(target), "");
  EXPECT_EQ(d.entries(), std::vector<std::string>{"out.bin"});  // no temporaries left
}

TEST(AtomicFile, ThrowingWriterLeavesNoFileAndNoTemporary) {
  TempDir d;
  const std::string target = d.path("out.bin");
  std::string seen_tmp;
  EXPECT_THROW(write_atomically(target,
                                [&](const std::string& tmp) {
                                  seen_tmp = tmp;
                                  std::ofstream(tmp) << "half written";
                                  throw WriterFailed();
                                }),
               WriterFailed);  // the writer's own exception propagates
  EXPECT_NE(seen_tmp, target);
  EXPECT_EQ(fs::path(seen_tmp).parent_path(), fs::path(target).parent_path());  // same fs: rename is atomic
  EXPECT_FALSE(fs::exists(target));
  EXPECT_FALSE(fs::exists(seen_tmp));
  EXPECT_TRUE(d.entries().empty());
}

TEST(AtomicFile, ThrowingWriterLeavesTheOldContentUntouched) {
  TempDir d;
  const std::string target = d.path("out.txt");
  write_file_atomically(target, "old");
  EXPECT_THROW(write_atomically(target,
                                [](const std::string& tmp) {
                                  std::ofstream(tmp) << "new but broken";
                                  throw WriterFailed();
                                }),
               WriterFailed);
  EXPECT_EQ(read_file(target), "old");
  EXPECT_EQ(d.entries(), std::vector<std::string>{"out.txt"});
}

TEST(AtomicFile, WriterThatWritesNothingIsAnError) {
  TempDir d;
  const std::string target = d.path("out.txt");
  try {
    write_atomically(target, [](const std::string&) {});
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(target), std::string::npos) << e.what();
  }
  EXPECT_TRUE(d.entries().empty());
}

TEST(AtomicFile, ErrorsNameThePath) {
  TempDir d;
  const std::string in_missing_dir = d.path("no/such/dir/out.txt");
  try {
    write_file_atomically(in_missing_dir, "x");
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(in_missing_dir), std::string::npos) << e.what();
  }
  EXPECT_TRUE(d.entries().empty());
  const std::string missing = d.path("missing.txt");
  try {
    read_file(missing);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(missing), std::string::npos) << e.what();
  }
}

TEST(AtomicFile, ConcurrentReadersNeverSeeAPartialFile) {
  TempDir d;
  const std::string target = d.path("shared.txt");
  const std::string a(1 << 16, 'a'), b(1 << 17, 'b');
  write_file_atomically(target, a);
  std::atomic<bool> done{false};
  std::atomic<int> bad{0};
  std::thread reader([&] {
    while (!done) {
      const std::string s = read_file(target);
      if (s != a && s != b) ++bad;
    }
  });
  std::vector<std::thread> writers;
  for (int t = 0; t < 3; ++t)
    writers.emplace_back([&, t] {
      for (int i = 0; i < 30; ++i) write_file_atomically(target, (i + t) % 2 ? a : b);
    });
  for (auto& w : writers) w.join();
  done = true;
  reader.join();
  EXPECT_EQ(bad.load(), 0);
  EXPECT_EQ(d.entries(), std::vector<std::string>{"shared.txt"});
}

TEST(AtomicFile, StaleTemporariesOfAKilledWriterAreRemoved) {
  TempDir tmp;
  const std::string dir = tmp.path("ckpt");
  fs::create_directories(dir + "/folder.tmp.12.3");
  for (const char* name : {"a.pt.tmp.123.0", "b.tmp.7.11", "keep.pt", "keep.tmp", "keep.tmp.x.1", "last"})
    std::ofstream(dir + "/" + name) << "x";
  EXPECT_EQ(remove_stale_temporaries(dir), 3);
  std::vector<std::string> left;
  for (const auto& e : fs::directory_iterator(dir)) left.push_back(e.path().filename().string());
  std::sort(left.begin(), left.end());
  EXPECT_EQ(left, (std::vector<std::string>{"keep.pt", "keep.tmp", "keep.tmp.x.1", "last"}));
  EXPECT_EQ(remove_stale_temporaries(tmp.path("missing")), 0);
}


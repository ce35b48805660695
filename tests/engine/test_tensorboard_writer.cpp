// The event file is checked by readers that share no code with the writer: a
// C++ TFRecord/protobuf decoder here and a Python one (standard library only)
// run by /usr/bin/python3, plus TensorBoard's own reader when importable.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "rafare/core/atomic_file.h"
#include "rafare/core/error.h"
#include "rafare/engine/tensorboard_writer.h"
#include "tests/engine/tensorboard_decoder.h"
#include "tests/temp_dir.h"

namespace {

using rafare::testing::TempDir;
using namespace rafare::testing::tb;

struct Written {
  std::string tag;
  double value;
  int64_t step;
};

std::vector<Written> sample_scalars() {
  return {{"base/loss", 0.125, 1},      {"base/loss", 1.0 / 3.0, 20},       {"base/lr", 1e-4, 20},
          {"fine/loss/sdf", -2.5e-7, 1234567890123}, {"val/l1", 3.4028234e38, 0}, {"é/unicode", 42, 7}};
}

std::string write_sample(const TempDir& tmp) {
  rafare::TensorBoardWriter w(tmp.path("tb"));
  for (const auto& s : sample_scalars()) w.add_scalar(s.tag, s.value, s.step, 1700000000.5);
  w.flush();
  return w.path();
}

TEST(TensorBoardWriter, CrcMatchesKnownVectors) {
  // RFC 3720 B.4: CRC-32C of 32 zero bytes is 0x8A9136AA; "123456789" -> 0xE3069283.
  const std::vector<unsigned char> zeros(32, 0);
  EXPECT_EQ(rafare::crc32c(zeros.data(), zeros.size()), 0x8A9136AAu);
  EXPECT_EQ(rafare::crc32c("123456789", 9), 0xE3069283u);
  EXPECT_EQ(ref_crc32c(reinterpret_cast<const unsigned char*>("123456789"), 9), 0xE3069283u);
  EXPECT_EQ(rafare::masked_crc32c("123456789", 9), ref_mask(0xE3069283u));
}

TEST(TensorBoardWriter, FileNameAndFirstEvent) {
  TempDir tmp;
  const std::string path = write_sample(tmp);
  const std::string name = std::filesystem::path(path).filename().string();
  EXPECT_EQ(name.rfind("events.out.tfevents.", 0), 0u) << name;
  EXPECT_EQ(std::filesystem::path(path).parent_path(), std::filesystem::path(tmp.path("tb")));
  const auto events = read_events(path);
  ASSERT_FALSE(events.empty());
  EXPECT_EQ(events[0].file_version, "brain.Event:2");
  EXPECT_TRUE(events[0].values.empty());
  EXPECT_GT(events[0].wall_time, 1.6e9);
}

TEST(TensorBoardWriter, CppDecoderReadsBackEveryScalar) {
  TempDir tmp;
  const auto events = read_events(write_sample(tmp));
  const auto written = sample_scalars();
  ASSERT_EQ(events.size(), written.size() + 1);
  for (size_t i = 0; i < written.size(); ++i) {
    const auto& e = events[i + 1];
    EXPECT_EQ(e.step, written[i].step);
    EXPECT_EQ(e.wall_time, 1700000000.5);
    EXPECT_TRUE(e.file_version.empty());
    ASSERT_EQ(e.values.size(), 1u);
    EXPECT_EQ(e.values[0].first, written[i].tag);
    EXPECT_EQ(e.values[0].second, static_cast<float>(written[i].value));
  }
}

TEST(TensorBoardWriter, SessionStartMarkerPurgesLaterStepsAsTensorBoardDoes) {
  TempDir tmp;
  {
    rafare::TensorBoardWriter w(tmp.path("tb"), ".a");
    for (int64_t step = 1; step <= 8; ++step) w.add_scalar("loss", double(step), step);
  }
  {
    rafare::TensorBoardWriter w(tmp.path("tb"), ".b");  // a resumed process, from step 6
    w.add_session_start(6, 1700000000.5);
    for (int64_t step = 6; step <= 10; ++step) w.add_scalar("loss", 100.0 + double(step), step);
  }
  std::vector<std::string> files;
  for (const auto& e : std::filesystem::directory_iterator(tmp.path("tb"))) files.push_back(e.path().string());
  std::sort(files.begin(), files.end());
  ASSERT_EQ(files.size(), 2u);
  const auto events = read_events(files[1]);
  ASSERT_EQ(events.size(), 7u);  // file_version, START, 5 scalars
  EXPECT_EQ(events[1].session_status, 1);
  EXPECT_EQ(events[1].step, 6);
  EXPECT_EQ(events[1].wall_time, 1700000000.5);
  EXPECT_TRUE(events[1].values.empty());
  const auto shown = shown_scalars(tmp.path("tb"));
  ASSERT_EQ(shown.size(), 10u);
  for (int64_t step = 1; step <= 10; ++step) {
    EXPECT_EQ(shown[size_t(step - 1)].step, step);
    EXPECT_EQ(shown[size_t(step - 1)].value, float(step <= 5 ? step : 100 + step));
  }
}

const char* kPythonReader = R"py(
import struct, sys

def crc32c(data):
    crc = 0xFFFFFFFF
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = (crc >> 1) ^ (0x82F63B78 if crc & 1 else 0)
    return crc ^ 0xFFFFFFFF

def masked(data):
    c = crc32c(data)
    return (((c >> 15) | (c << 17)) + 0xa282ead8) & 0xFFFFFFFF

def varint(buf, i):
    v, shift = 0, 0
    while True:
        b = buf[i]; i += 1
        v |= (b & 0x7f) << shift
        if not b & 0x80:
            return v, i
        shift += 7

def fields(buf):
    i = 0
    while i < len(buf):
        key, i = varint(buf, i)
        f, w = key >> 3, key & 7
        if w == 0:
            v, i = varint(buf, i)
        elif w == 1:
            v = buf[i:i + 8]; i += 8
        elif w == 5:
            v = buf[i:i + 4]; i += 4
        elif w == 2:
            n, i = varint(buf, i)
            v = buf[i:i + n]; i += n
        else:
            raise ValueError("wire type %d" % w)
        yield f, v

data = open(sys.argv[1], "rb").read()
i = 0
while i < len(data):
    (n,) = struct.unpack("<Q", data[i:i + 8])
    (lcrc,) = struct.unpack("<I", data[i + 8:i + 12])
    assert lcrc == masked(data[i:i + 8]), "length crc"
    payload = data[i + 12:i + 12 + n]
    (pcrc,) = struct.unpack("<I", data[i + 12 + n:i + 16 + n])
    assert pcrc == masked(payload), "payload crc"
    i += 16 + n
    step, version = 0, None
    for f, v in fields(payload):
        if f == 2:
            step = v
        elif f == 3:
            version = v.decode()
        elif f == 5:
            for sf, sv in fields(v):
                tag, val = None, None
                for vf, vv in fields(sv):
                    if vf == 1: tag = vv.decode()
                    if vf == 2: (val,) = struct.unpack("<f", vv)
                print("scalar\t%s\t%d\t%r" % (tag, step, val))
    if version is not None:
        print("version\t" + version)
)py";

std::string run(const std::string& cmd, int* status) {
  std::string out;
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return out;
  char buf[4096];
  size_t n;
  while ((n = fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
  *status = pclose(p);
  return out;
}

TEST(TensorBoardWriter, PythonStandardLibraryReaderAgrees) {
  if (!std::filesystem::exists("/usr/bin/python3")) GTEST_SKIP() << "/usr/bin/python3 not installed";
  TempDir tmp;
  const std::string path = write_sample(tmp);
  const std::string script = tmp.write("read_events.py", kPythonReader);
  int status = -1;
  const std::string out = run("/usr/bin/python3 '" + script + "' '" + path + "' 2>&1", &status);
  ASSERT_EQ(status, 0) << out;
  std::istringstream lines(out);
  std::string line;
  std::vector<std::string> got;
  while (std::getline(lines, line)) got.push_back(line);
  const auto written = sample_scalars();
  ASSERT_EQ(got.size(), written.size() + 1) << out;
  EXPECT_EQ(got[0], "version\tbrain.Event:2");
  for (size_t i = 0; i < written.size(); ++i) {
    std::istringstream f(got[i + 1]);
    std::string kind, tag, step, value;
    std::getline(f, kind, '\t');
    std::getline(f, tag, '\t');
    std::getline(f, step, '\t');
    std::getline(f, value, '\t');
    EXPECT_EQ(kind, "scalar");
    EXPECT_EQ(tag, written[i].tag);
    EXPECT_EQ(std::stoll(step), written[i].step);
    EXPECT_EQ(std::strtod(value.c_str(), nullptr), double(static_cast<float>(written[i].value))) << got[i + 1];
  }
}

TEST(TensorBoardWriter, TensorBoardsOwnReaderIfInstalled) {
  if (!std::filesystem::exists("/usr/bin/python3")) GTEST_SKIP() << "/usr/bin/python3 not installed";
  int status = -1;
  run("/usr/bin/python3 -c 'from tensorboard.backend.event_processing import event_file_loader' 2>/dev/null", &status);
  if (status != 0) GTEST_SKIP() << "tensorboard is not importable by /usr/bin/python3";
  TempDir tmp;
  const std::string path = write_sample(tmp);
  const std::string script = tmp.write("tb.py",
                                       "import sys\n"
                                       "from tensorboard.backend.event_processing import event_file_loader as l\n"
                                       "for e in l.LegacyEventFileLoader(sys.argv[1]).Load():\n"
                                       "    for v in e.summary.value:\n"
                                       "        print('%s\\t%d\\t%r' % (v.tag, e.step, v.simple_value))\n");
  const std::string out = run("/usr/bin/python3 '" + script + "' '" + path + "' 2>&1", &status);
  ASSERT_EQ(status, 0) << out;
  std::istringstream lines(out);
  std::string line;
  size_t i = 0;
  const auto written = sample_scalars();
  while (std::getline(lines, line) && i < written.size()) {
    EXPECT_EQ(line.substr(0, line.find('\t')), written[i].tag);
    ++i;
  }
  EXPECT_EQ(i, written.size()) << out;
}

TEST(TensorBoardWriter, UnwritableFolderIsAnErrorNamingTheFile) {
  TempDir tmp;
  const std::string blocker = tmp.write("file", "x");  // a file where the folder should be
  try {
    rafare::TensorBoardWriter w(blocker);
    FAIL() << "expected an error";
  } catch (const rafare::Error& e) {
    EXPECT_NE(std::string(e.what()).find(blocker), std::string::npos) << e.what();
  }
}

}  // namespace

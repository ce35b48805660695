// Progress in a log: plain lines (no carriage return), the first item's, then
// every 5% and the last; on a terminal one line rewritten in place, ending with a newline.
#include "rafare/core/progress.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <string>

using rafare::Progress;

namespace {

std::string run(int64_t total, bool tty) {
  std::FILE* f = std::tmpfile();
  {
    Progress p("make-dataset: samples", total, f, tty);
    for (int64_t i = 0; i < total; ++i) p.advance();
    EXPECT_EQ(p.done(), total);
  }
  std::rewind(f);
  std::string out;
  char buf[4096];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) out.append(buf, n);
  std::fclose(f);
  return out;
}

size_t count(const std::string& s, char c) { return static_cast<size_t>(std::count(s.begin(), s.end(), c)); }

}  // namespace

TEST(Progress, ALogGetsPlainLinesEveryFivePercentAndTheLast) {
  const std::string log = run(100, false);
  EXPECT_EQ(count(log, '\r'), 0u) << log;
  EXPECT_EQ(count(log, '\n'), 21u) << log;  // 1, then 5, 10, ..., 100
  EXPECT_NE(log.find("make-dataset: samples 5/100 "), std::string::npos) << log;
  EXPECT_NE(log.find("make-dataset: samples 100/100 in "), std::string::npos) << log;
  EXPECT_NE(log.find(" ETA "), std::string::npos) << log;
  // Fewer items than 20: a line each.
  EXPECT_EQ(count(run(3, false), '\n'), 3u);
}

TEST(Progress, ATerminalLineIsRewrittenInPlace) {
  const std::string tty = run(10, true);
  EXPECT_EQ(count(tty, '\r'), 10u);
  EXPECT_EQ(count(tty, '\n'), 1u) << "one final newline";
  EXPECT_NE(tty.find("10/10 in "), std::string::npos);
}

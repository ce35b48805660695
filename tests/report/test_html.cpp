// The reports' pieces: base64 (RFC 4648 vectors), escaping, and the SVG line
// chart's geometry (a point per finite value on round axes, gaps at NaN).
#include "rafare/report/html.h"

#include <gtest/gtest.h>

#include <cmath>

using namespace rafare::report;

namespace {
size_t count(const std::string& text, const std::string& what) {
  size_t n = 0;
  for (size_t p = text.find(what); p != std::string::npos; p = text.find(what, p + 1)) ++n;
  return n;
}
}  // namespace

TEST(ReportHtml, Base64IsRfc4648) {
  EXPECT_EQ(base64(""), "");
  EXPECT_EQ(base64("f"), "Zg==");
  EXPECT_EQ(base64("fo"), "Zm8=");
  EXPECT_EQ(base64("foo"), "Zm9v");
  EXPECT_EQ(base64("foob"), "Zm9vYg==");
  EXPECT_EQ(base64("fooba"), "Zm9vYmE=");
  EXPECT_EQ(base64("foobar"), "Zm9vYmFy");
  EXPECT_EQ(base64(std::string("\x00\xff\xfe", 3)), "AP/+");
}

TEST(ReportHtml, EscapesTheFiveCharacters) {
  EXPECT_EQ(html_escape("a<b>&\"c'"), "a&lt;b&gt;&amp;&quot;c&#39;");
}

TEST(ReportHtml, ALineChartPlacesEachPointOnRoundAxesAndBreaksAtNaN) {
  // x 0..100 over 336 px from x = 64; y 0..1 over 236 px from y = 24.
  const std::string svg = line_chart_svg({{"a", {0, 50, 100}, {0, 0.5, 1}}, {"b", {0, 50, 100}, {1, std::nan(""), 0}}},
                                         {"t", "x", "y", 560, 300, false});
  EXPECT_EQ(count(svg, "<polyline"), 3u) << "b breaks at its NaN";
  EXPECT_NE(svg.find("points=\"64.0,260.0 232.0,142.0 400.0,24.0 \""), std::string::npos) << svg;
  EXPECT_NE(svg.find(">0.5</text>"), std::string::npos) << svg;  // the step of a span of 1: 0.5
  EXPECT_NE(svg.find(">100</text>"), std::string::npos) << svg;
  // A log axis drops values <= 0; decades as ticks.
  const std::string log = line_chart_svg({{"a", {1, 2, 3}, {0.001, 0, 0.1}}}, {"t", "x", "y", 560, 300, true});
  EXPECT_NE(log.find(">0.001</text>"), std::string::npos) << log;
  EXPECT_NE(log.find(">0.1</text>"), std::string::npos) << log;
  EXPECT_EQ(count(log, "<polyline"), 2u);
  EXPECT_NE(line_chart_svg({}, {"empty", "x", "y", 560, 300, false}).find("no data"), std::string::npos);
}

#include "rafare/report/html.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <filesystem>
#include <sstream>
#include <utility>

#include "rafare/core/atomic_file.h"

namespace fs = std::filesystem;

namespace rafare::report {
namespace {

std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f", v);
  return buf;
}

std::string tick(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", v);
  return buf;
}

// A round step (1, 2 or 5 x 10^k) that splits `span` into about 4 parts.
double round_step(double span) {
  const double raw = span / 4;
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0})
    if (m * p >= raw) return m * p;
  return 10 * p;
}

}  // namespace

std::string html_escape(const std::string& s) {
  std::string o;
  o.reserve(s.size());
  for (char c : s) {
    if (c == '&') o += "&amp;";
    else if (c == '<') o += "&lt;";
    else if (c == '>') o += "&gt;";
    else if (c == '"') o += "&quot;";
    else if (c == '\'') o += "&#39;";
    else o += c;
  }
  return o;
}

std::string base64(const std::string& bytes) {
  static const char* table = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  size_t i = 0;
  auto byte = [&](size_t k) { return static_cast<uint32_t>(static_cast<uint8_t>(bytes[k])); };
  for (; i + 2 < bytes.size(); i += 3) {
    const uint32_t v = (byte(i) << 16) | (byte(i + 1) << 8) | byte(i + 2);
    for (int k = 3; k >= 0; --k) out += table[(v >> (6 * k)) & 63];
  }
  if (i + 1 == bytes.size()) {
    const uint32_t v = byte(i) << 16;
    out += table[(v >> 18) & 63];
    out += table[(v >> 12) & 63];
    out += "==";
  } else if (i + 2 == bytes.size()) {
    const uint32_t v = (byte(i) << 16) | (byte(i + 1) << 8);
    out += table[(v >> 18) & 63];
    out += table[(v >> 12) & 63];
    out += table[(v >> 6) & 63];
    out += '=';
  }
  return out;
}

const char* series_color(size_t i) {
  static const char* palette[] = {"#1f77b4", "#d62728", "#2ca02c", "#9467bd",
                                  "#ff7f0e", "#8c564b", "#e377c2", "#7f7f7f"};
  return palette[i % 8];
}

std::string line_chart_svg(const std::vector<ChartSeries>& series, const ChartOptions& o) {
  const int left = 64, right = 160, top = 24, bottom = 40;
  const double pw = o.width - left - right, ph = o.height - top - bottom;
  auto fy = [&](double y) { return o.log_y ? std::log10(y) : y; };
  double x0 = std::numeric_limits<double>::infinity(), x1 = -x0, y0 = x0, y1 = -x0;
  for (const auto& s : series)
    for (size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
      if (!std::isfinite(s.y[i]) || !std::isfinite(s.x[i]) || (o.log_y && s.y[i] <= 0)) continue;
      x0 = std::min(x0, s.x[i]), x1 = std::max(x1, s.x[i]);
      y0 = std::min(y0, fy(s.y[i])), y1 = std::max(y1, fy(s.y[i]));
    }
  std::ostringstream svg;
  svg << "<svg class=\"chart\" xmlns=\"http://www.w3.org/2000/svg\" width=\"" << o.width << "\" height=\"" << o.height
      << "\" viewBox=\"0 0 " << o.width << ' ' << o.height << "\" font-family=\"sans-serif\" font-size=\"12\">\n<title>"
      << html_escape(o.title) << "</title>\n<text x=\"" << left << "\" y=\"14\" font-weight=\"600\">"
      << html_escape(o.title) << "</text>\n";
  if (!(x1 >= x0)) {
    svg << "<text x=\"" << left + pw / 2 << "\" y=\"" << top + ph / 2 << "\" text-anchor=\"middle\" fill=\"#888\">"
        << "no data</text>\n</svg>\n";
    return svg.str();
  }
  if (x1 == x0) x0 -= 0.5, x1 += 0.5;
  if (y1 == y0) y0 -= o.log_y ? 0.5 : std::max(1e-12, std::abs(y0) * 0.1), y1 += o.log_y ? 0.5 : std::max(1e-12, std::abs(y1) * 0.1);
  const double ys = o.log_y ? 1 : round_step(y1 - y0);
  if (o.log_y) y0 = std::floor(y0), y1 = std::ceil(y1);
  else y0 = std::floor(y0 / ys) * ys, y1 = std::ceil(y1 / ys) * ys;
  auto px = [&](double x) { return left + pw * (x - x0) / (x1 - x0); };
  auto py = [&](double y) { return top + ph * (1 - (fy(y) - y0) / (y1 - y0)); };
  for (double v = y0; v <= y1 + ys * 1e-6; v += ys) {
    const double y = top + ph * (1 - (v - y0) / (y1 - y0));
    svg << "<line x1=\"" << left << "\" x2=\"" << num(left + pw) << "\" y1=\"" << num(y) << "\" y2=\"" << num(y)
        << "\" stroke=\"#e4e4e4\"/><text x=\"" << left - 6 << "\" y=\"" << num(y + 4) << "\" text-anchor=\"end\">"
        << tick(o.log_y ? std::pow(10.0, v) : v) << "</text>\n";
  }
  const double xs = round_step(x1 - x0);
  for (double v = std::ceil(x0 / xs) * xs; v <= x1 + xs * 1e-6; v += xs)
    svg << "<text x=\"" << num(px(v)) << "\" y=\"" << num(top + ph + 16) << "\" text-anchor=\"middle\">" << tick(v)
        << "</text>\n";
  svg << "<text x=\"" << num(left + pw / 2) << "\" y=\"" << o.height - 6 << "\" text-anchor=\"middle\">"
      << html_escape(o.x_label) << "</text>\n<text x=\"14\" y=\"" << num(top + ph / 2) << "\" transform=\"rotate(-90 14 "
      << num(top + ph / 2) << ")\" text-anchor=\"middle\">" << html_escape(o.y_label) << "</text>\n";
  for (size_t k = 0; k < series.size(); ++k) {
    const ChartSeries& s = series[k];
    std::string points;
    auto flush = [&] {
      if (!points.empty())
        svg << "<polyline data-series=\"" << html_escape(s.name) << "\" fill=\"none\" stroke=\"" << series_color(k)
            << "\" stroke-width=\"1.6\" points=\"" << points << "\"/>\n";
      points.clear();
    };
    for (size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
      if (!std::isfinite(s.y[i]) || (o.log_y && s.y[i] <= 0)) {
        flush();
        continue;
      }
      points += num(px(s.x[i])) + "," + num(py(s.y[i])) + " ";
    }
    flush();
    const double ly = top + 8 + 18.0 * static_cast<double>(k);
    svg << "<line x1=\"" << num(left + pw + 12) << "\" x2=\"" << num(left + pw + 32) << "\" y1=\"" << num(ly)
        << "\" y2=\"" << num(ly) << "\" stroke=\"" << series_color(k) << "\" stroke-width=\"2\"/><text x=\""
        << num(left + pw + 38) << "\" y=\"" << num(ly + 4) << "\">" << html_escape(s.name) << "</text>\n";
  }
  svg << "</svg>\n";
  return svg.str();
}

std::string copy_viewer_scripts(const std::string& three_dir, const std::string& report_files_dir) {
  const std::vector<std::pair<std::string, std::string>> files{
      {"build/three.min.js", "three.min.js"},
      {"examples/js/controls/OrbitControls.js", "OrbitControls.js"},
      {"examples/js/loaders/PLYLoader.js", "PLYLoader.js"}};
  for (const auto& [from, to] : files)
    if (!fs::is_regular_file(fs::path(three_dir) / from))
      return "no " + (fs::path(three_dir) / from).string() + " (three.js: Debian's libjs-three, tools/setup.sh)";
  fs::create_directories(report_files_dir);
  for (const auto& [from, to] : files)
    write_file_atomically((fs::path(report_files_dir) / to).string(), read_file((fs::path(three_dir) / from).string()));
  return "";
}

}  // namespace rafare::report

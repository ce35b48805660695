#include "rafare/benchmark/results_table.h"

#include "rafare/report/html.h"

#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <sstream>

#include "rafare/core/error.h"

namespace rafare::benchmark {

namespace {

std::string fmt(const char* f, double v) {
  if (!std::isfinite(v)) return "-";
  char buf[64];
  std::snprintf(buf, sizeof buf, f, v);
  return buf;
}

// CSV field: quoted when it holds a comma, quote or newline.
std::string csv_field(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string out = "\"";
  for (char c : s) out += c == '"' ? std::string("\"\"") : std::string(1, c);
  return out + "\"";
}

std::string latex_escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    if (c == '_' || c == '%' || c == '&' || c == '#' || c == '$') out += '\\';
    out += c;
  }
  return out;
}

// "±5°" -> "$\pm$5$^\circ$" for LaTeX.
std::string latex_bin(const std::string& s) {
  std::string out;
  for (size_t i = 0; i < s.size();) {
    if (s.compare(i, 2, "\xC2\xB1") == 0) {
      out += "$\\pm$";
      i += 2;
    } else if (s.compare(i, 2, "\xC2\xB0") == 0) {
      out += "$^\\circ$";
      i += 2;
    } else {
      out += s[i++];
    }
  }
  return out;
}

void finish(SummaryCell* c) {
  if (c->successes == 0) {
    c->cd = c->mne = c->cr = std::numeric_limits<double>::quiet_NaN();
  } else {
    c->cd /= c->successes;
    c->mne /= c->successes;
    c->cr /= c->successes;
  }
}

void add(SummaryCell* c, const ImageResult& r) {
  ++c->images;
  if (!r.success) return;
  ++c->successes;
  c->cd += r.cd;
  c->mne += r.mne;
  c->cr += r.cr;
}

std::vector<std::string> cells(const SummaryCell& c) {
  if (c.images == 0) return {"-", "-", "-"};
  return {fmt("%.2f", c.cd), fmt("%.3f", c.mne), fmt("%.1f", 100 * c.cr)};
}

// summary.csv is read by scripts (demo.sh's ratio, ablation.sh's verdicts):
// the means to a micrometre and a microradian, so that a ratio or a
// comparison of two rows is not one of rounded means.
std::vector<std::string> csv_cells(const SummaryCell& c) {
  if (c.images == 0) return {"-", "-", "-"};
  return {fmt("%.6f", c.cd), fmt("%.6f", c.mne), fmt("%.4f", 100 * c.cr)};
}

}  // namespace

TableLayout wild_pose_layout() {
  return {"FaceScape-wild protocol, by |yaw|", {"\xC2\xB1" "5\xC2\xB0", "\xC2\xB1" "30\xC2\xB0",
                                                "\xC2\xB1" "60\xC2\xB0", "\xC2\xB1" "90\xC2\xB0"}};
}

int wild_pose_bin(double yaw) {
  const double a = std::abs(yaw);
  if (a <= 5) return 0;
  if (a <= 30) return 1;
  if (a <= 60) return 2;
  return 3;
}

TableLayout lab_pose_layout() {
  return {"FaceScape-lab protocol, by view angle", {"\xC2\xB1" "0\xC2\xB0", "\xC2\xB1" "30\xC2\xB0",
                                                    "\xC2\xB1" "60\xC2\xB0"}};
}

int lab_pose_bin(int view) {
  if (view < 0 || view > 10) throw Error("lab_pose_bin: view " + std::to_string(view) + ", expected 0..10");
  return view == 0 ? 0 : view <= 8 ? 1 : 2;
}

std::vector<SummaryRow> summarize(const std::vector<ImageResult>& results, const TableLayout& layout) {
  std::vector<SummaryRow> rows;
  std::map<std::string, size_t> index;
  for (const ImageResult& r : results) {
    if (r.bin < 0 || r.bin >= static_cast<int>(layout.bins.size()))
      throw Error("summarize: image '" + r.id + "' has bin " + std::to_string(r.bin) + ", expected 0.." +
                  std::to_string(layout.bins.size() - 1));
    auto it = index.find(r.method);
    if (it == index.end()) {
      it = index.emplace(r.method, rows.size()).first;
      rows.push_back(SummaryRow{r.method, std::vector<SummaryCell>(layout.bins.size()), {}, 0});
    }
    SummaryRow& row = rows[it->second];
    add(&row.bins[r.bin], r);
    add(&row.all, r);
  }
  for (SummaryRow& row : rows) {
    for (SummaryCell& c : row.bins) finish(&c);
    row.success_rate = row.all.images ? static_cast<double>(row.all.successes) / row.all.images : 0;
    finish(&row.all);
  }
  return rows;
}

std::string results_csv(const std::vector<ImageResult>& results, const TableLayout& layout) {
  std::ostringstream o;
  o << "method,id,bin,yaw,success,cd_mm,mne_rad,cr_percent,common_cells,gt_cells,depth_offset,note\n";
  for (const ImageResult& r : results) {
    const std::string bin = r.bin >= 0 && r.bin < static_cast<int>(layout.bins.size()) ? layout.bins[r.bin] : "-";
    o << csv_field(r.method) << ',' << csv_field(r.id) << ',' << csv_field(bin) << ',' << fmt("%.2f", r.yaw) << ','
      << (r.success ? 1 : 0) << ',' << fmt("%.4f", r.cd) << ',' << fmt("%.5f", r.mne) << ','
      << fmt("%.3f", 100 * r.cr) << ',' << r.common_cells << ',' << r.gt_cells << ','
      << fmt("%.6g", r.depth_offset) << ',' << csv_field(r.note) << '\n';
  }
  return o.str();
}

std::string summary_csv(const std::vector<SummaryRow>& rows, const TableLayout& layout) {
  std::ostringstream o;
  o << "method";
  for (const auto& b : layout.bins) o << ',' << csv_field(b + " CD/mm") << ',' << csv_field(b + " MNE/rad") << ','
                                      << csv_field(b + " CR/%");
  o << ",all CD/mm,all MNE/rad,all CR/%,Succ./%\n";
  for (const SummaryRow& r : rows) {
    o << csv_field(r.method);
    for (const auto& c : r.bins)
      for (const auto& v : csv_cells(c)) o << ',' << v;
    for (const auto& v : csv_cells(r.all)) o << ',' << v;
    o << ',' << fmt("%.4f", 100 * r.success_rate) << '\n';
  }
  return o.str();
}

std::string summary_markdown(const std::vector<SummaryRow>& rows, const TableLayout& layout) {
  std::ostringstream o;
  o << "| Method |";
  for (const auto& b : layout.bins) o << ' ' << b << " CD/mm | " << b << " MNE/rad | " << b << " CR/% |";
  o << " all CD/mm | all MNE/rad | all CR/% | Succ./% |\n|---|";
  for (size_t i = 0; i < 3 * layout.bins.size() + 4; ++i) o << "---:|";
  o << '\n';
  for (const SummaryRow& r : rows) {
    o << "| " << r.method << " |";
    for (const auto& c : r.bins)
      for (const auto& v : cells(c)) o << ' ' << v << " |";
    for (const auto& v : cells(r.all)) o << ' ' << v << " |";
    o << ' ' << fmt("%.1f", 100 * r.success_rate) << " |\n";
  }
  o << "\nImages per bin:";
  if (!rows.empty())
    for (size_t b = 0; b < layout.bins.size(); ++b) o << ' ' << layout.bins[b] << ' ' << rows[0].bins[b].images << ';';
  o << " CD and MNE lower is better, CR and Succ. higher.\n";
  return o.str();
}

std::string summary_html(const std::vector<SummaryRow>& rows, const TableLayout& layout) {
  using report::html_escape;
  std::ostringstream o;
  o << "<table class=\"summary\">\n<caption>" << html_escape(layout.title) << "</caption>\n<thead><tr><th rowspan=\"2\">"
    << "Method</th>";
  for (const auto& b : layout.bins) o << "<th colspan=\"3\">" << html_escape(b) << "</th>";
  o << "<th colspan=\"3\">all</th><th rowspan=\"2\">Succ./%</th></tr>\n<tr>";
  for (size_t i = 0; i < layout.bins.size() + 1; ++i) o << "<th>CD/mm</th><th>MNE/rad</th><th>CR/%</th>";
  o << "</tr></thead>\n<tbody>\n";
  for (const SummaryRow& r : rows) {
    o << "<tr><th>" << html_escape(r.method) << "</th>";
    for (const auto& c : r.bins)
      for (const auto& v : cells(c)) o << "<td>" << v << "</td>";
    for (const auto& v : cells(r.all)) o << "<td>" << v << "</td>";
    o << "<td>" << fmt("%.1f", 100 * r.success_rate) << "</td></tr>\n";
  }
  o << "</tbody>\n</table>\n";
  return o.str();
}

std::string summary_latex(const std::vector<SummaryRow>& rows, const TableLayout& layout) {
  std::ostringstream o;
  const size_t nb = layout.bins.size();
  o << "% " << layout.title << " (written by rafare evaluate)\n";
  o << "\\begin{tabular}{l";
  for (size_t i = 0; i < nb + 1; ++i) o << "ccc";
  o << "c}\n\\toprule\n";
  o << "\\multirow{2}{*}{Method}";
  for (const auto& b : layout.bins) o << " & \\multicolumn{3}{c}{" << latex_bin(b) << "}";
  o << " & \\multicolumn{3}{c}{all} & \\multirow{2}{*}{Succ./\\%} \\\\\n";
  for (size_t i = 0; i < nb + 1; ++i) o << " & CD/mm & MNE/rad & CR/\\%";
  o << " & \\\\\n\\midrule\n";
  for (const SummaryRow& r : rows) {
    o << latex_escape(r.method);
    for (const auto& c : r.bins)
      for (const auto& v : cells(c)) o << " & " << v;
    for (const auto& v : cells(r.all)) o << " & " << v;
    o << " & " << fmt("%.1f", 100 * r.success_rate) << " \\\\\n";
  }
  o << "\\bottomrule\n\\end{tabular}\n";
  return o.str();
}

}  // namespace rafare::benchmark

#include "rafare/synth/landmark_io.h"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <vector>

#include "rafare/core/atomic_file.h"
#include "rafare/core/error.h"
#include "rafare/core/npy.h"

namespace rafare::synth {

namespace {

bool ends_with(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

std::string trim(const std::string& s) {
  const size_t b = s.find_first_not_of(" \t\r\n");
  if (b == std::string::npos) return "";
  return s.substr(b, s.find_last_not_of(" \t\r\n") - b + 1);
}

Eigen::MatrixXd to_matrix(const std::vector<double>& xy) {
  Eigen::MatrixXd m(xy.size() / 2, 2);
  for (size_t i = 0; i < xy.size() / 2; ++i) m.row(i) << xy[2 * i], xy[2 * i + 1];
  return m;
}

bool parse_xy(const std::string& line, double* x, double* y) {
  std::istringstream ss(line);
  std::string extra;
  return (ss >> *x >> *y) && !(ss >> extra);
}

Eigen::MatrixXd read_text(const std::string& path, bool pts) {
  std::ifstream in(path);
  if (!in) throw Error(path + ": cannot read the landmark file");
  std::vector<double> xy;
  std::string line;
  int declared = -1;
  bool open = !pts, closed = false;
  for (int no = 1; std::getline(in, line); ++no) {
    if (const auto h = line.find('#'); !pts && h != std::string::npos) line.resize(h);
    const std::string t = trim(line);
    if (t.empty()) continue;
    const std::string where = path + ": line " + std::to_string(no) + ": ";
    if (pts && !open) {
      if (t.rfind("version", 0) == 0) continue;
      if (t.rfind("n_points", 0) == 0) {
        const auto c = t.find(':');
        if (c == std::string::npos || std::sscanf(t.c_str() + c + 1, "%d", &declared) != 1 || declared < 1)
          throw Error(where + "expected 'n_points: N' with N >= 1, found '" + t + "'");
        continue;
      }
      if (t == "{") {
        open = true;
        continue;
      }
      throw Error(where + "expected 'version:', 'n_points:' or '{' before the points, found '" + t + "'");
    }
    if (pts && t == "}") {
      closed = true;
      break;
    }
    double x = 0, y = 0;
    if (!parse_xy(t, &x, &y)) throw Error(where + "expected two numbers 'x y', found '" + t + "'");
    xy.push_back(x);
    xy.push_back(y);
  }
  if (pts && !closed) throw Error(path + ": the .pts point list is not closed by '}'");
  if (xy.empty()) throw Error(path + ": no landmarks");
  if (declared >= 0 && static_cast<size_t>(declared) != xy.size() / 2)
    throw Error(path + ": n_points is " + std::to_string(declared) + " but " + std::to_string(xy.size() / 2) +
                " points follow");
  return to_matrix(xy);
}

}  // namespace

Eigen::MatrixXd read_landmarks(const std::string& path) {
  if (!std::filesystem::is_regular_file(path)) throw Error(path + ": missing landmark file");
  if (ends_with(path, ".npy")) {
    std::vector<int64_t> shape;
    const std::vector<double> xy = read_npy_as_double(path, &shape, {-1, 2});
    if (shape[0] < 1) throw Error(path + ": NPY shape is " + shape_string(shape) + ", expected [N, 2] with N >= 1");
    return to_matrix(xy);
  }
  return read_text(path, ends_with(path, ".pts"));
}

void check_landmarks_in_image(const Eigen::MatrixXd& l, int width, int height, const std::string& path) {
  for (int k = 0; k < l.rows(); ++k) {
    const double x = l(k, 0), y = l(k, 1);
    if (!std::isfinite(x) || !std::isfinite(y) || x < 0 || y < 0 || x > width - 1 || y > height - 1) {
      char buf[160];
      std::snprintf(buf, sizeof buf, ": landmark %d at (%.1f, %.1f) lies outside the %dx%d image", k, x, y, width,
                    height);
      throw Error(path + buf);
    }
  }
}

void write_pts(const std::string& path, const Eigen::MatrixXd& landmarks) {
  if (landmarks.cols() != 2) throw Error(path + ": landmarks must be N x 2 to write a .pts file");
  std::string text = "version: 1\nn_points: " + std::to_string(landmarks.rows()) + "\n{\n";
  char line[96];
  for (Eigen::Index k = 0; k < landmarks.rows(); ++k) {
    std::snprintf(line, sizeof line, "%.4f %.4f\n", landmarks(k, 0), landmarks(k, 1));
    text += line;
  }
  write_file_atomically(path, text + "}\n");
}

}  // namespace rafare::synth

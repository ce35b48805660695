#include "rafare/dataset/summary.h"

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <yaml-cpp/yaml.h>

#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "rafare/core/atomic_file.h"
#include "rafare/core/error.h"
#include "rafare/core/npy.h"
#include "rafare/core/labels.h"
#include "rafare/render/image_io.h"

namespace fs = std::filesystem;

namespace rafare::dataset {

std::string summarize_dataset(const std::string& root_str) {
  const fs::path root(root_str);
  const fs::path yaml_path = root / "dataset.yaml";
  if (!fs::exists(yaml_path)) throw Error("'" + yaml_path.string() + "' not found: not a dataset folder (see datasets/README.md)");
  YAML::Node info;
  try {
    info = YAML::LoadFile(yaml_path.string());
  } catch (const YAML::Exception& e) {
    throw Error("'" + yaml_path.string() + "': " + e.what());
  }
  std::ostringstream out;
  out << "dataset " << root_str << "\n";
  for (const char* k : {"generator", "generator_version", "count", "resolution", "grid", "band", "points", "seed"})
    if (info[k]) out << "  " << k << ": " << info[k].as<std::string>() << "\n";
  const std::array<double, 5> bins{0, 5, 30, 60, 90.0001};
  uintmax_t bytes = 0;
  long samples_total = 0;
  std::array<long, kNumLabels> label_pixels{};
  long pixels = 0;
  double mm_lo = 1e30, mm_hi = 0;
  for (const char* split : {"train", "val", "test"}) {
    const fs::path list = root / "splits" / (std::string(split) + ".txt");
    if (!fs::exists(list)) throw Error("'" + list.string() + "' not found");
    std::ifstream in(list);
    std::array<int, 4> pose{};
    int n = 0;
    for (std::string id; std::getline(in, id);) {
      if (id.empty()) continue;
      ++n;
      const fs::path dir = root / "samples" / id;
      const fs::path meta_path = dir / "meta.json";
      if (!fs::exists(meta_path)) throw Error("'" + meta_path.string() + "' not found (listed in " + list.string() + ")");
      nlohmann::json meta;
      try {
        meta = nlohmann::json::parse(read_file(meta_path.string()));
      } catch (const nlohmann::json::exception& e) {
        throw Error("'" + meta_path.string() + "': " + e.what());
      }
      const double yaw = std::abs(meta.value("yaw", 0.0));
      for (int b = 0; b < 4; ++b)
        if (yaw >= bins[b] && yaw < bins[b + 1]) ++pose[b];
      const double mm = meta.value("mm_per_unit", 0.0);
      mm_lo = std::min(mm_lo, mm), mm_hi = std::max(mm_hi, mm);
      const NpyArray a = read_npy((dir / "sdf_samples.npy").string());
      if (a.shape.size() != 2 || a.shape[1] != 5 || a.descr != "<f4")
        throw Error("'" + (dir / "sdf_samples.npy").string() + "': expected float32 [N, 5], found " + a.descr + " " +
                    shape_string(a.shape));
      samples_total += a.shape[0];
      const cv::Mat parsing = rafare::render::read_image((dir / "parsing.png").string(), cv::IMREAD_UNCHANGED);
      if (parsing.empty() || parsing.type() != CV_8UC1)
        throw Error("'" + (dir / "parsing.png").string() + "': expected an 8-bit single-channel PNG");
      for (int r = 0; r < parsing.rows; ++r)
        for (int c = 0; c < parsing.cols; ++c) {
          const int l = parsing.at<uint8_t>(r, c);
          if (l < kNumLabels) ++label_pixels[l];
        }
      pixels += static_cast<long>(parsing.total());
      for (auto& e : fs::directory_iterator(dir))
        if (e.is_regular_file()) bytes += e.file_size();
    }
    out << "  " << split << ": " << n << " samples; |yaw| 0-5: " << pose[0] << ", 5-30: " << pose[1]
        << ", 30-60: " << pose[2] << ", 60-90: " << pose[3] << "\n";
  }
  if (mm_hi > 0) out << "  mm_per_unit: " << mm_lo << " .. " << mm_hi << "\n";
  out << "  sdf samples: " << samples_total << " in all\n";
  out << "  label coverage (% of pixels):";
  for (int l = 0; l < kNumLabels; ++l)
    if (label_pixels[l]) {
      char buf[64];
      std::snprintf(buf, sizeof buf, " %s %.2f", kLabelNames[l], 100.0 * label_pixels[l] / std::max(1L, pixels));
      out << buf;
    }
  out << "\n  disk: " << bytes / (1024 * 1024) << " MiB\n";
  return out.str();
}

}  // namespace rafare::dataset

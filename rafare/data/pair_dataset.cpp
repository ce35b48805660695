#include "rafare/data/pair_dataset.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <mutex>
#include <random>

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <yaml-cpp/yaml.h>

#include "rafare/core/atomic_file.h"
#include "rafare/core/error.h"
#include "rafare/core/npy.h"
#include "rafare/core/random.h"
#include "rafare/dataset/split_file.h"
#include "rafare/geometry/mesh_io.h"
#include "rafare/geometry/signed_distance.h"
#include "rafare/render/image_resize.h"

namespace fs = std::filesystem;

namespace rafare {

namespace {

// A sample's files, decoded and checked, before augmentation.
struct RawSample {
  cv::Mat image;         // CV_8UC3, BGR as OpenCV decodes it
  cv::Mat parsing;       // CV_8UC1, labels 0..18
  cv::Mat normal_front;  // CV_8UC3, BGR
  cv::Mat normal_back;
  std::shared_ptr<const std::vector<float>> rows;  // [n, 5] row-major: x, y, z, d, d_box5
  int64_t n = 0;
  size_t bytes() const {
    return image.total() * image.elemSize() + parsing.total() * parsing.elemSize() +
           normal_front.total() * normal_front.elemSize() + normal_back.total() * normal_back.elemSize() +
           (rows ? rows->size() * sizeof(float) : 0);
  }
};

// A sample's ground-truth mesh as a point source: exact signed distance and
// area-weighted surface points.
struct MeshSampler {
  explicit MeshSampler(geometry::TriangleMesh m) : mesh(std::move(m)), sdf(mesh) {
    // surface_point reads the positions and faces only
    mesh.colors = {}, mesh.uvs = {}, mesh.normals = {}, mesh.face_labels = {};
    mesh.vertices.shrink_to_fit(), mesh.faces.shrink_to_fit();
    double total = 0;
    cdf.reserve(mesh.faces.size());
    for (const auto& f : mesh.faces) {
      const Eigen::Vector3d a = mesh.vertices[f[0]], b = mesh.vertices[f[1]], c = mesh.vertices[f[2]];
      total += 0.5 * (b - a).cross(c - a).norm();
      cdf.push_back(total);
    }
  }
  // A uniformly distributed point of the surface.
  Eigen::Vector3d surface_point(std::mt19937_64& rng) const {
    std::uniform_real_distribution<double> u01(0.0, 1.0);
    const double t = u01(rng) * cdf.back();
    const size_t f = std::min<size_t>(size_t(std::lower_bound(cdf.begin(), cdf.end(), t) - cdf.begin()), cdf.size() - 1);
    double r1 = u01(rng), r2 = u01(rng);
    if (r1 + r2 > 1) r1 = 1 - r1, r2 = 1 - r2;
    const auto& tri = mesh.faces[f];
    const Eigen::Vector3d a = mesh.vertices[tri[0]];
    return a + r1 * (mesh.vertices[tri[1]] - a) + r2 * (mesh.vertices[tri[2]] - a);
  }
  size_t bytes() const {
    return sizeof(MeshSampler) + sdf.memory_bytes() + mesh.vertices.capacity() * sizeof(Eigen::Vector3d) +
           mesh.faces.capacity() * sizeof(Eigen::Vector3i) + cdf.capacity() * sizeof(double);
  }
  geometry::TriangleMesh mesh;
  geometry::SignedDistance sdf;
  std::vector<double> cdf;  // running triangle areas
};

}  // namespace

struct PairDataset::Index {
  PairDatasetOptions options;
  std::vector<std::string> ids;   // good samples, in split-file order
  std::vector<std::string> dirs;  // their folders
  std::vector<SkippedSample> skipped;
  // uniform_fraction or surface_fraction > 0: each sample's mesh and distance
  // function (from mesh.obj), built on its first use and kept until
  // mesh_cache_mb is spent, shared by the loader's workers.
  mutable std::mutex sdf_mutex;
  mutable std::vector<std::shared_ptr<const MeshSampler>> sdf;
  mutable size_t sdf_count = 0, sdf_bytes = 0;
  // cache_mb > 0: decoded samples (RawSample, after the resize), kept until the budget is spent.
  mutable std::mutex cache_mutex;
  mutable std::vector<std::shared_ptr<const RawSample>> cache;
  mutable size_t cache_bytes = 0;
};

namespace {

std::string join(const std::string& a, const std::string& b) { return (fs::path(a) / b).string(); }

const char* depth_name(int depth) {
  switch (depth) {
    case CV_8U: return "8-bit unsigned";
    case CV_8S: return "8-bit signed";
    case CV_16U: return "16-bit unsigned";
    case CV_16S: return "16-bit signed";
    case CV_32S: return "32-bit integer";
    case CV_32F: return "32-bit float";
    case CV_64F: return "64-bit float";
    default: return "unknown depth";
  }
}

// Decodes a square 8-bit PNG with `channels` channels, resized to res x res.
cv::Mat read_png(const std::string& path, int channels, int64_t res, render::ResizeMode mode) {
  if (!fs::is_regular_file(path)) throw Error(path + ": missing file");
  cv::Mat m;
  try {
    m = cv::imread(path, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    throw Error(path + ": cannot decode the PNG: " + e.err);
  }
  if (m.empty()) throw Error(path + ": cannot decode the PNG (corrupt, truncated or not an image)");
  if (m.depth() != CV_8U)
    throw Error(path + ": PNG is " + depth_name(m.depth()) + ", expected 8-bit unsigned");
  if (m.channels() != channels)
    throw Error(path + ": PNG has " + std::to_string(m.channels()) + " channel(s), expected " +
                std::to_string(channels));
  if (m.cols != m.rows)
    throw Error(path + ": image is " + std::to_string(m.cols) + "x" + std::to_string(m.rows) +
                " (W x H), expected a square image");
  if (m.cols < 2) throw Error(path + ": image is " + std::to_string(m.cols) + "x" + std::to_string(m.rows) +
                              ", expected at least 2x2");
  // Other resolutions are resized in the cube frame's pixel convention (render/image_resize.h).
  if (m.cols != res) m = render::resize_square(m, static_cast<int>(res), mode);
  return m;
}

void check_meta(const std::string& path, const std::string& id) {
  nlohmann::json meta;
  try {
    meta = nlohmann::json::parse(read_file(path));
  } catch (const nlohmann::json::exception& e) {
    throw Error(path + ": not valid JSON: " + e.what());
  }
  if (!meta.is_object()) throw Error(path + ": expected a JSON object, found " + meta.type_name());
  const auto it = meta.find("id");
  if (it != meta.end() && it->is_string() && it->get<std::string>() != id)
    throw Error(path + ": \"id\" is \"" + it->get<std::string>() + "\", expected the folder name \"" +
                id + "\"");
}

// What load_raw decodes: the files behind PairDatasetOptions::fields.
struct RawFiles {
  bool image = true, parsing = true, normals = true, samples = true;
  static RawFiles of(const PairDatasetOptions& o) {
    const uint32_t f = o.fields();
    RawFiles r;
    r.image = (f & (kPairInput | kPairImage)) != 0;
    // face_columns draws the points from the face labels
    r.parsing = (f & (kPairInput | kPairMask | kPairParsing)) != 0 || ((f & kPairPoints) && o.face_columns());
    r.normals = (f & kPairNormals) != 0;
    r.samples = (f & kPairPoints) != 0;
    return r;
  }
};

RawSample load_raw(const std::string& dir, const std::string& id, int64_t res, RawFiles files = {}) {
  RawSample s;
  if (files.image) s.image = read_png(join(dir, "image.png"), 3, res, render::ResizeMode::kImage);
  if (files.parsing) {
    const std::string parsing_path = join(dir, "parsing.png");
    s.parsing = read_png(parsing_path, 1, res, render::ResizeMode::kLabels);
    double lo = 0, hi = 0;
    cv::minMaxLoc(s.parsing, &lo, &hi);
    if (hi >= kNumLabels)
      throw Error(parsing_path + ": label " + std::to_string(static_cast<int>(hi)) +
                  " found, expected CelebAMask-HQ labels 0..18");
  }
  if (files.normals) {
    s.normal_front = read_png(join(dir, "normal_front.png"), 3, res, render::ResizeMode::kImage);
    s.normal_back = read_png(join(dir, "normal_back.png"), 3, res, render::ResizeMode::kImage);
  }
  if (files.samples) {
    const std::string npy = join(dir, "sdf_samples.npy");
    if (!fs::is_regular_file(npy)) throw Error(npy + ": missing file");
    std::vector<int64_t> shape;
    auto rows = std::make_shared<std::vector<float>>(read_npy_as<float>(npy, &shape, {-1, 5}));
    s.rows = rows;
    s.n = shape[0];
    if (s.n == 0) throw Error(npy + ": NPY shape is [0, 5], expected [N, 5] with N >= 1");
    for (size_t i = 0; i < rows->size(); ++i)
      if (!std::isfinite((*rows)[i]))
        throw Error(npy + ": row " + std::to_string(i / 5) + " column " + std::to_string(i % 5) +
                    " is not finite");
  }

  const std::string meta = join(dir, "meta.json");
  if (!fs::is_regular_file(meta)) throw Error(meta + ": missing file");
  check_meta(meta, id);
  return s;
}

void validate(const PairDatasetOptions& o) {
  if (o.root().empty()) throw Error("PairDatasetOptions::root is empty, expected a dataset directory");
  if (o.split().empty()) throw Error("PairDatasetOptions::split is empty, expected e.g. \"train\"");
  if (o.resolution() < 2)
    throw Error("PairDatasetOptions::resolution is " + std::to_string(o.resolution()) + ", expected >= 2");
  if (o.points_per_item() < 1)
    throw Error("PairDatasetOptions::points_per_item is " + std::to_string(o.points_per_item()) +
                ", expected >= 1");
  if (!(o.uniform_fraction() >= 0 && o.uniform_fraction() < 1))
    throw Error("PairDatasetOptions::uniform_fraction is " + std::to_string(o.uniform_fraction()) +
                ", expected a fraction in [0, 1)");
  if (!(o.surface_fraction() >= 0 && o.surface_fraction() <= 1 && o.surface_fraction() + o.uniform_fraction() <= 1 + 1e-9))
    throw Error("PairDatasetOptions::surface_fraction is " + std::to_string(o.surface_fraction()) +
                ", expected a fraction in [0, 1] with surface_fraction + uniform_fraction (" +
                std::to_string(o.uniform_fraction()) + ") <= 1");
  if (!(o.surface_sigma() >= 0))
    throw Error("PairDatasetOptions::surface_sigma is " + std::to_string(o.surface_sigma()) +
                ", expected >= 0 (cube units)");
  if (o.mesh_cache_mb() < -1)
    throw Error("PairDatasetOptions::mesh_cache_mb is " + std::to_string(o.mesh_cache_mb()) +
                ", expected >= -1 (-1: no budget, 0: none kept, > 0: MiB)");
  if (o.cache_mb() < 0)
    throw Error("PairDatasetOptions::cache_mb is " + std::to_string(o.cache_mb()) + ", expected >= 0 (0: off)");
  if (o.fields() == 0 || (o.fields() & ~kAllPairFields) != 0)
    throw Error("PairDatasetOptions::fields is " + std::to_string(o.fields()) +
                ", expected a non-empty OR of PairField bits (1..." + std::to_string(kAllPairFields) + ")");
  if (!(o.uniform_clamp() >= 0))
    throw Error("PairDatasetOptions::uniform_clamp is " + std::to_string(o.uniform_clamp()) +
                ", expected >= 0 (0: no clamp)");
  validate(o.augment());
}

void check_dataset_yaml(const PairDatasetOptions& o) {
  const std::string path = join(o.root(), "dataset.yaml");
  if (!fs::is_regular_file(path))
    throw Error(path + ": missing file (every dataset has one; see datasets/README.md)");
  YAML::Node y;
  try {
    y = YAML::LoadFile(path);
  } catch (const YAML::Exception& e) {
    throw Error(path + ": not valid YAML: " + e.what());
  }
  if (!y.IsMap()) throw Error(path + ": expected a YAML mapping");
  if (const YAML::Node r = y["resolution"]) {
    int64_t res = 0;
    try {
      res = r.as<int64_t>();
    } catch (const YAML::Exception&) {
      throw Error(path + ": resolution is '" + r.as<std::string>("?") + "', expected an integer");
    }
    if (res < 2) throw Error(path + ": resolution is " + std::to_string(res) + ", expected >= 2");
  }
}

// Cheap check at construction: folder and files exist. "" when fine.
std::string missing_file(const std::string& dir) {
  if (!fs::is_directory(dir)) return dir + ": sample folder not found";
  for (const std::string& f : PairDataset::required_files())
    if (!fs::is_regular_file(join(dir, f))) return join(dir, f) + ": missing file";
  return "";
}

}  // namespace

const std::vector<std::string>& PairDataset::required_files() {
  static const std::vector<std::string> files = {"image.png",        "parsing.png",     "normal_front.png",
                                                 "normal_back.png",  "sdf_samples.npy", "meta.json"};
  return files;
}

PairDataset::PairDataset(PairDatasetOptions options)
    : epoch_(std::make_shared<std::atomic<int64_t>>(0)) {
  validate(options);
  if (!fs::is_directory(options.root())) throw Error(options.root() + ": dataset directory not found");
  check_dataset_yaml(options);
  const std::string split_path = join(join(options.root(), "splits"), options.split() + ".txt");
  const std::vector<std::string> all = dataset::read_split_file(split_path);

  auto index = std::make_shared<Index>();
  index->options = options;
  std::vector<std::string> dirs(all.size()), reasons(all.size());
  for (size_t i = 0; i < all.size(); ++i) {
    dirs[i] = join(join(options.root(), "samples"), all[i]);
    reasons[i] = missing_file(dirs[i]);
    if (!reasons[i].empty() && !options.skip_bad_samples()) throw Error(reasons[i]);
  }
  if (options.skip_bad_samples()) {
    // Eager validation: decode everything once, in parallel (decoding is the
    // cost; OpenCV's codecs are thread-safe).
    const int64_t n = static_cast<int64_t>(all.size());
#pragma omp parallel for schedule(dynamic)
    for (int64_t i = 0; i < n; ++i) {
      if (!reasons[i].empty()) continue;
      try {
        load_raw(dirs[i], all[i], options.resolution());
      } catch (const std::exception& e) {
        reasons[i] = e.what();
      }
    }
  }
  for (size_t i = 0; i < all.size(); ++i) {
    if (reasons[i].empty()) {
      index->ids.push_back(all[i]);
      index->dirs.push_back(dirs[i]);
    } else {
      index->skipped.push_back({all[i], reasons[i]});
    }
  }
  if (index->ids.empty())
    throw Error(split_path + ": split '" + options.split() + "' has no samples" +
                (index->skipped.empty() ? std::string()
                                        : " left after skipping " + std::to_string(index->skipped.size()) +
                                              " bad one(s); first: " + index->skipped.front().reason));
  index_ = std::move(index);
}

torch::optional<size_t> PairDataset::size() const { return index_->ids.size(); }
void PairDataset::set_epoch(int64_t epoch) { epoch_->store(epoch); }
int64_t PairDataset::epoch() const { return epoch_->load(); }
const std::vector<std::string>& PairDataset::ids() const { return index_->ids; }
size_t PairDataset::skipped() const { return index_->skipped.size(); }
const std::vector<SkippedSample>& PairDataset::skipped_samples() const { return index_->skipped; }
const PairDatasetOptions& PairDataset::options() const { return index_->options; }

size_t PairDataset::kept_meshes() const {
  std::lock_guard<std::mutex> lock(index_->sdf_mutex);
  return index_->sdf_count;
}

size_t PairDataset::kept_mesh_bytes() const {
  std::lock_guard<std::mutex> lock(index_->sdf_mutex);
  return index_->sdf_bytes;
}

const std::string& PairDataset::id(size_t index) const {
  if (index >= index_->ids.size())
    throw Error("PairDataset(" + index_->options.split() + "): index " + std::to_string(index) +
                " out of range, size " + std::to_string(index_->ids.size()));
  return index_->ids[index];
}

PairSample PairDataset::get(size_t index) { return load(index, epoch()); }

namespace {

torch::Tensor matrix4(const std::array<double, 16>& m) {
  auto t = torch::empty({4, 4}, torch::kFloat32);
  float* p = t.data_ptr<float>();
  for (int i = 0; i < 16; ++i) p[i] = static_cast<float>(m[i]);
  return t;
}

}  // namespace

torch::Tensor decode_normal_map(const cv::Mat& bgr, bool flip) {
  const int h = bgr.rows, w = bgr.cols;
  auto t = torch::empty({3, h, w}, torch::kFloat32);
  float* nx = t.data_ptr<float>();
  float* ny = nx + static_cast<size_t>(h) * w;
  float* nz = ny + static_cast<size_t>(h) * w;
  const float fx = flip ? -1.0f : 1.0f;
  for (int r = 0; r < h; ++r) {
    const cv::Vec3b* row = bgr.ptr<cv::Vec3b>(r);
    for (int c = 0; c < w; ++c) {
      const size_t k = static_cast<size_t>(r) * w + c;
      const cv::Vec3b v = row[c];
      if (v[0] == 0 && v[1] == 0 && v[2] == 0) {
        nx[k] = ny[k] = nz[k] = 0.0f;
      } else {
        nx[k] = fx * (v[2] / 127.5f - 1.0f);
        ny[k] = v[1] / 127.5f - 1.0f;
        nz[k] = v[0] / 127.5f - 1.0f;
      }
    }
  }
  return t;
}

PairSample PairDataset::load(size_t index, int64_t epoch) const {
  const PairDatasetOptions& o = index_->options;
  const std::string& id = this->id(index);
  RawSample raw;
  {
    std::shared_ptr<const RawSample> cached;
    if (o.cache_mb() > 0) {
      std::lock_guard<std::mutex> lock(index_->cache_mutex);
      if (index_->cache.size() != index_->dirs.size()) index_->cache.resize(index_->dirs.size());
      cached = index_->cache[index];
    }
    if (cached) {
      raw = *cached;  // shares the pixels (the warps below make new ones) and the rows
    } else {
      raw = load_raw(index_->dirs[index], id, o.resolution(), RawFiles::of(o));
      if (o.cache_mb() > 0) {
        std::lock_guard<std::mutex> lock(index_->cache_mutex);
        const size_t bytes = raw.bytes();
        if (!index_->cache[index] && index_->cache_bytes + bytes <= size_t(o.cache_mb()) << 20) {
          index_->cache[index] = std::make_shared<const RawSample>(raw);
          index_->cache_bytes += bytes;
        }
      }
    }
  }

  // Two streams so the point draws do not depend on the augmentation options.
  const uint64_t seed = o.seed(), item = index, ep = static_cast<uint64_t>(epoch);
  std::mt19937_64 point_rng = make_rng({seed, item, ep, 0});
  std::mt19937_64 aug_rng = make_rng({seed, item, ep, 1});
  const Similarity sim = draw_similarity(o.augment(), aug_rng);
  // A third stream: the colours' draws leave the geometry's as they were.
  std::mt19937_64 colour_rng = make_rng({seed, item, ep, 2});
  const ColorJitter jitter = draw_color_jitter(o.augment(), colour_rng);

  const uint32_t fields = o.fields();
  const bool want_points = (fields & kPairPoints) != 0;
  const int h = static_cast<int>(o.resolution()), w = h;  // every map was resized to it
  // The columns the reconstruction keeps, in the sample's own frame (before the warp).
  cv::Mat keep;
  if (o.face_columns() && want_points) {
    keep = cv::Mat(h, w, CV_8UC1);
    for (int r = 0; r < h; ++r)
      for (int c = 0; c < w; ++c) keep.at<uint8_t>(r, c) = is_face_label(raw.parsing.at<uint8_t>(r, c)) ? 1 : 0;
    const int rad = static_cast<int>(std::lround(static_cast<double>(o.face_dilation()) * w / 512.0));
    if (rad > 0) cv::dilate(keep, keep, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * rad + 1, 2 * rad + 1)));
    if (cv::countNonZero(keep) == 0) keep.release();
  }
  auto kept = [&](double x, double y) {
    if (keep.empty()) return true;
    const int c = std::clamp(static_cast<int>(std::lround((x + 1) / 2 * (w - 1))), 0, w - 1);
    const int r = std::clamp(static_cast<int>(std::lround((1 - y) / 2 * (h - 1))), 0, h - 1);
    return keep.at<uint8_t>(r, c) != 0;
  };
  constexpr int kTries = 64;
  if (!sim.is_identity()) {
    const std::array<double, 6> a = sim.pixel_matrix(w, h);
    const cv::Mat m = (cv::Mat_<double>(2, 3) << a[0], a[1], a[2], a[3], a[4], a[5]);
    const cv::Size size(w, h);
    auto warp = [&](cv::Mat& img, int interp) {
      if (img.empty()) return;  // a field not loaded
      cv::Mat out;
      cv::warpAffine(img, out, m, size, interp, cv::BORDER_CONSTANT, cv::Scalar::all(0));
      img = out;
    };
    warp(raw.image, cv::INTER_LINEAR);
    // Labels and normals must not blend across boundaries: nearest.
    warp(raw.parsing, cv::INTER_NEAREST);
    warp(raw.normal_front, cv::INTER_NEAREST);
    warp(raw.normal_back, cv::INTER_NEAREST);
  }

  PairSample s;
  s.index = static_cast<int64_t>(index);
  s.id = id;
  const size_t hw = static_cast<size_t>(h) * w;
  if (fields & kPairInput) s.input = torch::empty({4, h, w}, torch::kFloat32);
  if (fields & kPairImage) s.image = torch::empty({3, h, w}, torch::kFloat32);
  if (fields & kPairMask) s.mask = torch::empty({1, h, w}, torch::kFloat32);
  if (fields & kPairParsing) s.parsing = torch::empty({h, w}, torch::kInt64);
  float* in = s.input.defined() ? s.input.data_ptr<float>() : nullptr;
  float* im = s.image.defined() ? s.image.data_ptr<float>() : nullptr;
  float* mk = s.mask.defined() ? s.mask.data_ptr<float>() : nullptr;
  int64_t* lb = s.parsing.defined() ? s.parsing.data_ptr<int64_t>() : nullptr;
  const int rows = in || im || mk || lb ? h : 0;
  // The jittered colours in [0, 1], RGB interleaved (empty without jitter,
  // where the bytes are read as they are).
  std::vector<float> jittered;
  if (!jitter.is_identity() && (in || im) && !raw.image.empty()) {
    jittered.resize(3 * hw);
    for (int r = 0; r < h; ++r) {
      const cv::Vec3b* px = raw.image.ptr<cv::Vec3b>(r);
      for (int c = 0; c < w; ++c)
        for (int ch = 0; ch < 3; ++ch) jittered[3 * (static_cast<size_t>(r) * w + c) + ch] = px[c][2 - ch] / 255.0f;
    }
    jitter.apply(jittered.data(), hw);
  }
  for (int r = 0; r < rows; ++r) {
    const cv::Vec3b* px = raw.image.empty() ? nullptr : raw.image.ptr<cv::Vec3b>(r);
    const uint8_t* pl = raw.parsing.empty() ? nullptr : raw.parsing.ptr<uint8_t>(r);
    for (int c = 0; c < w; ++c) {
      const size_t k = static_cast<size_t>(r) * w + c;
      const int label = !pl ? 0 : sim.flip ? flip_label(pl[c]) : pl[c];
      const float on = is_face_label(label) ? 1.0f : 0.0f;
      if (lb) lb[k] = label;
      if (mk) mk[k] = on;
      if (!px) continue;
      for (int ch = 0; ch < 3; ++ch) {
        const float v = jittered.empty() ? px[c][2 - ch] / 127.5f - 1.0f  // BGR -> RGB
                                         : 2.0f * jittered[3 * k + ch] - 1.0f;
        if (im) im[ch * hw + k] = v;
        if (in) in[ch * hw + k] = on * v;
      }
      if (in) in[3 * hw + k] = on * static_cast<float>(kLabelGroup[label]) * 20.0f / 255.0f;
    }
  }
  if (fields & kPairNormals) {
    s.normal_front = decode_normal_map(raw.normal_front, sim.flip);
    s.normal_back = decode_normal_map(raw.normal_back, sim.flip);
  }
  s.calib = matrix4({1, 0, 0, 0, 0, -1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1});
  s.augmentation = matrix4(sim.cube_matrix());
  if (!want_points) return s;

  const int64_t n = o.points_per_item();
  s.points = torch::empty({n, 3}, torch::kFloat32);
  s.sdf = torch::empty({n}, torch::kFloat32);
  s.sdf_box = torch::empty({n}, torch::kFloat32);
  float* pt = s.points.data_ptr<float>();
  float* d = s.sdf.data_ptr<float>();
  float* db = s.sdf_box.data_ptr<float>();
  const int64_t n_uniform = std::llround(static_cast<double>(n) * o.uniform_fraction());
  const int64_t n_surface = std::min<int64_t>(n - n_uniform, std::llround(static_cast<double>(n) * o.surface_fraction()));
  const int64_t n_band = n - n_uniform - n_surface;
  for (int64_t i = 0; i < n_band; ++i) {
    const float* row = &(*raw.rows)[5 * uniform_index(point_rng, static_cast<uint64_t>(raw.n))];
    for (int t = 1; t < kTries && !kept(row[0], row[1]); ++t)
      row = &(*raw.rows)[5 * uniform_index(point_rng, static_cast<uint64_t>(raw.n))];
    const std::array<double, 3> p = sim.apply(row[0], row[1], row[2]);
    for (int j = 0; j < 3; ++j) pt[3 * i + j] = static_cast<float>(p[j]);
    d[i] = static_cast<float>(sim.scale * row[3]);
    db[i] = static_cast<float>(sim.scale * row[4]);
  }
  if (n_uniform + n_surface > 0) {
    std::shared_ptr<const MeshSampler> cached;
    {
      std::lock_guard<std::mutex> lock(index_->sdf_mutex);
      if (index_->sdf.size() != index_->dirs.size()) index_->sdf.resize(index_->dirs.size());
      cached = index_->sdf[index];
    }
    if (!cached) {
      // Built outside the lock; two workers racing on one sample build it twice, harmlessly.
      const std::string mesh_path = join(index_->dirs[index], "mesh.obj");
      if (!std::filesystem::is_regular_file(mesh_path))
        throw Error(mesh_path + ": missing; uniform_fraction and surface_fraction > 0 take their points' distances "
                    "from the mesh");
      cached = std::make_shared<const MeshSampler>(geometry::read_mesh(mesh_path));
      const size_t bytes = cached->bytes();
      std::lock_guard<std::mutex> lock(index_->sdf_mutex);
      if (!index_->sdf[index] &&
          (o.mesh_cache_mb() < 0 || index_->sdf_bytes + bytes <= size_t(o.mesh_cache_mb()) << 20)) {
        index_->sdf[index] = cached;
        index_->sdf_bytes += bytes;
        ++index_->sdf_count;
      }
    }
    const MeshSampler& mesh = *cached;
    std::uniform_real_distribution<double> cube(-1.0, 1.0);
    std::normal_distribution<double> offset(0.0, std::max(o.surface_sigma(), 1e-300));
    for (int64_t i = n_band; i < n; ++i) {
      Eigen::Vector3d q;
      for (int t = 0; t < kTries && (t == 0 || !kept(q.x(), q.y())); ++t) {
        if (i < n_band + n_surface) {
          q = mesh.surface_point(point_rng);
          if (o.surface_sigma() > 0)
            for (int j = 0; j < 3; ++j) q[j] += offset(point_rng);
        } else {
          q = Eigen::Vector3d(cube(point_rng), cube(point_rng), cube(point_rng));
        }
      }
      const std::array<double, 3> p = sim.apply(q.x(), q.y(), q.z());
      for (int j = 0; j < 3; ++j) pt[3 * i + j] = static_cast<float>(p[j]);
      const bool clamp = i >= n_band + n_surface && o.uniform_clamp() > 0;
      const double v = clamp ? mesh.sdf.clamped(q, o.uniform_clamp()) : mesh.sdf(q);
      d[i] = db[i] = static_cast<float>(sim.scale * v);
    }
  }
  return s;
}

}  // namespace rafare

#include "rafare/dataset/generator.h"

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <mutex>
#include <thread>

#include "rafare/core/atomic_file.h"
#include "rafare/core/error.h"
#include "rafare/core/npy.h"
#include "rafare/dataset/sample_pose.h"
#include "rafare/face/face_texture.h"
#include "rafare/face/morphable_model.h"
#include "rafare/geometry/box_filter.h"
#include "rafare/geometry/mesh_io.h"
#include "rafare/geometry/signed_distance.h"
#include "rafare/render/image_io.h"
#include "rafare/render/pose.h"
#include "rafare/render/renderer.h"

namespace fs = std::filesystem;

namespace rafare::dataset {

std::string sample_id(int i) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "%06d", i);
  return buf;
}

void validate(const GeneratorOptions& o) {
  auto need = [](bool ok, const std::string& what) {
    if (!ok) throw Error(what);
  };
  need(!o.out.empty(), "make-dataset: --out is required");
  need(o.count >= 1, "make-dataset: --count " + std::to_string(o.count) + " (expected >= 1)");
  need(o.resolution >= 32 && o.resolution <= 4096,
       "make-dataset: --resolution " + std::to_string(o.resolution) + " (expected 32..4096)");
  need(o.grid >= 16 && o.grid <= 1024, "make-dataset: --grid " + std::to_string(o.grid) + " (expected 16..1024)");
  need(o.band > 0 && o.band <= 1, "make-dataset: --band " + std::to_string(o.band) + " (expected in (0, 1])");
  need(o.points >= 1, "make-dataset: --points " + std::to_string(o.points) + " (expected >= 1)");
  need(o.jobs >= 0, "make-dataset: --jobs " + std::to_string(o.jobs) + " (expected >= 0; 0 = all cores)");
  need(o.subdivision >= 0 && o.subdivision <= 4,
       "make-dataset: subdivision " + std::to_string(o.subdivision) + " (expected 0..4)");
}

namespace {

uint64_t mix_seed(uint64_t seed, uint64_t i) {
  uint64_t z = seed + 0x9E3779B97F4A7C15ull * (i + 1);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

cv::Mat background(Random& rng, int size) {
  cv::Mat bg(size, size, CV_8UC3);
  const int kind = rng.integer(0, 2);
  const cv::Vec3d a(rng.uniform(), rng.uniform(), rng.uniform()), b(rng.uniform(), rng.uniform(), rng.uniform());
  const uint64_t seed = rng.bits();
  const double freq = rng.uniform(2, 8);
  for (int r = 0; r < size; ++r)
    for (int c = 0; c < size; ++c) {
      double t = 0;
      if (kind == 1) t = static_cast<double>(r) / size;
      if (kind == 2) t = 0.5 + 0.5 * face::fractal_noise(c * freq / size, r * freq / size, 0.0, seed, 4);
      const cv::Vec3d col = a * (1 - t) + b * t;
      bg.at<cv::Vec3b>(r, c) = cv::Vec3b(cv::saturate_cast<uint8_t>(255 * col[0]), cv::saturate_cast<uint8_t>(255 * col[1]),
                                         cv::saturate_cast<uint8_t>(255 * col[2]));
    }
  return bg;
}

// Lambertian with ambient (70%) or second-order spherical harmonics (30%):
// a soft environment with a dominant direction and some band-2 variation.
render::Lighting lighting(Random& rng, nlohmann::json* meta) {
  render::Lighting l;
  if (rng.chance(0.3)) {
    l.model = render::Lighting::Model::kSphericalHarmonics;
    const Eigen::Vector3f dir = Eigen::Vector3f(static_cast<float>(rng.uniform(-1, 1)), static_cast<float>(rng.uniform(-0.5, 1)),
                                                static_cast<float>(rng.uniform(0.3, 1.2))).normalized();
    const double level = rng.uniform(0.6, 1.0), directional = rng.uniform(0.2, 0.5);
    nlohmann::json coeffs = nlohmann::json::array();
    for (int c = 0; c < 3; ++c) {
      const double tint = rng.uniform(0.92, 1.08);
      // Band order of render::sh_basis: Y00, Y1-1 (y), Y10 (z), Y11 (x), then band 2.
      float k[9];
      k[0] = static_cast<float>(level * tint / 0.2820948);
      k[1] = static_cast<float>(directional * tint * dir.y() / 0.4886025);
      k[2] = static_cast<float>(directional * tint * dir.z() / 0.4886025);
      k[3] = static_cast<float>(directional * tint * dir.x() / 0.4886025);
      for (int b = 4; b < 9; ++b) k[b] = static_cast<float>(rng.normal(0.0, 0.06));
      for (int b = 0; b < 9; ++b) {
        l.sh[b][c] = k[b];
        coeffs.push_back(k[b]);
      }
    }
    (*meta)["model"] = "spherical_harmonics";
    (*meta)["sh_rgb"] = coeffs;  // 3 channels x 9 coefficients, channel-major
    return l;
  }
  const double ambient = rng.uniform(0.25, 0.55);
  const Eigen::Vector3f tint(static_cast<float>(rng.uniform(0.9, 1.1)), 1.0f, static_cast<float>(rng.uniform(0.9, 1.1)));
  l.ambient = static_cast<float>(ambient) * tint;
  Eigen::Vector3f dir(static_cast<float>(rng.uniform(-1, 1)), static_cast<float>(rng.uniform(-0.6, 1)),
                      static_cast<float>(rng.uniform(0.3, 1.2)));
  l.light_direction = dir.normalized();
  l.light_color = Eigen::Vector3f::Constant(static_cast<float>((1 - ambient) * rng.uniform(0.8, 1.1)));
  l.model = render::Lighting::Model::kLambert;
  (*meta)["model"] = "lambert";
  (*meta)["ambient"] = {l.ambient.x(), l.ambient.y(), l.ambient.z()};
  (*meta)["direction"] = {l.light_direction.x(), l.light_direction.y(), l.light_direction.z()};
  (*meta)["color"] = {l.light_color.x(), l.light_color.y(), l.light_color.z()};
  return l;
}

class Stopwatch {
 public:
  double lap() {
    const auto now = std::chrono::steady_clock::now();
    const double s = std::chrono::duration<double>(now - last_).count();
    last_ = now;
    return s;
  }

 private:
  std::chrono::steady_clock::time_point last_ = std::chrono::steady_clock::now();
};

void make_sample(const GeneratorOptions& o, const face::MorphableModel& model, int index, const fs::path& dir,
                 StageTimes* times) {
  Stopwatch watch;
  const uint64_t seed = mix_seed(o.seed, static_cast<uint64_t>(index));
  Random rng(seed);
  nlohmann::json meta;
  meta["id"] = sample_id(index);
  meta["seed"] = seed;

  // Shape and appearance.
  const face::FaceCoefficients coeffs = model.sample(rng);
  geometry::TriangleMesh mesh = model.instance(coeffs);
  times->shape += watch.lap();
  const face::TextureParams tex = face::TextureParams::sample(rng);
  const cv::Mat texture = face::procedural_texture(tex, 512);
  mesh.colors = face::bake_vertex_colors(model.head(), texture, tex);

  times->texture += watch.lap();
  // Pose about the head's bounding-box centre, then into the cube.
  const double yaw = rng.uniform(-o.max_yaw, o.max_yaw), pitch = rng.uniform(-o.max_pitch, o.max_pitch),
               roll = rng.uniform(-o.max_roll, o.max_roll);
  const Eigen::Matrix3d R = render::head_rotation(yaw, pitch, roll);
  Eigen::Vector3d lo, hi;
  geometry::bounds(mesh, &lo, &hi);
  const Eigen::Vector3d centre = 0.5 * (lo + hi);
  double radius = 0;
  for (const auto& v : mesh.vertices) radius = std::max(radius, (v - centre).norm());
  const Eigen::Vector2d offset(rng.uniform(-0.04, 0.04), rng.uniform(-0.04, 0.04));
  // Frame the face as the paper's crops (face 50-90% of the frame) while the
  // whole head stays inside the cube, away from the grid border.
  const double radius_mm = 10.0 * radius;
  const double mm_per_unit = std::max(rng.uniform(118.0, 135.0), radius_mm / (0.97 - offset.norm()));
  SamplePose pose;
  pose.rotation = R;
  pose.mm_per_unit = mm_per_unit;
  pose.head_center = Eigen::Vector3d(offset.x(), offset.y(), 0.0);
  place_head(&mesh, pose);
  meta["yaw"] = yaw;
  meta["pitch"] = pitch;
  meta["roll"] = roll;
  meta["rotation"] = {{R(0, 0), R(0, 1), R(0, 2)}, {R(1, 0), R(1, 1), R(1, 2)}, {R(2, 0), R(2, 1), R(2, 2)}};
  meta["mm_per_unit"] = mm_per_unit;
  meta["head_center"] = {offset.x(), offset.y(), 0.0};
  meta["model"]["identity"] = coeffs.identity;
  meta["model"]["identity_names"] = model.identity_names();
  meta["model"]["expression"] = coeffs.expression;
  meta["model"]["expression_names"] = model.expression_names();
  meta["model"]["detail"] = {{"seed", coeffs.detail.seed},
                             {"bumps", coeffs.detail.bumps},
                             {"forehead_wrinkles", coeffs.detail.forehead_wrinkles},
                             {"wrinkle_spacing", coeffs.detail.wrinkle_spacing},
                             {"nasolabial", coeffs.detail.nasolabial},
                             {"crows_feet", coeffs.detail.crows_feet}};
  meta["model"]["subdivision"] = o.subdivision;
  meta["texture"] = {{"seed", tex.seed}, {"skin_bgr", {tex.skin[0], tex.skin[1], tex.skin[2]}},
                     {"hair_bgr", {tex.hair[0], tex.hair[1], tex.hair[2]}}};

  // Images.
  render::RenderOptions ro;
  nlohmann::json light_meta;
  ro.lighting = lighting(rng, &light_meta);
  meta["lighting"] = light_meta;
  ro.background_image = background(rng, o.resolution);
  const render::RenderOutputs out = render::render(mesh, render::OrthographicCamera(o.resolution, o.resolution), ro);
  times->render += watch.lap();
  render::write_png((dir / "image.png").string(), out.rgb);
  render::write_png((dir / "parsing.png").string(), out.labels);
  render::write_png((dir / "normal_front.png").string(), out.normal_front);
  render::write_png((dir / "normal_back.png").string(), out.normal_back);

  times->write_images += watch.lap();
  // Ground truth: mesh and SDF samples of the band.
  if (!geometry::is_watertight_and_oriented(mesh))
    throw Error("internal: sample " + sample_id(index) + " mesh is not watertight");
  for (const auto& v : mesh.vertices)
    if (!v.allFinite() || v.cwiseAbs().maxCoeff() >= 1.0)
      throw Error("internal: sample " + sample_id(index) + " has a vertex outside the cube or not finite");
  geometry::write_obj((dir / "mesh.obj").string(), mesh);
  write_npy<uint8_t>((dir / "mesh_labels.npy").string(), mesh.face_labels,
                     {static_cast<int64_t>(mesh.face_labels.size())});
  times->write_mesh += watch.lap();
  const geometry::SignedDistance sdf(mesh);
  const geometry::BandSamples band = sdf.narrow_band(o.grid, o.band);
  times->band += watch.lap();
  const std::vector<float> box = geometry::box_filter_band(sdf, band, 5);
  times->box_filter += watch.lap();
  // A uniform subset of the band: partial Fisher-Yates, then node order.
  std::vector<size_t> pick(band.index.size());
  for (size_t i = 0; i < pick.size(); ++i) pick[i] = i;
  const size_t n = std::min(pick.size(), static_cast<size_t>(o.points));
  for (size_t i = 0; i < n; ++i) {
    const size_t j = i + static_cast<size_t>(rng.uniform() * static_cast<double>(pick.size() - i));
    std::swap(pick[i], pick[std::min(j, pick.size() - 1)]);
  }
  pick.resize(n);
  std::sort(pick.begin(), pick.end());
  const int64_t Rg = o.grid;
  const double h = 2.0 / o.grid;
  std::vector<float> rows(n * 5);
  for (size_t s = 0; s < n; ++s) {
    const int64_t idx = band.index[pick[s]];
    rows[5 * s + 0] = static_cast<float>(-1 + h * static_cast<double>(idx / (Rg * Rg)));
    rows[5 * s + 1] = static_cast<float>(-1 + h * static_cast<double>((idx / Rg) % Rg));
    rows[5 * s + 2] = static_cast<float>(-1 + h * static_cast<double>(idx % Rg));
    rows[5 * s + 3] = band.d[pick[s]];
    rows[5 * s + 4] = box[pick[s]];
  }
  write_npy<float>((dir / "sdf_samples.npy").string(), rows, {static_cast<int64_t>(n), 5});
  meta["band_nodes"] = band.index.size();
  write_file_atomically((dir / "meta.json").string(), meta.dump(2) + "\n");
  times->write_samples += watch.lap();
}

}  // namespace

std::string StageTimes::to_string() const {
  char buf[512];
  std::snprintf(buf, sizeof buf,
                "shape %.2f s, texture %.2f s, render %.2f s, write images %.2f s, write mesh %.2f s, "
                "sdf band %.2f s, box filter %.2f s, write samples %.2f s",
                shape, texture, render, write_images, write_mesh, band, box_filter, write_samples);
  return buf;
}

StageTimes make_dataset(const GeneratorOptions& o, const std::function<void(int, int)>& progress) {
  validate(o);
  const fs::path root(o.out);
  if (fs::exists(root / "dataset.yaml") && !o.overwrite)
    throw Error("make-dataset: '" + (root / "dataset.yaml").string() +
                "' exists: the folder already holds a dataset (pass --overwrite to replace it)");
  fs::create_directories(root / "samples");
  fs::create_directories(root / "splits");
  if (o.overwrite) fs::remove(root / "dataset.yaml");

  const face::MorphableModel model(o.subdivision);
  int jobs = o.jobs > 0 ? o.jobs : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  jobs = std::min(jobs, o.count);
  std::atomic<int> next{0}, done{0};
  std::mutex mutex;
  std::exception_ptr failure;
  StageTimes totals;
  auto worker = [&] {
    while (true) {
      const int i = next++;
      if (i >= o.count) return;
      {
        std::lock_guard<std::mutex> lock(mutex);
        if (failure) return;
      }
      const fs::path final_dir = root / "samples" / sample_id(i);
      const fs::path tmp_dir = root / "samples" / ("." + sample_id(i) + ".tmp");
      try {
        fs::remove_all(tmp_dir);
        fs::create_directories(tmp_dir);
        StageTimes t;
        make_sample(o, model, i, tmp_dir, &t);
        {
          std::lock_guard<std::mutex> lock(mutex);
          totals.shape += t.shape, totals.texture += t.texture, totals.render += t.render;
          totals.write_images += t.write_images, totals.write_mesh += t.write_mesh, totals.band += t.band;
          totals.box_filter += t.box_filter, totals.write_samples += t.write_samples;
        }
        fs::remove_all(final_dir);
        fs::rename(tmp_dir, final_dir);
      } catch (...) {
        std::error_code ec;
        fs::remove_all(tmp_dir, ec);
        std::lock_guard<std::mutex> lock(mutex);
        if (!failure) failure = std::current_exception();
        return;
      }
      const int d = ++done;
      if (progress) {
        std::lock_guard<std::mutex> lock(mutex);
        progress(d, o.count);
      }
    }
  };
  // One sample per thread: nested OpenMP regions inside run serially, so the
  // cores are shared by samples, not split inside one.
  std::vector<std::thread> pool;
  for (int t = 1; t < jobs; ++t) pool.emplace_back(worker);
  worker();
  for (auto& t : pool) t.join();
  if (failure) std::rethrow_exception(failure);

  // Splits: the last 10% (at least one) is test, the 10% before it val.
  const int n_test = o.count >= 3 ? std::max(1, static_cast<int>(std::lround(0.1 * o.count))) : 0;
  const int n_val = o.count >= 3 ? std::max(1, static_cast<int>(std::lround(0.1 * o.count))) : 0;
  std::string train, val, test;
  for (int i = 0; i < o.count; ++i) {
    std::string& s = i >= o.count - n_test ? test : (i >= o.count - n_test - n_val ? val : train);
    s += sample_id(i) + "\n";
  }
  write_file_atomically((root / "splits" / "train.txt").string(), train);
  write_file_atomically((root / "splits" / "val.txt").string(), val);
  write_file_atomically((root / "splits" / "test.txt").string(), test);
  char yaml[1024];
  std::snprintf(yaml, sizeof yaml,
                "# Written by `rafare make-dataset`; layout in datasets/README.md.\n"
                "generator: rafare-embedded\ngenerator_version: %d\ncount: %d\nresolution: %d\ngrid: %d\n"
                "band: %.10g\npoints: %d\nseed: %llu\nsubdivision: %d\nmax_yaw: %.10g\nmax_pitch: %.10g\n"
                "max_roll: %.10g\nsplits: {train: %d, val: %d, test: %d}\n",
                kGeneratorVersion, o.count, o.resolution, o.grid, o.band, o.points,
                static_cast<unsigned long long>(o.seed), o.subdivision, o.max_yaw, o.max_pitch, o.max_roll,
                o.count - n_val - n_test, n_val, n_test);
  write_file_atomically((root / "dataset.yaml").string(), yaml);
  return totals;
}

}  // namespace rafare::dataset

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
#include "rafare/dataset/random_face.h"
#include "rafare/dataset/sample_folders.h"
#include "rafare/dataset/sample_pose.h"
#include "rafare/dataset/sample_writer.h"
#include "rafare/dataset/scene_random.h"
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
  const std::string holdout = holdout_error(o.holdout, "make-dataset: --holdout");
  need(holdout.empty(), holdout);
  need(o.jobs >= 0, "make-dataset: --jobs " + std::to_string(o.jobs) + " (expected >= 0; 0 = all cores)");
  need(o.subdivision >= 0 && o.subdivision <= 4,
       "make-dataset: subdivision " + std::to_string(o.subdivision) + " (expected 0..4)");
}

namespace {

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

  RandomFace f = random_face(model, rng, PoseRange{o.max_yaw, o.max_pitch, o.max_roll}, o.resolution);
  f.meta["model"]["subdivision"] = o.subdivision;
  meta.update(f.meta);
  const geometry::TriangleMesh& mesh = f.mesh;
  times->shape += watch.lap();
  const render::RenderOutputs out = render::render(mesh, render::OrthographicCamera(o.resolution, o.resolution), f.render_options);
  times->render += watch.lap();
  PairImages images{out.rgb, out.labels, out.normal_front, out.normal_back};
  SampleWriteTimes wt;
  write_pair_sample(dir.string(), "sample " + sample_id(index), images, mesh, SdfSampling{o.grid, o.band, o.points}, rng,
                    std::move(meta), &wt);
  times->write_images += wt.write_images, times->write_mesh += wt.write_mesh, times->band += wt.band;
  times->box_filter += wt.box_filter, times->write_samples += wt.write_samples;
}

}  // namespace

std::string StageTimes::to_string() const {
  char buf[512];
  std::snprintf(buf, sizeof buf,
                "shape %.2f s, render %.2f s, write images %.2f s, write mesh %.2f s, "
                "sdf band %.2f s, box filter %.2f s, write samples %.2f s",
                shape, render, write_images, write_mesh, band, box_filter, write_samples);
  return buf;
}

StageTimes make_dataset(const GeneratorOptions& o, const std::function<void(int, int)>& progress) {
  validate(o);
  const fs::path root(o.out);
  for (const char* done : {"dataset.yaml", "shard.yaml"})
    if (fs::exists(root / done) && !o.overwrite)
      throw Error("make-dataset: '" + (root / done).string() + "' exists: the folder already holds a dataset" +
                  (std::string(done) == "shard.yaml" ? " part" : "") + " (pass --overwrite to replace it)");
  const bool holds_dataset = fs::exists(root / "dataset.yaml") || fs::exists(root / "shard.yaml");
  if (fs::exists(root) && (!fs::is_directory(root) || (!holds_dataset && !fs::is_empty(root))))
    throw Error("make-dataset: '" + o.out + "' exists and " +
                (fs::is_directory(root) ? "holds other files and no dataset (no dataset.yaml or shard.yaml)"
                                        : "is not a folder") +
                "; the dataset replaces its folder whole: give a new or empty folder");
  // Written whole into a scratch folder next to it and then put in place, so
  // that a failure (a full disk, a kill) leaves an earlier dataset as it was
  // and no half-made one.
  ScratchDir scratch(o.out);
  const fs::path tmp(scratch.path());
  fs::create_directories(tmp / "samples");
  if (o.shard.whole()) fs::create_directories(tmp / "splits");

  StageTimes totals;
  try {
    const face::MorphableModel model(o.subdivision);
    std::mutex mutex;
    const std::vector<std::string> ids = make_samples_in_parallel(
        (tmp / "samples").string(), o.count, o.jobs,
        [&](int i, const std::string& dir) {
          StageTimes t;
          make_sample(o, model, i, dir, &t);
          std::lock_guard<std::mutex> lock(mutex);
          totals.shape += t.shape, totals.render += t.render;
          totals.write_images += t.write_images, totals.write_mesh += t.write_mesh, totals.band += t.band;
          totals.box_filter += t.box_filter, totals.write_samples += t.write_samples;
          return sample_id(i);
        },
        progress, o.shard.index, o.shard.count);
    // (a holdout line only where it is not the default, so that datasets made
    // before the option keep their bytes)
    char holdout[64] = "";
    if (o.holdout != kDefaultHoldout) std::snprintf(holdout, sizeof holdout, "holdout: %.10g\n", o.holdout);
    char yaml[1024];
    std::snprintf(yaml, sizeof yaml,
                  "# Written by `rafare make-dataset`; layout in datasets/README.md.\n"
                  "generator: rafare-embedded\ngenerator_version: %d\ncount: @COUNT@\nresolution: %d\ngrid: %d\n"
                  "band: %.10g\npoints: %d\nseed: %llu\nsubdivision: %d\nmax_yaw: %.10g\nmax_pitch: %.10g\n"
                  "max_roll: %.10g\n%ssplits: {train: @TRAIN@, val: @VAL@, test: @TEST@}\n",
                  kGeneratorVersion, o.resolution, o.grid, o.band, o.points, static_cast<unsigned long long>(o.seed),
                  o.subdivision, o.max_yaw, o.max_pitch, o.max_roll, holdout);
    DatasetParts parts;
    parts.holdout = o.holdout;
    parts.root = tmp.string();
    parts.writer = "make-dataset";
    parts.yaml_template = yaml;
    for (const auto& id : ids) parts.samples.emplace_back(std::stoi(id), id);
    write_dataset_parts(parts, o.shard);
  } catch (const Error& e) {
    throw Error(std::string("make-dataset: writing '") + o.out + "' failed" +
                (holds_dataset ? " (the dataset there is unchanged)" : " (nothing was left there)") + ": " + e.what());
  }
  scratch.commit();
  return totals;
}

}  // namespace rafare::dataset

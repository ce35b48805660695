#include "rafare/synth/host_set.h"

#include <algorithm>
#include <atomic>
#include <cctype>
#include <cstdio>
#include <filesystem>
#include <mutex>
#include <thread>

#include "rafare/core/atomic_file.h"
#include "rafare/core/error.h"
#include "rafare/dataset/generator.h"
#include "rafare/dataset/scene_random.h"
#include "rafare/render/image_io.h"
#include "rafare/synth/ibug68.h"
#include "rafare/synth/landmark_io.h"

namespace fs = std::filesystem;

namespace rafare::synth {

namespace {

std::string lower_extension(const fs::path& p) {
  std::string e = p.extension().string();
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return e;
}

}  // namespace

void validate(const HostSetOptions& o) {
  auto bad = [](const std::string& what) { throw Error("make-hosts: " + what); };
  if (o.out.empty()) bad("--out is empty, expected a folder");
  if (o.count < 1) bad("--count is " + std::to_string(o.count) + ", expected >= 1");
  if (o.resolution < 64 || o.resolution > 4096) bad("--resolution is " + std::to_string(o.resolution) + ", expected 64..4096");
  if (o.textures < 1) bad("--textures is " + std::to_string(o.textures) + ", expected >= 1");
  if (o.max_occluders < 0) bad("--max-occluders is " + std::to_string(o.max_occluders) + ", expected >= 0");
  if (!(o.pose.max_yaw >= 0 && o.pose.max_yaw <= 90)) bad("--max-yaw is " + std::to_string(o.pose.max_yaw) + ", expected 0..90");
  if (!(o.pose.max_pitch >= 0 && o.pose.max_pitch <= 60)) bad("--max-pitch is " + std::to_string(o.pose.max_pitch) + ", expected 0..60");
  if (!(o.pose.max_roll >= 0 && o.pose.max_roll <= 45)) bad("--max-roll is " + std::to_string(o.pose.max_roll) + ", expected 0..45");
}

void make_host_set(const HostSetOptions& o, const std::function<void(int, int)>& progress) {
  validate(o);
  const fs::path root(o.out);
  if (fs::exists(root / "hosts.yaml") && !o.overwrite)
    throw Error("make-hosts: '" + (root / "hosts.yaml").string() +
                "' exists: the folder already holds a host set (pass --overwrite to replace it)");
  if (o.overwrite) fs::remove(root / "hosts.yaml");
  for (const char* d : {"images", "landmarks", "parsing", "textures"}) fs::create_directories(root / d);

  for (int k = 0; k < o.textures; ++k) {
    Random rng(mix_seed(o.seed, (1ull << 40) + static_cast<uint64_t>(k)));
    const face::TextureParams p = face::TextureParams::sample(rng);
    char name[64];
    std::snprintf(name, sizeof name, "texture_%03d.png", k);
    render::write_png((root / "textures" / name).string(), face::procedural_texture(p, 512));
  }

  const face::MorphableModel model(2);
  const int jobs = std::max(1, std::min(o.count, o.jobs > 0 ? o.jobs : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()))));
  std::atomic<int> next{0}, done{0};
  std::mutex mutex;
  std::exception_ptr failure;
  auto worker = [&] {
    for (int i = next++; i < o.count; i = next++) {
      try {
        Random rng(mix_seed(o.seed, static_cast<uint64_t>(i)));
        const dataset::RandomFace f = dataset::random_face(model, rng, o.pose, o.resolution);
        const render::RenderOutputs r =
            render::render(f.mesh, render::OrthographicCamera(o.resolution, o.resolution), f.render_options);
        cv::Mat image = r.rgb.clone(), labels = r.labels.clone();
        dataset::draw_random_occluders(rng, o.max_occluders, &image, &labels);
        const std::vector<int>& lm = ibug68_vertices();
        Eigen::MatrixXd l(lm.size(), 2);
        const double half = (o.resolution - 1) / 2.0;
        for (size_t k = 0; k < lm.size(); ++k) {
          const Eigen::Vector3d& v = f.mesh.vertices[lm[k]];
          l(k, 0) = (v.x() + 1) * half;
          l(k, 1) = (1 - v.y()) * half;
        }
        const std::string id = dataset::sample_id(i);
        write_pts((root / "landmarks" / (id + ".pts")).string(), l);
        render::write_png((root / "parsing" / (id + ".png")).string(), labels);
        render::write_png((root / "images" / (id + ".png")).string(), image);
      } catch (...) {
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
  std::vector<std::thread> pool;
  for (int t = 1; t < jobs; ++t) pool.emplace_back(worker);
  worker();
  for (auto& t : pool) t.join();
  if (failure) std::rethrow_exception(failure);
  char yaml[512];
  std::snprintf(yaml, sizeof yaml,
                "# Written by `rafare make-hosts`; layout in datasets/README.md.\n"
                "generator: rafare-embedded-hosts\ncount: %d\nresolution: %d\nseed: %llu\ntextures: %d\n"
                "max_occluders: %d\nmax_yaw: %.10g\nmax_pitch: %.10g\nmax_roll: %.10g\nlandmarks: ibug68\n",
                o.count, o.resolution, static_cast<unsigned long long>(o.seed), o.textures, o.max_occluders,
                o.pose.max_yaw, o.pose.max_pitch, o.pose.max_roll);
  write_file_atomically((root / "hosts.yaml").string(), yaml);
}

std::vector<HostEntry> list_hosts(const std::string& images_dir, const std::string& landmarks_dir,
                                  const std::string& parsing_dir) {
  if (!fs::is_directory(images_dir)) throw Error("--hosts: '" + images_dir + "' is not a folder");
  if (!landmarks_dir.empty() && !fs::is_directory(landmarks_dir))
    throw Error("--landmarks: '" + landmarks_dir + "' is not a folder");
  if (!parsing_dir.empty() && !fs::is_directory(parsing_dir))
    throw Error("--host-parsing: '" + parsing_dir + "' is not a folder");
  std::vector<HostEntry> hosts;
  for (const auto& e : fs::directory_iterator(images_dir)) {
    const std::string ext = lower_extension(e.path());
    if (!e.is_regular_file() || (ext != ".png" && ext != ".jpg" && ext != ".jpeg")) continue;
    HostEntry h;
    h.id = e.path().stem().string();
    h.image = e.path().string();
    for (const char* le : {".pts", ".txt", ".npy"}) {
      const fs::path p = fs::path(landmarks_dir) / (h.id + le);
      if (!landmarks_dir.empty() && fs::is_regular_file(p)) {
        h.landmarks = p.string();
        break;
      }
    }
    if (!parsing_dir.empty() && fs::is_regular_file(fs::path(parsing_dir) / (h.id + ".png")))
      h.parsing = (fs::path(parsing_dir) / (h.id + ".png")).string();
    hosts.push_back(h);
  }
  if (hosts.empty()) throw Error("--hosts: '" + images_dir + "' holds no .png or .jpg image");
  std::sort(hosts.begin(), hosts.end(), [](const HostEntry& a, const HostEntry& b) { return a.id < b.id; });
  return hosts;
}

std::vector<std::string> list_textures(const std::string& dir) {
  if (!fs::is_directory(dir)) throw Error("--textures: '" + dir + "' is not a folder");
  std::vector<std::string> t;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.is_regular_file() && lower_extension(e.path()) == ".png") t.push_back(e.path().string());
  if (t.empty()) throw Error("--textures: '" + dir + "' holds no .png texture");
  std::sort(t.begin(), t.end());
  return t;
}

}  // namespace rafare::synth

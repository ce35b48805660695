#include "rafare/synth/synthesize.h"

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <mutex>
#include <opencv2/imgcodecs.hpp>

#include "rafare/core/atomic_file.h"
#include "rafare/core/error.h"
#include "rafare/dataset/generator.h"
#include "rafare/dataset/sample_folders.h"
#include "rafare/render/image_io.h"
#include "rafare/synth/host_set.h"
#include "rafare/synth/landmark_io.h"

namespace fs = std::filesystem;

namespace rafare::synth {

namespace {

std::string csv_field(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string q = "\"";
  for (char ch : s) q += ch == '"' ? std::string("\"\"") : std::string(1, ch);
  return q + "\"";
}

struct ReportRow {
  std::string host, status, reason, sample;
  double rms = -1;
};

}  // namespace

void validate(const SynthesizeOptions& o) {
  if (o.out.empty()) throw Error("synthesize: --out is empty, expected a dataset folder");
  if (o.count < 0) throw Error("synthesize: --count is " + std::to_string(o.count) + ", expected >= 0");
  if (o.pair.resolution < 64 || o.pair.resolution > 4096)
    throw Error("synthesize: --resolution is " + std::to_string(o.pair.resolution) + ", expected 64..4096");
  if (o.sampling.grid < 16 || o.sampling.grid > 1024)
    throw Error("synthesize: --grid is " + std::to_string(o.sampling.grid) + ", expected 16..1024");
  if (!(o.sampling.band > 0)) throw Error("synthesize: --band must be > 0");
  if (o.sampling.points < 1) throw Error("synthesize: --points must be >= 1");
}

SynthesizeSummary synthesize_dataset(const SynthesizeOptions& o, const SynthesisStages& stages,
                                     const std::function<void(int, int)>& progress) {
  validate(o);
  const auto start = std::chrono::steady_clock::now();
  const SynthesisFaceModel model = SynthesisFaceModel::open(o.model, o.subdivision);
  const std::vector<HostEntry> hosts = list_hosts(o.hosts, o.landmarks, o.host_parsing);
  if (!stages.parse && o.host_parsing.empty())
    throw Error("synthesize: the hosts need a parsing: give --host-parsing DIR (label maps) or --parser BUNDLE (a parsing network)");
  std::vector<cv::Mat> textures;
  for (const std::string& p : list_textures(o.textures)) {
    cv::Mat t = rafare::render::read_image(p, cv::IMREAD_COLOR);
    if (t.empty()) throw Error(p + ": cannot read the texture (expected an 8-bit PNG)");
    textures.push_back(t);
  }
  const fs::path root(o.out);
  for (const char* done : {"dataset.yaml", "shard.yaml"})
    if (fs::exists(root / done) && !o.overwrite)
      throw Error("synthesize: '" + (root / done).string() + "' exists: the folder already holds a dataset" +
                  (std::string(done) == "shard.yaml" ? " part" : "") + " (pass --overwrite to replace it)");
  if (o.overwrite) fs::remove(root / "dataset.yaml"), fs::remove(root / "shard.yaml");
  if (!o.debug_dir.empty()) fs::create_directories(o.debug_dir);

  const int count = o.count > 0 ? o.count : static_cast<int>(hosts.size());
  std::vector<ReportRow> rows(count);
  SynthesizeSummary summary;
  summary.attempted = 0;
  for (int i = 0; i < count; ++i) summary.attempted += o.shard.has(i);
  std::mutex mutex;
  const std::vector<std::string> ids = dataset::make_samples_in_parallel(
      (root / "samples").string(), count, o.jobs,
      [&](int i, const std::string& dir) -> std::string {
        const HostEntry& h = hosts[i % hosts.size()];
        ReportRow& row = rows[i];
        row.host = h.id;
        auto skip = [&](const std::string& reason) {
          row.status = "skipped";
          row.reason = reason;
          return std::string();
        };
        HostImage host;
        host.id = h.id;
        host.image = rafare::render::read_image(h.image, cv::IMREAD_COLOR);
        if (host.image.empty()) return skip(h.image + ": cannot read the image");
        if (host.image.rows != host.image.cols)
          return skip(h.image + ": the image is " + std::to_string(host.image.cols) + "x" +
                      std::to_string(host.image.rows) + ", expected a square crop");
        if (h.landmarks.empty()) return skip("no landmark file <" + h.id + ">.pts/.txt/.npy in " + o.landmarks);
        try {
          host.landmarks = read_landmarks(h.landmarks);
          check_landmarks_in_image(host.landmarks, host.image.cols, host.image.rows, h.landmarks);
        } catch (const Error& e) {
          return skip(e.what());
        }
        if (!stages.parse) {
          if (h.parsing.empty()) return skip("no parsing map " + h.id + ".png in " + o.host_parsing);
          host.parsing = rafare::render::read_image(h.parsing, cv::IMREAD_UNCHANGED);
          if (host.parsing.empty()) return skip(h.parsing + ": cannot read the parsing map");
        }
        Random rng(mix_seed(o.seed, static_cast<uint64_t>(i)));
        SynthesisTimes t;
        PseudoPair pair = synthesize_pair(model, host, textures, stages, o.pair, rng, &t, !o.debug_dir.empty());
        row.rms = pair.fit_rms;
        if (!o.debug_dir.empty())
          for (const auto& [name, img] : pair.debug)
            render::write_png((fs::path(o.debug_dir) / (dataset::sample_id(i) + "_" + name + ".png")).string(), img);
        if (!pair.ok) return skip(pair.reason);
        const std::string id = dataset::sample_id(i);
        pair.meta["id"] = id;
        pair.meta["seed"] = mix_seed(o.seed, static_cast<uint64_t>(i));
        pair.meta["model"]["subdivision"] = o.subdivision;
        dataset::SampleWriteTimes wt;
        dataset::write_pair_sample(dir, "pair " + id + " (host " + h.id + ")",
                                   {pair.image, pair.parsing, pair.normal_front, pair.normal_back}, pair.mesh,
                                   o.sampling, rng, pair.meta, &wt);
        std::lock_guard<std::mutex> lock(mutex);
        SynthesisTimes& s = summary.stage_seconds;
        s.fit += t.fit, s.render += t.render, s.parse += t.parse, s.complement += t.complement;
        s.inpaint += t.inpaint, s.warp += t.warp, s.blend += t.blend;
        dataset::SampleWriteTimes& w = summary.write_seconds;
        w.write_images += wt.write_images, w.write_mesh += wt.write_mesh, w.band += wt.band;
        w.box_filter += wt.box_filter, w.write_samples += wt.write_samples;
        row.status = "made";
        row.sample = id;
        return id;
      },
      progress, o.shard.index, o.shard.count);
  summary.made = static_cast<int>(ids.size());

  dataset::DatasetParts parts;
  parts.root = root.string();
  parts.writer = "synthesize";
  parts.report_name = "synthesis_report.csv";
  parts.report_header = "index,host,status,sample,fit_rms_px,reason\n";
  for (int i = 0; i < count; ++i) {
    if (!o.shard.has(i)) continue;
    char rms[32] = "";
    if (rows[i].rms >= 0) std::snprintf(rms, sizeof rms, "%.3f", rows[i].rms);
    parts.report_rows.emplace_back(i, std::to_string(i) + "," + csv_field(rows[i].host) + "," + rows[i].status + "," +
                                          rows[i].sample + "," + rms + "," + csv_field(rows[i].reason) + "\n");
  }
  for (const auto& id : ids) parts.samples.emplace_back(std::stoi(id), id);
  char yaml[1024];
  std::snprintf(yaml, sizeof yaml,
                "# Written by `rafare synthesize`; layout in datasets/README.md.\n"
                "generator: rafare-synthesize\ngenerator_version: %d\ncount: @COUNT@\nresolution: %d\ngrid: %d\n"
                "band: %.10g\npoints: %d\nseed: %llu\nmodel: %s\nsubdivision: %d\nattempted: %d\n"
                "splits: {train: @TRAIN@, val: @VAL@, test: @TEST@}\n",
                dataset::kGeneratorVersion, o.pair.resolution, o.sampling.grid, o.sampling.band, o.sampling.points,
                static_cast<unsigned long long>(o.seed),
                model.is_embedded() ? "embedded" : fs::path(o.model).filename().string().c_str(), o.subdivision, count);
  parts.yaml_template = yaml;
  dataset::write_dataset_parts(parts, o.shard);
  summary.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

}  // namespace rafare::synth

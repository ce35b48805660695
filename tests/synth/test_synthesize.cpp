#include "rafare/synth/synthesize.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "rafare/core/error.h"
#include "rafare/synth/host_set.h"
#include "../temp_dir.h"
#include "rafare/dataset/dataset_shard.h"
#include "tests/file_tree.h"
#include "tests/synth/facescape_like_model.h"
#include "rafare/core/labels.h"
#include "rafare/core/npy.h"
#include "rafare/geometry/mesh_io.h"
#include "rafare/geometry/signed_distance.h"
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

namespace fs = std::filesystem;

namespace rafare::synth {
namespace {

std::string read(const std::string& p) {
  std::ifstream f(p);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

SynthesizeOptions options(const rafare::testing::TempDir& dir) {
  SynthesizeOptions o;
  o.hosts = dir.path("hosts/images");
  o.landmarks = dir.path("hosts/landmarks");
  o.host_parsing = dir.path("hosts/parsing");
  o.textures = dir.path("hosts/textures");
  o.out = dir.path("pairs");
  o.pair.resolution = 128;
  o.sampling = {64, 0.06, 2000};
  o.subdivision = 1;
  return o;
}

// An embedded host set of `count` 160 px hosts with two textures in dir/hosts.
void make_hosts(const rafare::testing::TempDir& dir, int count) {
  HostSetOptions h;
  h.out = dir.path("hosts");
  h.count = count;
  h.resolution = 160;
  h.textures = 2;
  make_host_set(h);
}

// A host folder with four good hosts, one without landmarks and one whose
// landmarks leave the image: four pairs in the dataset layout, two report
// rows that say why, no temporary folder left.
TEST(Synthesize, WritesTheDatasetLayoutAndReportsSkippedHosts) {
  rafare::testing::TempDir dir("rafare_synthesize");
  make_hosts(dir, 6);
  fs::remove(dir.path("hosts/landmarks/000002.pts"));
  {
    std::ofstream f(dir.path("hosts/landmarks/000004.txt"));
    for (int k = 0; k < 68; ++k) f << 400 + k << " 10\n";
  }
  fs::remove(dir.path("hosts/landmarks/000004.pts"));
  const SynthesizeSummary s = synthesize_dataset(options(dir), {});
  EXPECT_EQ(s.attempted, 6);
  EXPECT_EQ(s.made, 4);
  std::vector<std::string> samples;
  for (const auto& e : fs::directory_iterator(dir.path("pairs/samples"))) samples.push_back(e.path().filename().string());
  std::sort(samples.begin(), samples.end());
  EXPECT_EQ(samples, (std::vector<std::string>{"000000", "000001", "000003", "000005"}));
  for (const char* f : {"image.png", "parsing.png", "normal_front.png", "normal_back.png", "mesh.obj", "mesh_labels.npy",
                        "sdf_samples.npy", "meta.json"})
    EXPECT_TRUE(fs::is_regular_file(dir.path(std::string("pairs/samples/000003/") + f))) << f;
  const std::string report = read(dir.path("pairs/synthesis_report.csv"));
  EXPECT_NE(report.find("2,000002,skipped,,,no landmark file"), std::string::npos) << report;
  EXPECT_NE(report.find("4,000004,skipped,,,"), std::string::npos) << report;
  EXPECT_NE(report.find("lies outside the 160x160 image"), std::string::npos) << report;
  EXPECT_NE(read(dir.path("pairs/dataset.yaml")).find("count: 4"), std::string::npos);
  EXPECT_EQ(read(dir.path("pairs/splits/test.txt")), "000005\n");
  // A second run refuses to overwrite.
  EXPECT_THROW(synthesize_dataset(options(dir), {}), Error);
}

// Pairs made in two parts and merged are the single run's dataset, skipped
// hosts and the report included, byte for byte.
TEST(Synthesize, TwoPartsMergedAreTheSingleRunByteForByte) {
  rafare::testing::TempDir dir("rafare_synthesize_shard");
  make_hosts(dir, 5);
  fs::remove(dir.path("hosts/landmarks/000003.pts"));  // one skipped host
  SynthesizeOptions o = options(dir);
  o.out = dir.path("single");
  synthesize_dataset(o, {});
  for (int k = 0; k < 2; ++k) {
    o.out = dir.path("part" + std::to_string(k));
    o.shard = dataset::parse_shard(std::to_string(k) + "/2");
    const SynthesizeSummary s = synthesize_dataset(o, {});
    EXPECT_EQ(s.attempted, k == 0 ? 3 : 2);
  }
  EXPECT_FALSE(fs::exists(dir.path("part1/synthesis_report.csv"))) << "a part's report rows live in its shard.yaml";
  dataset::merge_datasets(dir.path("merged"), {dir.path("part1"), dir.path("part0")});
  rafare::testing::expect_same_files(dir.path("single"), dir.path("merged"));
  EXPECT_NE(read(dir.path("merged/synthesis_report.csv")).find("3,000003,skipped"), std::string::npos);
}

// Pairs from the FaceScape bilinear model (a numpy-made file of its layout,
// open at the neck): closed meshes whose SDF samples are exact, the
// template's labels in the parsing, the model recorded in meta.json; made in
// two parts and merged they are the single run byte for byte.
TEST(Synthesize, PairsFromTheFacescapeModelAreClosedLabelledAndSharded) {
  rafare::testing::TempDir dir("rafare_synthesize_facescape");
  make_hosts(dir, 4);
  SynthesizeOptions o = options(dir);
  o.model = rafare::testing::facescape_like_model(dir);
  o.subdivision = 2;
  o.out = dir.path("single");
  const SynthesizeSummary s = synthesize_dataset(o, {});
  EXPECT_EQ(s.attempted, 4);
  EXPECT_EQ(s.made, 4) << read(dir.path("single/synthesis_report.csv"));
  EXPECT_NE(read(dir.path("single/dataset.yaml")).find("model: facescape_like.npz"), std::string::npos);
  for (const auto& e : fs::directory_iterator(dir.path("single/samples"))) {
    const fs::path d = e.path();
    const nlohmann::json meta = nlohmann::json::parse(read((d / "meta.json").string()));
    EXPECT_EQ(meta["model"]["source"]["kind"], "facescape_bilinear");
    EXPECT_EQ(meta["model"]["source"]["caps"][0]["label"], "neck");
    const geometry::TriangleMesh mesh = geometry::read_obj((d / "mesh.obj").string());
    EXPECT_TRUE(geometry::is_watertight_and_oriented(mesh)) << d;
    // The SDF samples against the winding-number sign: right where the
    // neck is closed too.
    std::vector<int64_t> shape;
    const auto rows = read_npy_as<float>((d / "sdf_samples.npy").string(), &shape, {-1, 5});
    const geometry::SignedDistance sdf(mesh, geometry::SignRule::kWindingNumber);
    double worst = 0;
    for (int64_t n = 0; n < shape[0]; n += 7)
      worst = std::max(worst, std::abs(sdf(Eigen::Vector3d(rows[5 * n], rows[5 * n + 1], rows[5 * n + 2])) - rows[5 * n + 3]));
    EXPECT_LT(worst, 1e-5) << d;
    // The parsing holds the face's parts inside the blend region (both eyes
    // where the head is turned less than 30 degrees).
    const cv::Mat parsing = cv::imread((d / "parsing.png").string(), cv::IMREAD_UNCHANGED);
    const bool frontal = std::abs(meta["yaw"].get<double>()) < 30;
    for (int l : {kLeftEye, kRightEye, kNose, kUpperLip, kLowerLip, kLeftBrow, kRightBrow})
      if (frontal || l == kNose || l == kUpperLip)
        EXPECT_GT(cv::countNonZero(parsing == l), 3) << d << " " << kLabelNames[l];
  }
  for (int k = 0; k < 2; ++k) {
    o.out = dir.path("part" + std::to_string(k));
    o.shard = dataset::parse_shard(std::to_string(k) + "/2");
    synthesize_dataset(o, {});
  }
  dataset::merge_datasets(dir.path("merged"), {dir.path("part0"), dir.path("part1")});
  rafare::testing::expect_same_files(dir.path("single"), dir.path("merged"));
}

TEST(Synthesize, BadOptionsNameTheFlag) {
  rafare::testing::TempDir dir("rafare_synthesize_bad");
  SynthesizeOptions o = options(dir);
  auto message = [&](const SynthesizeOptions& opt) {
    try {
      synthesize_dataset(opt, {});
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(message(o).find("--hosts"), std::string::npos);  // the folder does not exist
  HostSetOptions h;
  h.out = dir.path("hosts");
  h.count = 1;
  h.resolution = 96;
  h.textures = 1;
  make_host_set(h);
  SynthesizeOptions no_parsing = o;
  no_parsing.host_parsing = "";
  EXPECT_NE(message(no_parsing).find("--host-parsing"), std::string::npos);
  SynthesizeOptions no_textures = o;
  no_textures.textures = dir.path("hosts/images/missing");
  EXPECT_NE(message(no_textures).find("--textures"), std::string::npos);
  SynthesizeOptions res = o;
  res.pair.resolution = 8;
  EXPECT_NE(message(res).find("--resolution"), std::string::npos);
  EXPECT_FALSE(fs::exists(dir.path("pairs/dataset.yaml")));
}

}  // namespace
}  // namespace rafare::synth

#include "rafare/dataset/generator.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <Eigen/Geometry>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <set>

#include "rafare/core/atomic_file.h"
#include "rafare/core/error.h"
#include "rafare/core/npy.h"
#include "rafare/geometry/mesh_io.h"
#include "rafare/geometry/signed_distance.h"
#include "rafare/dataset/sample_pose.h"
#include "rafare/render/renderer.h"
#include "tests/expect_error.h"

namespace fs = std::filesystem;
using namespace rafare;

namespace {

fs::path temp_dir(const std::string& name) {
  fs::path p = fs::temp_directory_path() / ("rafare_test_generator_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(p);
  return p;
}

dataset::GeneratorOptions small(const fs::path& out) {
  dataset::GeneratorOptions o;
  o.out = out.string();
  o.count = 4;
  o.resolution = 96;
  o.grid = 64;
  o.band = 0.06;
  o.points = 2000;
  o.seed = 7;
  o.subdivision = 1;
  return o;
}

std::vector<std::string> lines(const fs::path& p) {
  std::ifstream in(p);
  std::vector<std::string> out;
  for (std::string l; std::getline(in, l);) out.push_back(l);
  return out;
}

// Every file of a dataset with its bytes, keyed by relative path.
std::map<std::string, std::string> snapshot(const fs::path& root) {
  std::map<std::string, std::string> files;
  for (auto& e : fs::recursive_directory_iterator(root))
    if (e.is_regular_file()) files[fs::relative(e.path(), root).string()] = read_file(e.path().string());
  return files;
}

class Generator : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = temp_dir("main");
    auto o = small(root_);
    o.jobs = 2;
    dataset::make_dataset(o);
  }
  static void TearDownTestSuite() { fs::remove_all(root_); }
  static fs::path root_;
};
fs::path Generator::root_;

}  // namespace

TEST_F(Generator, WritesTheDocumentedLayout) {
  for (const char* f : {"dataset.yaml", "splits/train.txt", "splits/val.txt", "splits/test.txt"})
    EXPECT_TRUE(fs::exists(root_ / f)) << f;
  std::set<std::string> ids;
  for (const char* split : {"train", "val", "test"})
    for (auto& id : lines(root_ / "splits" / (std::string(split) + ".txt"))) EXPECT_TRUE(ids.insert(id).second) << id;
  EXPECT_EQ(ids.size(), 4u);
  EXPECT_EQ(lines(root_ / "splits/test.txt").size(), 1u);
  EXPECT_EQ(lines(root_ / "splits/val.txt").size(), 1u);
  // the default holdout leaves dataset.yaml as it was before the option
  const std::string yaml = read_file((root_ / "dataset.yaml").string());
  EXPECT_EQ(yaml.find("holdout"), std::string::npos) << yaml;
  EXPECT_NE(yaml.find("splits: {train: 2, val: 1, test: 1}\n"), std::string::npos) << yaml;
  for (const auto& id : ids) {
    const fs::path s = root_ / "samples" / id;
    for (const char* f : {"image.png", "parsing.png", "normal_front.png", "normal_back.png", "mesh.obj",
                          "mesh_labels.npy", "sdf_samples.npy", "meta.json"})
      EXPECT_TRUE(fs::exists(s / f)) << s / f;
    cv::Mat img = cv::imread((s / "image.png").string(), cv::IMREAD_UNCHANGED);
    EXPECT_EQ(img.type(), CV_8UC3);
    EXPECT_EQ(img.rows, 96);
    EXPECT_EQ(img.cols, 96);
    cv::Mat parsing = cv::imread((s / "parsing.png").string(), cv::IMREAD_UNCHANGED);
    EXPECT_EQ(parsing.type(), CV_8UC1);
    double lo, hi;
    cv::minMaxLoc(parsing, &lo, &hi);
    EXPECT_EQ(lo, 0);
    EXPECT_LE(hi, 18);
    auto meta = nlohmann::json::parse(read_file((s / "meta.json").string()));
    for (const char* k : {"yaw", "pitch", "roll", "rotation", "mm_per_unit", "head_center", "model", "seed"})
      EXPECT_TRUE(meta.contains(k)) << k;
    EXPECT_EQ(meta["id"], id);
  }
  // No temporary folders left behind.
  for (auto& e : fs::directory_iterator(root_ / "samples")) EXPECT_NE(e.path().filename().string()[0], '.');
}

// mesh_labels.npy labels mesh.obj's faces: rendering the mesh with them gives parsing.png.
TEST_F(Generator, MeshLabelsRenderToTheParsing) {
  const fs::path s = root_ / "samples" / dataset::sample_id(1);
  geometry::TriangleMesh mesh = geometry::read_obj((s / "mesh.obj").string());
  std::vector<int64_t> shape;
  const auto labels = read_npy_as<uint8_t>((s / "mesh_labels.npy").string(), &shape, {-1});
  ASSERT_EQ(labels.size(), mesh.faces.size());
  mesh.face_labels = labels;
  const cv::Mat parsing = cv::imread((s / "parsing.png").string(), cv::IMREAD_UNCHANGED);
  const auto out = render::render(mesh, render::OrthographicCamera(parsing.cols, parsing.rows));
  const double differ = cv::countNonZero(out.labels != parsing);
  EXPECT_LT(differ / parsing.total(), 1e-3);  // mesh.obj's 9 digits may move an edge pixel
  EXPECT_GT(cv::countNonZero(out.mask), 100);
}

// meta.json's pose undoes the placement: R^T (v - head_center) * mm_per_unit / 10
// is the head in centimetres, centred on its bounding box.
TEST_F(Generator, SamplePoseUndoesThePlacement) {
  const fs::path s = root_ / "samples" / dataset::sample_id(2);
  const dataset::SamplePose pose = dataset::read_sample_pose((s / "meta.json").string());
  const geometry::TriangleMesh mesh = geometry::read_obj((s / "mesh.obj").string());
  geometry::TriangleMesh cm = mesh;
  for (auto& v : cm.vertices) v = pose.rotation.transpose() * (v - pose.head_center) * pose.mm_per_unit / 10;
  Eigen::Vector3d lo, hi;
  geometry::bounds(cm, &lo, &hi);
  EXPECT_LT((0.5 * (lo + hi)).norm(), 1e-5);
  EXPECT_GT(hi.y() - lo.y(), 15.0);  // a head, in cm
  // Placing the unposed head again gives mesh.obj back.
  dataset::place_head(&cm, pose);
  for (size_t i = 0; i < mesh.vertices.size(); ++i) ASSERT_LT((cm.vertices[i] - mesh.vertices[i]).norm(), 1e-6);
  // Missing and malformed keys name the file and key.
  const std::string bad = (root_ / "bad_meta.json").string();
  write_file_atomically(bad, "{\"yaw\": 1, \"pitch\": 2, \"roll\": 3, \"head_center\": [0, 0]}");
  try {
    dataset::read_sample_pose(bad);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(bad + ": key \"mm_per_unit\" is missing"), std::string::npos) << e.what();
  }
  write_file_atomically(bad, "{\"yaw\": 1, \"pitch\": 2, \"roll\": 3, \"mm_per_unit\": 100, \"head_center\": [0, 0]}");
  EXPECT_THROW(dataset::read_sample_pose(bad), Error);
}

TEST_F(Generator, SdfSamplesAreExactBandNodesOfTheMesh) {
  const fs::path s = root_ / "samples" / dataset::sample_id(0);
  std::vector<int64_t> shape;
  auto rows = read_npy_as<float>((s / "sdf_samples.npy").string(), &shape, {-1, 5});
  ASSERT_EQ(shape[0], 2000);
  auto mesh = geometry::read_obj((s / "mesh.obj").string());
  EXPECT_TRUE(geometry::is_watertight_and_oriented(mesh));
  geometry::SignedDistance sdf(mesh);
  const int R = 64;
  const double h = 2.0 / R;
  std::set<std::array<int, 3>> seen;
  int inside = 0;
  for (int n = 0; n < shape[0]; ++n) {
    const float* r = &rows[5 * n];
    std::array<int, 3> ijk;
    for (int a = 0; a < 3; ++a) {
      const double t = (r[a] + 1) / h;
      ijk[a] = static_cast<int>(std::lround(t));
      ASSERT_NEAR(t, ijk[a], 1e-4) << "not a grid node";
    }
    EXPECT_TRUE(seen.insert(ijk).second) << "duplicate node";
    EXPECT_LT(std::abs(r[3]), 0.06f);
    inside += r[3] < 0;
    if (n % 97 == 0) {
      const Eigen::Vector3d p(r[0], r[1], r[2]);
      // mesh.obj is written with 9 significant digits; the distance agrees to that.
      EXPECT_NEAR(sdf(p), r[3], 1e-5);
      double sum = 0;
      for (int di = -2; di <= 2; ++di)
        for (int dj = -2; dj <= 2; ++dj)
          for (int dk = -2; dk <= 2; ++dk) sum += sdf(p + h * Eigen::Vector3d(di, dj, dk));
      EXPECT_NEAR(sum / 125.0, r[4], 1e-5);
    }
  }
  // The band straddles the surface.
  EXPECT_GT(inside, 400);
  EXPECT_LT(inside, 1600);
}

TEST_F(Generator, ImagesAgreeWithTheMesh) {
  // The face mask of parsing.png lies where the mesh projects, and the front
  // normal map is set exactly where parsing is not background.
  const fs::path s = root_ / "samples" / dataset::sample_id(1);
  cv::Mat parsing = cv::imread((s / "parsing.png").string(), cv::IMREAD_UNCHANGED);
  cv::Mat nf = cv::imread((s / "normal_front.png").string(), cv::IMREAD_UNCHANGED);
  ASSERT_FALSE(parsing.empty()) << s;
  ASSERT_EQ(nf.type(), CV_8UC3) << s;
  int face = 0, mismatch = 0;
  for (int r = 0; r < parsing.rows; ++r)
    for (int c = 0; c < parsing.cols; ++c) {
      const bool fg = parsing.at<uint8_t>(r, c) != 0;
      const bool nset = nf.at<cv::Vec3b>(r, c) != cv::Vec3b(0, 0, 0);
      face += fg;
      mismatch += fg != nset;
    }
  EXPECT_GT(face, 96 * 96 / 8);
  EXPECT_EQ(mismatch, 0);
}

TEST(GeneratorDeterminism, SameSeedSameBytesWhateverTheJobs) {
  const fs::path a = temp_dir("a"), b = temp_dir("b"), c = temp_dir("c");
  auto o = small(a);
  o.count = 3;
  o.jobs = 1;
  dataset::make_dataset(o);
  o.out = b.string();
  o.jobs = 2;
  dataset::make_dataset(o);
  o.out = c.string();
  o.seed = 8;
  dataset::make_dataset(o);
  const auto sa = snapshot(a), sb = snapshot(b), sc = snapshot(c);
  EXPECT_EQ(sa.size(), sb.size());
  for (auto& [path, bytes] : sa) EXPECT_TRUE(sb.count(path) && sb.at(path) == bytes) << path;
  EXPECT_NE(sa.at("samples/000000/image.png"), sc.at("samples/000000/image.png"));
  for (auto& p : {a, b, c}) fs::remove_all(p);
}

TEST(GeneratorErrors, RefusesAnExistingDatasetAndBadOptions) {
  const fs::path a = temp_dir("exists");
  auto o = small(a);
  o.count = 1;
  dataset::make_dataset(o);
  try {
    dataset::make_dataset(o);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("dataset.yaml"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("--overwrite"), std::string::npos) << e.what();
  }
  o.overwrite = true;
  EXPECT_NO_THROW(dataset::make_dataset(o));
  fs::remove_all(a);
  auto bad = small(temp_dir("bad"));
  bad.count = 0;
  rafare::testing::expect_mentions(rafare::testing::error_of([&] { dataset::make_dataset(bad); }), {"--count 0"});
  bad.count = 1;
  bad.band = -1;
  EXPECT_THROW(dataset::make_dataset(bad), Error);
  bad.band = 0.04;
  bad.holdout = 0.5;
  rafare::testing::expect_mentions(rafare::testing::error_of([&] { dataset::make_dataset(bad); }),
                                   {"--holdout 0.5", "(0, 0.4]"});
  EXPECT_FALSE(fs::exists(temp_dir("bad") / "dataset.yaml"));
}

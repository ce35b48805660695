// rafare/eval/reconstructor.h and `rafare reconstruct` on a tiny untrained
// bundle (made as `rafare export` makes one) and an image of a generated
// 128 px dataset. An untrained net has no clean surface, so this checks the
// plumbing (loading, input, levels, query counts, files, errors); the
// coarse-to-fine accuracy is test_grid_evaluator's.
#include <gtest/gtest.h>

#include <torch/types.h>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <tuple>
#include <vector>

#include "rafare/core/config.h"
#include "rafare/core/fingerprint.h"
#include "rafare/core/labels.h"
#include "rafare/core/rafare_schema.h"
#include "rafare/data/pair_dataset.h"
#include "rafare/dataset/generator.h"
#include "rafare/core/atomic_file.h"
#include "rafare/engine/checkpoint.h"
#include "rafare/engine/rafare_trainer.h"
#include "rafare/engine/model_bundle.h"
#include "rafare/eval/grid_evaluator.h"
#include "rafare/eval/reconstructor.h"
#include "rafare/geometry/mesh_io.h"
#include "rafare/render/image_resize.h"
#include "rafare/render/renderer.h"
#include "tests/expect_error.h"
#include "tests/subprocess.h"
#include "tests/eval/test_bundles.h"
#include "tests/temp_dir.h"

namespace {

namespace fs = std::filesystem;
namespace re = rafare::eval;
using rafare::testing::error_of;
using rafare::testing::expect_mentions;
using rafare::testing::run_command;
using rafare::testing::TempDir;

// One dataset and one bundle for the whole suite (generation takes seconds).
struct Fixture {
  TempDir dir{"rafare_reconstruct"};
  std::string dataset, bundle, image, parsing, id;
  Fixture() {
    rafare::dataset::GeneratorOptions g;
    g.out = dir.path("data");
    g.count = 3;
    g.resolution = 128;
    g.grid = 32;
    g.points = 500;
    g.jobs = 2;
    g.subdivision = 1;
    rafare::dataset::make_dataset(g);
    dataset = g.out;
    id = rafare::dataset::sample_id(0);
    image = dataset + "/samples/" + id + "/image.png";
    parsing = dataset + "/samples/" + id + "/parsing.png";
    bundle = rafare::testing::untrained_tiny_bundle(dir);
  }
};

Fixture& fixture() {
  static Fixture f;
  return f;
}

// A file's fingerprint ("missing" when it cannot be read).
std::string file_fingerprint(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return "missing";
  std::stringstream bytes;
  bytes << in.rdbuf();
  return rafare::fingerprint(bytes.str());
}

std::string rafare_bin() { return std::string(RAFARE_BINARY_DIR) + "/bin/rafare"; }

// `rafare evaluate` of the fixture's test split with its bundle at 32^3 into
// out_dir, `flags` added; fails with the program's output when it exits non-zero.
::testing::AssertionResult evaluate_fixture_bundle(const std::string& out_dir, const std::string& flags) {
  Fixture& f = fixture();
  int status = 0;
  const std::string out = run_command(rafare_bin() + " evaluate --dataset " + f.dataset + " --split test --model " +
                                          f.bundle + " --resolution 32 --no-heatmaps --no-renders " + flags +
                                          " --out " + out_dir,
                                      &status);
  if (status == 0) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "evaluate exited with status " << status << ":\n" << out;
}

TEST(Reconstructor, NetworkInputIsTheLoaders) {
  Fixture& f = fixture();
  rafare::PairDataset ds(rafare::PairDatasetOptions(f.dataset, "train").resolution(128).points_per_item(10));
  size_t index = 0;
  while (ds.id(index) != f.id && index + 1 < *ds.size()) ++index;
  if (ds.id(index) != f.id) GTEST_SKIP() << "sample " << f.id << " is not in the train split";
  const rafare::PairSample s = ds.load(index, 0);
  const cv::Mat image = cv::imread(f.image, cv::IMREAD_COLOR), parsing = cv::imread(f.parsing, cv::IMREAD_UNCHANGED);
  EXPECT_TRUE(re::network_input(image, parsing).squeeze(0).equal(s.input));
  EXPECT_TRUE(re::rgb_input(image).squeeze(0).equal(s.image));
  EXPECT_TRUE(re::face_mask(parsing).squeeze(0).equal(s.mask));
}

TEST(Reconstructor, LevelsQueriesAndTimings) {
  Fixture& f = fixture();
  re::Reconstructor rec(f.bundle);
  EXPECT_EQ(rec.input_resolution(), 128);
  EXPECT_TRUE(rec.has_fine());
  EXPECT_TRUE(rec.has_normals());
  const cv::Mat image = cv::imread(f.image, cv::IMREAD_COLOR), parsing = cv::imread(f.parsing, cv::IMREAD_UNCHANGED);
  re::ReconstructOptions o;
  o.resolution = 64;
  o.keep_grid = true;
  for (bool c2f : {true, false}) {
    o.coarse_to_fine = c2f;
    const re::Reconstruction r = rec.reconstruct(image, parsing, o);
    EXPECT_TRUE(r.used_fine && r.used_normals);
    EXPECT_EQ(r.dense_queries, 2 * 64 * 64 * 64);
    if (c2f) {
      EXPECT_LT(r.base_queries, 64 * 64 * 64);
    } else {
      EXPECT_EQ(r.base_queries, 64 * 64 * 64);
    }
    EXPECT_GT(r.base_queries, 0);
    EXPECT_GE(r.timing.total, r.timing.encoders + r.timing.queries);
    ASSERT_EQ(r.sdf.resolution, 64);
    // The clean-up: border +0.04, a background corner column +1.
    EXPECT_FLOAT_EQ(r.sdf.at(32, 32, 0), 0.04f);
    EXPECT_FLOAT_EQ(r.sdf.at(6, 6, 32), 1.f);
  }
  o.use_fine = o.use_normals = false;
  o.coarse_to_fine = true;
  const re::Reconstruction r = rec.reconstruct(image, parsing, o);
  EXPECT_FALSE(r.used_fine || r.used_normals);
  EXPECT_EQ(r.fine_queries, 0);
  EXPECT_EQ(r.dense_queries, 64 * 64 * 64);
  // The tensor form gives the same grid.
  const at::Tensor rgb = at::from_blob(image.data, {128, 128, 3}, at::kByte).flip({2}).contiguous();
  const at::Tensor lab = at::from_blob(parsing.data, {128, 128}, at::kByte).clone();
  EXPECT_EQ(rec.reconstruct(rgb, lab, o).sdf.values, r.sdf.values);
}

// The earlier levels' meshes from one reconstruction are what switching the
// later levels off gives (dense: every node exact, so identical meshes).
TEST(Reconstructor, StageMeshesAreTheLevelsSwitchedOff) {
  Fixture& f = fixture();
  re::Reconstructor rec(f.bundle);
  const cv::Mat image = cv::imread(f.image, cv::IMREAD_COLOR), parsing = cv::imread(f.parsing, cv::IMREAD_UNCHANGED);
  re::ReconstructOptions o;
  o.resolution = 48;
  o.coarse_to_fine = false;
  o.stage_meshes = true;
  const re::Reconstruction all = rec.reconstruct(image, parsing, o);
  o.stage_meshes = false;
  o.use_normals = false;
  const re::Reconstruction base_fine = rec.reconstruct(image, parsing, o);
  o.use_fine = false;
  o.keep_grid = true;
  const re::Reconstruction base = rec.reconstruct(image, parsing, o);
  const auto [lo, hi] = std::minmax_element(base.sdf.values.begin(), base.sdf.values.end());
  // The bundle's networks are untrained: under ctest -j2 beside the trained
  // bundle test their f_base field has once in about ten runs had no zero
  // crossing (SDF in [0.04, 1.18]), a nondeterminism not found yet (alone,
  // under load and under valgrind it always crosses). It is not a marginal
  // crossing lost to rounding: a normal run's field spans [-0.954, 1] with
  // 19,959 nodes below zero. With no surface there is nothing to compare: the
  // test says so instead of passing, with the inputs' fingerprints, so that
  // a skip shows which of them differed (RAFARE_TEST_VERBOSE=1 prints them
  // on every run; here: base.pth 153dfc51a2e7640d, image.png
  // 9385ba7a9fb8b874, parsing.png 4400fc657d4881d6).
  const std::string fingerprints = "base.pth " + file_fingerprint(f.bundle + "/base.pth") + ", image.png " +
                                   file_fingerprint(f.image) + ", parsing.png " + file_fingerprint(f.parsing);
  if (std::getenv("RAFARE_TEST_VERBOSE")) std::printf("inputs: %s\n", fingerprints.c_str());
  if (base.mesh.num_faces() == 0)
    GTEST_SKIP() << "no f_base surface to compare (SDF in [" << *lo << ", " << *hi << "]; " << fingerprints << ")";
  EXPECT_EQ(all.base_mesh.vertices, base.mesh.vertices);
  EXPECT_EQ(all.base_mesh.faces, base.mesh.faces);
  EXPECT_EQ(all.base_fine_mesh.vertices, base_fine.mesh.vertices);
  EXPECT_EQ(all.base_fine_mesh.faces, base_fine.mesh.faces);
  EXPECT_TRUE(base.base_mesh.vertices.empty() && base_fine.base_fine_mesh.vertices.empty());
}

// flip_average is its definition: the field is the mean of the image's and
// of the mirrored image's (labels' left and right swapped), the latter read at
// the mirrored node (i -> R - i), and the normal maps the renormalized mean of
// the image's and the mirrored image's mirrored back with n_x negated. Dense
// and base only, so that every node is queried; nodes the clean-up sets in
// either grid are left out (the border and the face columns are not
// symmetric to the voxel).
TEST(Reconstructor, FlipAverageIsTheMeanOfTheImageAndItsMirror) {
  Fixture& f = fixture();
  re::Reconstructor rec(f.bundle);
  const cv::Mat image = cv::imread(f.image, cv::IMREAD_COLOR), parsing = cv::imread(f.parsing, cv::IMREAD_UNCHANGED);
  cv::Mat image_m;
  cv::flip(image, image_m, 1);
  const cv::Mat parsing_m = rafare::render::flip_parsing(parsing);
  re::ReconstructOptions o;
  const int R = 48;
  o.resolution = R;
  o.coarse_to_fine = false;
  o.use_fine = o.use_normals = false;
  o.keep_grid = true;
  const re::Reconstruction plain = rec.reconstruct(image, parsing, o), mirrored = rec.reconstruct(image_m, parsing_m, o);
  o.flip_average = true;
  const re::Reconstruction averaged = rec.reconstruct(image, parsing, o);
  EXPECT_EQ(averaged.base_queries, 2 * plain.base_queries);
  EXPECT_EQ(averaged.dense_queries, 2 * plain.dense_queries);
  auto set_by_cleanup = [](float v) { return v == 1.f || v == 0.04f; };
  int64_t compared = 0, differs = 0;
  double worst = 0;
  for (int i = 1; i < R; ++i)
    for (int j = 0; j < R; ++j)
      for (int k = 0; k < R; ++k) {
        const float a = plain.sdf.at(i, j, k), b = mirrored.sdf.at(R - i, j, k), got = averaged.sdf.at(i, j, k);
        if (set_by_cleanup(a) || set_by_cleanup(b) || set_by_cleanup(got)) continue;
        ++compared;
        worst = std::max(worst, double(std::abs(got - 0.5f * (a + b))));
        if (std::abs(a - b) > 1e-3f) ++differs;
      }
  EXPECT_GT(compared, R * R * R / 10) << "too few nodes outside the clean-up to compare";
  EXPECT_LT(worst, 1e-5);
  EXPECT_GT(differs, compared / 10) << "the image and its mirror give the same field: the test proves nothing";

  o.use_normals = true;
  o.keep_grid = false;
  o.flip_average = false;
  const re::Reconstruction n_plain = rec.reconstruct(image, parsing, o), n_mirrored = rec.reconstruct(image_m, parsing_m, o);
  o.flip_average = true;
  const re::Reconstruction n_averaged = rec.reconstruct(image, parsing, o);
  ASSERT_TRUE(n_averaged.used_normals);
  const at::Tensor sign = at::tensor({-1.f, 1.f, 1.f}).view({1, 3, 1, 1});
  for (auto [own, mirror, got] : {std::tuple{&n_plain.normal_front, &n_mirrored.normal_front, &n_averaged.normal_front},
                                  std::tuple{&n_plain.normal_back, &n_mirrored.normal_back, &n_averaged.normal_back}}) {
    const at::Tensor mean = (*own + mirror->flip({3}) * sign) * 0.5;
    const at::Tensor want = mean / at::linalg_vector_norm(mean, 2, {1}, true).clamp_min(1e-6);
    ASSERT_EQ(got->sizes(), want.sizes());
    EXPECT_LT((*got - want).abs().max().item<double>(), 1e-5);
    EXPECT_LT((at::linalg_vector_norm(*got, 2, {1}) - 1).abs().max().item<double>(), 1e-5);
  }
}

// model.carving.residual: carving with the uncarved surface's own normal
// maps (rendered as the data's are) subtracts them to nothing, so the surface
// stays exactly where it is; the paper's additive carving moves it.
TEST(Reconstructor, ResidualCarvingWithTheSurfacesOwnNormalsLeavesItInPlace) {
  Fixture& f = fixture();
  const std::string residual = f.dir.path("bundle_residual");
  fs::remove_all(residual);
  fs::copy(f.bundle, residual);
  std::string yaml = rafare::read_file(residual + "/model.yaml");
  const auto at = yaml.find("residual: false");
  ASSERT_NE(at, std::string::npos) << "the exported model.yaml names model.carving.residual";
  yaml.replace(at, 15, "residual: true");
  rafare::write_file_atomically(residual + "/model.yaml", yaml);
  re::Reconstructor additive(f.bundle), subtractive(residual);
  const cv::Mat image = cv::imread(f.image, cv::IMREAD_COLOR), parsing = cv::imread(f.parsing, cv::IMREAD_UNCHANGED);
  re::ReconstructOptions o;
  o.resolution = 48;
  o.coarse_to_fine = false;  // the same nodes with and without carving
  o.use_normals = false;
  const re::Reconstruction uncarved = additive.reconstruct(image, parsing, o);
  // Untrained networks: see StageMeshesAreTheLevelsSwitchedOff.
  if (uncarved.mesh.num_faces() == 0) GTEST_SKIP() << "no f_base + f_fine surface to carve";
  const rafare::render::RenderOutputs seen =
      rafare::render::render(uncarved.mesh, rafare::render::OrthographicCamera(128, 128));
  o.use_normals = true;
  o.normal_front = rafare::decode_normal_map(seen.normal_front).unsqueeze(0);
  o.normal_back = rafare::decode_normal_map(seen.normal_back).unsqueeze(0);
  const re::Reconstruction kept = subtractive.reconstruct(image, parsing, o);
  ASSERT_TRUE(kept.used_normals);
  EXPECT_EQ(kept.mesh.vertices, uncarved.mesh.vertices);
  EXPECT_EQ(kept.mesh.faces, uncarved.mesh.faces);
  const re::Reconstruction moved = additive.reconstruct(image, parsing, o);
  EXPECT_EQ(moved.mesh.faces.size() == uncarved.mesh.faces.size() && moved.mesh.vertices == uncarved.mesh.vertices,
            false)
      << "the additive carving left the surface unchanged: the test proves nothing";
}

// evaluate --stages: rows for f_base and f_base + f_fine beside the full model.
TEST(ReconstructCli, EvaluateStagesAddsARowPerLevel) {
  Fixture& f = fixture();
  const std::string out_dir = f.dir.path("eval_stages");
  ASSERT_TRUE(evaluate_fixture_bundle(out_dir, "--stages"));
  const std::string csv = rafare::read_file(out_dir + "/summary.csv");
  for (const char* row : {"\nrafare f_base,", "\nrafare f_base + f_fine,", "\nrafare,", "\nmean shape,"})
    EXPECT_NE(csv.find(row), std::string::npos) << row << "\n" << csv;
  EXPECT_TRUE(fs::is_directory(out_dir + "/pred/" + "rafare_f_base"));

  // tools/summary_value.sh (demo.sh's and ablation.sh's reader) finds a cell
  // by row and column name, and it is the mean of results.csv's successful
  // rows for that method (to results.csv's own 4 decimals).
  const std::string tool = std::string(RAFARE_SOURCE_DIR) + "/tools/summary_value.sh " + out_dir + "/summary.csv ";
  std::ifstream results(out_dir + "/results.csv");
  std::string line;
  std::getline(results, line);
  ASSERT_EQ(line.rfind("method,id,bin,yaw,success,cd_mm,", 0), 0u) << line;
  for (const std::string method : {"rafare f_base", "rafare", "mean shape"}) {
    double sum = 0;
    int n = 0;
    std::ifstream rs(out_dir + "/results.csv");
    std::getline(rs, line);
    while (std::getline(rs, line)) {
      std::vector<std::string> cols;
      std::stringstream ss(line);
      for (std::string c; std::getline(ss, c, ',');) cols.push_back(c);
      if (cols.size() > 5 && cols[0] == method && cols[4] == "1") sum += std::stod(cols[5]), ++n;
    }
    int status = 0;
    const std::string v = run_command(tool + "'" + method + "' 'all CD/mm'", &status);
    ASSERT_EQ(status, 0) << v;
    if (n == 0) {
      EXPECT_EQ(v, "-\n") << method;
      continue;
    }
    EXPECT_NEAR(std::stod(v), sum / n, 5e-5) << method << ": " << v;
    EXPECT_EQ(v.size(), v.find('.') + 8) << "six decimals and a newline: " << v;
  }
  int status = 0;
  expect_mentions(run_command(tool + "rafare 'all CD/cm'", &status), {"summary.csv", "no column \"all CD/cm\""});
  EXPECT_NE(status, 0);
  expect_mentions(run_command(tool + "'rafare f_nothing' 'all CD/mm'", &status),
                  {"summary.csv", "no row for method \"rafare f_nothing\""});
  EXPECT_NE(status, 0);
}

// evaluate --model writes the normal nets' maps beside each mesh
// (<id>.normal_front.png, .normal_back.png, the dataset's 8-bit code, 0
// outside the face mask), and they are what normals_rafare.csv measured: the
// mean angle to the sample's own map, recomputed from the PNGs, agrees within
// the 8-bit code's rounding (0.05 degree).
TEST(ReconstructCli, EvaluateWritesTheNormalMapsItMeasured) {
  Fixture& f = fixture();
  const std::string out_dir = f.dir.path("eval_normal_maps");
  ASSERT_TRUE(evaluate_fixture_bundle(out_dir, "--no-report"));
  std::ifstream csv(out_dir + "/normals_rafare.csv");
  std::string line;
  std::getline(csv, line);
  ASSERT_EQ(line, "id,front_deg,back_deg");
  int rows = 0;
  while (std::getline(csv, line)) {
    const std::string id = line.substr(0, line.find(','));
    const double front_deg = std::stod(line.substr(id.size() + 1));
    const std::string stem = out_dir + "/pred/rafare/" + id;
    ASSERT_TRUE(fs::exists(stem + ".normal_back.png")) << stem;
    const cv::Mat pred = cv::imread(stem + ".normal_front.png", cv::IMREAD_COLOR);
    const cv::Mat gt = cv::imread(f.dataset + "/samples/" + id + "/normal_front.png", cv::IMREAD_COLOR);
    ASSERT_EQ(pred.size(), gt.size()) << "the bundle's normal maps are at the data's 128 px";
    double sum = 0;
    int n = 0;
    for (int y = 0; y < pred.rows; ++y)
      for (int x = 0; x < pred.cols; ++x) {
        const auto p = rafare::render::decode_normal(pred.at<cv::Vec3b>(y, x));
        const auto g = rafare::render::decode_normal(gt.at<cv::Vec3b>(y, x));
        if (pred.at<cv::Vec3b>(y, x) == cv::Vec3b(0, 0, 0) || g.norm() <= 0.5) continue;
        sum += std::acos(std::clamp(p.normalized().dot(g.normalized()), -1.0, 1.0)) * 180.0 / M_PI;
        ++n;
      }
    ASSERT_GT(n, 100) << id << ": no face pixels in the written map";
    EXPECT_NEAR(sum / n, front_deg, 0.05) << id;  // measured 0.0002 deg
    ++rows;
  }
  std::ifstream split(f.dataset + "/splits/test.txt");
  int ids = 0;
  for (std::string id; split >> id;) ++ids;
  EXPECT_EQ(rows, ids);
  EXPECT_GE(rows, 1);
}

TEST(Reconstructor, BadBundleAndInputAreErrors) {
  Fixture& f = fixture();
  expect_mentions(error_of([&] { re::Reconstructor("/nonexistent/bundle"); }), {"/nonexistent/bundle"});
  TempDir empty("rafare_empty_bundle");
  empty.write("model.yaml", rafare::testing::kTinyModelYaml);
  expect_mentions(error_of([&] { re::Reconstructor(empty.root().string()); }), {"base.pth"});
  re::Reconstructor rec(f.bundle);
  const cv::Mat small(64, 64, CV_8UC3, cv::Scalar::all(0)), labels(64, 64, CV_8UC1, cv::Scalar::all(0));
  expect_mentions(error_of([&] { rec.reconstruct(small, labels); }), {"64x64", "128"});
  const cv::Mat bad(128, 128, CV_8UC1, cv::Scalar::all(40)), image(128, 128, CV_8UC3, cv::Scalar::all(0));
  expect_mentions(error_of([&] { rec.reconstruct(image, bad); }), {"label 40"});
}

// A model trained here as the demo trains f_base (a truncated SDF, far points
// in the face columns; an untrained net's SDF has no clean surface): coarse to
// fine gives the dense grid's mesh (Chamfer below 0.02 mm) with at least 10x
// fewer queries. RAFARE_TEST_BUNDLE=DIR RAFARE_TEST_IMAGE=I.png
// RAFARE_TEST_PARSING=P.png [RAFARE_TEST_MM=mm per cube unit] run it on
// another bundle instead (tools/bench_reconstruct.sh: the demo's model).
TEST(Reconstructor, TrainedBundleCoarseToFineMatchesDense) {
  TempDir dir("rafare_trained_bundle");
  std::string bundle, image_path, parsing_path;
  double mm_per_unit = 125;
  const char* given = std::getenv("RAFARE_TEST_BUNDLE");
  if (given) {
    const char* image = std::getenv("RAFARE_TEST_IMAGE");
    const char* parsing = std::getenv("RAFARE_TEST_PARSING");
    ASSERT_TRUE(image && parsing) << "RAFARE_TEST_BUNDLE needs RAFARE_TEST_IMAGE and RAFARE_TEST_PARSING";
    bundle = given, image_path = image, parsing_path = parsing;
    if (const char* mm = std::getenv("RAFARE_TEST_MM")) mm_per_unit = std::atof(mm);
  } else {
    bundle = rafare::testing::trained_base_bundle(dir);
    const std::string data = dir.path("data");
    const std::string sample = data + "/samples/" + rafare::dataset::sample_id(11);  // a test-split image
    image_path = sample + "/image.png", parsing_path = sample + "/parsing.png";
    mm_per_unit = nlohmann::json::parse(rafare::read_file(sample + "/meta.json"))["mm_per_unit"].get<double>();
  }
  const char* res = std::getenv("RAFARE_TEST_RESOLUTION");
  re::Reconstructor rec(bundle);
  cv::Mat image = cv::imread(image_path, cv::IMREAD_COLOR), parsing = cv::imread(parsing_path, cv::IMREAD_UNCHANGED);
  ASSERT_FALSE(image.empty() || parsing.empty()) << image_path << ", " << parsing_path;
  if (image.cols != rec.input_resolution()) {  // a dataset's 512 px image for a 256 px model, as the CLI resizes
    image = rafare::render::resize_square(image, rec.input_resolution(), rafare::render::ResizeMode::kImage);
    parsing = rafare::render::resize_square(parsing, rec.input_resolution(), rafare::render::ResizeMode::kLabels);
  }
  re::ReconstructOptions o;
  o.resolution = res ? std::atoi(res) : 256;
  if (const char* m = std::getenv("RAFARE_TEST_MARGIN")) o.margin_voxels = std::atof(m);
  o.coarse_to_fine = false;
  const re::Reconstruction dense = rec.reconstruct(image, parsing, o);
  o.coarse_to_fine = true;
  const re::Reconstruction c2f = rec.reconstruct(image, parsing, o);
  const double cd_mm = re::chamfer_distance(dense.mesh, c2f.mesh) * mm_per_unit;
  const double ratio = double(dense.base_queries + dense.fine_queries) / double(c2f.base_queries + c2f.fine_queries);
  for (const auto* r : {&dense, &c2f})
    std::printf("%s: %zu faces, queries base %lld fine %lld, encoders %.2f s queries %.2f s compose %.2f s carving "
                "%.2f s meshing %.2f s total %.2f s\n",
                r == &dense ? "dense" : "coarse to fine", r->mesh.num_faces(), (long long)r->base_queries,
                (long long)r->fine_queries, r->timing.encoders, r->timing.queries, r->timing.compose,
                r->timing.carving, r->timing.meshing, r->timing.total);
  std::printf("R = %d: chamfer %.4f mm, %.2fx fewer queries\n", o.resolution, cd_mm, ratio);
  EXPECT_GT(dense.mesh.num_faces(), 1000u);
  EXPECT_LT(cd_mm, 0.02);
  // docs/reconstruction.md prints 14.0x for the model trained here (14.03x on
  // 2026-12-22): at least what rounds to it. A given bundle: the 10x target.
  if (o.resolution >= 256) EXPECT_GE(ratio, given ? 10.0 : 13.95);
}

TEST(ReconstructCli, MissingParsingIsAClearError) {
  Fixture& f = fixture();
  int status = 0;
  const std::string out = run_command(rafare_bin() + " reconstruct --model " + f.bundle + " --image " + f.image +
                                          " --out " + f.dir.path("x.obj"),
                                      &status);
  EXPECT_NE(status, 0) << out;
  expect_mentions(out, {"--parsing or --parser is required", "parsing network checkpoint"});
  EXPECT_FALSE(fs::exists(f.dir.path("x.obj")));
}

// With a parsing network the image alone suffices; a network of another
// task is refused by name.
TEST(ReconstructCli, AParsingNetworkReplacesTheParsingMap) {
  Fixture& f = fixture();
  int status = 0;
  std::string out = run_command(rafare_bin() + " train-synth --task parsing --data " + f.dataset + " --work-dir " +
                                    f.dir.path("parser") + " --iters 2 --batch 2 --resolution 64",
                                &status);
  ASSERT_EQ(status, 0) << out;
  const std::string mesh = f.dir.path("parsed.ply");
  out = run_command(rafare_bin() + " reconstruct --model " + f.bundle + " --image " + f.image + " --parser " +
                        f.dir.path("parser") + " --out " + mesh + " --resolution 32",
                    &status);
  EXPECT_EQ(status, 0) << out;
  EXPECT_TRUE(fs::exists(mesh)) << out;
  out = run_command(rafare_bin() + " train-synth --task complement --data " + f.dataset + " --work-dir " +
                        f.dir.path("complement") + " --iters 1 --batch 1 --resolution 64 --ngf 4 --n-blocks 0",
                    &status);
  ASSERT_EQ(status, 0) << out;
  out = run_command(rafare_bin() + " reconstruct --model " + f.bundle + " --image " + f.image + " --parser " +
                        f.dir.path("complement") + " --out " + f.dir.path("y.ply"),
                    &status);
  EXPECT_NE(status, 0);
  expect_mentions(out, {"complement network", "expected a parsing network"});
  EXPECT_FALSE(fs::exists(f.dir.path("y.ply")));
}

TEST(ReconstructCli, EndToEndWritesMeshesAndTimings) {
  Fixture& f = fixture();
  int status = 0;
  const std::string mesh = f.dir.path("one.ply");
  std::string out = run_command(rafare_bin() + " --threads 2 reconstruct --model " + f.bundle + " --image " + f.image +
                                    " --parsing " + f.parsing + " --out " + mesh + " --resolution 64",
                                &status);
  EXPECT_EQ(status, 0) << out;
  expect_mentions(out, {"encoders", "queries", "carving", "meshing", "fewer"});
  ASSERT_TRUE(fs::exists(mesh)) << out;
  rafare::geometry::read_mesh(mesh);

  // --flip-average reaches the reconstructor: the mesh is the mirror-averaged one.
  const std::string flipped = f.dir.path("flipped.ply");
  out = run_command(rafare_bin() + " --threads 2 reconstruct --model " + f.bundle + " --image " + f.image +
                        " --parsing " + f.parsing + " --out " + flipped + " --resolution 64 --flip-average",
                    &status);
  EXPECT_EQ(status, 0) << out;
  {
    re::Reconstructor rec(f.bundle);
    const cv::Mat image = cv::imread(f.image, cv::IMREAD_COLOR), parsing = cv::imread(f.parsing, cv::IMREAD_UNCHANGED);
    re::ReconstructOptions o;
    o.resolution = 64;
    const size_t plain_faces = rec.reconstruct(image, parsing, o).mesh.num_faces();
    o.flip_average = true;
    const size_t flip_faces = rec.reconstruct(image, parsing, o).mesh.num_faces();
    EXPECT_EQ(rafare::geometry::read_mesh(flipped).num_faces(), flip_faces);
    EXPECT_EQ(rafare::geometry::read_mesh(mesh).num_faces(), plain_faces);
    EXPECT_NE(flip_faces, plain_faces) << "the mirror-averaged mesh has as many faces as the plain one: the check "
                                          "proves nothing";
  }

  // --list, one good line and one with a missing image: the good one is written.
  const std::string list = f.dir.write("jobs.txt", f.image + " " + f.parsing + " " + f.dir.path("a.obj") +
                                                       "\n# comment\n/nonexistent.png " + f.parsing + " " +
                                                       f.dir.path("b.obj") + "\n");
  out = run_command(rafare_bin() + " reconstruct --model " + f.bundle + " --list " + list +
                        " --resolution 32 --dense --no-normals",
                    &status);
  EXPECT_NE(status, 0) << out;
  expect_mentions(out, {"1 of 2 reconstructed", "/nonexistent.png"});
  EXPECT_TRUE(fs::exists(f.dir.path("a.obj")));
  EXPECT_FALSE(fs::exists(f.dir.path("b.obj")));
}

}  // namespace

namespace {

// --video's own refusals (the library's are in test_video_reconstruction).
TEST(ReconstructCli, VideoNeedsAParserAnOutputFolderAndNoImage) {
  Fixture& f = fixture();
  int status = 0;
  std::string out = run_command(rafare_bin() + " reconstruct --model " + f.bundle + " --video clip.mp4 --out " +
                                    f.dir.path("v"),
                                &status);
  EXPECT_NE(status, 0);
  expect_mentions(out, {"--video needs --parser"});
  out = run_command(rafare_bin() + " reconstruct --model " + f.bundle + " --video clip.mp4 --image " + f.image +
                        " --out " + f.dir.path("v"),
                    &status);
  EXPECT_NE(status, 0);
  expect_mentions(out, {"--video 'clip.mp4' replaces --image"});
  out = run_command(rafare_bin() + " reconstruct --model " + f.bundle + " --image " + f.image + " --parsing " +
                        f.parsing + " --detect --detector /nonexistent.onnx --out " + f.dir.path("d.obj"),
                    &status);
  EXPECT_NE(status, 0);
  expect_mentions(out, {"/nonexistent.onnx", "tools/setup.sh"});
  EXPECT_FALSE(fs::exists(f.dir.path("d.obj")));
  EXPECT_FALSE(fs::exists(f.dir.path("v")));
}

}  // namespace

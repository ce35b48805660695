// The `rafare` program end to end: each command on real files, and bad input
// giving a message that names the culprit, a non-zero exit and no output file.
#include <gtest/gtest.h>
#include <unistd.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <sstream>

#include "rafare/benchmark/cube_placement.h"
#include "rafare/core/npy.h"
#include "rafare/geometry/grid.h"
#include "rafare/geometry/mesh_io.h"

namespace fs = std::filesystem;
using namespace rafare;

namespace {

struct Result {
  int status;
  std::string output;  // stdout and stderr
};

// A shell command line, its stdout (and whatever it redirects there).
Result run_in_shell(const std::string& cmd) {
  Result r{0, ""};
  FILE* p = popen(cmd.c_str(), "r");
  std::array<char, 4096> buf;
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), p)) > 0) r.output.append(buf.data(), n);
  r.status = pclose(p);
  return r;
}

Result run(const std::string& args) { return run_in_shell(std::string(RAFARE_BINARY_DIR) + "/bin/rafare " + args + " 2>&1"); }

fs::path temp(const std::string& name) {
  fs::path p = fs::temp_directory_path() / ("rafare_cli_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(p);
  fs::create_directories(p);
  return p;
}

// An axis-aligned cube [-0.5, 0.5]^3 as 12 outward triangles.
geometry::TriangleMesh cube() {
  geometry::TriangleMesh m;
  for (int i = 0; i < 8; ++i) m.vertices.emplace_back(i & 1 ? 0.5 : -0.5, i & 2 ? 0.5 : -0.5, i & 4 ? 0.5 : -0.5);
  const int f[12][3] = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                        {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
  for (auto& t : f) m.faces.emplace_back(t[0], t[1], t[2]);
  return m;
}

}  // namespace

TEST(Cli, SdfAtPointsAndOnAGridThenMeshRoundTrip) {
  const fs::path d = temp("sdf");
  geometry::write_obj((d / "cube.obj").string(), cube());
  ASSERT_TRUE(geometry::is_watertight_and_oriented(geometry::read_obj((d / "cube.obj").string())));
  const std::vector<float> pts{0, 0, 0, 0.9f, 0, 0, 0.5f, 0.5f, 0.5f, 0.8f, 0.9f, 0};
  write_npy<float>((d / "p.npy").string(), pts, {4, 3});
  auto r = run("sdf --mesh " + (d / "cube.obj").string() + " --points " + (d / "p.npy").string() + " --out " +
               (d / "d.npy").string());
  ASSERT_EQ(r.status, 0) << r.output;
  auto v = read_npy_as<float>((d / "d.npy").string(), nullptr, {4});
  EXPECT_NEAR(v[0], -0.5f, 1e-6);
  EXPECT_NEAR(v[1], 0.4f, 1e-6);
  EXPECT_NEAR(v[2], 0.0f, 1e-6);
  EXPECT_NEAR(v[3], std::sqrt(0.3f * 0.3f + 0.4f * 0.4f), 1e-6);

  r = run("sdf --mesh " + (d / "cube.obj").string() + " --grid 32 --out " + (d / "g.npy").string());
  ASSERT_EQ(r.status, 0) << r.output;
  const auto g = geometry::read_grid((d / "g.npy").string());
  EXPECT_EQ(g.resolution, 32);
  EXPECT_NEAR(g.at(16, 16, 16), -0.5f, 1e-6);  // node 16 is the origin

  r = run("mesh --grid " + (d / "g.npy").string() + " --out " + (d / "m.ply").string());
  ASSERT_EQ(r.status, 0) << r.output;
  const auto m = geometry::read_mesh((d / "m.ply").string());
  EXPECT_TRUE(geometry::is_watertight_and_oriented(m));
  Eigen::Vector3d lo, hi;
  geometry::bounds(m, &lo, &hi);
  EXPECT_NEAR(lo.x(), -0.5, 1e-5);
  EXPECT_NEAR(hi.y(), 0.5, 1e-5);
  fs::remove_all(d);
}

TEST(Cli, BadInputNamesTheCulpritAndWritesNothing) {
  const fs::path d = temp("bad");
  auto r = run("sdf --mesh " + (d / "missing.obj").string() + " --grid 8 --out " + (d / "g.npy").string());
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.output.find("missing.obj"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(d / "g.npy"));

  std::vector<float> wrong(8, 0.f);
  write_npy<float>((d / "p.npy").string(), wrong, {2, 4});
  geometry::write_obj((d / "cube.obj").string(), cube());
  r = run("sdf --mesh " + (d / "cube.obj").string() + " --points " + (d / "p.npy").string() + " --out " +
          (d / "d.npy").string());
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.output.find("p.npy"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("[2, 4]"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(d / "d.npy"));

  r = run("mesh --grid " + (d / "p.npy").string() + " --out " + (d / "m.stl").string());
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.output.find(".ply or .obj"), std::string::npos) << r.output;

  r = run("nonsense");
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.output.find("make-dataset"), std::string::npos) << "lists the valid commands: " << r.output;

  r = run("make-dataset --out " + (d / "ds").string() + " --count 0");
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.output.find("--count 0"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(d / "ds" / "dataset.yaml"));
  fs::remove_all(d);
}

TEST(Cli, ConfigPrintsTheResolvedConfigAndRejectsTypos) {
  const fs::path d = temp("config");
  {
    std::ofstream(d / "base.yaml") << "data:\n  points_per_item: 1000\n";
    std::ofstream(d / "child.yaml") << "_base_: base.yaml\ndata:\n  num_workers: 0\n";
  }
  auto r = run("config --print " + (d / "child.yaml").string() + " data.resolution=128");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("points_per_item: 1000"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("num_workers: 0"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("resolution: 128"), std::string::npos) << r.output;
  r = run("config --print " + (d / "child.yaml").string() + " data.points_per_iten=5");
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.output.find("data.points_per_item"), std::string::npos) << "suggests the key: " << r.output;
  fs::remove_all(d);
}

TEST(Cli, RenderWritesEveryMap) {
  const fs::path d = temp("render");
  geometry::write_obj((d / "cube.obj").string(), cube());
  auto r = run("render --mesh " + (d / "cube.obj").string() + " --yaw 30 --pitch 10 --resolution 64 --out " +
               (d / "out").string());
  ASSERT_EQ(r.status, 0) << r.output;
  for (const char* f : {"image.png", "depth.npy", "normal_front.png", "normal_back.png", "parsing.png", "mask.png"})
    EXPECT_TRUE(fs::exists(d / "out" / f)) << f;
  fs::remove_all(d);
}

namespace {

// A small geodesic-ish sphere (an octahedron subdivided and projected), radius r.
geometry::TriangleMesh small_sphere(double r, const Eigen::Vector3d& c = Eigen::Vector3d::Zero()) {
  geometry::TriangleMesh m;
  const int n = 12;  // UV sphere: n stacks, 2n slices
  for (int i = 0; i <= n; ++i)
    for (int j = 0; j < 2 * n; ++j) {
      const double th = M_PI * i / n, ph = M_PI * j / n;
      m.vertices.emplace_back(c + r * Eigen::Vector3d(std::sin(th) * std::sin(ph), std::cos(th),
                                                      std::sin(th) * std::cos(ph)));
    }
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < 2 * n; ++j) {
      const int a = i * 2 * n + j, b = i * 2 * n + (j + 1) % (2 * n), cc = a + 2 * n, d = b + 2 * n;
      if (i > 0) m.faces.emplace_back(a, cc, b);
      if (i < n - 1) m.faces.emplace_back(b, cc, d);
    }
  return geometry::remove_unreferenced_vertices(m);
}

std::string read_text(const fs::path& p) {
  std::ifstream f(p);
  return std::string(std::istreambuf_iterator<char>(f), {});
}

}  // namespace

// The embedded layout with predicted meshes: a perfect one, one moved in depth
// (the alignment removes it), a missing one and an unreadable one.
TEST(Cli, EvaluateADatasetSplitFromPredictedMeshes) {
  const fs::path d = temp("evaluate");
  auto r = run("make-dataset --out " + (d / "ds").string() +
               " --count 4 --resolution 64 --grid 64 --points 1000 --seed 3 --jobs 2");
  ASSERT_EQ(r.status, 0) << r.output;
  std::string all;
  for (int i = 0; i < 4; ++i) all += "00000" + std::to_string(i) + "\n";
  std::ofstream(d / "ds" / "splits" / "all.txt") << all;
  fs::create_directories(d / "pred");
  fs::copy_file(d / "ds" / "samples" / "000000" / "mesh.obj", d / "pred" / "000000.obj");
  geometry::TriangleMesh moved = geometry::read_obj((d / "ds" / "samples" / "000001" / "mesh.obj").string());
  for (auto& v : moved.vertices) v.z() -= 0.05;
  geometry::write_ply((d / "pred" / "000001.ply").string(), moved);
  std::ofstream(d / "pred" / "000003.obj") << "v 1 2\nf 1 2 9\n";
  r = run("evaluate --dataset " + (d / "ds").string() + " --split all --pred " + (d / "pred").string() +
          " --method mine --out " + (d / "eval").string());
  ASSERT_EQ(r.status, 0) << r.output;
  const std::string csv = read_text(d / "eval" / "results.csv");
  // Perfect and depth-shifted predictions: CD 0 (to float), CR 100.
  EXPECT_NE(csv.find("mine,000000,"), std::string::npos) << csv;
  std::istringstream lines(csv);
  std::string line;
  int perfect = 0, failed = 0, baseline = 0;
  while (std::getline(lines, line)) {
    if (line.rfind("mine,000000,", 0) == 0 || line.rfind("mine,000001,", 0) == 0) {
      EXPECT_NE(line.find(",1,0.0000,"), std::string::npos) << line;  // success, CD 0.0000 mm
      EXPECT_NE(line.find(",100.000,"), std::string::npos) << line;
      ++perfect;
    }
    if (line.rfind("mine,000002,", 0) == 0 || line.rfind("mine,000003,", 0) == 0) {
      EXPECT_NE(line.find(",0,-,-,-,"), std::string::npos) << line;
      ++failed;
    }
    if (line.rfind("mean shape,", 0) == 0) {
      EXPECT_NE(line.find(",1,"), std::string::npos) << line;
      ++baseline;
    }
  }
  EXPECT_EQ(perfect, 2);
  EXPECT_EQ(failed, 2);
  EXPECT_EQ(baseline, 4);
  EXPECT_NE(csv.find("no prediction"), std::string::npos) << csv;
  EXPECT_NE(csv.find("prediction not loaded"), std::string::npos) << csv;
  const std::string md = read_text(d / "eval" / "summary.md");
  EXPECT_NE(md.find("| mine |"), std::string::npos) << md;
  EXPECT_NE(md.find(" 50.0 |\n"), std::string::npos) << "Succ. of mine: " << md;
  EXPECT_NE(md.find(" 100.0 |\n"), std::string::npos) << "Succ. of the baseline: " << md;
  EXPECT_NE(read_text(d / "eval" / "summary.tex").find("\\toprule"), std::string::npos);
  EXPECT_TRUE(fs::is_regular_file(d / "eval" / "heatmaps" / "mine" / "000000.ply"));
  EXPECT_FALSE(fs::exists(d / "eval" / "heatmaps" / "mine" / "000002.ply"));
  EXPECT_TRUE(fs::is_regular_file(d / "eval" / "heatmaps" / "mean_shape" / "000002.ply"));
  EXPECT_TRUE(fs::is_regular_file(d / "eval" / "baseline" / "000003.obj"));
  const geometry::TriangleMesh heat =
      geometry::read_mesh((d / "eval" / "heatmaps" / "mean_shape" / "000002.ply").string());
  EXPECT_EQ(heat.colors.size(), heat.vertices.size());
  EXPECT_GT(heat.faces.size(), 100u);
  // Renders: input, ground truth, mine, mean shape; 256 px panels.
  const cv::Mat render = cv::imread((d / "eval" / "renders" / "000001.png").string());
  EXPECT_EQ(render.cols, 4 * 256);
  EXPECT_EQ(render.rows, 256);
  // report.html's panels: the heatmap is the prediction's face region moved
  // back into the image's frame, so it covers only pixels the shaded
  // prediction covers (a heat panel drawn in another frame would not).
  for (const char* id : {"000000", "000001"}) {
    const cv::Mat shaded = cv::imread((d / "eval" / "renders" / id / "mine.png").string());
    const cv::Mat heat = cv::imread((d / "eval" / "renders" / id / "mine_heat.png").string());
    ASSERT_FALSE(shaded.empty() || heat.empty()) << id;
    int heat_px = 0, inside = 0;
    for (int y = 0; y < heat.rows; ++y)
      for (int x = 0; x < heat.cols; ++x) {
        const auto h = heat.at<cv::Vec3b>(y, x), a = shaded.at<cv::Vec3b>(y, x);
        if (h[0] >= 250 && h[1] >= 250 && h[2] >= 250) continue;  // white background
        ++heat_px;
        inside += !(a[0] >= 250 && a[1] >= 250 && a[2] >= 250);
      }
    EXPECT_GT(heat_px, 1000) << id;
    EXPECT_GE(inside, heat_px * 99 / 100) << id << ": " << inside << " of " << heat_px << " heat pixels on the face";
  }
  const std::string page = read_text(d / "eval" / "report.html");
  EXPECT_NE(page.find("<tr data-id=\"000003\""), std::string::npos);
  // Images are evaluated in parallel; one thread writes the same files, byte
  // for byte, and prints the same lines.
  const auto result_lines = [](const std::string& out) {
    std::istringstream in(out);
    std::string kept, l;
    while (std::getline(in, l))
      if (l.rfind("evaluate:", 0) != 0 && l.rfind("wrote ", 0) != 0) kept += l + "\n";
    return kept;
  };
  const Result serial = run("--threads 1 evaluate --dataset " + (d / "ds").string() + " --split all --pred " +
                            (d / "pred").string() + " --method mine --out " + (d / "eval1").string());
  ASSERT_EQ(serial.status, 0) << serial.output;
  EXPECT_EQ(result_lines(serial.output), result_lines(r.output));
  int files = 0;
  for (const auto& e : fs::recursive_directory_iterator(d / "eval")) {
    if (!e.is_regular_file()) continue;
    const fs::path rel = fs::relative(e.path(), d / "eval");
    EXPECT_EQ(read_text(d / "eval1" / rel), read_text(e.path())) << rel;
    ++files;
  }
  int files1 = 0;
  for (const auto& e : fs::recursive_directory_iterator(d / "eval1")) files1 += e.is_regular_file();
  EXPECT_EQ(files1, files);
  EXPECT_GT(files, 20);

  // Bad input names the culprit.
  r = run("evaluate --dataset " + (d / "ds").string() + " --split nope --pred " + (d / "pred").string() + " --out " +
          (d / "e2").string());
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.output.find("nope.txt"), std::string::npos) << r.output;
  r = run("evaluate --dataset " + (d / "ds").string() + " --out " + (d / "e2").string());
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.output.find("--model BUNDLE"), std::string::npos) << r.output;
  r = run("evaluate --benchmark facescape-mars --data " + d.string() + " --pred " + (d / "pred").string() +
          " --out " + (d / "e2").string());
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.output.find("facescape-wild or facescape-lab"), std::string::npos) << r.output;
  fs::remove_all(d);
}

// The FaceScape-wild layout of the benchmark repository, with its predef arrays.
TEST(Cli, EvaluateTheFaceScapeWildLayout) {
  const fs::path d = temp("wild");
  fs::create_directories(d / "bench" / "data" / "wild_gt_mesh");
  fs::create_directories(d / "bench" / "code" / "predef");
  fs::create_directories(d / "pred");
  const geometry::TriangleMesh gt = small_sphere(0.5, Eigen::Vector3d(0, 0, -3));
  for (int i = 0; i < 400; ++i) {
    char name[16];
    std::snprintf(name, sizeof name, "%03d.obj", i);
    geometry::write_obj((d / "bench" / "data" / "wild_gt_mesh" / name).string(), gt);
  }
  geometry::write_obj((d / "pred" / "000.obj").string(), gt);
  geometry::TriangleMesh bigger = small_sphere(0.55, Eigen::Vector3d(0, 0, -3));
  geometry::write_obj((d / "pred" / "001.obj").string(), bigger);
  std::vector<double> scales(400, 120.0), centres, rotations;
  for (int i = 0; i < 400; ++i) {
    centres.insert(centres.end(), {0.0, 0.0, -3.0});
    rotations.insert(rotations.end(), {1, 0, 0, 0, 1, 0, 0, 0, 1});
  }
  write_npy<double>((d / "bench" / "code" / "predef" / "wild_pupil_scales.npy").string(), scales, {400});
  write_npy<double>((d / "bench" / "code" / "predef" / "wild_head_centers.npy").string(), centres, {400, 3});
  auto r = run("evaluate --benchmark facescape-wild --data " + (d / "bench").string() + " --pred " +
               (d / "pred").string() + " --limit 4 --out " + (d / "eval").string());
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.output.find("wild_rotations.npy: missing file"), std::string::npos) << r.output;
  std::vector<float> rot32(rotations.begin(), rotations.end());
  write_npy<float>((d / "bench" / "code" / "predef" / "wild_rotations.npy").string(), rot32, {400, 3, 3});
  r = run("evaluate --benchmark facescape-wild --data " + (d / "bench").string() + " --pred " +
          (d / "pred").string() + " --limit 4 --out " + (d / "eval").string());
  ASSERT_EQ(r.status, 0) << r.output;
  const std::string csv = read_text(d / "eval" / "results.csv");
  EXPECT_NE(csv.find("pred,000,\xC2\xB1" "5\xC2\xB0,0.00,1,0.0000,"), std::string::npos) << csv;
  EXPECT_NE(csv.find("pred,002,\xC2\xB1" "5\xC2\xB0,0.00,0,"), std::string::npos) << csv;
  // Sphere radii 60 and 66 mm: after the depth alignment the front caps touch, so CD is below the 6 mm gap.
  EXPECT_NE(csv.find("pred,001,"), std::string::npos) << csv;
  const std::string md = read_text(d / "eval" / "summary.md");
  EXPECT_NE(md.find(" 50.0 |\n"), std::string::npos) << md;  // 2 of the 4 evaluated images have a mesh
  fs::remove_all(d);
}

// The FaceScape-lab layout (cameras as [K, Rt] JSON, per-focal-length head
// centres), read in the benchmark's camera frame and, with --pred-frame cube,
// as rafare's cube-frame output placed in each image's camera.
TEST(Cli, EvaluateTheFaceScapeLabLayout) {
  const fs::path d = temp("lab");
  const fs::path bench = d / "bench";
  for (const char* sub : {"data/lab_gt_mesh", "data/lab_cam", "code/predef"}) fs::create_directories(bench / sub);
  fs::create_directories(d / "pred_cam");
  fs::create_directories(d / "pred_cube");
  // A sphere of 1.5 pupil units about the origin; every camera puts it 10 units ahead.
  const geometry::TriangleMesh gt = small_sphere(1.5);
  char name[32];
  for (int s = 0; s < 20; ++s) {
    std::snprintf(name, sizeof name, "%02d.obj", s);
    geometry::write_obj((bench / "data/lab_gt_mesh" / name).string(), gt);
    for (int f = 0; f < 3; ++f)
      for (int v = 0; v < 11; ++v) {
        std::snprintf(name, sizeof name, "%02d_%d_%02d.json", s, f, v);
        std::ofstream((bench / "data/lab_cam" / name).string())
            << "[[[1200, 0, 256], [0, 1200, 256], [0, 0, 1]], [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 10]]]";
      }
  }
  std::vector<double> centres, rotations;
  for (int f = 0; f < 3; ++f) centres.insert(centres.end(), {0.0, 0.0, 628.5});
  for (int v = 0; v < 11; ++v) rotations.insert(rotations.end(), {1, 0, 0, 0, 1, 0, 0, 0, 1});
  write_npy<double>((bench / "code/predef/lab_head_centers.npy").string(), centres, {3, 3});
  write_npy<double>((bench / "code/predef/lab_rotations.npy").string(), rotations, {11, 3, 3});
  // 00_0_00 in the camera frame (pupil units); the same surface in the cube
  // frame of a 512 px reconstruction of the 512 x 512 photograph.
  geometry::TriangleMesh cam = gt, cube = gt;
  for (auto& p : cam.vertices) p += Eigen::Vector3d(0, 0, 10);
  benchmark::CubePlacement place;
  place.fx = place.fy = 1200;
  place.cx = place.cy = 256;
  place.image_width = place.image_height = 512;
  place.depth = 628.5;
  for (auto& p : cube.vertices) p = benchmark::camera_to_cube((p + Eigen::Vector3d(0, 0, 10)) * 62.85, place);
  geometry::write_obj((d / "pred_cam/00_0_00.obj").string(), cam);
  geometry::write_obj((d / "pred_cube/00_0_00.obj").string(), cube);
  auto cd_of = [](const std::string& csv, const std::string& row) {
    const size_t at = csv.find(row);
    if (at == std::string::npos) return -1.0;
    std::stringstream line(csv.substr(at, csv.find('\n', at) - at));
    std::string field;
    for (int i = 0; i < 6; ++i) std::getline(line, field, ',');  // method, id, bin, yaw, success, CD
    try {
      return std::stod(field);
    } catch (const std::exception&) {
      return std::nan("");
    }
  };
  const std::string common = "evaluate --benchmark facescape-lab --data " + bench.string() + " --limit 2 --no-renders";
  auto r = run(common + " --pred " + (d / "pred_cam").string() + " --out " + (d / "eval_cam").string());
  ASSERT_EQ(r.status, 0) << r.output;
  std::string csv = read_text(d / "eval_cam" / "results.csv");
  EXPECT_NEAR(cd_of(csv, "pred_cam,00_0_00,"), 0.0, 0.01) << csv;
  r = run(common + " --pred " + (d / "pred_cube").string() + " --pred-frame cube --out " + (d / "eval_cube").string());
  ASSERT_EQ(r.status, 0) << r.output;
  csv = read_text(d / "eval_cube" / "results.csv");
  EXPECT_NEAR(cd_of(csv, "pred_cube,00_0_00,"), 0.0, 0.01) << csv;
  // Read as if it were in the camera frame, the cube-frame mesh is far off.
  r = run(common + " --pred " + (d / "pred_cube").string() + " --out " + (d / "eval_wrong").string());
  ASSERT_EQ(r.status, 0) << r.output;
  const double wrong = cd_of(read_text(d / "eval_wrong" / "results.csv"), "pred_cube,00_0_00,");
  // docs/evaluation.md prints 819 mm.
  std::printf("cube-frame meshes read as camera-frame: CD %.1f mm\n", wrong);
  EXPECT_NEAR(wrong, 819.0, 5.0) << wrong << "\n" << read_text(d / "eval_wrong" / "results.csv");
  r = run(common + " --pred " + (d / "pred_cube").string() + " --pred-frame sideways --out " + (d / "e").string());
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.output.find("expected benchmark or cube"), std::string::npos) << r.output;
  r = run("evaluate --benchmark facescape-wild --data " + bench.string() + " --pred " + (d / "pred_cube").string() +
          " --pred-frame cube --out " + (d / "e").string());
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.output.find("needs --benchmark facescape-lab"), std::string::npos) << r.output;
  fs::remove_all(d);
}

// make-hosts, then synthesize: the pairs, the report, the debug images; a
// host set without parsing and no parsing network is refused up front.
TEST(Cli, MakeHostsThenSynthesize) {
  const fs::path d = temp("synth");
  auto r = run("make-hosts --out " + (d / "hosts").string() + " --count 3 --resolution 128 --textures 2");
  ASSERT_EQ(r.status, 0) << r.output;
  for (const char* f : {"hosts.yaml", "images/000002.png", "landmarks/000002.pts", "parsing/000002.png",
                        "textures/texture_001.png"})
    EXPECT_TRUE(fs::exists(d / "hosts" / f)) << f;
  const std::string args = " --hosts " + (d / "hosts/images").string() + " --landmarks " +
                           (d / "hosts/landmarks").string() + " --textures " + (d / "hosts/textures").string() +
                           " --resolution 96 --grid 32 --points 500 --out " + (d / "pairs").string();
  r = run("synthesize" + args);
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.output.find("--host-parsing"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(d / "pairs" / "dataset.yaml"));
  r = run("synthesize" + args + " --host-parsing " + (d / "hosts/parsing").string() + " --debug-dir " +
          (d / "debug").string());
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("made 3 of 3 pairs"), std::string::npos) << r.output;
  EXPECT_TRUE(fs::exists(d / "pairs/samples/000001/sdf_samples.npy"));
  EXPECT_TRUE(fs::exists(d / "pairs/synthesis_report.csv"));
  EXPECT_TRUE(fs::exists(d / "debug/000001_6_blended.png"));
  r = run("dataset-info " + (d / "pairs").string());
  EXPECT_EQ(r.status, 0) << r.output;
  r = run("make-hosts --out " + (d / "hosts").string() + " --count 3");
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.output.find("--overwrite"), std::string::npos) << r.output;
  fs::remove_all(d);
}

// fit-landmarks on the real photograph: the fitted head as a mesh and the pose as JSON.
TEST(Cli, FitLandmarksOnARealPhotograph) {
  const std::string photo = "/usr/lib/python3/dist-packages/skimage/data/astronaut.png";
  if (!fs::exists(photo)) GTEST_SKIP() << photo << " is missing (python3-skimage)";
  const fs::path d = temp("fit");
  auto r = run("fit-landmarks --landmarks " RAFARE_SOURCE_DIR "/datasets/hosts/astronaut.pts --image " + photo +
               " --out " + (d / "fit.obj").string() + " --json " + (d / "fit.json").string());
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_TRUE(fs::exists(d / "fit.obj"));
  const auto j = nlohmann::json::parse(std::ifstream((d / "fit.json").string()));
  EXPECT_LT(j["rms_px"].get<double>(), 4.0);
  EXPECT_LT(std::abs(j["yaw"].get<double>()), 15.0);
  r = run("fit-landmarks --landmarks " RAFARE_SOURCE_DIR "/datasets/hosts/astronaut.pts --size 100 --out " +
          (d / "bad.obj").string());
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.output.find("outside the 100x100 image"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(d / "bad.obj"));
  fs::remove_all(d);
}

namespace {

// Every file under `dir` with its bytes, by relative path.
std::map<std::string, std::string> folder_bytes(const fs::path& dir) {
  std::map<std::string, std::string> files;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file()) files[fs::relative(e.path(), dir).string()] = read_text(e.path());
  return files;
}

bool has_scratch_folder(const fs::path& dir) {
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().filename().string().rfind(".rafare_tmp_", 0) == 0) return true;
  return false;
}

}  // namespace

// A make-dataset that fails midway (the file size limit of `prlimit --fsize`
// gives EFBIG, as a full disk gives ENOSPC) names the file, and leaves the
// dataset it was to replace byte for byte and no scratch folder; a folder of
// other files is never replaced.
TEST(Cli, AMakeDatasetThatFailsMidwayLeavesTheEarlierDatasetIntact) {
  const fs::path d = temp("make_dataset_full");
  const std::string make = "make-dataset --out " + (d / "ds").string() +
                           " --count 3 --resolution 64 --grid 32 --points 500 --jobs 1 --seed ";
  auto r = run(make + "3");
  ASSERT_EQ(r.status, 0) << r.output;
  const auto before = folder_bytes(d / "ds");
  ASSERT_GT(before.size(), 10u);
  // 20 KB: more than the small files, less than a sample's SDF points.
  r = run_in_shell("prlimit --fsize=20000 " + std::string(RAFARE_BINARY_DIR) + "/bin/rafare " + make +
                   "4 --overwrite 2>&1");
  EXPECT_NE(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("File too large"), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("terminate called"), std::string::npos) << r.output;
  EXPECT_EQ(folder_bytes(d / "ds"), before) << "the earlier dataset changed";
  EXPECT_FALSE(has_scratch_folder(d)) << "a scratch folder was left in " << d;
  // With room, --overwrite replaces it whole (another seed, other bytes).
  r = run(make + "4 --overwrite");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(folder_bytes(d / "ds"), before);
  EXPECT_FALSE(has_scratch_folder(d));
  // A folder of other files is not a dataset to replace.
  fs::create_directories(d / "mine");
  std::ofstream(d / "mine" / "notes.txt") << "mine";
  r = run("make-dataset --out " + (d / "mine").string() + " --count 1 --resolution 64 --grid 32 --points 500");
  EXPECT_NE(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("'" + (d / "mine").string() + "' exists and holds other files and no dataset"),
            std::string::npos)
      << r.output;
  EXPECT_EQ(read_text(d / "mine" / "notes.txt"), "mine");
  fs::remove_all(d);
}

// make-clip: the clip, each frame's true crop and ground truth, clip.csv;
// and clean refusals.
TEST(Cli, MakeClipWritesAClipWithItsGroundTruth) {
  const fs::path d = temp("make_clip");
  auto r = run("make-clip --out " + (d / "clip").string() + " --frames 6 --seed 2 --fps 12");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("wrote 6 frames (160x128, 12 fps, codec "), std::string::npos) << r.output;
  cv::VideoCapture video((d / "clip/clip.mp4").string());
  ASSERT_TRUE(video.isOpened());
  EXPECT_EQ(video.get(cv::CAP_PROP_FRAME_COUNT), 6);
  EXPECT_NEAR(video.get(cv::CAP_PROP_FPS), 12, 1e-6);
  std::ifstream csv(d / "clip/clip.csv");
  std::string line;
  int rows = -1;
  while (std::getline(csv, line)) ++rows;
  EXPECT_EQ(rows, 6);
  for (const char* f : {"crops/00000.png", "crops/00005.png", "gt/00000.obj", "gt/00005.obj"})
    EXPECT_TRUE(fs::exists(d / "clip" / f)) << f;
  EXPECT_EQ(cv::imread((d / "clip/crops/00003.png").string()).size(), cv::Size(112, 112));
  // The head turns: the first and last ground truths differ; the crops are the head's image.
  const auto first = geometry::read_mesh((d / "clip/gt/00000.obj").string());
  const auto last = geometry::read_mesh((d / "clip/gt/00005.obj").string());
  ASSERT_EQ(first.num_vertices(), last.num_vertices());
  EXPECT_GT((first.vertices[0] - last.vertices[0]).norm(), 0.01);

  r = run("make-clip --out " + (d / "clip").string() + " --frames 2");
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.output.find("give --overwrite"), std::string::npos) << r.output;
  r = run("make-clip --out " + (d / "big").string() + " --frames 2 --head-pixels 200");
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.output.find("leaves the frame"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(d / "big"));

  // --lossless: clip.mkv, whose decoded frames hold each true crop exactly
  // (noise and all), so a noisy clip's figures cannot depend on the encoder.
  r = run("make-clip --out " + (d / "still").string() + " --frames 3 --still --noise 6 --lossless");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("codec FFV1"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(d / "still/clip.mp4"));
  cv::VideoCapture still((d / "still/clip.mkv").string());
  cv::Mat frame;
  for (int i = 0; i < 3; ++i) {
    ASSERT_TRUE(still.read(frame)) << "frame " << i;
    const cv::Mat crop = cv::imread((d / "still/crops" / ("0000" + std::to_string(i) + ".png")).string());
    cv::Mat sqdiff;
    cv::matchTemplate(frame, crop, sqdiff, cv::TM_SQDIFF);
    cv::Point at;
    cv::minMaxLoc(sqdiff, nullptr, nullptr, &at);  // where it is (the sum itself is in float)
    EXPECT_EQ(cv::norm(frame(cv::Rect(at, crop.size())), crop, cv::NORM_INF), 0)
        << "frame " << i << ": its true crop is not in the decoded frame bit for bit";
  }
  EXPECT_FALSE(still.read(frame));
  fs::remove_all(d);
}

// The `rafare` program end to end: each command on real files, and bad input
// giving a message that names the culprit, a non-zero exit and no output file.
#include <gtest/gtest.h>
#include <unistd.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>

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

Result run(const std::string& args) {
  const std::string cmd = std::string(RAFARE_BINARY_DIR) + "/bin/rafare " + args + " 2>&1";
  Result r{0, ""};
  FILE* p = popen(cmd.c_str(), "r");
  std::array<char, 4096> buf;
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), p)) > 0) r.output.append(buf.data(), n);
  r.status = pclose(p);
  return r;
}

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

// Marching cubes on analytic SDF grids (sphere, torus) and on random grids full
// of ambiguous cells: topology, accuracy, orientation, determinism.
#include "rafare/geometry/marching_cubes.h"

#include <gtest/gtest.h>
#include <omp.h>

#include <Eigen/Geometry>

#include <cmath>
#include <functional>
#include <limits>
#include <random>
#include <set>
#include <tuple>

#include "rafare/core/error.h"

using namespace rafare::geometry;

namespace {

Grid sample(int r, const std::function<double(const Eigen::Vector3d&)>& f) {
  Grid g(r, 0.f);
  for (int i = 0; i < r; ++i)
    for (int j = 0; j < r; ++j)
      for (int k = 0; k < r; ++k) g.at(i, j, k) = static_cast<float>(f(g.point(i, j, k)));
  return g;
}

const Eigen::Vector3d kCentre(0.031, -0.017, 0.009);  // off the nodes, so no symmetric ties

double sphere_sdf(const Eigen::Vector3d& p, double radius) { return (p - kCentre).norm() - radius; }

// Ring of radius a in the x-z plane around the y axis, tube radius b.
double torus_sdf(const Eigen::Vector3d& p, double a, double b) {
  const Eigen::Vector3d q = p - kCentre;
  const double ring = std::hypot(q.x(), q.z()) - a;
  return std::hypot(ring, q.y()) - b;
}

double signed_volume(const TriangleMesh& m) {
  double v = 0;
  for (const auto& f : m.faces) v += m.vertices[f[0]].dot(m.vertices[f[1]].cross(m.vertices[f[2]]));
  return v / 6;
}

// Grid edges whose two node values straddle the level (value < level is inside).
size_t crossing_edges(const Grid& g, float level) {
  const int r = g.resolution;
  size_t n = 0;
  for (int i = 0; i < r; ++i)
    for (int j = 0; j < r; ++j)
      for (int k = 0; k < r; ++k) {
        const bool in = g.at(i, j, k) < level;
        if (i + 1 < r && in != (g.at(i + 1, j, k) < level)) ++n;
        if (j + 1 < r && in != (g.at(i, j + 1, k) < level)) ++n;
        if (k + 1 < r && in != (g.at(i, j, k + 1) < level)) ++n;
      }
  return n;
}

// Uniform noise in [-1,1] inside, +1 (outside) on the border, so the surface is closed.
// `quantise` snaps values to {-1, 0, 1}: many exact ties with the level and between saddles.
Grid noise_grid(int r, unsigned seed, bool quantise = false) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  Grid g(r, 1.f);
  for (int i = 1; i + 1 < r; ++i)
    for (int j = 1; j + 1 < r; ++j)
      for (int k = 1; k + 1 < r; ++k) g.at(i, j, k) = quantise ? std::round(u(rng)) : u(rng);
  return g;
}

void expect_surface_close(const TriangleMesh& m, const std::function<double(const Eigen::Vector3d&)>& sdf, int r) {
  double worst = 0;
  for (const auto& v : m.vertices) worst = std::max(worst, std::abs(sdf(v)));
  EXPECT_LT(worst, 0.5 * 2.0 / r) << "a vertex lies more than half a voxel off the surface";
}

}  // namespace

class SphereTest : public ::testing::TestWithParam<int> {};

TEST_P(SphereTest, ClosedAccurateOutward) {
  const int r = GetParam();
  const double radius = 0.55;
  auto sdf = [&](const Eigen::Vector3d& p) { return sphere_sdf(p, radius); };
  const Grid g = sample(r, sdf);
  const TriangleMesh m = marching_cubes(g);
  m.validate("sphere");
  ASSERT_GT(m.num_faces(), 0u);
  EXPECT_TRUE(is_watertight_and_oriented(m));
  EXPECT_EQ(euler_characteristic(m), 2);
  const double area = 4 * M_PI * radius * radius;
  EXPECT_NEAR(surface_area(m) / area, 1.0, 0.01);
  expect_surface_close(m, sdf, r);
  const double volume = 4.0 / 3.0 * M_PI * radius * radius * radius;
  EXPECT_GT(signed_volume(m), 0) << "normals must point toward increasing value (outward)";
  EXPECT_NEAR(signed_volume(m) / volume, 1.0, 0.01);
  // Welded: exactly one vertex per crossing edge, none duplicated.
  EXPECT_EQ(m.num_vertices(), crossing_edges(g, 0.f));
  std::set<std::tuple<double, double, double>> unique;
  for (const auto& v : m.vertices) unique.insert({v.x(), v.y(), v.z()});
  EXPECT_EQ(unique.size(), m.num_vertices());
}

INSTANTIATE_TEST_SUITE_P(Resolutions, SphereTest, ::testing::Values(64, 128));

class TorusTest : public ::testing::TestWithParam<int> {};

TEST_P(TorusTest, GenusOne) {
  const int r = GetParam();
  const double a = 0.5, b = 0.2;
  auto sdf = [&](const Eigen::Vector3d& p) { return torus_sdf(p, a, b); };
  const TriangleMesh m = marching_cubes(sample(r, sdf));
  EXPECT_TRUE(is_watertight_and_oriented(m));
  EXPECT_EQ(euler_characteristic(m), 0);
  EXPECT_NEAR(surface_area(m) / (4 * M_PI * M_PI * a * b), 1.0, 0.01);
  expect_surface_close(m, sdf, r);
  EXPECT_NEAR(signed_volume(m) / (2 * M_PI * M_PI * a * b * b), 1.0, 0.02);
}

INSTANTIATE_TEST_SUITE_P(Resolutions, TorusTest, ::testing::Values(64, 128));

TEST(MarchingCubes, LevelShiftsTheSurface) {
  const int r = 96;
  const double radius = 0.4, level = 0.1;
  const TriangleMesh m = marching_cubes(sample(r, [&](const Eigen::Vector3d& p) { return sphere_sdf(p, radius); }),
                                        static_cast<float>(level));
  EXPECT_TRUE(is_watertight_and_oriented(m));
  EXPECT_EQ(euler_characteristic(m), 2);
  expect_surface_close(m, [&](const Eigen::Vector3d& p) { return sphere_sdf(p, radius + level); }, r);
  EXPECT_NEAR(surface_area(m) / (4 * M_PI * (radius + level) * (radius + level)), 1.0, 0.01);
}

TEST(MarchingCubes, NegatedFieldFlipsOrientation) {
  const int r = 48;
  Grid g = sample(r, [](const Eigen::Vector3d& p) { return sphere_sdf(p, 0.5); });
  const TriangleMesh out = marching_cubes(g);
  for (float& v : g.values) v = -v;
  const TriangleMesh in = marching_cubes(g);
  EXPECT_TRUE(is_watertight_and_oriented(in));
  EXPECT_GT(signed_volume(out), 0);
  EXPECT_LT(signed_volume(in), 0);
}

TEST(MarchingCubes, RandomGridsAreClosedManifolds) {
  // Noise makes most cells active and many faces ambiguous; R = 70 also crosses
  // the 64-node words of the sign bits and spans several slabs.
  for (int r : {5, 9, 16, 33, 70})
    for (unsigned seed : {1u, 2u})
      for (bool quantise : {false, true}) {
        if (r == 70 && seed == 2) continue;  // the big grid once per kind keeps the test quick
        const Grid g = noise_grid(r, seed, quantise);
        const TriangleMesh m = marching_cubes(g);
        SCOPED_TRACE("R=" + std::to_string(r) + " seed=" + std::to_string(seed) + " quantise=" +
                     std::to_string(quantise));
        m.validate("noise");
        EXPECT_GT(m.num_faces(), 0u);
        EXPECT_TRUE(is_watertight_and_oriented(m));
        // One vertex per crossing edge plus the polygons' centre vertices.
        EXPECT_GE(m.num_vertices(), crossing_edges(g, 0.f));
        for (const auto& v : m.vertices) EXPECT_TRUE(v.cwiseAbs().maxCoeff() <= 1.0) << v.transpose();
      }
}

TEST(MarchingCubes, EveryCubeCaseIsClosed) {
  // The 2x2x2 interior nodes of a 4^3 grid take each of the 256 sign patterns,
  // with random magnitudes so that every face-decider outcome occurs.
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> mag(0.05f, 1.f);
  for (int cs = 1; cs < 256; ++cs)
    for (int draw = 0; draw < 40; ++draw) {
      Grid g(4, 1.f);
      for (int c = 0; c < 8; ++c)
        g.at(1 + (c & 1), 1 + (c >> 1 & 1), 1 + (c >> 2 & 1)) = (cs >> c & 1) ? -mag(rng) : mag(rng);
      const TriangleMesh m = marching_cubes(g);
      ASSERT_TRUE(is_watertight_and_oriented(m)) << "case " << cs << " draw " << draw;
      EXPECT_GT(signed_volume(m), 0) << "case " << cs;
      EXPECT_EQ(euler_characteristic(m) % 2, 0) << "case " << cs;
    }
}

TEST(MarchingCubes, RandomLevelsStayClosed) {
  const Grid g = noise_grid(24, 7);
  for (float level : {-0.5f, -0.1f, 0.3f, 0.9f}) {
    Grid h = g;
    for (int i = 0; i < 24; ++i)
      for (int j = 0; j < 24; ++j)
        for (int k = 0; k < 24; ++k)
          if (i == 0 || j == 0 || k == 0 || i == 23 || j == 23 || k == 23) h.at(i, j, k) = 2.f;
    EXPECT_TRUE(is_watertight_and_oriented(marching_cubes(h, level))) << "level " << level;
  }
}

TEST(MarchingCubes, IdenticalForAnyThreadCount) {
  const int saved = omp_get_max_threads();
  for (const Grid& g : {noise_grid(64, 11), sample(100, [](const Eigen::Vector3d& p) { return torus_sdf(p, 0.5, 0.2); })}) {
    omp_set_num_threads(1);
    const TriangleMesh a = marching_cubes(g);
    for (int threads : {2, 3, 5}) {
      omp_set_num_threads(threads);
      const TriangleMesh b = marching_cubes(g);
      ASSERT_EQ(a.vertices.size(), b.vertices.size());
      ASSERT_EQ(a.faces.size(), b.faces.size());
      EXPECT_TRUE(a.vertices == b.vertices) << threads << " threads";
      EXPECT_TRUE(a.faces == b.faces) << threads << " threads";
    }
  }
  omp_set_num_threads(saved);
}

TEST(MarchingCubes, EmptyWhenNoCrossing) {
  EXPECT_EQ(marching_cubes(Grid(8, 1.f)).num_faces(), 0u);
  EXPECT_EQ(marching_cubes(Grid(8, -1.f)).num_faces(), 0u);
  // A value equal to the level counts as outside.
  EXPECT_EQ(marching_cubes(Grid(8, 0.f)).num_faces(), 0u);
}

TEST(MarchingCubes, RejectsBadInput) {
  Grid g(4, 1.f);
  g.values.pop_back();
  EXPECT_THROW(marching_cubes(g), rafare::Error);
  Grid n(4, 1.f);
  n.at(1, 2, 3) = std::numeric_limits<float>::quiet_NaN();
  try {
    marching_cubes(n);
    FAIL() << "NaN accepted";
  } catch (const rafare::Error& e) {
    EXPECT_NE(std::string(e.what()).find("[1,2,3]"), std::string::npos) << e.what();
  }
  EXPECT_THROW(marching_cubes(g.values.data(), 1), rafare::Error);
}

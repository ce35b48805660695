#include "rafare/render/rasterizer.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <chrono>
#include <cmath>
#include <cstdio>

#include "rafare/core/error.h"
#include "tests/render/meshes.h"

using namespace rafare::render;
using rafare::geometry::TriangleMesh;

namespace {

// Cube coordinates of pixel centre (c, r) for the default orthographic camera.
Eigen::Vector2d pixel_to_cube(int c, int r, int W, int H) {
  return {2.0 * c / (W - 1) - 1.0, 1.0 - 2.0 * r / (H - 1)};
}

}  // namespace

TEST(Rasterizer, IcosphereIsOutwardAndClosed) {
  const TriangleMesh m = test::icosphere(0.8, 4);
  EXPECT_TRUE(rafare::geometry::is_watertight_and_oriented(m));
  const auto fn = rafare::geometry::face_normals(m);
  for (size_t f = 0; f < m.faces.size(); ++f) {
    const Eigen::Vector3d c = (m.vertices[m.faces[f][0]] + m.vertices[m.faces[f][1]] + m.vertices[m.faces[f][2]]) / 3;
    ASSERT_GT(fn[f].dot(c), 0) << "face " << f;
  }
}

TEST(Rasterizer, OrthographicSphereDepthFrontAndBack) {
  const double r = 0.8;
  const TriangleMesh m = test::icosphere(r, 5);
  const int W = 256, H = 256;
  const Fragments fr = rasterize(m.vertices, m.faces, OrthographicCamera(W, H));
  double max_err_front = 0, max_err_back = 0;
  int checked = 0;
  for (int row = 0; row < H; ++row)
    for (int c = 0; c < W; ++c) {
      const Eigen::Vector2d p = pixel_to_cube(c, row, W, H);
      const double rho2 = p.squaredNorm();
      const size_t k = size_t(row) * W + c;
      if (rho2 > 1.02 * r * r) {
        EXPECT_LT(fr.front_face[k], 0);
        EXPECT_TRUE(std::isnan(fr.front_depth[k]));
      }
      if (rho2 > 0.95 * 0.95 * r * r) continue;
      ASSERT_GE(fr.front_face[k], 0);
      ASSERT_GE(fr.back_face[k], 0);
      ASSERT_NE(fr.front_face[k], fr.back_face[k]);
      const double z = std::sqrt(r * r - rho2);
      max_err_front = std::max(max_err_front, std::abs(fr.front_depth[k] - z));
      max_err_back = std::max(max_err_back, std::abs(fr.back_depth[k] + z));
      EXPECT_NEAR(fr.front_bary[k].sum(), 1.0f, 1e-5f);
      EXPECT_GE(fr.front_bary[k].minCoeff(), -1e-5f);
      ++checked;
    }
  EXPECT_GT(checked, 25000);
  // Sagitta of a level-5 icosphere of radius 0.8 is ~2e-4, magnified ~3x near rho = 0.95 r.
  EXPECT_LT(max_err_front, 2e-3);
  EXPECT_LT(max_err_back, 2e-3);
}

TEST(Rasterizer, SphereCoverageMatchesDiscArea) {
  const int W = 512, H = 512;
  const double r = 0.7;
  const Fragments fr = rasterize(test::icosphere(r, 5).vertices, test::icosphere(r, 5).faces, OrthographicCamera(W, H));
  int covered = 0;
  for (size_t k = 0; k < fr.front_face.size(); ++k) covered += fr.front_face[k] >= 0;
  const double rpx = r * (W - 1) / 2.0;
  EXPECT_NEAR(covered, M_PI * rpx * rpx, 0.01 * M_PI * rpx * rpx);
}

TEST(Rasterizer, ClipsMeshesThatLeaveTheImage) {
  // A sphere centred on the right image border: only its left half is drawn,
  // and the pixel count matches the analytic count of centres inside the disc.
  const int W = 200, H = 200;
  const double r = 0.5;
  const TriangleMesh m = test::icosphere(r, 5, Eigen::Vector3d(1.0, 0.3, 0));
  const Fragments fr = rasterize(m.vertices, m.faces, OrthographicCamera(W, H));
  int covered = 0, expected = 0;
  for (int row = 0; row < H; ++row)
    for (int c = 0; c < W; ++c) {
      covered += fr.front_face[size_t(row) * W + c] >= 0;
      const Eigen::Vector2d p = pixel_to_cube(c, row, W, H) - Eigen::Vector2d(1.0, 0.3);
      expected += p.squaredNorm() < r * r;
    }
  EXPECT_GT(expected, 3000);
  EXPECT_NEAR(covered, expected, 0.01 * expected);
}

TEST(Rasterizer, TopLeftRuleCoversEachPixelOnceAndIsWatertight) {
  // A square with corners on pixel centres (cols/rows 10..20) split into many
  // triangles: the fill rule keeps the top and left edges only -> exactly 10x10
  // pixels, none missed on the internal edges.
  const int W = 32, H = 32;
  OrthographicCamera cam(W, H);
  auto cube = [&](double c, double r) { return Eigen::Vector2d(2.0 * c / (W - 1) - 1.0, 1.0 - 2.0 * r / (H - 1)); };
  const Eigen::Vector2d a = cube(10, 20), b = cube(20, 10);  // bottom-left, top-right
  TriangleMesh m = test::grid_plane(7, a.x(), b.x(), a.y(), b.y());
  const Fragments fr = rasterize(m.vertices, m.faces, cam);
  for (int row = 0; row < H; ++row)
    for (int c = 0; c < W; ++c) {
      const bool inside = c >= 10 && c < 20 && row >= 10 && row < 20;
      EXPECT_EQ(fr.front_face[size_t(row) * W + c] >= 0, inside) << "col " << c << " row " << row;
      if (inside) EXPECT_NEAR(fr.front_depth[size_t(row) * W + c], 0.0f, 1e-6f);
    }
  // Same coverage whichever way the triangles wind.
  for (auto& f : m.faces) std::swap(f[1], f[2]);
  const Fragments flipped = rasterize(m.vertices, m.faces, cam);
  EXPECT_EQ(flipped.front_face, fr.front_face);
}

TEST(Rasterizer, NearestAndFarthestOfOverlappingPlanes) {
  TriangleMesh m = test::grid_plane(1, -0.5, 0.5, -0.5, 0.5, 0.2);
  const TriangleMesh far_plane = test::grid_plane(1, -0.9, 0.9, -0.9, 0.9, -0.4);
  const int off = int(m.vertices.size());
  for (const auto& v : far_plane.vertices) m.vertices.push_back(v);
  for (const auto& f : far_plane.faces) m.faces.push_back(f + Eigen::Vector3i::Constant(off));
  const int W = 64, H = 64;
  const Fragments fr = rasterize(m.vertices, m.faces, OrthographicCamera(W, H));
  const size_t centre = size_t(32) * W + 32, edge = size_t(32) * W + 4;
  EXPECT_LT(fr.front_face[centre], 2);
  EXPECT_GE(fr.back_face[centre], 2);
  EXPECT_NEAR(fr.front_depth[centre], 0.2f, 1e-6f);
  EXPECT_NEAR(fr.back_depth[centre], -0.4f, 1e-6f);
  EXPECT_EQ(fr.front_face[edge], fr.back_face[edge]);
  EXPECT_NEAR(fr.front_depth[edge], -0.4f, 1e-6f);
}

TEST(Rasterizer, PerspectiveSquareSizeIsFocalTimesSideOverDepth) {
  const int W = 512, H = 512;
  const double f = 500, Z = 2.0, L = 0.4;  // f L / Z = 100 pixels
  PinholeCamera cam(W, H, f, f, 255.5, 255.5);  // identity pose: world = camera frame
  TriangleMesh m = test::grid_plane(3, -L / 2, L / 2, -L / 2, L / 2, Z);
  const Fragments fr = rasterize(m.vertices, m.faces, cam);
  int covered = 0, cmin = W, cmax = -1, rmin = H, rmax = -1;
  for (int r = 0; r < H; ++r)
    for (int c = 0; c < W; ++c) {
      const size_t k = size_t(r) * W + c;
      if (fr.front_face[k] < 0) continue;
      ++covered;
      cmin = std::min(cmin, c);
      cmax = std::max(cmax, c);
      rmin = std::min(rmin, r);
      rmax = std::max(rmax, r);
      EXPECT_NEAR(fr.front_depth[k], Z, 1e-5);
    }
  EXPECT_EQ(cmax - cmin + 1, 100);
  EXPECT_EQ(rmax - rmin + 1, 100);
  EXPECT_EQ(covered, 100 * 100);
}

TEST(Rasterizer, PerspectiveCorrectInterpolationIsExactOnATiltedPlane) {
  const int W = 256, H = 256;
  const double f = 300;
  PinholeCamera cam(W, H, f, f, 127.5, 127.5);
  // A plane leaning strongly away from the camera: z from 1 to 4 across x.
  const Eigen::Vector3d A(-0.6, -0.5, 1.0), B(1.6, -0.5, 4.0), C(-0.6, 0.5, 1.0), D(1.6, 0.5, 4.0);
  TriangleMesh m;
  m.vertices = {A, B, C, D};
  m.faces = {{0, 1, 3}, {0, 3, 2}};
  const Eigen::Vector3d n = (B - A).cross(C - A).normalized();
  auto attribute = [](const Eigen::Vector3d& X) { return X.x() + 2 * X.y() + 3 * X.z(); };
  const Fragments fr = rasterize(m.vertices, m.faces, cam);
  double max_attr = 0, max_depth = 0, max_screen_linear = 0;
  int checked = 0;
  for (int r = 0; r < H; ++r)
    for (int c = 0; c < W; ++c) {
      const size_t k = size_t(r) * W + c;
      const int face = fr.front_face[k];
      if (face < 0) continue;
      // Analytic: intersect the pixel's ray with the plane.
      const Eigen::Vector3d ray((c - 127.5) / f, (r - 127.5) / f, 1.0);
      const double s = n.dot(A) / n.dot(ray);
      const Eigen::Vector3d X = s * ray;
      const Eigen::Vector3f& b = fr.front_bary[k];
      const auto& t = m.faces[face];
      const double interp = b[0] * attribute(m.vertices[t[0]]) + b[1] * attribute(m.vertices[t[1]]) +
                            b[2] * attribute(m.vertices[t[2]]);
      max_attr = std::max(max_attr, std::abs(interp - attribute(X)));
      max_depth = std::max(max_depth, std::abs(fr.front_depth[k] - X.z()));
      // Screen-space (affine) interpolation would be visibly wrong here.
      Eigen::Vector3d zs(m.vertices[t[0]].z(), m.vertices[t[1]].z(), m.vertices[t[2]].z());
      Eigen::Vector3d l = b.cast<double>().cwiseQuotient(zs);
      l /= l.sum();  // un-correct: screen-space weights
      const double affine = l[0] * attribute(m.vertices[t[0]]) + l[1] * attribute(m.vertices[t[1]]) +
                            l[2] * attribute(m.vertices[t[2]]);
      max_screen_linear = std::max(max_screen_linear, std::abs(affine - attribute(X)));
      ++checked;
    }
  EXPECT_GT(checked, 5000);
  EXPECT_LT(max_attr, 2e-4);  // float barycentrics
  EXPECT_LT(max_depth, 2e-5);
  EXPECT_GT(max_screen_linear, 0.1);
}

TEST(Rasterizer, PerspectiveSkipsTrianglesBehindTheCamera) {
  PinholeCamera cam(64, 64, 50, 50, 31.5, 31.5);
  TriangleMesh m;
  m.vertices = {{-1, -1, -1}, {1, -1, 2}, {0, 1, 2}};
  m.faces = {{0, 1, 2}};
  const Fragments fr = rasterize(m.vertices, m.faces, cam);
  for (int id : fr.front_face) EXPECT_LT(id, 0);
}

TEST(Rasterizer, RejectsBadIndices) {
  std::vector<Eigen::Vector3d> v = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  std::vector<Eigen::Vector3i> f = {{0, 1, 3}};
  EXPECT_THROW(rasterize(v, f, OrthographicCamera(8, 8)), rafare::Error);
}

TEST(Rasterizer, ThirtyThousandTrianglesAt512AreFast) {
  const TriangleMesh m = test::uv_sphere(0.9, 120, 128);  // 30464 triangles
  ASSERT_EQ(m.faces.size(), 30464u);
  const Camera cam = OrthographicCamera(512, 512);
  double best = 1e9;
  for (int i = 0; i < 10; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    const Fragments fr = rasterize(m.vertices, m.faces, cam);
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    best = std::min(best, ms);
    ASSERT_GE(fr.front_face[256 * 512 + 256], 0);
  }
  std::printf("rasterize: %zu triangles at 512x512: %.2f ms (best of 10)\n", m.faces.size(), best);
  RecordProperty("rasterize_ms", std::to_string(best));
  EXPECT_LT(best, 200.0);  // generous: catches regressions, not noise of shared machines
}

// Times marching_cubes on a 256^3 SDF grid of a head-sized shape (bumpy
// ellipsoid joined with a torus); tools/bench_marching_cubes.py times
// scikit-image on the same grid, written to argv[1] when given.
//   bench_marching_cubes [GRID.npy]
#include <Eigen/Core>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>

#include "rafare/core/threads.h"
#include "rafare/geometry/grid.h"
#include "rafare/geometry/marching_cubes.h"

using rafare::geometry::Grid;

static Grid head_grid(int r) {
  Grid g(r, 0.f);
#pragma omp parallel for schedule(static)
  for (int i = 0; i < r; ++i)
    for (int j = 0; j < r; ++j)
      for (int k = 0; k < r; ++k) {
        const Eigen::Vector3d p = g.point(i, j, k);
        // Ellipsoid (head proportions) with small bumps: an approximate SDF, as a network's is.
        const Eigen::Vector3d axes(0.55, 0.7, 0.6);
        const double ell = (p.cwiseQuotient(axes).norm() - 1.0) * axes.minCoeff();
        const double bumps = 0.015 * std::sin(23 * p.x()) * std::sin(19 * p.y()) * std::sin(21 * p.z());
        // A torus around the neck adds genus and a second kind of curvature.
        const Eigen::Vector3d q = p - Eigen::Vector3d(0, -0.55, 0);
        const double torus = std::hypot(std::hypot(q.x(), q.z()) - 0.45, q.y()) - 0.12;
        g.at(i, j, k) = static_cast<float>(std::min(ell + bumps, torus));
      }
  return g;
}

int main(int argc, char** argv) {
  try {
    const int threads = rafare::set_thread_count();
    const Grid grid = head_grid(256);
    if (argc > 1) rafare::geometry::write_grid(argv[1], grid);
    double best = 1e30;
    size_t faces = 0, vertices = 0;
    for (int run = 0; run < 3; ++run) {
      const auto t0 = std::chrono::steady_clock::now();
      const auto mesh = rafare::geometry::marching_cubes(grid, 0.f);
      const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      best = std::min(best, s);
      faces = mesh.num_faces();
      vertices = mesh.num_vertices();
    }
    std::printf("marching_cubes_256 %.4f s\n", best);
    std::printf("triangles %zu vertices %zu threads %d\n", faces, vertices, threads);
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_marching_cubes: error: %s\n", e.what());
    return 1;
  }
}

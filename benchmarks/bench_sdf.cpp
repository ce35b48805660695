// Signed-distance throughput on a generated face (the embedded model's head,
// 24k triangles, posed into the cube as make-dataset does):
// query points/s for points near the surface, the narrow band at 256^3 and
// its box-5 filter, and a dense 128^3 grid.
// Prints `metric value unit` lines. With a folder argument it also writes the
// mesh (mesh.ply) and the query points (points.npy) there, for
// tools/bench_sdf_open3d.py to time Open3D on the same input.
//   bench_sdf [DIR]
#include <chrono>
#include <cstdio>
#include <random>

#include "rafare/core/npy.h"
#include "rafare/core/threads.h"
#include "rafare/geometry/mesh_io.h"
#include "rafare/geometry/box_filter.h"
#include "rafare/geometry/signed_distance.h"
#include "rafare/face/morphable_model.h"

using namespace rafare::geometry;

namespace {
double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}
}  // namespace

static int run(int argc, char** argv) {
  const int threads = rafare::set_thread_count(0);
  const rafare::face::MorphableModel model(2);
  rafare::Random face_rng(1);
  TriangleMesh mesh = model.instance(model.sample(face_rng));
  Eigen::Vector3d lo, hi;
  bounds(mesh, &lo, &hi);
  const Eigen::Vector3d centre = 0.5 * (lo + hi);
  for (auto& v : mesh.vertices) v = (v - centre) / 12.5;  // cm -> cube units at 125 mm per unit
  auto t0 = std::chrono::steady_clock::now();
  const SignedDistance sdf(mesh);
  const double build_s = seconds_since(t0);

  // Band distribution: a surface vertex plus a Gaussian offset (sigma 0.02), as the dataset samples.
  const size_t n = 1000000;
  std::mt19937 rng(7);
  std::uniform_int_distribution<size_t> pick(0, mesh.vertices.size() - 1);
  std::normal_distribution<float> off(0, 0.02f);
  std::vector<float> pts(3 * n), out(n);
  for (size_t i = 0; i < n; ++i) {
    const auto& v = mesh.vertices[pick(rng)];
    for (int k = 0; k < 3; ++k) pts[3 * i + k] = static_cast<float>(v[k]) + off(rng);
  }
  if (argc > 1) {
    write_ply(std::string(argv[1]) + "/mesh.ply", mesh);
    rafare::write_npy<float>(std::string(argv[1]) + "/points.npy", pts, {static_cast<int64_t>(n), 3});
  }
  sdf.query(pts.data(), 10000, out.data());  // warm-up
  t0 = std::chrono::steady_clock::now();
  sdf.query(pts.data(), n, out.data());
  const double query_s = seconds_since(t0);

  const SignedDistance sdf_wn(mesh, SignRule::kWindingNumber);
  const size_t n_wn = 100000;
  t0 = std::chrono::steady_clock::now();
  sdf_wn.query(pts.data(), n_wn, out.data());
  const double query_wn_s = seconds_since(t0);

  t0 = std::chrono::steady_clock::now();
  const BandSamples band = sdf.narrow_band(256, 0.04);
  const double band_s = seconds_since(t0);

  t0 = std::chrono::steady_clock::now();
  const std::vector<float> box5 = box_filter_band(sdf, band, 5);
  const double box_s = seconds_since(t0);

  // Dense grids pay for far nodes (near the medial axis many triangles are almost equidistant).
  t0 = std::chrono::steady_clock::now();
  const Grid dense = sdf.dense_grid(128);
  const double dense_s = seconds_since(t0);

  std::printf("threads %d count\n", threads);
  std::printf("mesh_triangles %zu count\n", mesh.num_faces());
  std::printf("sdf_build_time %.4f s\n", build_s);
  std::printf("sdf_query_near_surface %.3f Mpoints/s\n", n / query_s / 1e6);
  std::printf("sdf_query_near_surface_winding_number %.3f Mpoints/s\n", n_wn / query_wn_s / 1e6);
  std::printf("narrow_band_256_b0.04_time %.3f s\n", band_s);
  std::printf("narrow_band_256_b0.04_nodes %zu count\n", band.index.size());
  std::printf("box5_band_256_time %.3f s\n", box_s);
  std::printf("dense_grid_128_time %.3f s\n", dense_s);
  std::printf("dense_grid_128_rate %.3f Mpoints/s\n", dense.values.size() / dense_s / 1e6);
  return box5.size() == band.index.size() ? 0 : 1;
}

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_sdf: error: %s\n", e.what());
    return 1;
  }
}

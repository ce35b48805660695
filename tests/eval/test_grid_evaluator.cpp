// Coarse-to-fine grid evaluation (rafare/eval/grid_evaluator.h) against the
// dense grid on analytic SDFs: same mesh, exact values around the surface,
// right signs everywhere, and far fewer queries.
#include <gtest/gtest.h>

#include <torch/types.h>

#include <cmath>
#include <cstdio>
#include <functional>

#include "rafare/eval/grid_evaluator.h"
#include "rafare/geometry/marching_cubes.h"
#include "tests/expect_error.h"

namespace {

namespace re = rafare::eval;
using rafare::testing::error_of;
using rafare::testing::expect_mentions;

// Wraps an SDF of (x, y, z) tensors and counts the points it is sent.
struct Counted {
  std::function<at::Tensor(const at::Tensor&, const at::Tensor&, const at::Tensor&)> f;
  int64_t points = 0;
  re::SdfQuery query() {
    return [this](const at::Tensor& p) {
      points += p.size(0);
      return f(p.select(1, 0), p.select(1, 1), p.select(1, 2));
    };
  }
};

at::Tensor sphere(const at::Tensor& x, const at::Tensor& y, const at::Tensor& z) {
  return (x * x + y * y + z * z).sqrt() - 0.5;
}
at::Tensor torus(const at::Tensor& x, const at::Tensor& y, const at::Tensor& z) {
  const at::Tensor q = (x * x + z * z).sqrt() - 0.5;
  return (q * q + y * y).sqrt() - 0.2;
}
// An ellipsoid with bumps, scaled to be 1-Lipschitz, so |f| is a lower bound
// of the distance (what the refine test needs) without being a distance.
at::Tensor bumpy(const at::Tensor& x, const at::Tensor& y, const at::Tensor& z) {
  const at::Tensor e = ((x / 0.7).pow(2) + (y / 0.5).pow(2) + (z / 0.4).pow(2)).sqrt() - 1;
  const at::Tensor b = 0.02 * (x * 10).sin() * (y * 10).sin() * (z * 10).sin();
  return (e * 0.4 + b) / 1.35;
}

struct Compared {
  re::GridEvalResult dense, fine;
  double chamfer = 0;
  int64_t faces = 0;
};

Compared compare(Counted& sdf, int R, const re::GridEvalOptions& base = {}) {
  re::GridEvalOptions o = base;
  o.resolution = R;
  Compared c;
  sdf.points = 0;
  c.dense = re::evaluate_grid_dense(sdf.query(), o);
  EXPECT_EQ(sdf.points, c.dense.queries);
  sdf.points = 0;
  c.fine = re::evaluate_grid_coarse_to_fine(sdf.query(), o);
  EXPECT_EQ(sdf.points, c.fine.queries);
  const auto a = rafare::geometry::marching_cubes(c.dense.grid);
  const auto b = rafare::geometry::marching_cubes(c.fine.grid);
  c.faces = int64_t(a.num_faces());
  c.chamfer = re::chamfer_distance(a, b);
  // Around the surface the values are the queries'; elsewhere the sign is right.
  int64_t surface = 0, wrong_sign = 0, differ = 0;
  for (size_t n = 0; n < c.dense.grid.values.size(); ++n) {
    const float d = c.dense.grid.values[n], f = c.fine.grid.values[n];
    if (c.fine.surface[n]) {
      ++surface;
      differ += d != f;
    }
    wrong_sign += (d < 0) != (f < 0);
  }
  EXPECT_GT(surface, 0);
  EXPECT_EQ(differ, 0);
  EXPECT_EQ(wrong_sign, 0);
  return c;
}

TEST(GridEvaluator, SphereAt256MatchesDenseWithOver15xFewerQueries) {
  Counted s{sphere};
  const Compared c = compare(s, 256);
  const double ratio = double(c.dense.queries) / double(c.fine.queries);
  std::printf("sphere r=0.5, R=256: dense %lld, coarse to fine %lld queries (%.1fx), chamfer %.2e (voxel %.2e)\n",
              (long long)c.dense.queries, (long long)c.fine.queries, ratio, c.chamfer, 2.0 / 256);
  EXPECT_GT(c.faces, 10000);
  EXPECT_LT(c.chamfer, 0.5 * 2.0 / 256);
  EXPECT_GE(ratio, 33.0);  // docs/reconstruction.md prints 33.9x
}

TEST(GridEvaluator, TorusAndBumpyEllipsoidAt128MatchDense) {
  for (auto f : {torus, bumpy}) {
    Counted s{f};
    const Compared c = compare(s, 128);
    const double ratio = double(c.dense.queries) / double(c.fine.queries);
    std::printf("R=128: %lld faces, %.1fx fewer queries, chamfer %.2e\n", (long long)c.faces, ratio, c.chamfer);
    EXPECT_GT(c.faces, 1000);
    EXPECT_LT(c.chamfer, 0.5 * 2.0 / 128);
    EXPECT_GE(ratio, 5.0);  // 128^3 has 8x fewer nodes than 256^3 but only 4x less surface
  }
}

// A truncated SDF (a distance within 0.04 of the surface, beyond it only
// +-0.04, as f_base trained with train.base.truncation 0.04): coarse to fine
// starts at the coarsest spacing its test can trust and still gives the dense
// grid's mesh, with far fewer queries.
TEST(GridEvaluator, TruncatedSdfMatchesDense) {
  const double t = 0.04;
  Counted s{[t](const at::Tensor& x, const at::Tensor& y, const at::Tensor& z) {
    return sphere(x, y, z).clamp(-t, t);
  }};
  re::GridEvalOptions o;
  o.truncation = t;
  o.band = 2 * 2.0 / 256;  // the reconstructor's 2-voxel margin
  const Compared c = compare(s, 256, o);
  const double ratio = double(c.dense.queries) / double(c.fine.queries);
  std::printf("truncated sphere, R=256: %.1fx fewer queries (first level %lld nodes), chamfer %.2e\n", ratio,
              (long long)c.fine.queries_per_level.front(), c.chamfer);
  EXPECT_EQ(c.chamfer, 0.0);
  EXPECT_GE(ratio, 5.0);
}

// A later per-column change (as normal carving's) is covered column by
// column: with column_band = |shift|, coarse to fine then shift gives the
// dense grid then shift, exactly; the room is not spent where the shift is 0.
TEST(GridEvaluator, ColumnBandCoversAPerColumnShift) {
  const int R = 128;
  std::vector<float> shift(size_t(R) * R, 0.f);
  for (int i = 0; i < R; ++i)
    for (int j = 0; j < R; ++j) {
      const double x = -1 + 2.0 * i / R, y = -1 + 2.0 * j / R;
      shift[size_t(i) * R + j] = x > 0.2 ? float(0.03 * std::sin(20 * y)) : 0.f;  // up to 2 voxels, on one side
    }
  auto apply = [&](const rafare::geometry::Grid& g) {
    rafare::geometry::Grid out = g;
    for (int i = 0; i < R; ++i)
      for (int j = 0; j < R; ++j)
        for (int k = 0; k < R; ++k) out.at(i, j, k) -= shift[size_t(i) * R + j];
    return rafare::geometry::marching_cubes(out);
  };
  Counted s{sphere};
  re::GridEvalOptions o;
  o.resolution = R;
  const auto dense = re::evaluate_grid_dense(s.query(), o);
  o.column_band.resize(shift.size());
  for (size_t c = 0; c < shift.size(); ++c) o.column_band[c] = std::fabs(shift[c]);
  s.points = 0;
  const auto c2f = re::evaluate_grid_coarse_to_fine(s.query(), o);
  const int64_t with_band = s.points;
  EXPECT_EQ(re::chamfer_distance(apply(dense.grid), apply(c2f.grid)), 0.0);
  // The same room everywhere (the image's largest shift) queries more.
  o.column_band.clear();
  o.band = 0.03;
  s.points = 0;
  re::evaluate_grid_coarse_to_fine(s.query(), o);
  std::printf("per-column room: %lld queries; the largest shift everywhere: %lld\n", (long long)with_band,
              (long long)s.points);
  EXPECT_LT(with_band, s.points);
  o.column_band.assign(7, 0.f);
  expect_mentions(error_of([&] { re::evaluate_grid_coarse_to_fine(s.query(), o); }), {"column_band", "R*R"});
}

TEST(GridEvaluator, DilationMakesTheBoxFilterSupportExact) {
  Counted s{sphere};
  re::GridEvalOptions o;
  o.resolution = 64;
  o.dilate = 2;
  const re::GridEvalResult r = re::evaluate_grid_coarse_to_fine(s.query(), o);
  const int R = 64;
  for (int i = 2; i < R - 2; ++i)
    for (int j = 2; j < R - 2; ++j)
      for (int k = 2; k < R - 2; ++k) {
        if (!r.surface[r.grid.index(i, j, k)]) continue;
        for (int a = -2; a <= 2; ++a)
          for (int b = -2; b <= 2; ++b)
            for (int d = -2; d <= 2; ++d) ASSERT_TRUE(r.exact[r.grid.index(i + a, j + b, k + d)]);
      }
}

TEST(GridEvaluator, SkippedColumnsAreNeverQueried) {
  const int R = 64;
  re::GridEvalOptions o;
  o.resolution = R;
  o.columns.assign(size_t(R) * R, 1);
  for (int i = 0; i < R / 2; ++i)
    for (int j = 0; j < R; ++j) o.columns[size_t(i) * R + j] = 0;  // x < 0 off
  bool queried_off = false;
  re::SdfQuery q = [&](const at::Tensor& p) {
    if ((p.select(1, 0) < -1e-6).any().item<bool>()) queried_off = true;
    return sphere(p.select(1, 0), p.select(1, 1), p.select(1, 2));
  };
  for (bool dense : {true, false}) {
    queried_off = false;
    const re::GridEvalResult r = dense ? re::evaluate_grid_dense(q, o) : re::evaluate_grid_coarse_to_fine(q, o);
    EXPECT_FALSE(queried_off);
    EXPECT_EQ(r.grid.at(5, 32, 32), 1.f);
    EXPECT_LT(r.grid.at(40, 32, 32), 0.f);
  }
}

TEST(GridEvaluator, BadCallbackAndOptionsAreErrors) {
  re::GridEvalOptions o;
  o.resolution = 32;
  expect_mentions(error_of([&] { re::evaluate_grid_dense([](const at::Tensor&) { return at::zeros({3}); }, o); }),
                  {"returned 3 values"});
  o.columns.assign(5, 1);
  expect_mentions(error_of([&] { re::evaluate_grid_dense([](const at::Tensor& p) { return p.select(1, 0); }, o); }),
                  {"columns", "R*R"});
}

TEST(GridEvaluator, ChamferOfShiftedMeshIsTheShift) {
  Counted s{sphere};
  re::GridEvalOptions o;
  o.resolution = 64;
  const auto a = rafare::geometry::marching_cubes(re::evaluate_grid_dense(s.query(), o).grid);
  auto b = a;
  for (auto& v : b.vertices) v *= 1.1;  // concentric sphere, radius 0.55
  EXPECT_NEAR(re::chamfer_distance(a, b), 0.05, 0.005);
  EXPECT_EQ(re::chamfer_distance(a, a), 0.0);
}

}  // namespace

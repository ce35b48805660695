#include "rafare/eval/grid_evaluator.h"

#include <ATen/ops/empty.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "rafare/core/error.h"
#include "rafare/geometry/aabb_tree.h"

namespace rafare::eval {
namespace {

constexpr uint8_t kUnset = 0, kExact = 1, kInterpolated = 2;

void check(const GridEvalOptions& o) {
  if (o.resolution < 2) throw Error("grid evaluation: resolution " + std::to_string(o.resolution) + ", expected >= 2");
  if (o.chunk < 1) throw Error("grid evaluation: chunk " + std::to_string(o.chunk) + ", expected >= 1");
  if (o.dilate < 0) throw Error("grid evaluation: dilate " + std::to_string(o.dilate) + ", expected >= 0");
  const size_t rr = static_cast<size_t>(o.resolution) * o.resolution;
  if (!o.columns.empty() && o.columns.size() != rr)
    throw Error("grid evaluation: columns mask has " + std::to_string(o.columns.size()) + " entries, expected R*R = " +
                std::to_string(rr));
  if (!o.column_band.empty() && o.column_band.size() != rr)
    throw Error("grid evaluation: column_band has " + std::to_string(o.column_band.size()) +
                " entries, expected R*R = " + std::to_string(rr));
}

// The (R+1)^3 lattice the refinement works on: node index R sits at x = +1,
// one step beyond the grid, so that every grid node lies in a closed cell.
struct Lattice {
  int R, N;
  std::vector<float> value;
  std::vector<uint8_t> state;
  explicit Lattice(int r) : R(r), N(r + 1), value(size_t(N) * N * N, 0.f), state(size_t(N) * N * N, kUnset) {}
  size_t at(int i, int j, int k) const { return (size_t(i) * N + j) * N + k; }
};

bool column_on(const GridEvalOptions& o, int i, int j) {
  if (o.columns.empty()) return true;
  const int R = o.resolution;
  return o.columns[size_t(std::min(i, R - 1)) * R + std::min(j, R - 1)] != 0;
}

// Queries the lattice nodes `idx` (in chunks) and marks them exact.
int64_t query_nodes(const SdfQuery& query, Lattice& L, const std::vector<size_t>& idx, int64_t chunk) {
  const double h = 2.0 / L.R;
  const size_t N = L.N;
  for (size_t s = 0; s < idx.size(); s += size_t(chunk)) {
    const size_t m = std::min(idx.size() - s, size_t(chunk));
    at::Tensor p = at::empty({int64_t(m), 3}, at::TensorOptions().dtype(at::kFloat));
    float* pp = p.data_ptr<float>();
    for (size_t t = 0; t < m; ++t) {
      const size_t n = idx[s + t];
      pp[3 * t] = float(-1 + h * double(n / (N * N)));
      pp[3 * t + 1] = float(-1 + h * double((n / N) % N));
      pp[3 * t + 2] = float(-1 + h * double(n % N));
    }
    const at::Tensor v = query(p).to(at::kCPU).to(at::kFloat).contiguous().reshape({-1});
    if (v.numel() != int64_t(m))
      throw Error("grid evaluation: the query callback returned " + std::to_string(v.numel()) + " values for " +
                  std::to_string(m) + " points");
    const float* pv = v.data_ptr<float>();
    for (size_t t = 0; t < m; ++t) {
      if (!std::isfinite(pv[t])) throw Error("grid evaluation: the query callback returned a non-finite value");
      L.value[idx[s + t]] = pv[t];
      L.state[idx[s + t]] = kExact;
    }
  }
  return int64_t(idx.size());
}

// Skipped columns: fixed value, counted as exact (the caller's final value).
void fix_columns(const GridEvalOptions& o, Lattice& L) {
  if (o.columns.empty()) return;
  for (int i = 0; i < L.N; ++i)
    for (int j = 0; j < L.N; ++j)
      if (!column_on(o, i, j))
        for (int k = 0; k < L.N; ++k) {
          L.value[L.at(i, j, k)] = o.skipped_value;
          L.state[L.at(i, j, k)] = kExact;
        }
}

GridEvalResult to_result(const Lattice& L, int64_t queries, std::vector<int64_t> per_level,
                         const std::vector<uint8_t>* surface_lattice) {
  const int R = L.R;
  GridEvalResult r;
  r.grid = geometry::Grid(R, 0.f);
  r.exact.assign(size_t(R) * R * R, 0);
  r.surface.assign(size_t(R) * R * R, surface_lattice ? 0 : 1);
  for (int i = 0; i < R; ++i)
    for (int j = 0; j < R; ++j)
      for (int k = 0; k < R; ++k) {
        const size_t g = r.grid.index(i, j, k), l = L.at(i, j, k);
        r.grid.values[g] = L.value[l];
        r.exact[g] = L.state[l] == kExact;
        if (surface_lattice) r.surface[g] = (*surface_lattice)[l];
      }
  r.queries = queries;
  r.queries_per_level = std::move(per_level);
  return r;
}

// Separable Chebyshev dilation of a lattice mask by d nodes.
void dilate_mask(std::vector<uint8_t>& m, int N, int d) {
  if (d <= 0) return;
  std::vector<uint8_t> tmp(m.size());
  const size_t stride[3] = {size_t(N) * N, size_t(N), 1};
  for (int axis = 0; axis < 3; ++axis) {
    const size_t st = stride[axis];
    for (size_t base = 0; base < m.size(); ++base) {
      const int c = int((base / st) % N);
      uint8_t v = 0;
      for (int o = std::max(0, c - d); o <= std::min(N - 1, c + d) && !v; ++o) v = m[base + (size_t(o) - c) * st];
      tmp[base] = v;
    }
    m.swap(tmp);
  }
}

}  // namespace

GridEvalResult evaluate_grid_dense(const SdfQuery& query, const GridEvalOptions& o) {
  check(o);
  Lattice L(o.resolution);
  fix_columns(o, L);
  std::vector<size_t> idx;
  idx.reserve(size_t(o.resolution) * o.resolution * o.resolution);
  for (int i = 0; i < o.resolution; ++i)
    for (int j = 0; j < o.resolution; ++j)
      if (column_on(o, i, j))
        for (int k = 0; k < o.resolution; ++k) idx.push_back(L.at(i, j, k));
  const int64_t q = query_nodes(query, L, idx, o.chunk);
  return to_result(L, q, {q}, nullptr);
}

GridEvalResult evaluate_grid_coarse_to_fine(const SdfQuery& query, const GridEvalOptions& o) {
  check(o);
  const int R = o.resolution;
  const double voxel = 2.0 / R;
  // The refine test of a cell of side s: its corners' |sdf| against half its
  // diagonal (no point of a cube is farther than that from its nearest
  // corner) plus the band.
  auto limit_of = [&](int s) { return 0.5 * s * std::sqrt(3.0) * voxel + o.band; };
  // A truncated SDF proves nothing about cells whose limit reaches the
  // truncation: start at the coarsest spacing whose test can conclude.
  auto conclusive = [&](int s) { return o.truncation <= 0 || limit_of(s) < o.truncation; };
  int s0 = 1;
  while (s0 * 2 <= std::max(1, o.coarse_step) && R % (s0 * 2) == 0 && conclusive(s0 * 2)) s0 *= 2;
  Lattice L(R);
  const int N = L.N;
  fix_columns(o, L);

  std::vector<int64_t> per_level;
  int64_t total = 0;
  std::vector<size_t> idx;
  for (int i = 0; i <= R; i += s0)
    for (int j = 0; j <= R; j += s0)
      for (int k = 0; k <= R; k += s0)
        if (L.state[L.at(i, j, k)] != kExact) idx.push_back(L.at(i, j, k));
  per_level.push_back(query_nodes(query, L, idx, o.chunk));
  total += per_level.back();

  struct Cell { int i, j, k; };
  std::vector<Cell> active;
  for (int i = 0; i < R; i += s0)
    for (int j = 0; j < R; j += s0)
      for (int k = 0; k < R; k += s0) active.push_back({i, j, k});

  std::vector<uint8_t> surface(size_t(N) * N * N, 0);
  // The largest column_band over the columns a cell of side s at (i, j)
  // touches (i .. i + s, j .. j + s, clamped to the grid), per level.
  auto cell_band = [&](int s) {
    std::vector<float> m;
    if (o.column_band.empty()) return m;
    const int n = R / s + 1;
    m.assign(size_t(n) * n, 0.f);
    for (int ci = 0; ci < n; ++ci)
      for (int cj = 0; cj < n; ++cj) {
        float v = 0.f;
        for (int i = ci * s; i <= std::min(R - 1, ci * s + s); ++i)
          for (int j = cj * s; j <= std::min(R - 1, cj * s + s); ++j) v = std::max(v, o.column_band[size_t(i) * R + j]);
        m[size_t(ci) * n + cj] = v;
      }
    return m;
  };
  for (int s = s0;; s /= 2) {
    const double limit = limit_of(s);
    const bool decides = conclusive(s);
    const std::vector<float> extra = cell_band(s);
    const int per_row = R / s + 1;
    std::vector<Cell> refined;
    for (const Cell& c : active) {
      float v[8];
      int n = 0;
      for (int a = 0; a < 2; ++a)
        for (int b = 0; b < 2; ++b)
          for (int d = 0; d < 2; ++d) v[n++] = L.value[L.at(c.i + a * s, c.j + b * s, c.k + d * s)];
      bool neg = false, pos = false;
      float amin = std::numeric_limits<float>::infinity();
      for (float x : v) {
        (x < 0 ? neg : pos) = true;
        amin = std::min(amin, std::fabs(x));
      }
      const double cell_limit = extra.empty() ? limit : limit + extra[size_t(c.i / s) * per_row + c.j / s];
      const bool cell_decides = decides && (o.truncation <= 0 || cell_limit < o.truncation);
      if ((neg && pos) || amin < cell_limit || !cell_decides) {
        refined.push_back(c);
        continue;
      }
      // Not refined: its inner nodes (those no finer cell or query sets
      // later) take the trilinear interpolation of its corners.
      if (s == 1) continue;
      for (int a = 0; a <= s; ++a)
        for (int b = 0; b <= s; ++b)
          for (int d = 0; d <= s; ++d) {
            const size_t l = L.at(c.i + a, c.j + b, c.k + d);
            if (L.state[l] == kExact) continue;
            const float x = float(a) / s, y = float(b) / s, z = float(d) / s;
            const float c00 = v[0] * (1 - z) + v[1] * z, c01 = v[2] * (1 - z) + v[3] * z;
            const float c10 = v[4] * (1 - z) + v[5] * z, c11 = v[6] * (1 - z) + v[7] * z;
            L.value[l] = (c00 * (1 - y) + c01 * y) * (1 - x) + (c10 * (1 - y) + c11 * y) * x;
            L.state[l] = kInterpolated;
          }
    }
    if (s == 1) {
      for (const Cell& c : refined)
        for (int a = 0; a < 2; ++a)
          for (int b = 0; b < 2; ++b)
            for (int d = 0; d < 2; ++d) surface[L.at(c.i + a, c.j + b, c.k + d)] = 1;
      break;
    }
    const int h = s / 2;
    idx.clear();
    active.clear();
    for (const Cell& c : refined) {
      for (int a = 0; a < 2; ++a)
        for (int b = 0; b < 2; ++b)
          for (int d = 0; d < 2; ++d) active.push_back({c.i + a * h, c.j + b * h, c.k + d * h});
      for (int a = 0; a <= 2; ++a)
        for (int b = 0; b <= 2; ++b)
          for (int d = 0; d <= 2; ++d) {
            const size_t l = L.at(c.i + a * h, c.j + b * h, c.k + d * h);
            if (L.state[l] != kExact && L.state[l] != 3) {
              L.state[l] = 3;  // pending: listed once even when cells share it
              idx.push_back(l);
            }
          }
    }
    per_level.push_back(query_nodes(query, L, idx, o.chunk));
    total += per_level.back();
  }

  // The box filter's support around the surface set.
  std::vector<uint8_t> need = surface;
  dilate_mask(need, N, o.dilate);
  idx.clear();
  for (size_t l = 0; l < need.size(); ++l)
    if (need[l] && L.state[l] != kExact) {
      const int i = int(l / (size_t(N) * N)), j = int((l / N) % N);
      if (i < R && j < R && size_t(l % N) < size_t(R)) idx.push_back(l);
    }
  per_level.push_back(query_nodes(query, L, idx, o.chunk));
  total += per_level.back();
  for (size_t l = 0; l < L.state.size(); ++l)
    if (L.state[l] == kUnset) throw Error("grid evaluation: internal error, a node was neither queried nor filled");
  return to_result(L, total, std::move(per_level), &surface);
}

geometry::Grid evaluate_nodes(const SdfQuery& query, int resolution, const std::vector<uint8_t>& mask, float fill,
                              int64_t chunk, int64_t* queries) {
  const size_t n = size_t(resolution) * resolution * resolution;
  if (mask.size() != n)
    throw Error("evaluate_nodes: mask has " + std::to_string(mask.size()) + " entries, expected R^3 = " +
                std::to_string(n));
  Lattice L(resolution);
  std::vector<size_t> idx;
  for (int i = 0; i < resolution; ++i)
    for (int j = 0; j < resolution; ++j)
      for (int k = 0; k < resolution; ++k)
        if (mask[(size_t(i) * resolution + j) * resolution + k]) idx.push_back(L.at(i, j, k));
  const int64_t q = query_nodes(query, L, idx, std::max<int64_t>(1, chunk));
  if (queries) *queries += q;
  geometry::Grid g(resolution, fill);
  for (int i = 0; i < resolution; ++i)
    for (int j = 0; j < resolution; ++j)
      for (int k = 0; k < resolution; ++k)
        if (L.state[L.at(i, j, k)] == kExact) g.at(i, j, k) = L.value[L.at(i, j, k)];
  return g;
}

double chamfer_distance(const geometry::TriangleMesh& a, const geometry::TriangleMesh& b) {
  if (a.num_faces() == 0 && b.num_faces() == 0) return 0;
  if (a.num_faces() == 0 || b.num_faces() == 0) return std::numeric_limits<double>::infinity();
  auto one_way = [](const geometry::TriangleMesh& from, const geometry::TriangleMesh& to) {
    const geometry::AabbTree tree(to);
    double sum = 0;
    const int64_t n = int64_t(from.vertices.size());
#pragma omp parallel for reduction(+ : sum) schedule(static)
    for (int64_t v = 0; v < n; ++v) sum += (tree.closest(from.vertices[size_t(v)]).point - from.vertices[size_t(v)]).norm();
    return sum / double(std::max<int64_t>(1, n));
  };
  return 0.5 * (one_way(a, b) + one_way(b, a));
}

}  // namespace rafare::eval

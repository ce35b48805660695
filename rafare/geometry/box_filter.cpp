#include "rafare/geometry/box_filter.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "rafare/core/error.h"

namespace rafare::geometry {

namespace {

void check_k(int k, const char* what) {
  if (k < 1 || k % 2 == 0) throw Error(std::string(what) + ": box size k " + std::to_string(k) + " (expected odd >= 1)");
}

inline int clampi(int x, int n) { return x < 0 ? 0 : (x >= n ? n - 1 : x); }

// One separable pass along `axis` (0 = i, 1 = j, 2 = k) from src into dst.
void pass(const std::vector<float>& src, std::vector<float>& dst, int R, int axis, int k) {
  const int64_t stride[3] = {static_cast<int64_t>(R) * R, R, 1};
  const int b = (axis + 1) % 3, c = (axis + 2) % 3;
  const int r = k / 2;
  const double inv = 1.0 / k;
#pragma omp parallel
  {
    std::vector<double> line(R);
#pragma omp for collapse(2) schedule(static)
    for (int ib = 0; ib < R; ++ib)
      for (int ic = 0; ic < R; ++ic) {
        const int64_t base = ib * stride[b] + ic * stride[c];
        const int64_t s = stride[axis];
        for (int x = 0; x < R; ++x) line[x] = src[base + x * s];
        // Running window sum over clamped indices x-r..x+r.
        double sum = 0;
        for (int t = -r; t <= r; ++t) sum += line[clampi(t, R)];
        for (int x = 0; x < R; ++x) {
          dst[base + x * s] = static_cast<float>(sum * inv);
          sum += line[clampi(x + r + 1, R)] - line[clampi(x - r, R)];
        }
      }
  }
}

// In-place dilation of a byte mask by r nodes along `axis`, restricted to the grid.
void dilate(std::vector<uint8_t>& m, int R, int axis, int r) {
  const int64_t stride[3] = {static_cast<int64_t>(R) * R, R, 1};
  const int b = (axis + 1) % 3, c = (axis + 2) % 3;
#pragma omp parallel
  {
    std::vector<uint8_t> line(R);
#pragma omp for collapse(2) schedule(static)
    for (int ib = 0; ib < R; ++ib)
      for (int ic = 0; ic < R; ++ic) {
        const int64_t base = ib * stride[b] + ic * stride[c];
        const int64_t s = stride[axis];
        bool any = false;
        for (int x = 0; x < R; ++x) any |= (line[x] = m[base + x * s]) != 0;
        if (!any) continue;
        int last = -(1 << 30);  // last set position seen so far
        for (int x = 0; x < R; ++x) {
          if (line[x]) last = x;
          if (x - last <= r) m[base + x * s] = 1;
        }
        last = 1 << 30;
        for (int x = R - 1; x >= 0; --x) {
          if (line[x]) last = x;
          if (last - x <= r) m[base + x * s] = 1;
        }
      }
  }
}

}  // namespace

Grid box_filter(const Grid& grid, int k) {
  check_k(k, "box_filter");
  const int R = grid.resolution;
  if (R < 1 || grid.values.size() != static_cast<size_t>(R) * R * R)
    throw Error("box_filter: grid of resolution " + std::to_string(R) + " holds " + std::to_string(grid.values.size()) +
                " values (expected R^3)");
  Grid out(R, 0.0f);
  std::vector<float> tmp(grid.values.size());
  pass(grid.values, out.values, R, 2, k);
  pass(out.values, tmp, R, 1, k);
  pass(tmp, out.values, R, 0, k);
  return out;
}

std::vector<float> box_filter_band(const SignedDistance& sdf, const BandSamples& band, int k) {
  check_k(k, "box_filter_band");
  const int R = band.resolution;
  if (R < 2) throw Error("box_filter_band: band resolution " + std::to_string(R) + " (expected >= 2)");
  if (band.index.size() != band.d.size())
    throw Error("box_filter_band: band has " + std::to_string(band.index.size()) + " indices but " +
                std::to_string(band.d.size()) + " values");
  const int64_t R2 = static_cast<int64_t>(R) * R, R3 = R2 * R;
  const int r = k / 2;
  const double h = 2.0 / R;

  // Needed nodes: the band dilated by r on each axis (clamped neighbourhoods
  // never leave the grid, so this is exactly the set they read).
  std::vector<uint8_t> mask(static_cast<size_t>(R3), 0);
  double max_abs = 0;
  for (size_t n = 0; n < band.index.size(); ++n) {
    const int64_t idx = band.index[n];
    if (idx < 0 || idx >= R3 || (n > 0 && idx <= band.index[n - 1]))
      throw Error("box_filter_band: band index " + std::to_string(idx) + " at " + std::to_string(n) +
                  " out of range or not ascending (R = " + std::to_string(R) + ")");
    mask[idx] = 1;
    max_abs = std::max(max_abs, static_cast<double>(std::abs(band.d[n])));
  }
  for (int axis = 0; axis < 3; ++axis) dilate(mask, R, axis, r);

  // Sorted needed nodes and, per (i,j) column, where its nodes start.
  // Band nodes take their stored value (value_of_band = its position in band);
  // only the rim around the band is queried.
  std::vector<int64_t> need, known;
  std::vector<int64_t> col_start(R2 + 1, 0);
  size_t b = 0;
  for (int64_t idx = 0; idx < R3; ++idx)
    if (mask[idx]) {
      const bool in_band = b < band.index.size() && band.index[b] == idx;
      known.push_back(in_band ? static_cast<int64_t>(b++) : -1);
      need.push_back(idx);
      ++col_start[idx / R + 1];
    }
  mask = {};
  for (int64_t c = 0; c < R2; ++c) col_start[c + 1] += col_start[c];

  // Every needed node is within r*h*sqrt(3) of a band node, so this bound is exact.
  const double bound = (max_abs + r * h * std::sqrt(3.0)) * (1 + 1e-6) + 1e-9;
  std::vector<float> value(need.size());
  const auto nn = static_cast<int64_t>(need.size());
  constexpr int64_t kChunk = 512;  // nodes are in column order: each seeds the next
#pragma omp parallel for schedule(dynamic, 1)
  for (int64_t n0 = 0; n0 < nn; n0 += kChunk) {
    int hint = -1;
    for (int64_t n = n0; n < std::min(nn, n0 + kChunk); ++n) {
      if (known[n] >= 0) {
        value[n] = band.d[known[n]];
        continue;
      }
      const int64_t idx = need[n];
      const Eigen::Vector3d p(-1 + h * static_cast<int>(idx / R2), -1 + h * static_cast<int>((idx / R) % R),
                              -1 + h * static_cast<int>(idx % R));
      double d = sdf.bounded(p, bound, &hint);
      if (std::isinf(d)) d = sdf(p);  // cannot happen for a consistent band; stay exact anyway
      value[n] = static_cast<float>(d);
    }
  }

  std::vector<float> out(band.index.size());
  const auto nb = static_cast<int64_t>(band.index.size());
  const double inv = 1.0 / (static_cast<double>(k) * k * k);
#pragma omp parallel for schedule(dynamic, 1024)
  for (int64_t n = 0; n < nb; ++n) {
    const int64_t idx = band.index[n];
    const int i = static_cast<int>(idx / R2), j = static_cast<int>((idx / R) % R), kk = static_cast<int>(idx % R);
    const int k0 = std::max(kk - r, 0);
    double sum = 0;
    for (int di = -r; di <= r; ++di) {
      const int ii = clampi(i + di, R);
      for (int dj = -r; dj <= r; ++dj) {
        const int jj = clampi(j + dj, R);
        const int64_t col = static_cast<int64_t>(ii) * R + jj;
        // The column holds k0..k0+2r (clamped) contiguously: find k0 once.
        const int64_t* first = need.data() + col_start[col];
        const int64_t* last = need.data() + col_start[col + 1];
        const int64_t pos = std::lower_bound(first, last, col * R + k0) - need.data();
        for (int dk = -r; dk <= r; ++dk) sum += value[pos + (clampi(kk + dk, R) - k0)];
      }
    }
    out[n] = static_cast<float>(sum * inv);
  }
  return out;
}

}  // namespace rafare::geometry

#include "rafare/geometry/box_filter.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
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

// dst[x] |= src[x] for x < len, eight bytes at a time.
void or_into(uint8_t* __restrict dst, const uint8_t* __restrict src, int64_t len) {
  int64_t x = 0;
  for (; x + 8 <= len; x += 8) {
    uint64_t u, v;
    std::memcpy(&u, dst + x, 8);
    std::memcpy(&v, src + x, 8);
    u |= v;
    std::memcpy(dst + x, &u, 8);
  }
  for (; x < len; ++x) dst[x] |= src[x];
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
  std::vector<size_t> all(band.index.size());
  for (size_t n = 0; n < all.size(); ++n) all[n] = n;
  return box_filter_band(sdf, band, k, all);
}

std::vector<float> box_filter_band(const SignedDistance& sdf, const BandSamples& band, int k,
                                   const std::vector<size_t>& at) {
  check_k(k, "box_filter_band");
  const int R = band.resolution;
  if (R < 2) throw Error("box_filter_band: band resolution " + std::to_string(R) + " (expected >= 2)");
  if (band.index.size() != band.d.size())
    throw Error("box_filter_band: band has " + std::to_string(band.index.size()) + " indices but " +
                std::to_string(band.d.size()) + " values");
  const int64_t R2 = static_cast<int64_t>(R) * R, R3 = R2 * R;
  const int r = k / 2;
  const double h = 2.0 / R;

  // Needed nodes: the band dilated by r on each axis, restricted to the grid
  // (clamped neighbourhoods never leave it, so this is exactly the set they
  // read). Separably: along k while marking, along j per i-slab, and along i
  // while listing the nodes.
  std::vector<uint8_t> mask(static_cast<size_t>(R3), 0);
  std::vector<uint8_t> slab_used(R, 0);  // slab holds a band node
  double max_abs = 0;
  for (size_t n = 0; n < band.index.size(); ++n) {
    const int64_t idx = band.index[n];
    if (idx < 0 || idx >= R3 || (n > 0 && idx <= band.index[n - 1]))
      throw Error("box_filter_band: band index " + std::to_string(idx) + " at " + std::to_string(n) +
                  " out of range or not ascending (R = " + std::to_string(R) + ")");
    max_abs = std::max(max_abs, static_cast<double>(std::abs(band.d[n])));
  }
  for (size_t t = 0; t < at.size(); ++t) {
    if (at[t] >= band.index.size() || (t > 0 && at[t] <= at[t - 1]))
      throw Error("box_filter_band: position " + std::to_string(at[t]) + " at " + std::to_string(t) +
                  " out of the band's " + std::to_string(band.index.size()) + " nodes or not ascending");
    const int64_t idx = band.index[at[t]];
    const int kk = static_cast<int>(idx % R);
    const int k0 = std::max(kk - r, 0), k1 = std::min(kk + r, R - 1);
    std::memset(&mask[idx - kk + k0], 1, k1 - k0 + 1);
    slab_used[idx / R2] = 1;
  }
#pragma omp parallel
  {
    std::vector<uint8_t> slab(static_cast<size_t>(R2));
#pragma omp for schedule(dynamic, 4)
    for (int i = 0; i < R; ++i) {
      if (!slab_used[i]) continue;
      uint8_t* m = &mask[i * R2];
      std::memcpy(slab.data(), m, R2);
      for (int j = 0; j < R; ++j)
        for (int jj = std::max(j - r, 0); jj <= std::min(j + r, R - 1); ++jj)
          if (jj != j) or_into(m + static_cast<int64_t>(j) * R, slab.data() + static_cast<int64_t>(jj) * R, R);
    }
  }

  // Sorted needed nodes; band nodes take their stored value, only the rim
  // around the band is queried.
  std::vector<int64_t> need, rim;
  std::vector<size_t> rim_at;  // position in need of each rim node
  std::vector<float> value;
  std::vector<int64_t> slab_start(R + 1, 0);  // need position where each i-slab starts
  size_t b = 0;
  auto add = [&](int64_t idx) {
    while (b < band.index.size() && band.index[b] < idx) ++b;  // band nodes no target reads
    if (b < band.index.size() && band.index[b] == idx) {
      value.push_back(band.d[b++]);
    } else {
      rim_at.push_back(need.size());
      rim.push_back(idx);
      value.push_back(0);
    }
    need.push_back(idx);
  };
  for (int i = 0; i < R; ++i) {
    slab_start[i] = static_cast<int64_t>(need.size());
    const int i0 = std::max(i - r, 0), i1 = std::min(i + r, R - 1);
    bool any = false;
    for (int ii = i0; ii <= i1; ++ii) any |= slab_used[ii] != 0;
    if (!any) continue;
    const int64_t base = i * R2;
    int64_t x = 0;
    for (; x + 8 <= R2; x += 8) {
      uint64_t w = 0;
      for (int ii = i0; ii <= i1; ++ii) {
        uint64_t v;
        std::memcpy(&v, &mask[ii * R2 + x], 8);
        w |= v;
      }
      if (w == 0) continue;
      for (int t = 0; t < 8; ++t) {
        bool set = false;
        for (int ii = i0; ii <= i1; ++ii) set |= mask[ii * R2 + x + t] != 0;
        if (set) add(base + x + t);
      }
    }
    for (; x < R2; ++x) {
      bool set = false;
      for (int ii = i0; ii <= i1; ++ii) set |= mask[ii * R2 + x] != 0;
      if (set) add(base + x);
    }
  }
  slab_start[R] = static_cast<int64_t>(need.size());
  mask = {};

  // Every needed node is within r*h*sqrt(3) of a band node, so this bound is exact.
  const double bound = (max_abs + r * h * std::sqrt(3.0)) * (1 + 1e-6) + 1e-9;
  {
    std::vector<float> rim_value(rim.size());
    sdf.bounded_nodes(R, rim.data(), rim.size(), bound, rim_value.data());
    for (size_t n = 0; n < rim.size(); ++n) {
      float v = rim_value[n];
      if (std::isinf(v)) {  // cannot happen for a consistent band; stay exact anyway
        const int64_t idx = rim[n];
        v = static_cast<float>(sdf(Eigen::Vector3d(-1 + h * static_cast<int>(idx / R2),
                                                   -1 + h * static_cast<int>((idx / R) % R),
                                                   -1 + h * static_cast<int>(idx % R))));
      }
      value[rim_at[n]] = v;
    }
  }

  // The k^3 sums, in the order di, dj, dk (outer to inner) for every node, so
  // the result does not depend on how nodes are grouped. Each thread keeps the
  // k i-slabs around its current slab as dense R^2 planes (slot i mod k; only
  // needed nodes are written, and only those are read), and sums kLanes
  // nodes of one slab side by side for instruction-level parallelism.
  std::vector<float> out(at.size());
  const double inv = 1.0 / (static_cast<double>(k) * k * k);
  std::vector<int64_t> band_slab(R + 1, 0);  // target position where each i-slab starts
  for (const size_t n : at) ++band_slab[band.index[n] / R2 + 1];
  for (int i = 0; i < R; ++i) band_slab[i + 1] += band_slab[i];
#pragma omp parallel
  {
    std::vector<float> planes(static_cast<size_t>(k) * R2);
    std::vector<int> loaded(k, -1);  // slab held by each slot
    constexpr int kLanes = 4;
    std::vector<const float*> plane(k);  // plane of slab clamp(i + di), di = -r..r
    std::vector<int> koff(static_cast<size_t>(kLanes) * k);  // clamped k + dk per lane
#pragma omp for schedule(static)
    for (int i = 0; i < R; ++i) {
      if (band_slab[i] == band_slab[i + 1]) continue;
      for (int di = -r; di <= r; ++di) {
        const int ii = clampi(i + di, R);
        const int slot = ii % k;
        if (loaded[slot] != ii) {
          float* dst = planes.data() + slot * R2;
          for (int64_t n = slab_start[ii]; n < slab_start[ii + 1]; ++n) dst[need[n] - ii * R2] = value[n];
          loaded[slot] = ii;
        }
        plane[di + r] = planes.data() + slot * R2;
      }
      for (int64_t n0 = band_slab[i]; n0 < band_slab[i + 1]; n0 += kLanes) {
        const int lanes = static_cast<int>(std::min<int64_t>(kLanes, band_slab[i + 1] - n0));
        int jj[kLanes], kk[kLanes];
        for (int l = 0; l < kLanes; ++l) {
          const int64_t idx = band.index[at[n0 + std::min(l, lanes - 1)]];  // pad with the last node
          jj[l] = static_cast<int>((idx / R) % R);
          kk[l] = static_cast<int>(idx % R);
        }
        for (int l = 0; l < kLanes; ++l)
          for (int dk = -r; dk <= r; ++dk) koff[l * k + dk + r] = clampi(kk[l] + dk, R);
        double sum[kLanes] = {};
        for (int di = 0; di < k; ++di)
          for (int dj = -r; dj <= r; ++dj) {
            const float* row[kLanes];
            for (int l = 0; l < kLanes; ++l) row[l] = plane[di] + static_cast<int64_t>(clampi(jj[l] + dj, R)) * R;
            for (int dk = 0; dk < k; ++dk)
              for (int l = 0; l < kLanes; ++l) sum[l] += row[l][koff[l * k + dk]];
          }
        for (int l = 0; l < lanes; ++l) out[n0 + l] = static_cast<float>(sum[l] * inv);
      }
    }
  }
  return out;
}

}  // namespace rafare::geometry

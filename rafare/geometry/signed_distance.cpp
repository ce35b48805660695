#include "rafare/geometry/signed_distance.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <string>
#include <unordered_map>

#include "rafare/core/error.h"

namespace rafare::geometry {

namespace {

void check_resolution(int r, const char* what) {
  if (r < 2 || r > 2048)
    throw Error(std::string(what) + ": resolution " + std::to_string(r) + " (expected 2..2048)");
}

}  // namespace

SignedDistance::SignedDistance(const TriangleMesh& mesh, SignRule rule)
    : tree_(mesh), rule_(rule), faces_(mesh.faces), vertices_(mesh.vertices) {
  const size_t nf = faces_.size();
  face_normal_ = face_normals(mesh);
  edge_normal_.assign(3 * nf, Eigen::Vector3d::Zero());
  vertex_normal_.assign(vertices_.size(), Eigen::Vector3d::Zero());

  // Edge pseudo-normal: every incident face weighs pi, i.e. a plain sum of unit
  // normals (one face on a boundary edge, all of them on a non-manifold one).
  std::unordered_map<uint64_t, Eigen::Vector3d> edge_sum;
  edge_sum.reserve(2 * nf);
  auto key = [](int a, int b) {
    if (a > b) std::swap(a, b);
    return (static_cast<uint64_t>(a) << 32) | static_cast<uint32_t>(b);
  };
  for (size_t f = 0; f < nf; ++f)
    for (int e = 0; e < 3; ++e) {
      auto it = edge_sum.try_emplace(key(faces_[f][e], faces_[f][(e + 1) % 3]), Eigen::Vector3d::Zero()).first;
      it->second += face_normal_[f];
    }
  for (size_t f = 0; f < nf; ++f) {
    for (int e = 0; e < 3; ++e) edge_normal_[3 * f + e] = edge_sum[key(faces_[f][e], faces_[f][(e + 1) % 3])];
    // Vertex pseudo-normal: face normals weighted by the face's angle at the vertex.
    for (int c = 0; c < 3; ++c) {
      const Eigen::Vector3d u = vertices_[faces_[f][(c + 1) % 3]] - vertices_[faces_[f][c]];
      const Eigen::Vector3d w = vertices_[faces_[f][(c + 2) % 3]] - vertices_[faces_[f][c]];
      const double angle = std::atan2(u.cross(w).norm(), u.dot(w));
      vertex_normal_[faces_[f][c]] += angle * face_normal_[f];
    }
  }
}

double SignedDistance::signed_from(const Eigen::Vector3d& p, const ClosestHit& hit) const {
  if (hit.distance == 0) return 0;
  if (rule_ == SignRule::kWindingNumber) {
    // w near 1/2 means "at the surface or a hole": the far-field error can flip
    // it there, while the local pseudo-normal is right at a clean surface.
    const double w = tree_.winding_number(p);
    if (w >= 0.75) return -hit.distance;
    if (w <= 0.25) return hit.distance;
  }
  const int f = hit.triangle;
  const Eigen::Vector3d* n;
  switch (hit.feature) {
    case Feature::kFace: n = &face_normal_[f]; break;
    case Feature::kEdge: n = &edge_normal_[3 * f + hit.local]; break;
    default: n = &vertex_normal_[faces_[f][hit.local]]; break;
  }
  return (p - hit.point).dot(*n) < 0 ? -hit.distance : hit.distance;
}

size_t SignedDistance::memory_bytes() const {
  return tree_.memory_bytes() + faces_.capacity() * sizeof(Eigen::Vector3i) +
         (vertices_.capacity() + face_normal_.capacity() + edge_normal_.capacity() + vertex_normal_.capacity()) *
             sizeof(Eigen::Vector3d);
}

double SignedDistance::operator()(const Eigen::Vector3d& p) const { return signed_from(p, tree_.closest(p)); }


double SignedDistance::bounded(const Eigen::Vector3d& p, double max_distance) const {
  int hint = -1;
  return bounded(p, max_distance, &hint);
}

double SignedDistance::bounded(const Eigen::Vector3d& p, double max_distance, int* hint) const {
  const ClosestHit hit = tree_.closest(p, max_distance, *hint);
  if (hit.triangle < 0) return std::numeric_limits<double>::infinity();
  *hint = hit.triangle;
  return signed_from(p, hit);
}

double SignedDistance::clamped(const Eigen::Vector3d& p, double clamp) const {
  const double d = bounded(p, clamp);
  if (std::isfinite(d)) return std::clamp(d, -clamp, clamp);
  return tree_.winding_number(p) >= 0.5 ? -clamp : clamp;
}

namespace {

// 10 bits per axis of x in [-2, 2), interleaved: nearby points get nearby codes.
uint32_t morton(const float* p) {
  uint32_t code = 0;
  for (int k = 0; k < 3; ++k) {
    const float t = std::clamp((p[k] + 2.0f) * 256.0f, 0.0f, 1023.0f);
    uint32_t x = static_cast<uint32_t>(t);
    x = (x | (x << 16)) & 0x030000FF;
    x = (x | (x << 8)) & 0x0300F00F;
    x = (x | (x << 4)) & 0x030C30C3;
    x = (x | (x << 2)) & 0x09249249;
    code |= x << k;
  }
  return code;
}

}  // namespace

void SignedDistance::query(const float* points, size_t n, float* out) const {
  constexpr int64_t kChunk = 1 << 15;
  const auto count = static_cast<int64_t>(n);
  const int64_t chunks = (count + kChunk - 1) / kChunk;
  const double inf = std::numeric_limits<double>::infinity();
#pragma omp parallel
  {
    std::vector<uint64_t> order;
#pragma omp for schedule(dynamic, 1)
    for (int64_t c = 0; c < chunks; ++c) {
      const int64_t begin = c * kChunk, end = std::min(count, begin + kChunk);
      order.resize(end - begin);
      for (int64_t i = begin; i < end; ++i)
        order[i - begin] = (static_cast<uint64_t>(morton(points + 3 * i)) << 32) | static_cast<uint64_t>(i - begin);
      std::sort(order.begin(), order.end());
      int hint = -1;
      for (const uint64_t o : order) {
        const int64_t i = begin + static_cast<int64_t>(o & 0xffffffffu);
        const Eigen::Vector3d p(points[3 * i], points[3 * i + 1], points[3 * i + 2]);
        out[i] = static_cast<float>(bounded(p, inf, &hint));
      }
    }
  }
}

void SignedDistance::bounded_nodes(int resolution, const int64_t* index, size_t n, double max_distance,
                                   float* out) const {
  check_resolution(resolution, "SignedDistance::bounded_nodes");
  const int R = resolution;
  const int64_t R2 = static_cast<int64_t>(R) * R;
  for (size_t c = 0; c < n; ++c)
    if (index[c] < 0 || index[c] >= R2 * R)
      throw Error("SignedDistance::bounded_nodes: node index " + std::to_string(index[c]) + " at " +
                  std::to_string(c) + " outside the " + std::to_string(R) + "^3 grid");
  // Visit the nodes sorted by index (a permutation when not already sorted),
  // so that each slab of kBrick i-layers is one contiguous run.
  // 8^3 bricks rather than 4^3: make-dataset 1.02-1.09x in side-by-side pairs,
  // mostly in the box filter's rim (docs/benchmarks.md); 16^3 slower.
  constexpr int kShift = 3, kBrick = 1 << kShift;
  std::vector<int64_t> sorted;
  if (!std::is_sorted(index, index + n)) {
    sorted.resize(n);
    for (size_t c = 0; c < n; ++c) sorted[c] = static_cast<int64_t>(c);
    std::sort(sorted.begin(), sorted.end(), [&](int64_t a, int64_t b) { return index[a] < index[b]; });
  }
  auto at = [&](size_t c) { return sorted.empty() ? static_cast<int64_t>(c) : sorted[c]; };
  std::vector<size_t> slab_start;  // runs with equal i >> kShift
  for (size_t c = 0; c < n; ++c)
    if (c == 0 || (index[at(c)] / R2) >> kShift != (index[at(c - 1)] / R2) >> kShift) slab_start.push_back(c);
  slab_start.push_back(n);

  const int nb = (R + kBrick - 1) / kBrick;  // bricks per axis
  const double h = 2.0 / R;
  const auto slabs = static_cast<int64_t>(slab_start.size()) - 1;
#pragma omp parallel
  {
    AabbTree::ClusterWorkspace ws;
    std::vector<int> count(static_cast<size_t>(nb) * nb + 1);
    std::vector<int64_t> order;  // positions in index, bucketed by brick
    std::vector<Eigen::Vector3d> points;
    std::vector<ClosestHit> hits;
#pragma omp for schedule(dynamic, 1)
    for (int64_t sl = 0; sl < slabs; ++sl) {
      const size_t begin = slab_start[sl], end = slab_start[sl + 1];
      // Counting sort of the slab's nodes by brick (j >> kShift, k >> kShift).
      auto brick = [&](int64_t idx) {
        return static_cast<int>((((idx / R) % R) >> kShift) * nb + ((idx % R) >> kShift));
      };
      std::fill(count.begin(), count.end(), 0);
      for (size_t c = begin; c < end; ++c) ++count[brick(index[at(c)]) + 1];
      for (size_t b = 0; b + 1 < count.size(); ++b) count[b + 1] += count[b];
      order.resize(end - begin);
      for (size_t c = begin; c < end; ++c) order[count[brick(index[at(c)])]++] = at(c);
      // count[b] is now the end of brick b's run (and the start of b + 1's).
      size_t first = 0;
      for (size_t b = 0; b + 1 < count.size() && first < order.size(); ++b) {
        const size_t last = static_cast<size_t>(count[b]);
        if (last == first) continue;
        points.clear();
        for (size_t o = first; o < last; ++o) {
          const int64_t idx = index[order[o]];
          points.emplace_back(-1 + h * static_cast<int>(idx / R2), -1 + h * static_cast<int>((idx / R) % R),
                              -1 + h * static_cast<int>(idx % R));
        }
        hits.resize(points.size());
        tree_.closest_cluster(points.data(), static_cast<int>(points.size()), max_distance, hits.data(), &ws);
        for (size_t o = first; o < last; ++o) {
          const ClosestHit& hit = hits[o - first];
          out[order[o]] = hit.triangle < 0 ? std::numeric_limits<float>::infinity()
                                           : static_cast<float>(signed_from(points[o - first], hit));
        }
        first = last;
      }
    }
  }
}

Grid SignedDistance::dense_grid(int resolution) const {
  check_resolution(resolution, "SignedDistance::dense_grid");
  Grid g(resolution, 0.0f);
  const int r = resolution;
  const double inf = std::numeric_limits<double>::infinity();
  // One column (i, j) per task: consecutive nodes seed each other.
#pragma omp parallel for collapse(2) schedule(dynamic, 4)
  for (int i = 0; i < r; ++i)
    for (int j = 0; j < r; ++j) {
      int hint = -1;
      for (int k = 0; k < r; ++k) g.at(i, j, k) = static_cast<float>(bounded(g.point(i, j, k), inf, &hint));
    }
  return g;
}

BandSamples SignedDistance::narrow_band(int resolution, double band) const {
  check_resolution(resolution, "SignedDistance::narrow_band");
  if (!(band > 0 && band < 4))
    throw Error("SignedDistance::narrow_band: band " + std::to_string(band) + " (expected 0 < band < 4)");
  const int R = resolution;
  const double h = 2.0 / R;
  const int64_t stride[3] = {static_cast<int64_t>(R) * R, R, 1};
  std::vector<uint8_t> mask(static_cast<size_t>(R) * R * R, 0);
  // Node range of coordinates [lo, hi] along one axis, clamped to the grid.
  auto lo_index = [&](double x) { return std::max(0, static_cast<int>(std::ceil((x + 1) / h))); };
  auto hi_index = [&](double x) { return std::min(R - 1, static_cast<int>(std::floor((x + 1) / h))); };

  const auto nf = static_cast<int64_t>(faces_.size());
#pragma omp parallel for schedule(dynamic, 64)
  for (int64_t f = 0; f < nf; ++f) {
    const auto& a = vertices_[faces_[f][0]];
    const auto& b = vertices_[faces_[f][1]];
    const auto& c = vertices_[faces_[f][2]];
    const Eigen::Vector3d lo = a.cwiseMin(b).cwiseMin(c).array() - band;
    const Eigen::Vector3d hi = a.cwiseMax(b).cwiseMax(c).array() + band;
    int i0[3], i1[3];
    for (int k = 0; k < 3; ++k) {
      i0[k] = lo_index(lo[k]);
      i1[k] = hi_index(hi[k]);
    }
    if (i0[0] > i1[0] || i0[1] > i1[1] || i0[2] > i1[2]) continue;
    // Sweep columns along the normal's dominant axis, keeping only the nodes
    // in the slab |n.(x - a)| < band (a necessary condition); pad one node for rounding.
    const Eigen::Vector3d& n = face_normal_[f];
    int ax = 0;
    for (int k = 1; k < 3; ++k)
      if (std::abs(n[k]) > std::abs(n[ax])) ax = k;
    const int u = (ax + 1) % 3, v = (ax + 2) % 3;
    const double off = n.dot(a);
    const bool trim = std::abs(n[ax]) > 0.1;
    for (int iu = i0[u]; iu <= i1[u]; ++iu) {
      const double xu = -1 + h * iu;
      for (int iv = i0[v]; iv <= i1[v]; ++iv) {
        const double xv = -1 + h * iv;
        int s0 = i0[ax], s1 = i1[ax];
        if (trim) {
          // Coordinate along ax where the plane distance is -band and +band.
          const double rest = n[u] * xu + n[v] * xv - off;
          double z0 = (-band - rest) / n[ax], z1 = (band - rest) / n[ax];
          if (z0 > z1) std::swap(z0, z1);
          s0 = std::max(s0, lo_index(z0) - 1);
          s1 = std::min(s1, hi_index(z1) + 1);
        }
        const int64_t base = iu * stride[u] + iv * stride[v];
        for (int s = s0; s <= s1; ++s) __atomic_store_n(&mask[base + s * stride[ax]], uint8_t{1}, __ATOMIC_RELAXED);
      }
    }
  }

  std::vector<int64_t> cand;
  size_t i = 0;
  for (; i + 8 <= mask.size(); i += 8) {  // skip empty runs eight bytes at a time
    uint64_t w;
    std::memcpy(&w, &mask[i], 8);
    if (w == 0) continue;
    for (size_t t = i; t < i + 8; ++t)
      if (mask[t]) cand.push_back(static_cast<int64_t>(t));
  }
  for (; i < mask.size(); ++i)
    if (mask[i]) cand.push_back(static_cast<int64_t>(i));
  mask = {};

  // The bound is padded so that a float-rounded |d| just under band is never lost.
  const double bound = band * (1 + 1e-6) + 1e-12;
  std::vector<float> dv(cand.size());
  const auto nc = static_cast<int64_t>(cand.size());
  bounded_nodes(R, cand.data(), cand.size(), bound, dv.data());
  BandSamples out;
  out.resolution = R;
  for (int64_t c = 0; c < nc; ++c)
    if (std::abs(dv[c]) < band) {
      out.index.push_back(cand[c]);
      out.d.push_back(dv[c]);
    }
  return out;
}

}  // namespace rafare::geometry

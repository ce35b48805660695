#include "rafare/render/rasterizer.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "rafare/core/error.h"

namespace rafare::render {
namespace {

constexpr int kSubBits = 8;  // 1/256 pixel vertex snapping
constexpr int64_t kOne = int64_t(1) << kSubBits;
constexpr double kGuard = double(1 << 21);  // pixels; keeps edge products inside int64
constexpr int kTile = 32;

struct ScreenVertex {
  int64_t x = 0, y = 0;  // snapped col, row, in 1/256 pixel
  double q = 0;          // depth key, screen-linear: ortho z, pinhole 1/z_c (larger = nearer)
  double inv_z = 0;      // pinhole 1/z_c (perspective-correct weights)
  bool ok = false;
};

// Edge function of (a -> b) at p: twice the signed area of (a, b, p).
inline int64_t edge(const ScreenVertex& a, const ScreenVertex& b, int64_t px, int64_t py) {
  return (b.x - a.x) * (py - a.y) - (b.y - a.y) * (px - a.x);
}

// Per-triangle constants, computed once: edge functions w_i(col, row) =
// e[i] + col * dx[i] + row * dy[i] in 1/65536 pixel^2, exact.
struct Setup {
  int64_t e[3], dx[3], dy[3];
  int64_t bias[3];     // 0 on a top or left edge, -1 otherwise (fill rule)
  double q[3];         // depth keys over the doubled area
  double inv_area;     // 1 / area (area > 0 after reordering)
  int c0, c1, r0, r1;  // inclusive pixel bounds clipped to the image; c0 > c1 when not drawn
  bool swapped;        // vertices 1 and 2 were exchanged to make the area positive
};

// Screen-space weights l of triangle t -> weights of its world-space attributes
// (l_i / z_i normalised) and the camera depth 1 / sum(l_i / z_i).
inline void perspective_correct(const Eigen::Vector3i& t, const std::vector<ScreenVertex>& sv, const float* l,
                                Eigen::Vector3f* bary, float* depth) {
  const double p0 = l[0] * sv[t[0]].inv_z, p1 = l[1] * sv[t[1]].inv_z, p2 = l[2] * sv[t[2]].inv_z;
  const double sum = p0 + p1 + p2;
  *bary = Eigen::Vector3f(float(p0 / sum), float(p1 / sum), float(p2 / sum));
  *depth = float(1.0 / sum);
}

inline int64_t floor_div(int64_t a, int64_t b) { return a >= 0 ? a / b : -((-a + b - 1) / b); }
inline int64_t ceil_div(int64_t a, int64_t b) { return -floor_div(-a, b); }

}  // namespace

Fragments rasterize(const std::vector<Eigen::Vector3d>& vertices,
                    const std::vector<Eigen::Vector3i>& faces, const Camera& camera) {
  camera.validate();
  const int W = camera.width(), H = camera.height();
  const bool persp = camera.is_perspective();
  const int nv = static_cast<int>(vertices.size());
  const int nf = static_cast<int>(faces.size());
  for (int f = 0; f < nf; ++f)
    for (int k = 0; k < 3; ++k)
      if (faces[f][k] < 0 || faces[f][k] >= nv)
        throw Error("rasterize: face " + std::to_string(f) + " has vertex index " + std::to_string(faces[f][k]) +
                    " (expected 0.." + std::to_string(nv - 1) + ")");

  double near = 0;
  if (persp) near = std::get<PinholeCamera>(camera.variant()).near;

  // 1. Project and snap.
  std::vector<ScreenVertex> sv(static_cast<size_t>(nv));
#pragma omp parallel for schedule(static)
  for (int i = 0; i < nv; ++i) {
    const Eigen::Vector3d p = camera.project(vertices[i]);
    ScreenVertex& s = sv[i];
    if (!p.allFinite()) continue;
    if (persp && !(p.z() > near)) continue;
    if (std::abs(p.x()) > kGuard || std::abs(p.y()) > kGuard) continue;
    s.x = std::llround(p.x() * kOne);
    s.y = std::llround(p.y() * kOne);
    s.inv_z = persp ? 1.0 / p.z() : 0.0;
    s.q = persp ? s.inv_z : p.z();
    s.ok = true;
  }

  // 2. Triangle setup: orientation, edge functions, bounds.
  std::vector<Setup> setup(static_cast<size_t>(nf));
#pragma omp parallel for schedule(static)
  for (int f = 0; f < nf; ++f) {
    Setup& s = setup[f];
    s.c0 = 1;
    s.c1 = 0;
    int a = faces[f][0], b = faces[f][1], c = faces[f][2];
    if (!sv[a].ok || !sv[b].ok || !sv[c].ok) continue;
    int64_t area = edge(sv[a], sv[b], sv[c].x, sv[c].y);
    if (area == 0) continue;
    s.swapped = area < 0;
    if (s.swapped) {
      std::swap(b, c);
      area = -area;
    }
    const ScreenVertex* V[3] = {&sv[a], &sv[b], &sv[c]};
    const int64_t xmin = std::min({V[0]->x, V[1]->x, V[2]->x}), xmax = std::max({V[0]->x, V[1]->x, V[2]->x});
    const int64_t ymin = std::min({V[0]->y, V[1]->y, V[2]->y}), ymax = std::max({V[0]->y, V[1]->y, V[2]->y});
    const int64_t c0 = std::max<int64_t>(0, ceil_div(xmin, kOne)), c1 = std::min<int64_t>(W - 1, floor_div(xmax, kOne));
    const int64_t r0 = std::max<int64_t>(0, ceil_div(ymin, kOne)), r1 = std::min<int64_t>(H - 1, floor_div(ymax, kOne));
    if (c0 > c1 || r0 > r1) continue;
    s.c0 = int(c0);
    s.c1 = int(c1);
    s.r0 = int(r0);
    s.r1 = int(r1);
    s.inv_area = 1.0 / double(area);
    // Edge i is opposite vertex i: w0 on V1->V2, w1 on V2->V0, w2 on V0->V1. With
    // area > 0 in row-down coordinates the inside is w > 0; an edge going up is a
    // left edge and a horizontal edge going right is a top edge.
    for (int i = 0; i < 3; ++i) {
      const ScreenVertex& P = *V[(i + 1) % 3];
      const ScreenVertex& Q = *V[(i + 2) % 3];
      const int64_t ex = Q.x - P.x, ey = Q.y - P.y;
      s.e[i] = edge(P, Q, 0, 0);
      s.dx[i] = -ey * kOne;
      s.dy[i] = ex * kOne;
      s.bias[i] = (ey < 0 || (ey == 0 && ex > 0)) ? 0 : -1;
      s.q[i] = V[i]->q * s.inv_area;
    }
  }

  // 3. Bin into tiles, in face order so ties resolve to the lowest face id.
  const int tx = (W + kTile - 1) / kTile, ty = (H + kTile - 1) / kTile;
  std::vector<std::vector<int>> bins(static_cast<size_t>(tx) * ty);
  for (int f = 0; f < nf; ++f) {
    const Setup& s = setup[f];
    if (s.c0 > s.c1) continue;
    for (int j = s.r0 / kTile; j <= s.r1 / kTile; ++j)
      for (int i = s.c0 / kTile; i <= s.c1 / kTile; ++i) bins[size_t(j) * tx + i].push_back(f);
  }

  // 4. Rasterise tiles, keeping per pixel the nearest (largest key) and the
  // farthest (smallest key) triangle with its screen-space weights, then write
  // the tile's pixels (all of them, so the outputs need no prior fill).
  Fragments out;
  out.width = W;
  out.height = H;
  const size_t n = size_t(W) * H;
  out.front_face.resize(n);
  out.back_face.resize(n);
  out.front_bary.resize(n);
  out.back_bary.resize(n);
  out.front_depth.resize(n);
  out.back_depth.resize(n);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  constexpr int kT2 = kTile * kTile;
#pragma omp parallel for schedule(dynamic, 1)
  for (int t = 0; t < tx * ty; ++t) {
    const auto& bin = bins[t];
    const int tc0 = (t % tx) * kTile, tr0 = (t / tx) * kTile;
    const int tc1 = std::min(W - 1, tc0 + kTile - 1), tr1 = std::min(H - 1, tr0 + kTile - 1);
    float fq[kT2], bq[kT2], fl[kT2][3], bl[kT2][3];
    int32_t fid[kT2], bid[kT2];
    std::fill(fq, fq + kT2, -std::numeric_limits<float>::infinity());
    std::fill(bq, bq + kT2, std::numeric_limits<float>::infinity());
    std::fill(fid, fid + kT2, -1);
    std::fill(bid, bid + kT2, -1);
    for (int f : bin) {
      const Setup& s = setup[f];
      const int c0 = std::max(s.c0, tc0), c1 = std::min(s.c1, tc1);
      const int r0 = std::max(s.r0, tr0), r1 = std::min(s.r1, tr1);
      if (c0 > c1 || r0 > r1) continue;
      int64_t w0r = s.e[0] + c0 * s.dx[0] + r0 * s.dy[0];
      int64_t w1r = s.e[1] + c0 * s.dx[1] + r0 * s.dy[1];
      int64_t w2r = s.e[2] + c0 * s.dx[2] + r0 * s.dy[2];
      // Local copies keep the loop in registers.
      const int64_t dx0 = s.dx[0], dx1 = s.dx[1], dx2 = s.dx[2];
      const int64_t b0 = s.bias[0], b1 = s.bias[1], b2 = s.bias[2];
      const double qs0 = s.q[0], qs1 = s.q[1], qs2 = s.q[2], ia = s.inv_area;
      // Weights are stored in the face's own vertex order (undoing the reorder).
      const int i1 = s.swapped ? 2 : 1, i2 = s.swapped ? 1 : 2;
      for (int r = r0; r <= r1; ++r) {
        int64_t w0 = w0r, w1 = w1r, w2 = w2r;
        const int row = (r - tr0) * kTile - tc0;
        for (int c = c0; c <= c1; ++c) {
          if (((w0 + b0) | (w1 + b1) | (w2 + b2)) >= 0) {
            const double d0 = double(w0), d1 = double(w1), d2 = double(w2);
            const float q = float(d0 * qs0 + d1 * qs1 + d2 * qs2);
            const int k = row + c;
            if (q > fq[k]) {
              fq[k] = q;
              fid[k] = f;
              fl[k][0] = float(d0 * ia);
              fl[k][i1] = float(d1 * ia);
              fl[k][i2] = float(d2 * ia);
            }
            if (q < bq[k]) {
              bq[k] = q;
              bid[k] = f;
              bl[k][0] = float(d0 * ia);
              bl[k][i1] = float(d1 * ia);
              bl[k][i2] = float(d2 * ia);
            }
          }
          w0 += dx0;
          w1 += dx1;
          w2 += dx2;
        }
        w0r += s.dy[0];
        w1r += s.dy[1];
        w2r += s.dy[2];
      }
    }
    // Screen-space weights -> perspective-correct for a pinhole camera; depth from the key.
    for (int r = tr0; r <= tr1; ++r) {
      const size_t g0 = size_t(r) * W;
      const int k0 = (r - tr0) * kTile - tc0;
      for (int c = tc0; c <= tc1; ++c) {
        const int k = k0 + c;
        const size_t g = g0 + c;
        out.front_face[g] = fid[k];
        out.back_face[g] = bid[k];
        if (fid[k] < 0) {
          out.front_bary[g].setZero();
          out.back_bary[g].setZero();
          out.front_depth[g] = nan;
          out.back_depth[g] = nan;
        } else if (!persp) {
          out.front_bary[g] = Eigen::Vector3f(fl[k][0], fl[k][1], fl[k][2]);
          out.back_bary[g] = Eigen::Vector3f(bl[k][0], bl[k][1], bl[k][2]);
          out.front_depth[g] = fq[k];
          out.back_depth[g] = bq[k];
        } else {
          perspective_correct(faces[fid[k]], sv, fl[k], &out.front_bary[g], &out.front_depth[g]);
          perspective_correct(faces[bid[k]], sv, bl[k], &out.back_bary[g], &out.back_depth[g]);
        }
      }
    }
  }
  return out;
}

}  // namespace rafare::render

#include "rafare/geometry/marching_cubes.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "rafare/core/error.h"

namespace rafare::geometry {
namespace {

// ---------------------------------------------------------------------------
// Cube topology. Corner c sits at offset (c & 1, c >> 1 & 1, c >> 2 & 1) along
// (i, j, k) = (x, y, z). Edge a*4 + m runs along axis a from its lower corner;
// m = bit(b1) + 2 bit(b2) for the other two axes b1 < b2. Face a*2 + s has the
// outward normal (2s - 1) e_a.
// ---------------------------------------------------------------------------
struct CubeTopology {
  int edge_lo[12], edge_hi[12];
  int face_corner[6][4];  // counter-clockwise seen from outside the cube
  int face_edge[6][4];    // face_edge[f][m] joins face_corner[f][m] and [m+1]
  bool share_face[12][12];

  static int edge_of(int c1, int c2) {
    const int d = c1 ^ c2;
    const int a = d == 1 ? 0 : d == 2 ? 1 : 2;
    const int lo = std::min(c1, c2);
    int m = 0, w = 1;
    for (int b = 0; b < 3; ++b)
      if (b != a) {
        m += w * ((lo >> b) & 1);
        w *= 2;
      }
    return a * 4 + m;
  }

  CubeTopology() {
    for (int c = 0; c < 8; ++c)
      for (int a = 0; a < 3; ++a)
        if (!(c >> a & 1)) {
          const int e = edge_of(c, c | 1 << a);
          edge_lo[e] = c;
          edge_hi[e] = c | 1 << a;
        }
    for (int a = 0; a < 3; ++a)
      for (int s = 0; s < 2; ++s) {
        // e_u x e_v = e_a for cyclic (a, u, v): (0,0),(1,0),(1,1),(0,1) turns
        // counter-clockwise about +e_a; the -e_a face takes the reverse.
        const int u = (a + 1) % 3, v = (a + 2) % 3;
        static const int uv_pos[4][2] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
        static const int uv_neg[4][2] = {{0, 0}, {0, 1}, {1, 1}, {1, 0}};
        const int f = a * 2 + s;
        for (int m = 0; m < 4; ++m) {
          const int* uv = s ? uv_pos[m] : uv_neg[m];
          face_corner[f][m] = s << a | uv[0] << u | uv[1] << v;
        }
        for (int m = 0; m < 4; ++m) face_edge[f][m] = edge_of(face_corner[f][m], face_corner[f][(m + 1) % 4]);
      }
    for (auto& row : share_face) std::fill(std::begin(row), std::end(row), false);
    for (int f = 0; f < 6; ++f)
      for (int m = 0; m < 4; ++m)
        for (int n = 0; n < 4; ++n) share_face[face_edge[f][m]][face_edge[f][n]] = true;
  }
};

// A contour polygon of one cell as edge ids, ordered so that its right-hand
// normal points toward increasing value.
//   kFan:    triangles (e0, e_m, e_m+1)
//   kQuad:   four edges, either diagonal is safe; the shorter is taken at run time
//   kCentre: triangles (centroid, e_m, e_m+1)
enum PolyMode : uint8_t { kFan = 0, kQuad = 1, kCentre = 2 };
struct Poly {
  uint8_t n = 0, mode = kFan;
  uint8_t e[12] = {};
};

// Per cube case (bit c set = corner c inside) and per choice at its ambiguous
// faces (bit q of `sub` = the q-th ambiguous face keeps its inside corners
// apart), the polygons. Derived here from the face rules, not written out.
struct Table {
  CubeTopology topo;
  uint8_t num_ambiguous[256];
  uint8_t ambiguous[256][6];
  uint32_t entry_base[256];
  std::vector<uint32_t> entry_first;  // polys of entry x: [entry_first[x], entry_first[x+1])
  std::vector<Poly> polys;

  Table() {
    uint32_t base = 0;
    for (int cs = 0; cs < 256; ++cs) {
      num_ambiguous[cs] = 0;
      for (int f = 0; f < 6; ++f) {
        bool in[4];
        for (int m = 0; m < 4; ++m) in[m] = cs >> topo.face_corner[f][m] & 1;
        if (in[0] == in[2] && in[1] == in[3] && in[0] != in[1]) ambiguous[cs][num_ambiguous[cs]++] = f;
      }
      entry_base[cs] = base;
      base += 1u << num_ambiguous[cs];
    }
    entry_first.reserve(base + 1);
    for (int cs = 0; cs < 256; ++cs)
      for (uint32_t sub = 0; sub < (1u << num_ambiguous[cs]); ++sub) {
        entry_first.push_back(static_cast<uint32_t>(polys.size()));
        build(cs, sub);
      }
    entry_first.push_back(static_cast<uint32_t>(polys.size()));
  }

  void build(int cs, uint32_t sub) {
    // Walking each face counter-clockwise from outside, a crossing from an outside
    // to an inside corner starts a segment and one from inside to outside ends it;
    // with the inside on the segment's right, the cell's loops come out oriented
    // and the two cells of a face traverse its segments in opposite directions.
    int next[12];
    std::fill(std::begin(next), std::end(next), -1);
    int q = 0;
    for (int f = 0; f < 6; ++f) {
      bool in[4];
      for (int m = 0; m < 4; ++m) in[m] = cs >> topo.face_corner[f][m] & 1;
      const bool amb = q < num_ambiguous[cs] && ambiguous[cs][q] == f;
      const bool apart = amb && (sub >> q & 1);
      if (amb) ++q;
      for (int m = 0; m < 4; ++m) {
        if (in[m] || !in[(m + 1) % 4]) continue;  // not an entering crossing
        int leave;
        if (amb) {
          leave = apart ? (m + 1) % 4 : (m + 3) % 4;
        } else {
          leave = (m + 1) % 4;
          while (!(in[leave] && !in[(leave + 1) % 4])) leave = (leave + 1) % 4;
        }
        next[topo.face_edge[f][m]] = topo.face_edge[f][leave];
      }
    }
    bool seen[12] = {};
    for (int start = 0; start < 12; ++start) {
      if (next[start] < 0 || seen[start]) continue;
      Poly p;
      for (int e = start; !seen[e]; e = next[e]) {
        seen[e] = true;
        p.e[p.n++] = static_cast<uint8_t>(e);
      }
      finish(&p);
      polys.push_back(p);
    }
  }

  // A diagonal between two vertices of one cube face could also be drawn by the
  // neighbour across that face; fans avoid such diagonals or use a centre vertex.
  bool safe_apex(const Poly& p, int a) const {
    for (int j = 0; j < p.n; ++j) {
      const int d = (j - a + p.n) % p.n;
      if (d > 1 && d < p.n - 1 && topo.share_face[p.e[a]][p.e[j]]) return false;
    }
    return true;
  }

  void finish(Poly* p) const {
    if (p->n == 3) return;
    if (p->n == 4) {
      const bool d02 = !topo.share_face[p->e[0]][p->e[2]], d13 = !topo.share_face[p->e[1]][p->e[3]];
      if (d02 && d13) {
        p->mode = kQuad;
      } else if (d02 || d13) {
        if (!d02) std::rotate(p->e, p->e + 1, p->e + 4);
      } else {
        p->mode = kCentre;
      }
      return;
    }
    for (int a = 0; a < p->n; ++a)
      if (safe_apex(*p, a)) {
        std::rotate(p->e, p->e + a, p->e + p->n);
        return;
      }
    p->mode = kCentre;
  }
};

const Table& table() {
  static const Table t;
  return t;
}

constexpr uint32_t kCentreBit = 1u << 31;
// A fixed slab split (depending on R only) keeps the output thread-count independent.
constexpr int kSlabLayers = 8;

struct Slab {
  std::vector<Eigen::Vector3d> pos;      // edge vertices: owned, then the next slab's first plane
  size_t owned = 0;                      // pos[0, owned) belong to this slab
  size_t first_plane = 0;                // vertices on this slab's first y/z plane
  std::vector<Eigen::Vector3d> centres;  // centre vertices (ids kCentreBit | c)
  std::vector<std::array<uint32_t, 3>> tris;
};

class Extractor {
 public:
  Extractor(const float* v, int r, float level)
      : v_(v), r_(r), words_((r + 63) / 64), level_(level), h_(2.0 / r), bits_(size_t(r) * r * words_, 0) {}

  TriangleMesh run() {
    signs();
    const int cells = r_ - 1;
    const int nslabs = (cells + kSlabLayers - 1) / kSlabLayers;
    std::vector<Slab> slabs(nslabs);
    table();  // built once, before the threads need it
    // Small grids run on the calling thread: waking a team costs more than they take.
#pragma omp parallel if (nslabs > 1)
    {
      std::vector<int32_t> y[2], z[2], x;
      for (auto* b : {&y[0], &y[1], &z[0], &z[1], &x}) b->resize(size_t(r_) * r_);
#pragma omp for schedule(dynamic, 1)
      for (int s = 0; s < nslabs; ++s)
        slab(s * kSlabLayers, std::min(cells, (s + 1) * kSlabLayers), s == nslabs - 1, y, z, x, &slabs[s]);
    }
    return merge(slabs);
  }

 private:
  const uint64_t* row(int i, int j) const { return &bits_[(size_t(i) * r_ + j) * words_]; }
  size_t index(int i, int j, int k) const { return (size_t(i) * r_ + j) * r_ + k; }

  // One bit per node, set where value < level; NaNs are reported by position.
  // This pass reads every value and dominates the run time, hence SSE.
  void signs() {
    size_t first_nan = SIZE_MAX;
#pragma omp parallel for schedule(dynamic, 4) reduction(min : first_nan) if (r_ >= 32)
    for (int i = 0; i < r_; ++i)
      for (int j = 0; j < r_; ++j) {
        const float* src = v_ + index(i, j, 0);
        uint64_t* dst = &bits_[(size_t(i) * r_ + j) * words_];
        unsigned nan = 0;
        for (int w = 0; w < words_; ++w) {
          uint64_t b = 0;
          const int k0 = w * 64, k1 = std::min(r_, k0 + 64);
          int k = k0;
#if defined(__SSE2__)
          const __m128 lv = _mm_set1_ps(level_);
          for (; k + 4 <= k1; k += 4) {
            const __m128 x = _mm_loadu_ps(src + k);
            b |= uint64_t(_mm_movemask_ps(_mm_cmplt_ps(x, lv))) << (k - k0);
            nan |= unsigned(_mm_movemask_ps(_mm_cmpunord_ps(x, x)));
          }
#endif
          for (; k < k1; ++k) {
            b |= uint64_t(src[k] < level_) << (k - k0);
            nan |= unsigned(std::isnan(src[k]));
          }
          dst[w] = b;
        }
        if (nan && first_nan == SIZE_MAX)
          for (int k = 0; k < r_; ++k)
            if (std::isnan(src[k])) {
              first_nan = index(i, j, k);
              break;
            }
      }
    if (first_nan != SIZE_MAX) {
      const size_t k = first_nan % r_, j = first_nan / r_ % r_, i = first_nan / r_ / r_;
      throw Error("marching_cubes: grid value at [" + std::to_string(i) + "," + std::to_string(j) + "," +
                  std::to_string(k) + "] is NaN; expected finite values");
    }
  }

  // Bit k of the result: bits k and k+1 of `a` differ, for k < r-1.
  uint64_t z_changes(const uint64_t* a, int w) const {
    const uint64_t up = (a[w] >> 1) | (w + 1 < words_ ? a[w + 1] << 63 : 0);
    return (a[w] ^ up) & valid_mask(w, r_ - 1);
  }
  uint64_t valid_mask(int w, int n) const {  // bits of word w below index n
    const int left = n - w * 64;
    return left >= 64 ? ~uint64_t(0) : left <= 0 ? 0 : (uint64_t(1) << left) - 1;
  }

  uint32_t vertex(Slab* out, size_t a, size_t b, int i, int j, int k, int axis) const {
    // Interpolated from the lower-index node so every cell and slab gets the same point.
    const double va = v_[a], vb = v_[b];
    const double t = (double(level_) - va) / (vb - va);
    Eigen::Vector3d p(-1 + h_ * i, -1 + h_ * j, -1 + h_ * k);
    p[axis] += t * h_;
    out->pos.push_back(p);
    return static_cast<uint32_t>(out->pos.size() - 1);
  }

  // Vertices of the y and z edges of node plane i (row by row), ids into y/z.
  void plane_yz(int i, std::vector<int32_t>& y, std::vector<int32_t>& z, Slab* out) const {
    for (int j = 0; j < r_; ++j) {
      const uint64_t* a = row(i, j);
      const uint64_t* b = j + 1 < r_ ? row(i, j + 1) : nullptr;
      for (int w = 0; w < words_; ++w) {
        for (uint64_t m = z_changes(a, w); m; m &= m - 1) {
          const int k = w * 64 + __builtin_ctzll(m);
          z[size_t(j) * r_ + k] = vertex(out, index(i, j, k), index(i, j, k + 1), i, j, k, 2);
        }
        if (!b) continue;
        for (uint64_t m = a[w] ^ b[w]; m; m &= m - 1) {
          const int k = w * 64 + __builtin_ctzll(m);
          y[size_t(j) * r_ + k] = vertex(out, index(i, j, k), index(i, j + 1, k), i, j, k, 1);
        }
      }
    }
  }

  // Vertices of the x edges between node planes i and i+1.
  void layer_x(int i, std::vector<int32_t>& x, Slab* out) const {
    for (int j = 0; j < r_; ++j) {
      const uint64_t *a = row(i, j), *b = row(i + 1, j);
      for (int w = 0; w < words_; ++w)
        for (uint64_t m = a[w] ^ b[w]; m; m &= m - 1) {
          const int k = w * 64 + __builtin_ctzll(m);
          x[size_t(j) * r_ + k] = vertex(out, index(i, j, k), index(i + 1, j, k), i, j, k, 0);
        }
    }
  }

  void slab(int c0, int c1, bool last, std::vector<int32_t>* y, std::vector<int32_t>* z, std::vector<int32_t>& x,
            Slab* out) const {
    plane_yz(c0, y[c0 & 1], z[c0 & 1], out);
    out->first_plane = out->pos.size();
    for (int i = c0; i < c1; ++i) {
      layer_x(i, x, out);
      if (i + 1 == c1 && !last) out->owned = out->pos.size();
      plane_yz(i + 1, y[(i + 1) & 1], z[(i + 1) & 1], out);
      cells(i, y, z, x, out);
    }
    if (last) out->owned = out->pos.size();
  }

  // Cells of layer i (between node planes i and i+1).
  void cells(int i, std::vector<int32_t>* y, std::vector<int32_t>* z, std::vector<int32_t>& x, Slab* out) const {
    const Table& T = table();
    const CubeTopology& topo = T.topo;
    // Edge e of cell (i,j,k) has its id at base[e][j*R + k + off[e]].
    const int32_t* base[12];
    size_t off[12];
    for (int e = 0; e < 12; ++e) {
      const int lo = topo.edge_lo[e], dx = lo & 1, dy = lo >> 1 & 1, dz = lo >> 2 & 1;
      switch (e / 4) {
        case 0: base[e] = x.data(); off[e] = size_t(dy) * r_ + dz; break;
        case 1: base[e] = y[(i + dx) & 1].data(); off[e] = dz; break;
        default: base[e] = z[(i + dx) & 1].data(); off[e] = size_t(dy) * r_; break;
      }
    }
    const size_t corner_off[8] = {0,
                                  size_t(r_) * r_,
                                  size_t(r_),
                                  size_t(r_) * r_ + r_,
                                  1,
                                  size_t(r_) * r_ + 1,
                                  size_t(r_) + 1,
                                  size_t(r_) * r_ + r_ + 1};
    for (int j = 0; j + 1 < r_; ++j) {
      const uint64_t* rows[4] = {row(i, j), row(i + 1, j), row(i, j + 1), row(i + 1, j + 1)};
      for (int w = 0; w < words_; ++w) {
        // A cell is active unless its 8 corners agree: skip uniform runs word by word.
        uint64_t any = 0, all = ~uint64_t(0), any_n = 0, all_n = ~uint64_t(0);
        for (const uint64_t* rw : rows) {
          any |= rw[w];
          all &= rw[w];
          const uint64_t n = w + 1 < words_ ? rw[w + 1] : 0;
          any_n |= n;
          all_n &= n;
        }
        const uint64_t any1 = (any >> 1) | (any_n << 63), all1 = (all >> 1) | (all_n << 63);
        uint64_t active = (any | any1) & ~(all & all1) & valid_mask(w, r_ - 1);
        for (; active; active &= active - 1) {
          const int k = w * 64 + __builtin_ctzll(active);
          unsigned cs = 0;
          for (int dz = 0; dz < 2; ++dz) {
            const int kk = k + dz;
            for (int q = 0; q < 4; ++q) cs |= unsigned(rows[q][kk >> 6] >> (kk & 63) & 1) << (q | dz << 2);
          }
          uint32_t sub = 0;
          if (const int na = T.num_ambiguous[cs]) {
            const float* c0 = v_ + index(i, j, k);
            double f[8];
            for (int c = 0; c < 8; ++c) f[c] = double(c0[corner_off[c]]) - double(level_);
            for (int q = 0; q < na; ++q) {
              // Asymptotic decider: the bilinear saddle is outside (>= level), so the
              // inside corners stay apart, iff the inside diagonal's product of
              // (value - level) is <= the outside one's. Both cells of the face
              // compute the same two products, so they agree.
              const int* fc = topo.face_corner[T.ambiguous[cs][q]];
              const double p02 = f[fc[0]] * f[fc[2]], p13 = f[fc[1]] * f[fc[3]];
              const bool inside02 = cs >> fc[0] & 1;
              const bool apart = inside02 ? p02 <= p13 : p13 <= p02;
              sub |= uint32_t(apart) << q;
            }
          }
          const uint32_t entry = T.entry_base[cs] + sub;
          const size_t cell = size_t(j) * r_ + k;
          for (uint32_t pi = T.entry_first[entry]; pi < T.entry_first[entry + 1]; ++pi) {
            const Poly& p = T.polys[pi];
            uint32_t id[12];
            for (int m = 0; m < p.n; ++m) id[m] = static_cast<uint32_t>(base[p.e[m]][cell + off[p.e[m]]]);
            emit(p, id, out);
          }
        }
      }
    }
  }

  static void emit(const Poly& p, const uint32_t* id, Slab* out) {
    if (p.mode == kCentre) {
      Eigen::Vector3d c = Eigen::Vector3d::Zero();
      for (int m = 0; m < p.n; ++m) c += out->pos[id[m]];
      out->centres.push_back(c / p.n);
      const uint32_t cid = kCentreBit | static_cast<uint32_t>(out->centres.size() - 1);
      for (int m = 0; m < p.n; ++m) out->tris.push_back({cid, id[m], id[(m + 1) % p.n]});
      return;
    }
    int a = 0;
    if (p.mode == kQuad &&
        (out->pos[id[1]] - out->pos[id[3]]).squaredNorm() < (out->pos[id[0]] - out->pos[id[2]]).squaredNorm())
      a = 1;  // the shorter diagonal gives the better-shaped pair
    for (int m = 1; m + 1 < p.n; ++m)
      out->tris.push_back({id[a], id[(a + m) % p.n], id[(a + m + 1) % p.n]});
  }

  TriangleMesh merge(std::vector<Slab>& slabs) const {
    const size_t n = slabs.size();
    std::vector<size_t> vbase(n + 1, 0), fbase(n + 1, 0);
    for (size_t s = 0; s < n; ++s) {
      vbase[s + 1] = vbase[s] + slabs[s].owned + slabs[s].centres.size();
      fbase[s + 1] = fbase[s] + slabs[s].tris.size();
      // The tail of slab s is the first plane of slab s+1, computed the same way.
      if (s + 1 < n && slabs[s].pos.size() - slabs[s].owned != slabs[s + 1].first_plane)
        throw Error("marching_cubes: internal error, slab seams disagree");
    }
    if (vbase[n] > size_t(INT32_MAX) || fbase[n] > size_t(INT32_MAX))
      throw Error("marching_cubes: " + std::to_string(vbase[n]) + " vertices exceed the mesh's 32-bit indices");
    TriangleMesh mesh;
    mesh.vertices.resize(vbase[n]);
    mesh.faces.resize(fbase[n]);
#pragma omp parallel for schedule(dynamic, 1) if (n > 1)
    for (long s = 0; s < long(n); ++s) {
      const Slab& sl = slabs[s];
      std::copy(sl.pos.begin(), sl.pos.begin() + sl.owned, mesh.vertices.begin() + vbase[s]);
      std::copy(sl.centres.begin(), sl.centres.end(), mesh.vertices.begin() + vbase[s] + sl.owned);
      const size_t centre0 = vbase[s] + sl.owned, next0 = vbase[s + 1];
      for (size_t t = 0; t < sl.tris.size(); ++t) {
        Eigen::Vector3i f;
        for (int m = 0; m < 3; ++m) {
          const uint32_t l = sl.tris[t][m];
          const size_t g = (l & kCentreBit) ? centre0 + (l & ~kCentreBit) : l < sl.owned ? vbase[s] + l : next0 + (l - sl.owned);
          f[m] = static_cast<int>(g);
        }
        mesh.faces[fbase[s] + t] = f;
      }
      std::vector<Eigen::Vector3d>().swap(slabs[s].pos);  // free as we go
    }
    return mesh;
  }

  const float* v_;
  int r_, words_;
  float level_;
  double h_;
  std::vector<uint64_t> bits_;
};

}  // namespace

TriangleMesh marching_cubes(const float* values, int resolution, float level) {
  if (resolution < 2) throw Error("marching_cubes: resolution " + std::to_string(resolution) + ", expected >= 2");
  if (!values) throw Error("marching_cubes: values is null");
  if (std::isnan(level)) throw Error("marching_cubes: level is NaN");
  return Extractor(values, resolution, level).run();
}

TriangleMesh marching_cubes(const Grid& grid, float level) {
  const size_t r = grid.resolution > 0 ? size_t(grid.resolution) : 0;
  if (grid.values.size() != r * r * r)
    throw Error("marching_cubes: grid has " + std::to_string(grid.values.size()) + " values for resolution " +
                std::to_string(grid.resolution) + ", expected R^3 = " + std::to_string(r * r * r));
  return marching_cubes(grid.values.data(), grid.resolution, level);
}

}  // namespace rafare::geometry

#include "rafare/geometry/aabb_tree.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <string>

#include "rafare/core/error.h"

namespace rafare::geometry {

namespace {

// Barycentric weights below this (relative) snap to the edge or corner.
constexpr double kSnap = 1e-7;

ClosestHit make_hit(const Eigen::Vector3d& p, const Eigen::Vector3d& q, Feature f, int local) {
  ClosestHit h;
  h.point = q;
  h.distance = (p - q).squaredNorm();  // squared here; callers take the root once
  h.feature = f;
  h.local = local;
  return h;
}

// Point on segment corner e -> corner e+1 at parameter t, snapped to a corner
// when t is within kSnap of an end.
ClosestHit edge_hit(const Eigen::Vector3d& p, const Eigen::Vector3d& s, const Eigen::Vector3d& t_end, double t,
                    int e) {
  if (t <= kSnap) return make_hit(p, s, Feature::kVertex, e);
  if (t >= 1 - kSnap) return make_hit(p, t_end, Feature::kVertex, (e + 1) % 3);
  return make_hit(p, s + t * (t_end - s), Feature::kEdge, e);
}

// Squared-distance version used inside the tree (no square root per triangle).
ClosestHit closest_sq(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                      const Eigen::Vector3d& c) {
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return make_hit(p, a, Feature::kVertex, 0);
  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return make_hit(p, b, Feature::kVertex, 1);
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return edge_hit(p, a, b, d1 / (d1 - d3), 0);
  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return make_hit(p, c, Feature::kVertex, 2);
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return edge_hit(p, c, a, 1 - d2 / (d2 - d6), 2);  // edge 2 runs c -> a
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0)
    return edge_hit(p, b, c, (d4 - d3) / ((d4 - d3) + (d5 - d6)), 1);
  const double sum = va + vb + vc;
  if (!(sum > 0)) {
    // Degenerate triangle that slipped through the region tests: best of its edges.
    auto seg = [&](const Eigen::Vector3d& s, const Eigen::Vector3d& e, int k) {
      const Eigen::Vector3d d = e - s;
      const double l2 = d.squaredNorm();
      const double t = l2 > 0 ? std::clamp((p - s).dot(d) / l2, 0.0, 1.0) : 0.0;
      return edge_hit(p, s, e, t, k);
    };
    ClosestHit best = seg(a, b, 0);
    for (auto h : {seg(b, c, 1), seg(c, a, 2)})
      if (h.distance < best.distance) best = h;
    return best;
  }
  const double v = vb / sum, w = vc / sum, u = 1 - v - w;
  const Eigen::Vector3d q = a + v * ab + w * ac;
  // Snap to the feature the weights say we are on (u ~ 0: edge b-c, etc.).
  const bool su = u < kSnap, sv = v < kSnap, sw = w < kSnap;
  const int nsnap = su + sv + sw;
  if (nsnap == 0) return make_hit(p, q, Feature::kFace, 0);
  if (nsnap >= 2) {
    const int corner = !su ? 0 : (!sv ? 1 : 2);
    return make_hit(p, q, Feature::kVertex, corner);
  }
  return make_hit(p, q, Feature::kEdge, su ? 1 : (sv ? 2 : 0));
}

inline double box_sq(const double* lo, const double* hi, const Eigen::Vector3d& p) {
  double d = 0;
  for (int k = 0; k < 3; ++k) {
    const double e = std::max({lo[k] - p[k], 0.0, p[k] - hi[k]});
    d += e * e;
  }
  return d;
}

}  // namespace

ClosestHit closest_point_on_triangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                     const Eigen::Vector3d& c) {
  ClosestHit h = closest_sq(p, a, b, c);
  h.distance = std::sqrt(h.distance);
  h.triangle = 0;
  return h;
}

AabbTree::AabbTree(const TriangleMesh& mesh, int leaf_size) {
  const int nf = static_cast<int>(mesh.faces.size());
  if (nf == 0) throw Error("AabbTree: mesh has no faces (expected at least one triangle)");
  if (leaf_size < 1) throw Error("AabbTree: leaf_size " + std::to_string(leaf_size) + " (expected >= 1)");
  const int nv = static_cast<int>(mesh.vertices.size());
  std::vector<Eigen::Vector3d> lo(nf), hi(nf), centroid(nf);
  for (int f = 0; f < nf; ++f) {
    for (int k = 0; k < 3; ++k)
      if (mesh.faces[f][k] < 0 || mesh.faces[f][k] >= nv)
        throw Error("AabbTree: face " + std::to_string(f) + " references vertex " + std::to_string(mesh.faces[f][k]) +
                    " of " + std::to_string(nv));
    const auto& a = mesh.vertices[mesh.faces[f][0]];
    const auto& b = mesh.vertices[mesh.faces[f][1]];
    const auto& c = mesh.vertices[mesh.faces[f][2]];
    lo[f] = a.cwiseMin(b).cwiseMin(c);
    hi[f] = a.cwiseMax(b).cwiseMax(c);
    centroid[f] = (a + b + c) / 3;
  }
  std::vector<int> order(nf);
  for (int f = 0; f < nf; ++f) order[f] = f;
  nodes_.reserve(2 * (nf / leaf_size + 1));
  build(order, centroid, lo, hi, 0, nf, leaf_size);
  corners_.resize(3 * static_cast<size_t>(nf));
  tri_id_ = order;
  slot_of_.resize(nf);
  for (int s = 0; s < nf; ++s) slot_of_[order[s]] = s;
  for (int s = 0; s < nf; ++s)
    for (int k = 0; k < 3; ++k) corners_[3 * s + k] = mesh.vertices[mesh.faces[order[s]][k]];
  build_dipoles();
  build_planes();
}

int AabbTree::build(std::vector<int>& order, std::vector<Eigen::Vector3d>& centroid,
                    const std::vector<Eigen::Vector3d>& lo, const std::vector<Eigen::Vector3d>& hi, int begin, int end,
                    int leaf_size) {
  const int id = static_cast<int>(nodes_.size());
  nodes_.push_back({});
  Eigen::Vector3d blo = lo[order[begin]], bhi = hi[order[begin]];
  Eigen::Vector3d clo = centroid[order[begin]], chi = clo;
  for (int i = begin + 1; i < end; ++i) {
    blo = blo.cwiseMin(lo[order[i]]);
    bhi = bhi.cwiseMax(hi[order[i]]);
    clo = clo.cwiseMin(centroid[order[i]]);
    chi = chi.cwiseMax(centroid[order[i]]);
  }
  for (int k = 0; k < 3; ++k) {
    nodes_[id].lo[k] = blo[k];
    nodes_[id].hi[k] = bhi[k];
  }
  if (end - begin <= leaf_size) {
    nodes_[id].first = begin;
    nodes_[id].count = end - begin;
    return id;
  }
  // Median split on the widest centroid axis: balanced, depth log2(F / leaf).
  int axis = 0;
  const Eigen::Vector3d ext = chi - clo;
  if (ext[1] > ext[axis]) axis = 1;
  if (ext[2] > ext[axis]) axis = 2;
  const int mid = begin + (end - begin) / 2;
  std::nth_element(order.begin() + begin, order.begin() + mid, order.begin() + end,
                   [&](int x, int y) { return centroid[x][axis] < centroid[y][axis]; });
  build(order, centroid, lo, hi, begin, mid, leaf_size);
  const int right = build(order, centroid, lo, hi, mid, end, leaf_size);
  nodes_[id].first = right;
  nodes_[id].count = 0;
  return id;
}

inline void AabbTree::consider(int s, const Eigen::Vector3d& p, double* best_sq, ClosestHit* best) const {
  ClosestHit h = closest_sq(p, corners_[3 * s], corners_[3 * s + 1], corners_[3 * s + 2]);
  const int id = tri_id_[s];
  // Lexicographic (distance, triangle id): independent of the visiting order.
  if (h.distance < *best_sq || (h.distance == *best_sq && best->triangle >= 0 && id < best->triangle)) {
    *best_sq = h.distance;
    *best = h;
    best->triangle = id;
  }
}

ClosestHit AabbTree::closest(const Eigen::Vector3d& p, double max_distance, int hint) const {
  ClosestHit best;
  double best_sq = max_distance * max_distance;
  if (!(max_distance < std::numeric_limits<double>::infinity()))
    best_sq = std::numeric_limits<double>::infinity();
  auto consider = [&](int s) { this->consider(s, p, &best_sq, &best); };
  if (hint >= 0 && hint < static_cast<int>(slot_of_.size())) consider(slot_of_[hint]);
  struct Entry {
    int node;
    double d;
  };
  Entry stack[128];
  int top = 0;
  // Boxes at exactly the best distance are still opened (strict >), for the tie rule.
  const double root_d = box_sq(nodes_[0].lo, nodes_[0].hi, p);
  if (root_d <= best_sq) stack[top++] = {0, root_d};
  while (top > 0) {
    const Entry e = stack[--top];
    if (e.d > best_sq) continue;
    const Node& n = nodes_[e.node];
    if (n.count > 0) {
      for (int s = n.first; s < n.first + n.count; ++s) consider(s);
      continue;
    }
    const int l = e.node + 1, r = n.first;
    const double dl = box_sq(nodes_[l].lo, nodes_[l].hi, p);
    const double dr = box_sq(nodes_[r].lo, nodes_[r].hi, p);
    // Push the farther child first so the nearer one is searched first.
    if (dl <= dr) {
      if (dr <= best_sq) stack[top++] = {r, dr};
      if (dl <= best_sq) stack[top++] = {l, dl};
    } else {
      if (dl <= best_sq) stack[top++] = {l, dl};
      if (dr <= best_sq) stack[top++] = {r, dr};
    }
  }
  if (best.triangle >= 0) best.distance = std::sqrt(best_sq);
  return best;
}

void AabbTree::build_planes() {
  const int ns = static_cast<int>(tri_id_.size());
  planes_.assign(ns, Planes{});
  for (int s = 0; s < ns; ++s) {
    const Eigen::Vector3d* v = &corners_[3 * s];
    const Eigen::Vector3d ab = v[1] - v[0], ac = v[2] - v[0];
    const Eigen::Vector3d cr = ab.cross(ac);
    const double area2 = cr.norm();
    // The cross product's direction is accurate to ~1e-16 / sin(angle at corner 0):
    // below sin 1e-6 leave the bound at zero (the triangle is always tested exactly).
    if (!(area2 > 1e-6 * ab.norm() * ac.norm())) continue;
    Planes& pl = planes_[s];
    const Eigen::Vector3d n = cr / area2;
    for (int k = 0; k < 3; ++k) pl.dir[0][k] = n[k];
    pl.off[0] = n.dot(v[0]);
    for (int e = 0; e < 3; ++e) {
      const Eigen::Vector3d u = n.cross(v[(e + 1) % 3] - v[e]).normalized();
      for (int k = 0; k < 3; ++k) pl.dir[e + 1][k] = u[k];
      pl.off[e + 1] = u.dot(v[e]);
    }
  }
}

void AabbTree::closest_cluster(const Eigen::Vector3d* points, int n, double max_distance, ClosestHit* out,
                               ClusterWorkspace* ws) const {
  if (n <= 0) return;
  const double inf = std::numeric_limits<double>::infinity();
  if (n < 4) {  // not worth gathering
    for (int i = 0; i < n; ++i) out[i] = closest(points[i], max_distance, i > 0 ? out[i - 1].triangle : -1);
    return;
  }
  Eigen::Vector3d blo = points[0], bhi = points[0];
  for (int i = 1; i < n; ++i) {
    blo = blo.cwiseMin(points[i]);
    bhi = bhi.cwiseMax(points[i]);
  }
  const Eigen::Vector3d c = 0.5 * (blo + bhi);
  const double rho = 0.5 * (bhi - blo).norm();  // every point is within rho of c

  // d(p) <= d(c) + rho for every point, and nothing beyond max_distance counts,
  // so only triangles within min(d(c) + rho, max_distance) of the box can be nearest.
  // The relative and absolute pads swamp double rounding.
  const bool bounded = max_distance < inf;
  const double reach = bounded ? (max_distance + rho) * (1 + 1e-9) + 1e-12 : inf;
  const ClosestHit hc = closest(c, reach, ws->hint);
  if (hc.triangle < 0) {  // every point is at least max_distance away from the surface
    for (int i = 0; i < n; ++i) out[i] = ClosestHit();
    return;
  }
  ws->hint = hc.triangle;
  const double t = std::min(hc.distance + rho, max_distance) * (1 + 1e-9) + 1e-12;
  const double t2 = t * t;

  std::vector<int>& slots = ws->slots;
  slots.clear();
  double far2 = 0;  // max squared distance of a candidate's corner from c
  {
    auto box_box_sq = [&](const double* lo, const double* hi) {
      double d = 0;
      for (int k = 0; k < 3; ++k) {
        const double e = std::max({lo[k] - bhi[k], 0.0, blo[k] - hi[k]});
        d += e * e;
      }
      return d;
    };
    int stack[128];
    int top = 0;
    stack[top++] = 0;
    while (top > 0) {
      const Node& nd = nodes_[stack[--top]];
      if (box_box_sq(nd.lo, nd.hi) > t2) continue;
      if (nd.count == 0) {
        stack[top++] = nd.first;
        stack[top++] = static_cast<int>(&nd - nodes_.data()) + 1;
        continue;
      }
      for (int s = nd.first; s < nd.first + nd.count; ++s) {
        const Eigen::Vector3d* v = &corners_[3 * s];
        const Eigen::Vector3d lo = v[0].cwiseMin(v[1]).cwiseMin(v[2]), hi = v[0].cwiseMax(v[1]).cwiseMax(v[2]);
        if (box_box_sq(lo.data(), hi.data()) > t2) continue;
        slots.push_back(s);
        for (int k = 0; k < 3; ++k) far2 = std::max(far2, (v[k] - c).squaredNorm());
      }
    }
  }
  const int m = static_cast<int>(slots.size());
  if (m == 0) {
    for (int i = 0; i < n; ++i) out[i] = ClosestHit();
    return;
  }

  // Structure of arrays, kLanes candidates per block: for plane q (0: face, 1..3:
  // edges) lanes [4q + 0..2] hold its direction and [4q + 3] its offset
  // relative to c (in double, then rounded).
  using Lanes = ClusterWorkspace::Lanes;
  constexpr int kLanes = sizeof(Lanes) / sizeof(float);
  const int blocks = (m + kLanes - 1) / kLanes;
  ws->planes.assign(16 * static_cast<size_t>(blocks), Lanes{});
  for (int j = m; j < blocks * kLanes; ++j)  // padding: face plane offset -1e30, bound +inf
    ws->planes[16 * static_cast<size_t>(j / kLanes) + 3][j % kLanes] = -1e30f;
  for (int j = 0; j < m; ++j) {
    const Planes& pl = planes_[slots[j]];
    Lanes* blk = &ws->planes[16 * static_cast<size_t>(j / kLanes)];
    const int lane = j % kLanes;
    for (int q = 0; q < 4; ++q) {
      const double* d = pl.dir[q];
      blk[4 * q + 0][lane] = static_cast<float>(d[0]);
      blk[4 * q + 1][lane] = static_cast<float>(d[1]);
      blk[4 * q + 2][lane] = static_cast<float>(d[2]);
      blk[4 * q + 3][lane] = static_cast<float>(pl.off[q] - (d[0] * c[0] + d[1] * c[1] + d[2] * c[2]));
    }
  }
  // Float error of the bound: a few units of 6e-8 times the magnitudes
  // involved (|p - c| <= rho, plane offsets <= sqrt(far2)); 1e-5 leaves a wide pad.
  const double margin = 1e-5 * (std::sqrt(far2) + rho) + 1e-300;
  auto threshold = [&](double best_sq) {
    if (!(best_sq < inf)) return std::numeric_limits<float>::infinity();
    const double r = std::sqrt(best_sq) + margin;
    return static_cast<float>(r * r * (1 + 1e-6));
  };
  ws->bound_sq.resize(kLanes * static_cast<size_t>(blocks));
  float* bsq = ws->bound_sq.data();

  typedef int32_t Ints __attribute__((vector_size(sizeof(Lanes))));
  auto any_lane = [](Ints mask) {
    uint64_t u[sizeof(Ints) / 8];
    std::memcpy(u, &mask, sizeof mask);
    uint64_t any = 0;
    for (const uint64_t w : u) any |= w;
    return any != 0;
  };
  Ints lane_index;
  for (int l = 0; l < kLanes; ++l) lane_index[l] = l;

  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d& p = points[i];
    const float qx = static_cast<float>(p[0] - c[0]), qy = static_cast<float>(p[1] - c[1]),
                qz = static_cast<float>(p[2] - c[2]);
    const Lanes zero = {};
    // Lower bound of the squared distance to each candidate: the triangle lies
    // in its plane and in each edge's inner half-plane, so
    // |p - x|^2 >= (n.p - n.a)^2 + max_e(u_e.v_e - u_e.p, 0)^2 for x on it.
    // Padding lanes come out as +inf. Tracks the smallest bound per lane.
    Lanes min_lb = zero + std::numeric_limits<float>::infinity();
    Ints min_at = lane_index;
    for (int b = 0; b < blocks; ++b) {
      const Lanes* P = &ws->planes[16 * static_cast<size_t>(b)];
      const Lanes h = P[0] * qx + P[1] * qy + P[2] * qz - P[3];
      const Lanes s0 = P[4] * qx + P[5] * qy + P[6] * qz - P[7];
      const Lanes s1 = P[8] * qx + P[9] * qy + P[10] * qz - P[11];
      const Lanes s2 = P[12] * qx + P[13] * qy + P[14] * qz - P[15];
      Lanes e = s0 < s1 ? s0 : s1;
      e = e < s2 ? e : s2;
      e = e < zero ? e : zero;
      const Lanes lb = h * h + e * e;
      std::memcpy(bsq + kLanes * b, &lb, sizeof lb);
      const Ints lower = lb < min_lb;
      min_lb = lower ? lb : min_lb;
      min_at = lower ? lane_index + b * kLanes : min_at;
    }
    // Exact tests: first the candidate with the smallest bound (usually the
    // answer), then every candidate whose bound does not exclude it.
    int first = min_at[0];
    for (int l = 1; l < kLanes; ++l)
      if (min_lb[l] < min_lb[0] || (min_lb[l] == min_lb[0] && min_at[l] < first)) {
        min_lb[0] = min_lb[l];
        first = min_at[l];
      }
    ClosestHit best;
    double best_sq = max_distance * max_distance;
    if (!bounded) best_sq = inf;
    consider(slots[first], p, &best_sq, &best);
    float thr = threshold(best_sq);
    for (int b = 0; b < blocks; ++b) {
      Lanes lb;
      std::memcpy(&lb, bsq + kLanes * b, sizeof lb);
      if (!any_lane(lb <= thr)) continue;
      for (int j = b * kLanes; j < std::min(m, (b + 1) * kLanes); ++j) {
        if (!(bsq[j] <= thr) || j == first) continue;
        const double before = best_sq;
        consider(slots[j], p, &best_sq, &best);
        if (best_sq != before) thr = threshold(best_sq);
      }
    }
    if (best.triangle >= 0) best.distance = std::sqrt(best_sq);
    out[i] = best;
  }
}

void AabbTree::build_dipoles() {
  dipoles_.resize(nodes_.size());
  std::vector<double> area(nodes_.size());
  // Children follow their parent in the array: a reverse sweep is bottom-up.
  for (int id = static_cast<int>(nodes_.size()) - 1; id >= 0; --id) {
    const Node& n = nodes_[id];
    Dipole& d = dipoles_[id];
    d.normal.setZero();
    if (n.count > 0) {
      Eigen::Vector3d weighted = Eigen::Vector3d::Zero(), mean = Eigen::Vector3d::Zero();
      double a_sum = 0;
      for (int s = n.first; s < n.first + n.count; ++s) {
        const auto &a = corners_[3 * s], &b = corners_[3 * s + 1], &c = corners_[3 * s + 2];
        const Eigen::Vector3d nrm = 0.5 * (b - a).cross(c - a);
        const double ar = nrm.norm();
        d.normal += nrm;
        weighted += ar * (a + b + c) / 3;
        mean += (a + b + c) / 3;
        a_sum += ar;
      }
      d.center = a_sum > 0 ? Eigen::Vector3d(weighted / a_sum) : Eigen::Vector3d(mean / n.count);
      area[id] = a_sum;
      d.radius = 0;
      for (int s = 3 * n.first; s < 3 * (n.first + n.count); ++s)
        d.radius = std::max(d.radius, (corners_[s] - d.center).norm());
    } else {
      const int l = id + 1, r = n.first;
      const double a_sum = area[l] + area[r];
      d.center = a_sum > 0 ? Eigen::Vector3d((area[l] * dipoles_[l].center + area[r] * dipoles_[r].center) / a_sum)
                           : Eigen::Vector3d(0.5 * (dipoles_[l].center + dipoles_[r].center));
      d.normal = dipoles_[l].normal + dipoles_[r].normal;
      area[id] = a_sum;
      d.radius = std::max((dipoles_[l].center - d.center).norm() + dipoles_[l].radius,
                          (dipoles_[r].center - d.center).norm() + dipoles_[r].radius);
    }
  }
}

double AabbTree::winding_number(const Eigen::Vector3d& p, double beta) const {
  double omega = 0;  // total solid angle
  int stack[128];
  int top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const int id = stack[--top];
    const Dipole& d = dipoles_[id];
    const Eigen::Vector3d r = d.center - p;
    const double dist = r.norm();
    if (dist > beta * d.radius) {
      omega += d.normal.dot(r) / (dist * dist * dist);
      continue;
    }
    const Node& n = nodes_[id];
    if (n.count == 0) {
      stack[top++] = id + 1;
      stack[top++] = n.first;
      continue;
    }
    for (int s = n.first; s < n.first + n.count; ++s) {
      const Eigen::Vector3d A = corners_[3 * s] - p, B = corners_[3 * s + 1] - p, C = corners_[3 * s + 2] - p;
      const double la = A.norm(), lb = B.norm(), lc = C.norm();
      const double det = A.dot(B.cross(C));
      const double den = la * lb * lc + A.dot(B) * lc + B.dot(C) * la + C.dot(A) * lb;
      omega += 2 * std::atan2(det, den);
    }
  }
  constexpr double kPi = 3.14159265358979323846;
  return omega / (4 * kPi);
}

RayHit AabbTree::last_ray_hit(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction) const {
  RayHit best;
  if (nodes_.empty()) return best;
  // Slab test with the reciprocal direction; an axis-parallel ray gets +-inf,
  // which the min/max below handle (0 * inf cannot occur: the origin term is
  // subtracted before the multiply).
  const Eigen::Vector3d inv = direction.cwiseInverse();
  auto box_exit = [&](const Node& n, double* t_exit) {
    double t0 = 0, t1 = std::numeric_limits<double>::infinity();
    for (int a = 0; a < 3; ++a) {
      double lo = (n.lo[a] - origin[a]) * inv[a], hi = (n.hi[a] - origin[a]) * inv[a];
      if (std::isnan(lo) || std::isnan(hi)) {  // parallel to this slab and on its boundary plane
        if (origin[a] < n.lo[a] || origin[a] > n.hi[a]) return false;
        continue;
      }
      if (lo > hi) std::swap(lo, hi);
      t0 = std::max(t0, lo);
      t1 = std::min(t1, hi);
    }
    *t_exit = t1;
    // A small slack keeps rays that graze a box face inside it.
    return t0 <= t1 * (1 + 1e-12) + 1e-12;
  };
  int stack[128];
  int top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const int id = stack[--top];
    const Node& n = nodes_[id];
    double t_exit = 0;
    if (!box_exit(n, &t_exit)) continue;
    // Every crossing in this box has t <= t_exit: skip it if that cannot beat the best.
    if (best.triangle >= 0 && t_exit * (1 + 1e-9) + 1e-12 < best.t) continue;
    if (n.count == 0) {
      stack[top++] = id + 1;
      stack[top++] = n.first;
      continue;
    }
    for (int s = n.first; s < n.first + n.count; ++s) {
      const Eigen::Vector3d& a = corners_[3 * s];
      const Eigen::Vector3d e1 = corners_[3 * s + 1] - a, e2 = corners_[3 * s + 2] - a;
      const Eigen::Vector3d pv = direction.cross(e2);
      const double det = e1.dot(pv);
      if (det == 0) continue;  // parallel or degenerate
      const double inv_det = 1.0 / det;
      const Eigen::Vector3d tv = origin - a;
      // A small barycentric slack: a ray through a shared edge or corner must
      // not slip between its triangles through rounding (a closed mesh is hit).
      constexpr double kEdgeSlack = 1e-9;
      const double u = tv.dot(pv) * inv_det;
      if (u < -kEdgeSlack || u > 1 + kEdgeSlack) continue;
      const Eigen::Vector3d qv = tv.cross(e1);
      const double v = direction.dot(qv) * inv_det;
      if (v < -kEdgeSlack || u + v > 1 + kEdgeSlack) continue;
      const double t = e2.dot(qv) * inv_det;
      if (t < 0) continue;
      const int tri = tri_id_[s];
      if (best.triangle < 0 || t > best.t || (t == best.t && tri < best.triangle)) {
        best.t = t;
        best.triangle = tri;
      }
    }
  }
  if (best.triangle >= 0) best.point = origin + best.t * direction;
  return best;
}

size_t AabbTree::memory_bytes() const {
  return planes_.capacity() * sizeof(Planes) + nodes_.capacity() * sizeof(Node) + dipoles_.capacity() * sizeof(Dipole) +
         corners_.capacity() * sizeof(Eigen::Vector3d) + (tri_id_.capacity() + slot_of_.capacity()) * sizeof(int);
}

Eigen::Vector3d AabbTree::lower() const { return {nodes_[0].lo[0], nodes_[0].lo[1], nodes_[0].lo[2]}; }
Eigen::Vector3d AabbTree::upper() const { return {nodes_[0].hi[0], nodes_[0].hi[1], nodes_[0].hi[2]}; }

}  // namespace rafare::geometry

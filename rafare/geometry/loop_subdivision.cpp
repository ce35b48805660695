#include "rafare/geometry/loop_subdivision.h"

#include <cmath>
#include <unordered_map>
#include <vector>

#include "rafare/core/error.h"

namespace rafare::geometry {
namespace {

uint64_t key(int a, int b) {
  if (a > b) std::swap(a, b);
  return (static_cast<uint64_t>(a) << 32) | static_cast<uint32_t>(b);
}

// All per-vertex channels packed as rows of one matrix so one set of masks
// moves positions and attributes alike.
Eigen::MatrixXd pack(const TriangleMesh& m, const Eigen::MatrixXd* extra, int* layout) {
  const int n = static_cast<int>(m.vertices.size());
  int c = 3 + (m.colors.empty() ? 0 : 3) + (m.uvs.empty() ? 0 : 2) + (m.normals.empty() ? 0 : 3) +
          (extra ? static_cast<int>(extra->cols()) : 0);
  Eigen::MatrixXd a(n, c);
  for (int v = 0; v < n; ++v) {
    int o = 0;
    a.block<1, 3>(v, o) = m.vertices[v].transpose(), o += 3;
    if (!m.colors.empty()) a.block<1, 3>(v, o) = m.colors[v].cast<double>().transpose(), o += 3;
    if (!m.uvs.empty()) a.block<1, 2>(v, o) = m.uvs[v].cast<double>().transpose(), o += 2;
    if (!m.normals.empty()) a.block<1, 3>(v, o) = m.normals[v].transpose(), o += 3;
    if (extra) a.block(v, o, 1, extra->cols()) = extra->row(v);
  }
  *layout = c;
  return a;
}

void unpack(const Eigen::MatrixXd& a, const TriangleMesh& like, TriangleMesh* m, Eigen::MatrixXd* extra) {
  const int n = static_cast<int>(a.rows());
  m->vertices.resize(n);
  if (!like.colors.empty()) m->colors.resize(n);
  if (!like.uvs.empty()) m->uvs.resize(n);
  if (!like.normals.empty()) m->normals.resize(n);
  for (int v = 0; v < n; ++v) {
    int o = 0;
    m->vertices[v] = a.block<1, 3>(v, o).transpose(), o += 3;
    if (!like.colors.empty()) m->colors[v] = a.block<1, 3>(v, o).transpose().cast<float>(), o += 3;
    if (!like.uvs.empty()) m->uvs[v] = a.block<1, 2>(v, o).transpose().cast<float>(), o += 2;
    if (!like.normals.empty()) m->normals[v] = a.block<1, 3>(v, o).transpose().normalized(), o += 3;
    if (extra) extra->row(v) = a.block(v, o, 1, extra->cols());
  }
}

}  // namespace

TriangleMesh loop_subdivide(const TriangleMesh& mesh, int levels, Eigen::MatrixXd* attributes) {
  mesh.validate("loop_subdivide input");
  if (levels < 0) throw Error("loop_subdivide: levels = " + std::to_string(levels) + ", expected >= 0");
  if (attributes && attributes->rows() != static_cast<long>(mesh.vertices.size()))
    throw Error("loop_subdivide: attributes have " + std::to_string(attributes->rows()) + " rows, expected #V = " +
                std::to_string(mesh.vertices.size()));
  TriangleMesh cur = mesh;
  for (int level = 0; level < levels; ++level) {
    int cols = 0;
    const Eigen::MatrixXd a = pack(cur, attributes, &cols);
    const int nv = static_cast<int>(cur.vertices.size());
    // Edge table: the (up to two) opposite vertices of every edge.
    struct EdgeInfo { int a, b, opp0 = -1, opp1 = -1, index = -1; };
    std::unordered_map<uint64_t, int> edge_of;
    std::vector<EdgeInfo> edges;
    edges.reserve(cur.faces.size() * 3 / 2 + 8);
    for (const auto& f : cur.faces)
      for (int k = 0; k < 3; ++k) {
        const int u = f[k], w = f[(k + 1) % 3], o = f[(k + 2) % 3];
        auto [it, fresh] = edge_of.emplace(key(u, w), static_cast<int>(edges.size()));
        if (fresh) edges.push_back({u, w, o});
        else if (edges[it->second].opp1 < 0) edges[it->second].opp1 = o;
        else throw Error("loop_subdivide: edge (" + std::to_string(u) + ", " + std::to_string(w) +
                         ") has more than two faces (non-manifold input)");
      }
    // Neighbours and boundary flags of old vertices.
    std::vector<std::vector<int>> ring(nv);
    std::vector<std::vector<int>> boundary_nb(nv);
    for (const auto& e : edges) {
      ring[e.a].push_back(e.b);
      ring[e.b].push_back(e.a);
      if (e.opp1 < 0) {
        boundary_nb[e.a].push_back(e.b);
        boundary_nb[e.b].push_back(e.a);
      }
    }
    Eigen::MatrixXd out(nv + static_cast<long>(edges.size()), cols);
    for (int v = 0; v < nv; ++v) {
      if (!boundary_nb[v].empty()) {
        if (boundary_nb[v].size() == 2)
          out.row(v) = 0.75 * a.row(v) + 0.125 * (a.row(boundary_nb[v][0]) + a.row(boundary_nb[v][1]));
        else
          out.row(v) = a.row(v);  // corner or non-manifold boundary vertex: keep it
        continue;
      }
      const size_t n = ring[v].size();
      if (n == 0) {
        out.row(v) = a.row(v);
        continue;
      }
      const double beta = n == 3 ? 3.0 / 16.0 : 3.0 / (8.0 * static_cast<double>(n));
      Eigen::RowVectorXd s = Eigen::RowVectorXd::Zero(cols);
      for (int w : ring[v]) s += a.row(w);
      out.row(v) = (1.0 - static_cast<double>(n) * beta) * a.row(v) + beta * s;
    }
    for (size_t i = 0; i < edges.size(); ++i) {
      const auto& e = edges[i];
      const long r = nv + static_cast<long>(i);
      if (e.opp1 < 0) out.row(r) = 0.5 * (a.row(e.a) + a.row(e.b));
      else out.row(r) = 0.375 * (a.row(e.a) + a.row(e.b)) + 0.125 * (a.row(e.opp0) + a.row(e.opp1));
    }
    TriangleMesh next;
    next.faces.reserve(cur.faces.size() * 4);
    if (!cur.face_labels.empty()) next.face_labels.reserve(cur.faces.size() * 4);
    for (size_t fi = 0; fi < cur.faces.size(); ++fi) {
      const auto& f = cur.faces[fi];
      const int m01 = nv + edge_of.at(key(f[0], f[1]));
      const int m12 = nv + edge_of.at(key(f[1], f[2]));
      const int m20 = nv + edge_of.at(key(f[2], f[0]));
      next.faces.emplace_back(f[0], m01, m20);
      next.faces.emplace_back(f[1], m12, m01);
      next.faces.emplace_back(f[2], m20, m12);
      next.faces.emplace_back(m01, m12, m20);
      if (!cur.face_labels.empty()) next.face_labels.insert(next.face_labels.end(), 4, cur.face_labels[fi]);
    }
    if (attributes) attributes->resize(out.rows(), attributes->cols());
    unpack(out, cur, &next, attributes);
    cur = std::move(next);
  }
  return cur;
}

}  // namespace rafare::geometry

#include "rafare/geometry/triangle_mesh.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <numeric>
#include <unordered_map>
#include <unordered_set>

#include "rafare/core/error.h"

namespace rafare::geometry {

void TriangleMesh::validate(const std::string& what) const {
  const auto nv = static_cast<int>(vertices.size());
  for (size_t f = 0; f < faces.size(); ++f)
    for (int c = 0; c < 3; ++c)
      if (faces[f][c] < 0 || faces[f][c] >= nv)
        throw Error(what + ": face " + std::to_string(f) + " references vertex " + std::to_string(faces[f][c]) +
                    " of " + std::to_string(nv));
  auto check = [&](size_t n, size_t want, const char* name) {
    if (n != 0 && n != want)
      throw Error(what + ": " + name + " has " + std::to_string(n) + " entries, expected 0 or " + std::to_string(want));
  };
  check(colors.size(), vertices.size(), "colors");
  check(uvs.size(), vertices.size(), "uvs");
  check(normals.size(), vertices.size(), "normals");
  check(face_labels.size(), faces.size(), "face_labels");
}

std::vector<Eigen::Vector3d> face_normals(const TriangleMesh& m) {
  std::vector<Eigen::Vector3d> n(m.faces.size());
  for (size_t f = 0; f < m.faces.size(); ++f) {
    const auto& t = m.faces[f];
    Eigen::Vector3d c = (m.vertices[t[1]] - m.vertices[t[0]]).cross(m.vertices[t[2]] - m.vertices[t[0]]);
    const double len = c.norm();
    n[f] = len > 0 ? Eigen::Vector3d(c / len) : Eigen::Vector3d::Zero();
  }
  return n;
}

std::vector<Eigen::Vector3d> vertex_normals(const TriangleMesh& m) {
  std::vector<Eigen::Vector3d> n(m.vertices.size(), Eigen::Vector3d::Zero());
  for (const auto& t : m.faces) {
    // The cross product's length is twice the area: area weighting for free.
    Eigen::Vector3d c = (m.vertices[t[1]] - m.vertices[t[0]]).cross(m.vertices[t[2]] - m.vertices[t[0]]);
    for (int k = 0; k < 3; ++k) n[t[k]] += c;
  }
  for (auto& v : n) {
    const double len = v.norm();
    if (len > 0) v /= len;
  }
  return n;
}

double surface_area(const TriangleMesh& m) {
  double a = 0;
  for (const auto& t : m.faces)
    a += 0.5 * (m.vertices[t[1]] - m.vertices[t[0]]).cross(m.vertices[t[2]] - m.vertices[t[0]]).norm();
  return a;
}

void bounds(const TriangleMesh& m, Eigen::Vector3d* lo, Eigen::Vector3d* hi) {
  *lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  *hi = -*lo;
  for (const auto& v : m.vertices) {
    *lo = lo->cwiseMin(v);
    *hi = hi->cwiseMax(v);
  }
}

namespace {
int find(std::vector<int>& parent, int x) {
  while (parent[x] != x) x = parent[x] = parent[parent[x]];
  return x;
}
}  // namespace

int connected_components(const TriangleMesh& m, std::vector<int>* face_component) {
  std::vector<int> parent(m.vertices.size());
  std::iota(parent.begin(), parent.end(), 0);
  for (const auto& t : m.faces)
    for (int k = 1; k < 3; ++k) {
      int a = find(parent, t[0]), b = find(parent, t[k]);
      if (a != b) parent[a] = b;
    }
  std::unordered_map<int, int> id;
  face_component->assign(m.faces.size(), -1);
  for (size_t f = 0; f < m.faces.size(); ++f) {
    int r = find(parent, m.faces[f][0]);
    auto it = id.emplace(r, static_cast<int>(id.size())).first;
    (*face_component)[f] = it->second;
  }
  return static_cast<int>(id.size());
}

TriangleMesh remove_unreferenced_vertices(const TriangleMesh& m) {
  std::vector<int> remap(m.vertices.size(), -1);
  TriangleMesh out;
  out.face_labels = m.face_labels;
  out.faces.reserve(m.faces.size());
  for (const auto& t : m.faces) {
    Eigen::Vector3i nt;
    for (int k = 0; k < 3; ++k) {
      int& r = remap[t[k]];
      if (r < 0) {
        r = static_cast<int>(out.vertices.size());
        out.vertices.push_back(m.vertices[t[k]]);
        if (!m.colors.empty()) out.colors.push_back(m.colors[t[k]]);
        if (!m.uvs.empty()) out.uvs.push_back(m.uvs[t[k]]);
        if (!m.normals.empty()) out.normals.push_back(m.normals[t[k]]);
      }
      nt[k] = r;
    }
    out.faces.push_back(nt);
  }
  return out;
}

TriangleMesh largest_connected_component(const TriangleMesh& m) {
  std::vector<int> comp;
  const int n = connected_components(m, &comp);
  if (n <= 1) return remove_unreferenced_vertices(m);
  std::vector<int> count(n, 0);
  for (int c : comp) ++count[c];
  const int best = static_cast<int>(std::max_element(count.begin(), count.end()) - count.begin());
  TriangleMesh kept;
  kept.vertices = m.vertices;
  kept.colors = m.colors;
  kept.uvs = m.uvs;
  kept.normals = m.normals;
  for (size_t f = 0; f < m.faces.size(); ++f)
    if (comp[f] == best) {
      kept.faces.push_back(m.faces[f]);
      if (!m.face_labels.empty()) kept.face_labels.push_back(m.face_labels[f]);
    }
  return remove_unreferenced_vertices(kept);
}

namespace {
uint64_t edge_key(int a, int b) { return (static_cast<uint64_t>(static_cast<uint32_t>(a)) << 32) | static_cast<uint32_t>(b); }
}  // namespace

bool is_watertight_and_oriented(const TriangleMesh& m) {
  // Each directed edge must appear once and its reverse once.
  std::unordered_map<uint64_t, int> directed;
  directed.reserve(m.faces.size() * 3);
  for (const auto& t : m.faces)
    for (int k = 0; k < 3; ++k) {
      int a = t[k], b = t[(k + 1) % 3];
      if (a == b) return false;
      if (++directed[edge_key(a, b)] > 1) return false;
    }
  for (const auto& [key, n] : directed) {
    const int a = static_cast<int>(key >> 32), b = static_cast<int>(key & 0xffffffffu);
    if (!directed.count(edge_key(b, a))) return false;
  }
  return true;
}

int euler_characteristic(const TriangleMesh& m) {
  std::unordered_set<uint64_t> edges;
  std::vector<char> used(m.vertices.size(), 0);
  for (const auto& t : m.faces)
    for (int k = 0; k < 3; ++k) {
      int a = t[k], b = t[(k + 1) % 3];
      used[a] = 1;
      edges.insert(edge_key(std::min(a, b), std::max(a, b)));
    }
  const long v = std::count(used.begin(), used.end(), 1);
  return static_cast<int>(v - static_cast<long>(edges.size()) + static_cast<long>(m.faces.size()));
}

}  // namespace rafare::geometry

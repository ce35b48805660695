#include "rafare/geometry/boundary_caps.h"

#include <algorithm>
#include <array>
#include <map>
#include <unordered_map>

#include "rafare/core/error.h"

namespace rafare::geometry {

namespace {
uint64_t key(int a, int b) { return (static_cast<uint64_t>(static_cast<uint32_t>(a)) << 32) | static_cast<uint32_t>(b); }
}  // namespace

std::vector<std::vector<int>> boundary_loops(const TriangleMesh& mesh) {
  mesh.validate("boundary_loops");
  std::unordered_map<uint64_t, int> directed;
  directed.reserve(mesh.faces.size() * 3);
  for (size_t f = 0; f < mesh.faces.size(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int a = mesh.faces[f][k], b = mesh.faces[f][(k + 1) % 3];
      if (++directed[key(a, b)] > 1)
        throw Error("boundary_loops: the edge " + std::to_string(a) + " -> " + std::to_string(b) +
                    " is used twice in one direction (face " + std::to_string(f) +
                    "): the faces are not consistently oriented");
    }
  // Boundary edge a -> b: present without its reverse. next[a] = b.
  std::map<int, int> next;
  for (const auto& [k, n] : directed) {
    const int a = static_cast<int>(k >> 32), b = static_cast<int>(k & 0xffffffffu);
    if (directed.count(key(b, a))) continue;
    if (!next.emplace(a, b).second)
      throw Error("boundary_loops: two boundary edges leave vertex " + std::to_string(a) +
                  ": the boundary is not a set of simple loops (a bow tie)");
  }
  std::vector<std::vector<int>> loops;
  while (!next.empty()) {
    std::vector<int> loop;
    int v = next.begin()->first;  // the smallest vertex left starts its loop
    const int first = v;
    do {
      const auto it = next.find(v);
      if (it == next.end())
        throw Error("boundary_loops: the boundary through vertex " + std::to_string(v) + " does not close");
      loop.push_back(v);
      v = it->second;
      next.erase(it);
    } while (v != first);
    loops.push_back(std::move(loop));
  }
  return loops;
}

TriangleMesh cap_boundary_loops(const TriangleMesh& mesh, const std::vector<std::vector<int>>& loops,
                                const CapOptions& o) {
  mesh.validate("cap_boundary_loops");
  if (!o.labels.empty() && o.labels.size() != loops.size())
    throw Error("cap_boundary_loops: " + std::to_string(o.labels.size()) + " cap labels for " +
                std::to_string(loops.size()) + " loops");
  TriangleMesh out = mesh;
  const int nv = static_cast<int>(mesh.vertices.size());
  // Face along each loop edge a -> b, for the majority label.
  std::unordered_map<uint64_t, int> face_of;
  if (!mesh.face_labels.empty() && o.labels.empty())
    for (size_t f = 0; f < mesh.faces.size(); ++f)
      for (int k = 0; k < 3; ++k) face_of[key(mesh.faces[f][k], mesh.faces[f][(k + 1) % 3])] = static_cast<int>(f);
  for (size_t l = 0; l < loops.size(); ++l) {
    const auto& loop = loops[l];
    if (loop.size() < 3) throw Error("cap_boundary_loops: loop " + std::to_string(l) + " has fewer than 3 vertices");
    for (int v : loop)
      if (v < 0 || v >= nv) throw Error("cap_boundary_loops: loop " + std::to_string(l) + " names vertex " +
                                        std::to_string(v) + " of " + std::to_string(nv));
    const int centre = nv + static_cast<int>(l);
    const double n = static_cast<double>(loop.size());
    Eigen::Vector3d p = Eigen::Vector3d::Zero();
    for (int v : loop) p += mesh.vertices[v];
    out.vertices.push_back(p / n);
    if (!mesh.colors.empty()) {
      Eigen::Vector3f c = Eigen::Vector3f::Zero();
      for (int v : loop) c += mesh.colors[v];
      out.colors.push_back(c / static_cast<float>(n));
    }
    if (!mesh.uvs.empty()) {
      Eigen::Vector2f c = Eigen::Vector2f::Zero();
      for (int v : loop) c += mesh.uvs[v];
      out.uvs.push_back(c / static_cast<float>(n));
    }
    if (!mesh.normals.empty()) {
      Eigen::Vector3d c = Eigen::Vector3d::Zero();
      for (int v : loop) c += mesh.normals[v];
      out.normals.push_back(c.norm() > 0 ? Eigen::Vector3d(c.normalized()) : c);
    }
    uint8_t label = 0;
    if (!mesh.face_labels.empty()) {
      if (!o.labels.empty()) {
        label = o.labels[l];
      } else {
        std::array<int, 256> votes{};
        for (size_t k = 0; k < loop.size(); ++k) {
          const auto it = face_of.find(key(loop[k], loop[(k + 1) % loop.size()]));
          if (it != face_of.end()) ++votes[mesh.face_labels[it->second]];
        }
        label = static_cast<uint8_t>(std::max_element(votes.begin(), votes.end()) - votes.begin());
      }
    }
    for (size_t k = 0; k < loop.size(); ++k) {
      out.faces.emplace_back(loop[(k + 1) % loop.size()], loop[k], centre);
      if (!mesh.face_labels.empty()) out.face_labels.push_back(label);
    }
  }
  return out;
}

}  // namespace rafare::geometry

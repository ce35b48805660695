#include "rafare/geometry/boundary_caps.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <unordered_map>
#include <unordered_set>

#include <Eigen/Geometry>

#include "rafare/core/error.h"

namespace rafare::geometry {

namespace {
uint64_t key(int a, int b) { return (static_cast<uint64_t>(static_cast<uint32_t>(a)) << 32) | static_cast<uint32_t>(b); }
}  // namespace

std::vector<std::vector<int>> boundary_loops(const TriangleMesh& mesh) {
  mesh.validate("boundary_loops");
  std::unordered_set<uint64_t> directed;  // the faces' edges a -> b
  directed.reserve(mesh.faces.size() * 3);
  for (size_t f = 0; f < mesh.faces.size(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int a = mesh.faces[f][k], b = mesh.faces[f][(k + 1) % 3];
      if (!directed.insert(key(a, b)).second)
        throw Error("boundary_loops: the edge " + std::to_string(a) + " -> " + std::to_string(b) +
                    " is used twice in one direction (face " + std::to_string(f) +
                    "): the faces are not consistently oriented");
    }
  // Boundary edges a -> b (present without their reverse), in order of (a, b).
  std::map<std::pair<int, int>, bool> boundary;  // -> visited
  for (const uint64_t k : directed) {
    const int a = static_cast<int>(k >> 32), b = static_cast<int>(k & 0xffffffffu);
    if (!directed.count(key(b, a))) boundary.emplace(std::make_pair(a, b), false);
  }
  // Where holes touch at a vertex (two or more boundary edges leave it), an
  // arriving edge u -> v continues with the leaving edge v -> w that follows
  // it counter-clockwise about v seen from outside (the faces' orientation):
  // a face's corner at v runs counter-clockwise from its leaving edge to its
  // arriving one, so what follows an arriving boundary edge is its hole, and
  // the hole ends at the next leaving edge. Directions are compared in the
  // plane normal to the area-weighted normal of v's faces.
  std::unordered_map<int, std::vector<int>> leaving, arriving;
  for (const auto& [e, visited] : boundary) {
    leaving[e.first].push_back(e.second);
    arriving[e.second].push_back(e.first);
  }
  std::unordered_map<int, std::vector<int>> faces_at;  // vertices where holes touch -> their faces
  for (const auto& [v, out] : leaving)
    if (out.size() > 1) faces_at[v];
  if (!faces_at.empty())
    for (size_t f = 0; f < mesh.faces.size(); ++f)
      for (int k = 0; k < 3; ++k) {
        auto it = faces_at.find(mesh.faces[f][k]);
        if (it != faces_at.end()) it->second.push_back(static_cast<int>(f));
      }
  std::map<std::pair<int, int>, int> next_at_touch;  // (u, v) -> w
  for (const auto& [v, faces] : faces_at) {
    Eigen::Vector3d n = Eigen::Vector3d::Zero();
    for (int f : faces) {
      const auto& t = mesh.faces[f];
      n += (mesh.vertices[t[1]] - mesh.vertices[t[0]]).cross(mesh.vertices[t[2]] - mesh.vertices[t[0]]);
    }
    if (!(n.norm() > 0))
      throw Error("boundary_loops: holes touch at vertex " + std::to_string(v) +
                  ", whose faces have no normal to order its boundary edges by");
    n.normalize();
    const Eigen::Vector3d t1 = n.unitOrthogonal(), t2 = n.cross(t1);
    struct Around {
      double angle;
      bool arriving;
      int other;
    };
    std::vector<Around> around;
    auto add = [&](int other, bool arriving) {
      const Eigen::Vector3d d = mesh.vertices[other] - mesh.vertices[v];
      around.push_back({std::atan2(d.dot(t2), d.dot(t1)), arriving, other});
    };
    for (int w : leaving.at(v)) add(w, false);
    for (int u : arriving.at(v)) add(u, true);
    std::sort(around.begin(), around.end(), [](const Around& x, const Around& y) { return x.angle < y.angle; });
    for (size_t i = 0; i < around.size(); ++i) {
      const Around& x = around[i];
      const Around& y = around[(i + 1) % around.size()];
      if (x.arriving == y.arriving)
        throw Error("boundary_loops: the boundary edges around vertex " + std::to_string(v) +
                    " do not alternate between holes and faces (its fans of faces overlap)");
      if (x.arriving) next_at_touch[{x.other, v}] = y.other;
    }
  }
  auto continuation = [&](int u, int v) {
    const auto& out = leaving.at(v);  // every boundary vertex has a leaving edge
    return out.size() == 1 ? out[0] : next_at_touch.at({u, v});
  };
  std::vector<std::vector<int>> loops;
  for (auto& [start, visited] : boundary) {
    if (visited) continue;
    std::vector<int> loop;
    std::pair<int, int> e = start;
    do {
      auto it = boundary.find(e);
      if (it == boundary.end() || it->second)
        throw Error("boundary_loops: the boundary through vertex " + std::to_string(e.first) + " does not close");
      it->second = true;
      loop.push_back(e.first);
      e = {e.second, continuation(e.first, e.second)};
    } while (e != start);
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

#pragma once
// Bounding-volume hierarchy of axis-aligned boxes over a mesh's triangles, for
// exact closest-point queries (the unsigned part of SignedDistance) and
// hierarchical winding numbers (its optional sign rule). Points
// and distances are in the mesh's own frame and units (the cube [-1,1]^3 of
// FACTS.md for the project's meshes). Built once; queries are const and
// thread-safe.
#include <Eigen/Core>
#include <cstdint>
#include <limits>
#include <vector>

#include "rafare/geometry/triangle_mesh.h"

namespace rafare::geometry {

// Which part of the closest triangle holds the closest point. The sign of a
// signed distance needs it: each feature has its own pseudo-normal.
enum class Feature : uint8_t { kFace, kEdge, kVertex };

struct ClosestHit {
  double distance = std::numeric_limits<double>::infinity();  // Euclidean, >= 0
  Eigen::Vector3d point = Eigen::Vector3d::Zero();            // closest point on the surface
  int triangle = -1;             // index into mesh.faces; -1 when nothing lies within max_distance
  Feature feature = Feature::kFace;
  // kVertex: corner 0..2 of the triangle; kEdge: edge 0..2, edge e joining
  // corners e and (e+1)%3; kFace: 0.
  int local = 0;
};

// Closest point of triangle (a, b, c) to p (Ericson, Real-Time Collision
// Detection 5.1.5). A closest point within relative barycentric distance
// 1e-7 of an edge or corner is reported as that edge or corner, so that two
// triangles sharing the feature agree on it despite rounding. Degenerate
// (zero-area) triangles are handled through their edges.
ClosestHit closest_point_on_triangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                     const Eigen::Vector3d& b, const Eigen::Vector3d& c);

// A ray's crossing of a triangle: origin + t * direction.
struct RayHit {
  double t = -1;      // ray parameter (>= 0 when hit); a distance when the direction is a unit vector
  int triangle = -1;  // index into mesh.faces; -1 when the ray hits nothing
  Eigen::Vector3d point = Eigen::Vector3d::Zero();
};

class AabbTree {
 public:
  // Copies the triangles into flat arrays in tree order; `mesh` may die after.
  // Throws rafare::Error if the mesh has no faces or a face index is out of range.
  explicit AabbTree(const TriangleMesh& mesh, int leaf_size = 4);

  // Exact closest point to p among the triangles that lie strictly closer
  // than max_distance (infinity: all of them). Nearest-first iterative
  // traversal. Ties between triangles go to the lowest triangle index, so the
  // answer depends only on p: a finite max_distance (when the distance is
  // below it) and `hint` (a triangle index believed close, e.g. the previous
  // answer for a neighbouring point; -1 for none) only speed the search up.
  ClosestHit closest(const Eigen::Vector3d& p, double max_distance = std::numeric_limits<double>::infinity(),
                     int hint = -1) const;

  // Reusable buffers for closest_cluster (one per thread).
  struct ClusterWorkspace {
    typedef float Lanes __attribute__((vector_size(16)));  // 4 floats (one SSE register)
    std::vector<int> slots;      // candidate triangle slots
    std::vector<Lanes> planes;   // 16 Lanes per 4 candidates (structure of arrays)
    std::vector<float> bound_sq; // per candidate, for the current point
    int hint = -1;               // nearest triangle to the previous cluster's centre
  };
  // out[i] = closest(points[i], max_distance) for i < n, bit for bit, but
  // faster for points that lie close together (a brick of grid nodes): the
  // triangles that can be nearest to some point of the cluster's bounding box
  // are gathered once; each point then bounds its distance to every candidate
  // from below in float (plane and edge half-spaces, with a safety margin)
  // and runs the exact test only on those that can still win or tie.
  void closest_cluster(const Eigen::Vector3d* points, int n, double max_distance, ClosestHit* out,
                       ClusterWorkspace* ws) const;

  // Generalised winding number of the triangles around p (Jacobson et al.
  // 2013): 1 inside a closed surface oriented counter-clockwise from outside,
  // 0 outside, summed over shells (2 where two overlap), fractional near holes.
  // Subtrees farther than beta times their radius use their area-weighted
  // normal dipole (Barill et al. 2018, first order; error ~ 1/beta^2 of their
  // share); nearer triangles use exact solid angles (Van Oosterom-Strackee).
  double winding_number(const Eigen::Vector3d& p, double beta = 2.0) const;

  // The crossing with the largest t >= 0 of the ray origin + t * direction
  // (direction need not be unit), over both faces of every triangle
  // (Moller-Trumbore; edges and corners count as inside, with a 1e-9
  // barycentric slack, so a ray through a shared edge never slips through). Ties in t go to the lowest triangle index. The
  // FaceScape cylindrical unwrap keeps this last hit (FACTS.md 2).
  RayHit last_ray_hit(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction) const;

  size_t num_triangles() const { return tri_id_.size(); }
  size_t num_nodes() const { return nodes_.size(); }
  // Bytes held by the tree's arrays (their capacity), for memory budgets.
  size_t memory_bytes() const;
  // Bounds of all triangles.
  Eigen::Vector3d lower() const;
  Eigen::Vector3d upper() const;

 private:
  struct Node {
    double lo[3], hi[3];
    int32_t first;  // leaf: first triangle slot; inner: right child (left child is this + 1)
    int32_t count;  // leaf: triangle count (> 0); inner: 0
  };
  int build(std::vector<int>& order, std::vector<Eigen::Vector3d>& centroid,
            const std::vector<Eigen::Vector3d>& lo, const std::vector<Eigen::Vector3d>& hi, int begin, int end,
            int leaf_size);

  struct Dipole {
    Eigen::Vector3d center;  // area-weighted centroid of the subtree's triangles
    Eigen::Vector3d normal;  // sum of area-weighted normals (half cross products)
    double radius;           // bounds |corner - center| over the subtree
  };
  void build_dipoles();

  // Exact test of the triangle in `slot` under the (distance, id) rule.
  void consider(int slot, const Eigen::Vector3d& p, double* best_sq, ClosestHit* best) const;

  // Per slot: unit normal n and unit in-plane inward edge normals u_e (edge e
  // from corner e to e+1), so the triangle is {x : n.x = off[0], u_e.x >= off[e+1]};
  // all zero for needle-like triangles, whose bound is then 0 (always tested).
  struct Planes {
    double dir[4][3];
    double off[4];
  };
  void build_planes();

  std::vector<Planes> planes_;  // per slot

  std::vector<Node> nodes_;
  std::vector<Dipole> dipoles_;  // per node
  std::vector<Eigen::Vector3d> corners_;  // 3 per triangle slot, in tree order
  std::vector<int> tri_id_;               // slot -> index into mesh.faces
  std::vector<int> slot_of_;              // index into mesh.faces -> slot
};

}  // namespace rafare::geometry

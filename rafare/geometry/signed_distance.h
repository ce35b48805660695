#pragma once
// Exact signed distance to a triangle mesh: the ground-truth SDF of the
// dataset (FACTS.md: positive outside, negative inside). Points, distances
// and grids are in the mesh's frame and units: the cube [-1,1]^3 for the
// project's meshes, grid node [i,j,k] of an R^3 grid at -1 + 2(i,j,k)/R
// (grid.h).
//
// Magnitude: the exact Euclidean distance to the nearest triangle (AabbTree).
// Sign: angle-weighted pseudo-normals (Baerentzen & Aanaes 2005). With c the
// closest surface point and N the pseudo-normal of the feature holding c
// (face: its normal; edge: the sum of its faces' normals; vertex: the sum of
// its faces' normals weighted by their angles there), d > 0 iff (p - c).N > 0.
//   - Closed, consistently oriented (counter-clockwise seen from outside),
//     self-intersection-free meshes: the sign is right everywhere.
//   - Open meshes (a cropped face patch): "outside" is the side the normals
//     point to. Points whose closest point is interior to the patch get the
//     sign of their side, exactly. Points whose closest point lies on the
//     boundary use the boundary feature's pseudo-normal, whose faces are all on
//     one side, so the sign is that of the half-space of those faces (for a
//     boundary edge: the plane of its one face). Points beyond the rim, near
//     that plane, can therefore flip sign along it; only points whose closest
//     point is interior are guaranteed.
//   - Not handled by it: flipped or inconsistent orientation,
//     self-intersections, overlapping shells. p exactly on the surface gives 0.
// SignRule::kWindingNumber instead takes the sign from the generalised winding
// number w (AabbTree::winding_number): inside if w >= 3/4, outside if
// w <= 1/4, and the pseudo-normal rule in between (w ~ 1/2 only at the
// surface or near a hole, where the winding number's far-field error could
// flip it; points on a triangle to rounding, |d| ~ 1e-16, may get either
// sign). Right for closed-but-messy meshes (overlapping or
// self-intersecting shells, small holes); use kPseudoNormal for open patches;
// several times slower. The magnitude is the same
// distance to the nearest triangle either way (for overlapping shells that
// may be a triangle buried inside the union).
#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "rafare/geometry/aabb_tree.h"
#include "rafare/geometry/grid.h"
#include "rafare/geometry/triangle_mesh.h"

namespace rafare::geometry {

// Grid nodes near the surface, as stored by the dataset generator.
struct BandSamples {
  int resolution = 0;          // R of the R^3 grid the nodes belong to
  std::vector<int64_t> index;  // flat node index (i*R + j)*R + k, strictly ascending
  std::vector<float> d;        // signed distance at each node, |d| < band
};

enum class SignRule { kPseudoNormal, kWindingNumber };

class SignedDistance {
 public:
  // Builds the tree and pseudo-normals once. Throws rafare::Error if the mesh
  // has no faces or a face index is out of range.
  explicit SignedDistance(const TriangleMesh& mesh, SignRule rule = SignRule::kPseudoNormal);
  SignRule sign_rule() const { return rule_; }

  // Signed distance at p.
  double operator()(const Eigen::Vector3d& p) const;
  // Exact signed distance if |d| < max_distance, else +infinity: a finite
  // bound prunes the search (narrow bands, box filters).
  double bounded(const Eigen::Vector3d& p, double max_distance) const;
  // clamp(d, -clamp, clamp) (clamp > 0), fast far from the surface: within
  // clamp the exact value; beyond it only the side, from the generalised
  // winding number (inside if w >= 1/2), which is cheap where the search for
  // the nearest triangle is not. For closed meshes (the side of a point more
  // than `clamp` from an open patch's surface is the winding number's guess).
  double clamped(const Eigen::Vector3d& p, double clamp) const;
  // The same, for runs of neighbouring queries: *hint (a triangle index, or -1)
  // seeds the search and is overwritten by this answer's triangle (left as is
  // when nothing lies within the bound). The value never depends on the hint.
  double bounded(const Eigen::Vector3d& p, double max_distance, int* hint) const;
  // Grid nodes, for many at once: out[i] = float(bounded(node, max_distance))
  // (+infinity beyond the bound) for node index[i] (flat (i*R + j)*R + k) of
  // the R^3 grid, bit for bit, independent of the thread count. OpenMP
  // parallel; nodes are grouped into 8^3 bricks that share their candidate
  // triangles (AabbTree::closest_cluster), fastest when index is ascending.
  void bounded_nodes(int resolution, const int64_t* index, size_t n, double max_distance, float* out) const;
  // points: row-major n x 3 (x y z); out: n values. OpenMP parallel; points
  // are visited in Morton order within chunks so each seeds the next.
  void query(const float* points, size_t n, float* out) const;

  // All R^3 nodes (R >= 2). Far nodes cost several times more than near
  // ones (near the medial axis many triangles are almost equidistant): about
  // 5 s for 128^3 around a 30k-face head on 2 cores; use narrow_band for data.
  Grid dense_grid(int resolution) const;
  // Exactly the nodes whose float32 distance has |d| < band (band > 0, R >= 2),
  // without visiting the R^3 grid: each triangle's box dilated by band, trimmed
  // to the slab |distance to its plane| < band, marks candidate nodes in a
  // byte mask (R^3 bytes), which are then queried with the bound `band`.
  BandSamples narrow_band(int resolution, double band) const;

  const AabbTree& tree() const { return tree_; }
  // Bytes held by the tree and the pseudo-normals (their capacity), for
  // memory budgets: about 400 bytes a triangle.
  size_t memory_bytes() const;

 private:
  double signed_from(const Eigen::Vector3d& p, const ClosestHit& hit) const;

  AabbTree tree_;
  SignRule rule_;
  std::vector<Eigen::Vector3i> faces_;
  std::vector<Eigen::Vector3d> vertices_;
  std::vector<Eigen::Vector3d> face_normal_;    // #F unit (zero if degenerate)
  std::vector<Eigen::Vector3d> edge_normal_;    // 3 #F, slot 3f+e for edge e of face f (unnormalised)
  std::vector<Eigen::Vector3d> vertex_normal_;  // #V angle-weighted (unnormalised)
};

}  // namespace rafare::geometry

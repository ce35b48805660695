#pragma once
// The FaceScape benchmark's cylindrical unwrap (FACTS.md 2). A mesh in the
// neutral head frame (millimetres, origin at the head centre, y up, the face
// toward +z) is sampled by N x N rays leaving the vertical axis: cell (i, j)
// is the ray from (0, y_i, 0) in direction (-sin phi_j, 0, -cos phi_j), with
// y_i = 150 - 300 i / (N - 1) mm and phi_j = 2 pi j / (N - 1) (the
// benchmark's 255 for N = 256, so column 0 and column N - 1 are the same
// angle, the back of the head, -z). The last crossing along the ray is kept.
#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "rafare/geometry/aabb_tree.h"
#include "rafare/geometry/triangle_mesh.h"

namespace rafare::benchmark {

struct CylinderOptions {
  int size = 256;             // N, rows (heights) and columns (angles)
  double half_height = 150;   // mm: rays from y = +half_height (row 0) to -half_height (row N - 1)
};

struct CylindricalMap {
  int size = 0;
  double half_height = 0;
  // N * N row-major entries, cell (i, j) at i * N + j.
  std::vector<double> radius;      // mm, distance of the hit from the axis (its xz norm); 0 = no hit
  std::vector<int> triangle;       // hit triangle (index into the mesh's faces); -1 = no hit
  std::vector<Eigen::Vector3d> point;  // hit position (head frame, mm)

  bool hit(int cell) const { return triangle[cell] >= 0; }
  int count() const;               // cells with a hit
  double height(int row) const;    // y_i, mm
  double angle(int col) const;     // phi_j, radians
  // The point at radius r of cell (i, j): (-r sin phi_j, y_i, -r cos phi_j).
  Eigen::Vector3d cell_point(int row, int col, double r) const;
};

// Casts the N x N rays against `tree` (built on the mesh in the head frame).
// Parallel over rows.
CylindricalMap unwrap_cylinder(const geometry::AabbTree& tree, const CylinderOptions& options = {});

// The depth-map mesh of the benchmark: one vertex per cell where keep[cell]
// (N * N flags; empty = every hit cell), at its map radius; two triangles per
// 2 x 2 block of kept cells (i, j), (i, j+1), (i+1, j), (i+1, j+1) whose
// radii differ by less than `jump` mm (faces across depth jumps dropped).
// Vertices that no triangle uses are dropped; `cell_of_vertex` (if given)
// receives each remaining vertex's cell.
geometry::TriangleMesh cylinder_mesh(const CylindricalMap& map, const std::vector<uint8_t>& keep, double jump = 15,
                                     std::vector<int>* cell_of_vertex = nullptr);

}  // namespace rafare::benchmark

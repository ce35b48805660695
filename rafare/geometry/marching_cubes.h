#pragma once
// Iso-surface extraction from a dense grid (grid.h): a crack-free marching cubes.
//
// Frame and units: vertices are in the cube frame of grid.h, node [i,j,k] at
// (-1 + 2i/R, -1 + 2j/R, -1 + 2k/R), so one voxel is 2/R wide. Each vertex lies
// on a grid edge whose end values straddle `level`, linearly interpolated, and is
// shared by every cell around that edge (one vertex per edge crossing).
//
// Sign convention: a node is "inside" when value < level; a value equal to level
// counts as outside (>= level), so such a node can carry the vertices of several
// of its edges (zero-area faces, topology unaffected). For the SDF of FACTS.md
// (positive outside) the faces are counter-clockwise seen from outside: right-hand
// normals point toward increasing value, so a closed surface has positive signed
// volume. (A polygon centroid vertex, below, is the only vertex off the grid edges.)
//
// Topology: each cell's triangles are the iso-contour polygons traced on its six
// faces and then triangulated. A face with four crossings (inside corners on one
// diagonal) is resolved by the asymptotic decider: its two inside corners are
// joined iff the saddle of the face's bilinear interpolant is inside. The decision
// depends only on the face's four values, so both cells sharing a face draw the same
// contour segments on it and no cracks open. Inside a cell the polygons are what
// the face contours give (a cell never adds a tunnel of its own). Where the surface
// does not reach the grid border the output is therefore a closed, oriented
// 2-manifold: every edge is shared by two faces, once in each direction.
// A polygon is fanned without extra vertices unless its fan would need a diagonal
// joining two vertices of one cube face (which the neighbour could draw too); then
// it is fanned around an added vertex at its centroid.
//
// Threads: OpenMP over fixed slabs of the grid; the slab split depends on R only,
// so the mesh (vertex and face order included) is identical for any thread count.
#include "rafare/geometry/grid.h"
#include "rafare/geometry/triangle_mesh.h"

namespace rafare::geometry {

// The iso-surface {value == level} of `grid` (R >= 2, R^3 values). Throws
// rafare::Error if the value count is not R^3 or a value is NaN.
TriangleMesh marching_cubes(const Grid& grid, float level = 0.f);

// The same on raw values: `values` holds resolution^3 floats in grid.h's order
// (index (i*R + j)*R + k, node [i,j,k] at -1 + 2[i,j,k]/R).
TriangleMesh marching_cubes(const float* values, int resolution, float level = 0.f);

}  // namespace rafare::geometry

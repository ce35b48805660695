#pragma once
// Evaluating an SDF on the dense R^3 grid of rafare/geometry/grid.h (node
// [i,j,k] at (-1 + 2i/R, -1 + 2j/R, -1 + 2k/R)) through a batched query
// callback, densely or coarse to fine.
//
// Coarse to fine (an octree refinement with an SDF test, not PIFu's
// occupancy value-range test, which misses thin SDF bands):
//  1. Nodes at multiples of s0 = coarse_step are queried (the lattice runs to
//     index R, one node beyond the grid, so the top cells close).
//  2. A cell of side s (voxels) is refined when its 8 corners disagree in sign
//     or min |sdf| < s * sqrt(3)/2 * 2/R + band: no point of a cube lies
//     farther than half its diagonal from its nearest corner, so for a
//     distance function corners all farther than that from the surface prove
//     the cell holds none; `band` leaves room for what is added to the SDF
//     later (the fine residual, normal carving). Refining queries the cell's
//     nodes at spacing s/2, until s = 1.
//     A truncated SDF (truncation > 0: a distance only within `truncation` of
//     the surface, beyond it just at least that far on the right side, as
//     trained with a truncated loss) proves this only while the limit stays
//     below the truncation: the first spacing is the coarsest (<= coarse_step)
//     for which it does.
//  3. At s = 1 the cells that pass the same test are the surface set; their
//     nodes dilated by `dilate` voxels (Chebyshev) are queried too, so that
//     a k^3 box filter (dilate = k/2) sees exact values around the surface.
//  4. Every node that was not queried takes the trilinear interpolation of
//     the corners of the smallest unrefined cell holding it: those corners
//     share one sign and lie at least a diagonal from the surface, so the
//     value keeps the right sign and is far from level 0.
// Columns (i, j) switched off in `columns` are never queried; their nodes
// take `skipped_value` (the caller overwrites them anyway, e.g. background
// columns set outside).
#include <cstdint>
#include <functional>
#include <vector>

#include <ATen/core/Tensor.h>

#include "rafare/geometry/grid.h"
#include "rafare/geometry/triangle_mesh.h"

namespace rafare::eval {

// points float32 CPU [M, 3] (cube frame) -> sdf float32 [M] (any device: it is
// copied to the CPU). Called with M <= chunk.
using SdfQuery = std::function<at::Tensor(const at::Tensor& points)>;

struct GridEvalOptions {
  int resolution = 256;
  // s0: initial node spacing in voxels (a power of two dividing R; 8 at
  // R = 256 starts from 32^3 cells). Lowered to the largest power of two
  // dividing R when it does not.
  int coarse_step = 8;
  double band = 0;          // cube units added to half the cell diagonal in the refine test
  double truncation = 0;    // > 0: the query is a truncated SDF (a distance within this of the surface)
  int dilate = 0;           // voxels around the surface set queried exactly (box filter: k/2)
  int64_t chunk = 65536;    // points per callback call
  std::vector<uint8_t> columns;  // empty (all on) or R*R, index i*R + j, 0 = column skipped
  // Empty, or R*R cube units added to `band` per column (index i*R + j): room
  // for a later change that differs by column (normal carving's shift), so a
  // cell's test uses the largest of its columns instead of the image's.
  std::vector<float> column_band;
  float skipped_value = 1.f;
};

struct GridEvalResult {
  geometry::Grid grid;            // R^3 values
  std::vector<uint8_t> exact;     // R^3: 1 where the value is a query's (or a skipped column's)
  std::vector<uint8_t> surface;   // R^3: nodes of the surface cells (coarse to fine: step 3's set; dense: all)
  int64_t queries = 0;            // points sent to the callback
  std::vector<int64_t> queries_per_level;  // s0, s0/2, ..., 1, then the dilation
};

// All R^3 nodes (columns honoured when given; an empty `columns` queries all).
GridEvalResult evaluate_grid_dense(const SdfQuery& query, const GridEvalOptions& options);
GridEvalResult evaluate_grid_coarse_to_fine(const SdfQuery& query, const GridEvalOptions& options);

// Queries the nodes where mask (R^3) is 1; the others get `fill`. Adds the
// points sent to *queries when given.
geometry::Grid evaluate_nodes(const SdfQuery& query, int resolution, const std::vector<uint8_t>& mask, float fill,
                              int64_t chunk, int64_t* queries = nullptr);

// Symmetric Chamfer distance between two meshes: the mean, over the vertices of
// each, of the exact distance to the other's surface, averaged over the two
// directions (cube units). Infinity when exactly one is empty, 0 when both are.
double chamfer_distance(const geometry::TriangleMesh& a, const geometry::TriangleMesh& b);

}  // namespace rafare::eval

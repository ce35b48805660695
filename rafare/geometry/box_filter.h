#pragma once
// 3D box filter: the mean over the k x k x k node neighbourhood, k odd
// (FACTS.md: the paper's fine target is d - box5(d)). Border rule:
// clamp-to-edge, i.e. a neighbour index outside [0, R-1] reads the nearest
// edge node, so the weights always sum to one and a constant stays constant.
#include <vector>

#include "rafare/geometry/grid.h"
#include "rafare/geometry/signed_distance.h"

namespace rafare::geometry {

// Dense filter of an R^3 grid: three separable running-sum passes (O(R^3)
// each, independent of k), accumulated in double. k odd, >= 1.
Grid box_filter(const Grid& grid, int k);

// For each node of `band` (in its order), the k^3 mean of sdf's exact values
// (float-rounded, as dense_grid stores them) over the node's clamped
// neighbourhood: equal, up to summation order, to box_filter(sdf.dense_grid(R), k)
// at those nodes. `band` must come from sdf.narrow_band (its d values are
// taken as the SDF at its nodes); the rim of neighbours outside it is
// evaluated, each node once (SignedDistance::bounded_nodes). Memory: R^3
// bytes for a mask, the values, and k R^2 floats per thread for the sums.
std::vector<float> box_filter_band(const SignedDistance& sdf, const BandSamples& band, int k);
// The same values at the band nodes of positions `at` only (ascending
// positions into band.index), bit for bit: a sample of the band is filtered
// without summing the rest (the rim around the band is still evaluated
// where a target's neighbourhood reaches it).
std::vector<float> box_filter_band(const SignedDistance& sdf, const BandSamples& band, int k,
                                   const std::vector<size_t>& at);

}  // namespace rafare::geometry

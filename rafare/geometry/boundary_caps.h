#pragma once
// Closing the holes of an open surface (a scanned or modelled head open at the
// neck) so that inside / outside, and so an exact SDF, are defined.
#include <cstdint>
#include <vector>

#include "rafare/geometry/triangle_mesh.h"

namespace rafare::geometry {

// The mesh's boundary loops: the edges used by one face only, chained. Each
// loop lists its vertices in the direction of its faces' edges (a face
// (a, b, c) with boundary edge a -> b puts b right after a), so for a surface
// counter-clockwise from outside a loop runs clockwise seen from outside the
// hole. Loops are ordered by their smallest vertex index, each starting at
// it. Where holes touch at a vertex (two or more boundary edges leave it), an
// arriving edge continues with the leaving edge that follows it
// counter-clockwise about the vertex seen from outside, across its hole: two
// holes that touch get a loop each, and a hole pinched at a vertex (the
// outside of two faces that share only that vertex) one loop through it twice.
// Throws rafare::Error naming the edge used twice in one direction
// (inconsistent orientation), or the vertex where holes touch and its boundary
// edges do not alternate between holes and faces (overlapping fans of faces).
std::vector<std::vector<int>> boundary_loops(const TriangleMesh& mesh);

struct CapOptions {
  // Face label of loop k's cap; empty: the most common label of the faces
  // along the loop (ties to the lower label). Ignored when the mesh has no
  // face labels.
  std::vector<uint8_t> labels;
};

// The mesh with each loop closed by a fan around a new vertex at the mean of
// its vertices (loop k's at index #V + k): faces (b, a, centre) for each loop
// edge a -> b, so the cap continues the mesh's orientation and a watertight
// result is oriented as the input. Per-vertex attributes of the new vertices
// are the loop's means (normals renormalised). A planar, star-shaped loop
// gives a flat cap without self-intersection; other loops a cone.
TriangleMesh cap_boundary_loops(const TriangleMesh& mesh, const std::vector<std::vector<int>>& loops,
                                const CapOptions& options = {});

}  // namespace rafare::geometry

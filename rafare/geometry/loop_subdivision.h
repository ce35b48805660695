#pragma once
// Loop subdivision (Loop 1987) of a triangle mesh, one level per call.
// Each level splits every triangle into four; old vertices keep their indices
// 0..#V-1 (so landmark indices of a template stay valid) and new edge vertices
// follow. Interior vertices use Warren's weights (beta = 3/(8n), 3/16 for n = 3),
// boundary vertices and edges the crease rule (1/8, 3/4, 1/8 and 1/2, 1/2), so
// open patches keep their boundary curve.
#include <Eigen/Core>

#include "rafare/geometry/triangle_mesh.h"

namespace rafare::geometry {

// Subdivides `mesh` `levels` times. Per-vertex colours, uvs and normals are
// carried with the same masks; face_labels are inherited by the four children.
// `attributes` (optional, #V by C) are extra per-vertex channels carried the
// same way and resized to the new vertex count.
TriangleMesh loop_subdivide(const TriangleMesh& mesh, int levels, Eigen::MatrixXd* attributes = nullptr);

}  // namespace rafare::geometry

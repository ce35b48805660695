#pragma once
// Placing a cube-frame reconstruction of a photograph in that photograph's
// pinhole camera frame, so that perspective benchmarks (FaceScape-lab) can
// measure it.
//
// `rafare reconstruct` centre-crops a W x H photograph to its shorter side S
// (offsets ((W - S) / 2, (H - S) / 2), integer division, as
// render::center_square), resizes it to the model's n x n input, and
// reconstructs in the cube frame, where (x, -y) are the grid_sample
// coordinates of that input (align_corners: -1 and 1 are the centres of its
// first and last pixels) and z points toward the camera. So a cube point
// (x, y, z) lies on the ray through the photograph's pixel
//   column = ox - 1/2 + (S / n) (1/2 + (x + 1) / 2 (n - 1)),
//   row    = oy - 1/2 + (S / n) (1/2 + (1 - y) / 2 (n - 1))
// (pixel centres at integers, as OpenCV's K). Its depth along the optical
// axis is Z = Z0 - z a Z0 / fx, where a = (S / n) (n - 1) / 2 is the photo's
// pixels per cube unit: the cube's origin at depth Z0 and its depth unit equal
// to its lateral unit there. The point is then back-projected at Z:
// X = (column - cx) Z / fx, Y = (row - cy) Z / fy (OpenCV: x right, y down,
// z forward). The mesh projects through K exactly where the cube frame put it
// in the photograph; a scale about the camera centre (the perspective
// alignment) leaves that projection unchanged. The map keeps triangle
// orientation (outward normals stay outward).
#include <Eigen/Core>

#include "rafare/geometry/triangle_mesh.h"

namespace rafare::benchmark {

struct CubePlacement {
  double fx = 1, fy = 1, cx = 0, cy = 0;  // K of the photograph, pixels
  int image_width = 1, image_height = 1;  // the photograph as given to reconstruct, pixels
  int input_size = 512;                   // n: the model's square input (data.resolution)
  double depth = 1;                       // Z0 > 0, in the output's units (mm for FaceScape-lab)
};

// One cube-frame point -> the camera frame (units of placement.depth).
// Throws rafare::Error on a non-positive focal length, size or depth, or a
// point at or behind the camera (Z <= 0).
Eigen::Vector3d cube_to_camera(const Eigen::Vector3d& cube_point, const CubePlacement& placement);
// The inverse: a camera-frame point (Z > 0) -> the cube frame.
Eigen::Vector3d camera_to_cube(const Eigen::Vector3d& camera_point, const CubePlacement& placement);

// Every vertex by cube_to_camera; faces unchanged.
geometry::TriangleMesh place_in_camera(const geometry::TriangleMesh& cube_mesh, const CubePlacement& placement);

}  // namespace rafare::benchmark

#pragma once
// Z-buffered triangle rasteriser. For every pixel centre (integer col, row) it
// finds the nearest and the farthest covering triangle, with no back-face
// culling (the back normal map needs the far side of the head).
//
// Coverage is exact and watertight: vertices are snapped to 1/256 pixel and the
// edge functions evaluated in 64-bit integers with the top-left fill rule, so a
// pixel centre on an edge shared by two triangles belongs to exactly one.
// Triangles with a vertex at |col| or |row| > 2^21 pixels (keeps the integer
// edge functions inside int64), a non-finite vertex, or (pinhole) a vertex at
// camera z <= near (no near-plane clipping), are not drawn.
// Work is binned into 32x32 tiles rasterised in parallel with OpenMP.
#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "rafare/render/camera.h"

namespace rafare::render {

// Per-pixel results, row-major [H, W] (index = row * W + col).
struct Fragments {
  int width = 0;
  int height = 0;
  // Face index into the `faces` passed to rasterize, -1 where no triangle covers the centre.
  std::vector<int32_t> front_face;  // nearest surface
  std::vector<int32_t> back_face;   // farthest surface (== front_face where only one layer)
  // Weights of faces[f][0], [1], [2] at the pixel centre, summing to 1;
  // perspective-correct for a pinhole camera (so they interpolate world-space
  // attributes linearly on the triangle). Zero where empty.
  std::vector<Eigen::Vector3f> front_bary;
  std::vector<Eigen::Vector3f> back_bary;
  // Camera depth (orthographic: cube z, larger = nearer; pinhole: camera z,
  // smaller = nearer); NaN where empty.
  std::vector<float> front_depth;
  std::vector<float> back_depth;

  bool covered(int index) const { return front_face[static_cast<size_t>(index)] >= 0; }
};

// Faces index `vertices` (world frame); throws rafare::Error on an index out of
// range or an invalid camera.
Fragments rasterize(const std::vector<Eigen::Vector3d>& vertices,
                    const std::vector<Eigen::Vector3i>& faces, const Camera& camera);

}  // namespace rafare::render

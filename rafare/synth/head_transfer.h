#pragma once
// The embedded head's texture coordinates, face weights and labels carried
// onto a head of another topology (the FaceScape bilinear model's), so that
// synthesis can texture, label and blend it as it does the embedded faces.
//
// The template head (face::head_template) is warped onto the target by a 3D
// thin-plate spline through their 68 iBUG landmark pairs (the template's
// ibug68_vertices()); each target vertex then takes the uv and face weight of
// its closest point on the warped template (barycentric in the closest
// triangle), and each target face the template's label rule
// (face::head_label) at its centroid, so that labels follow the same
// texture-space contours the textures are drawn in.
#include <vector>

#include "rafare/face/head_template.h"
#include "rafare/geometry/triangle_mesh.h"

namespace rafare::synth {

// target: the head in the template frame (cm, x to the subject's left, y up,
// +z out of the face); landmarks: its 68 iBUG vertex indices. Returns a
// HeadTemplate whose mesh is `target` with face labels, and whose uv,
// face_weight and center (the template's head centre, warped) are for it.
// Throws rafare::Error naming the index when a landmark is out of range, or
// when the landmarks are degenerate.
face::HeadTemplate transfer_head(const geometry::TriangleMesh& target, const std::vector<int>& landmarks,
                                 int template_levels = 2);

}  // namespace rafare::synth

#pragma once
// Synthesis stage 2's geometry: the fitted face (landmark_fitting.h) as a
// full head mesh in the cube frame of the host image (FACTS.md: x, y in
// [-1, 1] spanning the image, y up, z toward the camera, one unit per half
// image width in z too), so that the orthographic renderer
// (render::OrthographicCamera at the host's size) draws every vertex exactly
// where the fit projects it: the image and the mesh of a pseudo pair align
// by construction.
#include "rafare/face/morphable_model.h"
#include "rafare/geometry/triangle_mesh.h"
#include "rafare/synth/landmark_fitting.h"

namespace rafare::synth {

// The model instance of fit's coefficients (no detail unless `detail`), with
// the template's faces, labels and uvs, moved into the cube frame of a
// width x height image by the fit's orthographic pose. Square images only
// (the cube frame's pixel convention). Throws rafare::Error for a
// perspective camera (not supported yet) or a non-square image.
// One model point (the model's units) in that cube frame.
Eigen::Vector3d fitted_point_in_cube(const Eigen::Vector3d& model_point, const FitResult& fit, const FitCamera& camera);

// A mesh in the model's frame (cm, template frame: SynthesisFaceModel::
// instance) moved into that cube frame the same way, attributes kept.
geometry::TriangleMesh mesh_in_cube(geometry::TriangleMesh model_mesh, const FitResult& fit, const FitCamera& camera);

geometry::TriangleMesh fitted_head_in_cube(const face::MorphableModel& model, const FitResult& fit,
                                           const FitCamera& camera, const face::DetailParams& detail = {});

}  // namespace rafare::synth

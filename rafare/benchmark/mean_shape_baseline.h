#pragma once
// The baseline row of every table: the morphable model's mean shape (all
// coefficients 0, no detail) placed with the ground-truth pose of the image
// (rotation, scale and head centre from meta.json). It shows what the image
// adds over knowing the pose alone.
#include "rafare/dataset/sample_pose.h"
#include "rafare/face/morphable_model.h"
#include "rafare/geometry/triangle_mesh.h"

namespace rafare::benchmark {

// The mean head of `model` posed by make-dataset's placement
// (dataset::place_head), in the cube frame, with the template's face labels.
geometry::TriangleMesh mean_shape_baseline(const face::MorphableModel& model, const dataset::SamplePose& pose);

}  // namespace rafare::benchmark

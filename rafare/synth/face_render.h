#pragma once
// Synthesis stage 2: the fitted mesh rendered with a UV texture of the
// texture set under the host image's camera (the cube frame's orthographic
// camera at the host's size), and the scan-like version of that render the
// complementing network starts from.
#include <opencv2/core.hpp>

#include "rafare/face/face_texture.h"
#include "rafare/face/morphable_model.h"
#include "rafare/render/renderer.h"

namespace rafare::synth {

// mesh: the fitted head in the cube frame (fitted_face.h), with the topology
// of `head` (the model's: SynthesisFaceModel::head()), whose uvs and face
// weights place the texture; texture: CV_8UC3 BGR in MediaPipe's texture space (face_texture.h);
// hair colours the cap (texture params' hair). Renders at size x size with
// `lighting` over a black background.
render::RenderOutputs render_textured_face(const face::HeadTemplate& head, geometry::TriangleMesh mesh,
                                           const cv::Mat& texture, const face::TextureParams& hair,
                                           const render::Lighting& lighting, int size);

// The render as a 3D scan without eyeballs and teeth would give it: pixels
// labelled l_eye, r_eye or mouth take the median colour of the skin pixels
// (labels 1). rgb: CV_8UC3; labels: CV_8U of its size. Also returns, in
// *holes (may be null), the CV_8U mask (255) of the pixels replaced.
cv::Mat blank_eyes_and_mouth(const cv::Mat& rgb, const cv::Mat& labels, cv::Mat* holes = nullptr);

}  // namespace rafare::synth

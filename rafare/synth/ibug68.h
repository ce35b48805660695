#pragma once
// The 68-point iBUG / 300-W landmark scheme (the .pts files of 300-W, the
// output of dlib, FAN and most detectors) on the embedded model's MediaPipe
// vertices: landmark k of a host's .pts file corresponds to vertex
// ibug68_vertices()[k] of the face model.
//
// iBUG order (image left is the subject's right for a frontal face):
//   0-16 jaw, subject's right ear level -> chin (8) -> left; 17-21 right brow
//   (outer -> inner); 22-26 left brow (inner -> outer); 27-30 nose bridge
//   down to the tip; 31-35 nostril base, right -> left; 36-41 right eye from
//   its outer corner, clockwise in the image; 42-47 left eye from its inner
//   corner; 48-59 outer lip from the right corner; 60-67 inner lip.
// The MediaPipe vertices are picked on MediaPipe's face oval, brow, eye and
// lip contours at those anatomical points; the jaw's MediaPipe oval has 23
// points below the temples, of which the 17 evenly spaced ones are used.
#include <vector>

namespace rafare::synth {

const std::vector<int>& ibug68_vertices();

// The iBUG index of the landmark mirrored across the face's midline
// (0 <-> 16, 36 <-> 45, 48 <-> 54, 8 <-> 8, ...).
int ibug68_mirror(int index);

}  // namespace rafare::synth

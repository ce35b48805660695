#pragma once
// 2D landmark files of host images: iBUG / 300-W `.pts` ("version: 1",
// "n_points: N", "{", N lines "x y", "}"), plain text (N lines "x y"; '#'
// starts a comment) or NumPy `.npy` (float32 or float64, [N, 2]). Coordinates
// are pixels, column then row. (.pts files count from 1 in some tools; this
// reader takes them as written, like most of their users.)
#include <Eigen/Core>
#include <string>

namespace rafare::synth {

// #N by 2 (col, row). Throws rafare::Error naming the file and the line (or
// the NPY shape / dtype) at fault.
Eigen::MatrixXd read_landmarks(const std::string& path);

// Writes an iBUG .pts file (atomically): "version: 1", "n_points: N", "{",
// N lines "x y" (pixels, column then row), "}".
void write_pts(const std::string& path, const Eigen::MatrixXd& landmarks);

// Throws rafare::Error naming `path`, the landmark index and its position if
// one lies outside the image [0, width - 1] x [0, height - 1] or is not finite.
void check_landmarks_in_image(const Eigen::MatrixXd& landmarks, int width, int height, const std::string& path);

}  // namespace rafare::synth

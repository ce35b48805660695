#pragma once
// Synthesis stage 5's image warping: moves the host image's face edge onto
// the edge of the region the new face will cover, so that after blending no
// strip of the host's own face is left between the new face and the host's
// hair, ears or background.
//
// A radial warp about the centroid c of `target`: along each direction theta
// the host face's outer edge radius r_H(theta) and the target's r_T(theta)
// (the farthest pixel of each mask in a 1-degree sector, smoothed over 5
// sectors; sectors the target misses keep r_T = r_H) define the backward map
//   r <= r_T:          r_src = r * r_H / r_T
//   r_T < r < r_out:   r_src = r_H + (r - r_T) (r_out - r_H) / (r_out - r_T)
//   r >= r_out:        r_src = r           (the image is unchanged there)
// with r_out = reach * max(r_H, r_T): the ring between the two edges is
// filled by the host's surroundings stretched inward, continuously. Faces are
// close to star-shaped about their centroid, which the method assumes. Only
// the connected parts of the host face that overlap the target count (a
// parsing's stray face pixels elsewhere move nothing), and r_H is capped at
// max_stretch * r_T.
#include <opencv2/core.hpp>

namespace rafare::synth {

struct EdgeWarpOptions {
  double reach = 1.6;       // r_out / edge radius, > 1
  double max_stretch = 1.5; // r_H is capped at max_stretch * r_T, >= 1
};

struct EdgeWarp {
  cv::Mat map_x, map_y;  // CV_32F source coordinates per output pixel (cv::remap)
  // Applies the map: bilinear for images (CV_8UC3), nearest for labels
  // (CV_8U); border pixels replicate.
  cv::Mat warp_image(const cv::Mat& image) const;
  cv::Mat warp_labels(const cv::Mat& labels) const;
};

// host_face, target: CV_8U masks (nonzero = inside) of one size. An empty
// target or host face gives the identity map. Throws rafare::Error on
// mismatched sizes or types, reach <= 1 or max_stretch < 1.
EdgeWarp face_edge_warp(const cv::Mat& host_face, const cv::Mat& target, const EdgeWarpOptions& options = {});

}  // namespace rafare::synth

#pragma once
// The neutral head every embedded face is made from: MediaPipe's canonical
// face mesh (compiled in from datasets/template/mediapipe_face.obj), closed
// behind by a swept cap into a watertight, genus-0 head, then Loop-subdivided.
//
// Template frame and units: centimetres, x toward the subject's left, y up,
// +z out of the face (toward a frontal camera), as MediaPipe's metric model.
#include <Eigen/Core>
#include <array>
#include <vector>

#include "rafare/core/labels.h"
#include "rafare/geometry/triangle_mesh.h"

namespace rafare::face {


// MediaPipe landmark contours (vertex indices of the 468-vertex topology),
// closed polygons in order. "Left" is the subject's left (+x).
struct MediapipeContours {
  static const std::vector<int>& lips_outer();
  static const std::vector<int>& lips_inner();
  static const std::vector<int>& left_eye();
  static const std::vector<int>& right_eye();
  static const std::vector<int>& left_brow();
  static const std::vector<int>& right_brow();
  static constexpr int kNoseTip = 4, kNoseBridge = 168, kChin = 152, kForeheadTop = 10;
  static constexpr int kMouthLeftCorner = 291, kMouthRightCorner = 61, kUpperLipInner = 13, kLowerLipInner = 14;
};

// The raw MediaPipe patch: 468 vertices (cm) with uvs (MediaPipe's: u right,
// v DOWN the texture), 898 triangles, counter-clockwise from the front.
geometry::TriangleMesh mediapipe_face_mesh();

struct HeadTemplate {
  // Neutral closed head (cm), with face_labels. Vertices 0..467 are the
  // MediaPipe landmarks (Loop subdivision keeps old vertices' indices).
  geometry::TriangleMesh mesh;
  Eigen::MatrixXd uv;           // #V by 2 MediaPipe texture coordinates (valid where face_weight > 0)
  Eigen::VectorXd face_weight;  // #V in [0,1]: 1 on the MediaPipe patch, 0 on the closing cap
  Eigen::Vector3d center;       // centre of the closing ellipsoid (cm): the head centre
  Eigen::Vector3d semi_axes;    // its semi-axes (cm)
  int subdivision_levels = 0;
};

// The template's label rule (CelebAMask-HQ labels, core/labels.h) at a point
// of a head with MediaPipe texture coordinate uv, face weight (HeadTemplate)
// and position (cm, template frame): on the face patch (weight >= 0.5) the
// parts inside the MediaPipe contours in texture space, a nose wedge, skin
// elsewhere; off it hair above head_center.y - 3 cm and neck below.
uint8_t head_label(const Eigen::Vector2d& uv, double face_weight, const Eigen::Vector3d& position,
                   const Eigen::Vector3d& head_center);

// Builds (once per level count, then cached; thread-safe) the closed head.
// levels = 2 gives about 30k triangles.
const HeadTemplate& head_template(int subdivision_levels = 2);

}  // namespace rafare::face

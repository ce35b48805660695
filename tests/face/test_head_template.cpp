#include "rafare/face/head_template.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <map>

#include <set>

using namespace rafare;

TEST(HeadTemplate, MediapipePatchHasItsPublishedSize) {
  auto m = face::mediapipe_face_mesh();
  EXPECT_EQ(m.vertices.size(), 468u);
  EXPECT_EQ(m.faces.size(), 898u);
  // Counter-clockwise from the front: most face normals point toward +z.
  auto n = geometry::face_normals(m);
  int front = 0;
  for (auto& v : n) front += v.z() > 0;
  EXPECT_GT(front, 0.95 * n.size());
}

TEST(HeadTemplate, ClosedHeadIsWatertightGenusZeroAndOutward) {
  for (int levels : {0, 2}) {
    const auto& t = face::head_template(levels);
    EXPECT_TRUE(geometry::is_watertight_and_oriented(t.mesh)) << levels;
    EXPECT_EQ(geometry::euler_characteristic(t.mesh), 2) << levels;
    // Outward orientation: the divergence theorem gives a positive volume.
    double volume = 0;
    for (auto& f : t.mesh.faces)
      volume += t.mesh.vertices[f[0]].dot(t.mesh.vertices[f[1]].cross(t.mesh.vertices[f[2]])) / 6.0;
    EXPECT_GT(volume, 1500.0) << "cm^3";  // a head is about 3-5 litres
    EXPECT_LT(volume, 6000.0);
    EXPECT_EQ(t.uv.rows(), static_cast<long>(t.mesh.vertices.size()));
    EXPECT_EQ(t.mesh.face_labels.size(), t.mesh.faces.size());
  }
  EXPECT_NEAR(static_cast<double>(face::head_template(2).mesh.faces.size()), 30000.0, 8000.0);
}

TEST(HeadTemplate, LabelsCoverTheFaceParts) {
  const auto& t = face::head_template(2);
  std::map<int, int> count;
  for (auto l : t.mesh.face_labels) count[l]++;
  for (int l : {rafare::kSkin, rafare::kNose, rafare::kLeftEye, rafare::kRightEye, rafare::kLeftBrow, rafare::kRightBrow,
                rafare::kMouth, rafare::kUpperLip, rafare::kLowerLip, rafare::kHair, rafare::kNeck})
    EXPECT_GT(count[l], 20) << "label " << l;
  // The subject's left eye is on +x.
  for (size_t f = 0; f < t.mesh.faces.size(); ++f) {
    if (t.mesh.face_labels[f] == rafare::kLeftEye) EXPECT_GT(t.mesh.vertices[t.mesh.faces[f][0]].x(), 0.0);
    if (t.mesh.face_labels[f] == rafare::kRightEye) EXPECT_LT(t.mesh.vertices[t.mesh.faces[f][0]].x(), 0.0);
  }
  // The nose tip is the frontmost labelled-nose region.
  const auto& tip = t.mesh.vertices[face::MediapipeContours::kNoseTip];
  for (const auto& v : t.mesh.vertices) EXPECT_LE(v.z(), tip.z() + 0.5);
}

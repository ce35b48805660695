#include "rafare/benchmark/face_metrics.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>

#include "rafare/core/error.h"
#include "rafare/render/pose.h"
#include "tests/geometry/shapes.h"

namespace rafare::benchmark {
namespace {

using geometry::TriangleMesh;

// A closed vertical cylinder (axis y, radius r, |y| <= h), `slices` around, `stacks` along.
TriangleMesh closed_cylinder(double r, double h, int slices = 720, int stacks = 8) {
  TriangleMesh m;
  for (int s = 0; s <= stacks; ++s)
    for (int k = 0; k < slices; ++k) {
      const double a = 2 * M_PI * k / slices;
      m.vertices.emplace_back(r * std::sin(a), h - 2 * h * s / stacks, r * std::cos(a));
    }
  for (int s = 0; s < stacks; ++s)
    for (int k = 0; k < slices; ++k) {
      const int a = s * slices + k, b = s * slices + (k + 1) % slices;
      m.faces.emplace_back(a, a + slices, b);
      m.faces.emplace_back(b, a + slices, b + slices);
    }
  const int top = static_cast<int>(m.vertices.size());
  m.vertices.emplace_back(0, h, 0);
  m.vertices.emplace_back(0, -h, 0);
  for (int k = 0; k < slices; ++k) {
    m.faces.emplace_back(top, k, (k + 1) % slices);
    m.faces.emplace_back(top + 1, stacks * slices + (k + 1) % slices, stacks * slices + k);
  }
  return m;
}

FaceFrame frame_mm(double mm_per_unit, Alignment alignment) {
  FaceFrame f;
  f.mm_per_unit = mm_per_unit;
  f.alignment = alignment;
  return f;
}

TEST(FaceMetrics, IdenticalMeshesGiveZeroErrorAndFullCoverage) {
  const TriangleMesh head = test_shapes::geodesic_sphere(24, 0.6);
  const FaceEvaluation e = evaluate_face(head, head, frame_mm(100, Alignment::kDepthOffset));
  ASSERT_TRUE(e.valid());
  EXPECT_EQ(e.cd, 0.0);
  EXPECT_NEAR(e.mne, 0.0, 1e-6);  // acos of a rounded 1
  EXPECT_EQ(e.cr, 1.0);
  EXPECT_EQ(e.depth.offset, 0.0);
  EXPECT_GT(e.common_cells, 20000);  // |y| < 60 mm of +-150: about 102 rows of 256 columns
  EXPECT_EQ(e.heat_mesh.vertices.size(), e.heat_error.size());
  for (double d : e.heat_error) EXPECT_EQ(d, 0.0);
}

// Concentric cylinders 5 mm apart: every cell's radius differs by 5 mm and the
// depth-map meshes are 5 mm apart everywhere.
TEST(FaceMetrics, ConcentricCylindersGiveTheRadiusGap) {
  const TriangleMesh gt = closed_cylinder(0.60, 2.0), pred = closed_cylinder(0.65, 2.0);
  const FaceEvaluation e = evaluate_face(gt, pred, frame_mm(100, Alignment::kNone));
  ASSERT_TRUE(e.valid());
  EXPECT_NEAR(e.cd, 5.0, 0.02);
  EXPECT_EQ(e.cr, 1.0);
  EXPECT_EQ(e.common_cells, 256 * 256);
  EXPECT_NEAR(e.mne, 0.0, 0.01);  // same normals up to faceting
}

// Concentric spheres: the gap again, up to the cut at the map's top and bottom rows.
TEST(FaceMetrics, ConcentricSpheresGiveTheRadiusGap) {
  const TriangleMesh gt = test_shapes::geodesic_sphere(32, 0.60), pred = test_shapes::geodesic_sphere(32, 0.64);
  ProtocolOptions o;
  o.cylinder.half_height = 40;  // rows within |y| <= 40 mm, well inside both spheres
  const FaceEvaluation e = evaluate_face(gt, pred, frame_mm(100, Alignment::kNone), o);
  ASSERT_TRUE(e.valid());
  EXPECT_NEAR(e.cd, 4.0, 0.2);
  EXPECT_EQ(e.cr, 1.0);
}

TEST(FaceMetrics, DepthAlignmentRecoversAKnownOffset) {
  // Radius 52 mm: no map row grazes the top or bottom (row 85 lies at y = 50 mm exactly).
  const TriangleMesh gt = test_shapes::geodesic_sphere(24, 0.52);
  TriangleMesh pred = gt;
  for (auto& v : pred.vertices) v.z() -= 0.07;  // 7 mm farther from the camera
  const FaceEvaluation e = evaluate_face(gt, pred, frame_mm(100, Alignment::kDepthOffset));
  ASSERT_TRUE(e.valid());
  EXPECT_NEAR(e.depth.offset, 0.07, 1e-6);
  EXPECT_LT(e.cd, 1e-4);
  EXPECT_EQ(e.cr, 1.0) << e.gt_cells << " " << e.pred_cells;
  // Without the alignment the same pair is about 7 mm off where the surfaces face the camera.
  const FaceEvaluation raw = evaluate_face(gt, pred, frame_mm(100, Alignment::kNone));
  EXPECT_GT(raw.cd, 2.0);
}

TEST(FaceMetrics, PartialCoverageGivesTheCoveredFraction) {
  const TriangleMesh gt = test_shapes::geodesic_sphere(24, 0.6);
  TriangleMesh half;
  half.vertices = gt.vertices;
  for (const auto& f : gt.faces)
    if (gt.vertices[f[0]].y() + gt.vertices[f[1]].y() + gt.vertices[f[2]].y() > 0) half.faces.push_back(f);
  const FaceEvaluation e = evaluate_face(gt, half, frame_mm(100, Alignment::kNone));
  ASSERT_TRUE(e.valid());
  EXPECT_NEAR(e.cr, 0.5, 0.03);
  // Where both cover, the meshes are identical (the same triangles), whichever hit is last.
  EXPECT_LT(e.cd, 0.05);
  EXPECT_LT(e.mne, 1e-3);
  EXPECT_EQ(e.pred_cells, e.common_cells);
}

// The metrics live in the neutral head frame: posing both meshes by R about a
// head centre, and saying so in the frame, changes nothing.
TEST(FaceMetrics, InvariantToTheHeadPoseGivenInTheFrame) {
  const TriangleMesh gt = test_shapes::geodesic_sphere(20, 0.55);
  TriangleMesh pred = gt;
  for (auto& v : pred.vertices) v = Eigen::Vector3d(1.08 * v.x(), v.y(), 0.95 * v.z());  // an ellipsoid
  const FaceEvaluation base = evaluate_face(gt, pred, frame_mm(120, Alignment::kNone));
  FaceFrame posed = frame_mm(120, Alignment::kNone);
  posed.rotation = render::head_rotation(35, 10, -5);
  posed.head_center = Eigen::Vector3d(0.1, -0.05, 0.2);
  auto place = [&](TriangleMesh m) {
    for (auto& v : m.vertices) v = posed.rotation * v + posed.head_center;
    return m;
  };
  const FaceEvaluation moved = evaluate_face(place(gt), place(pred), posed);
  ASSERT_TRUE(base.valid());
  EXPECT_NEAR(moved.cd, base.cd, 1e-4 * base.cd);
  EXPECT_NEAR(moved.mne, base.mne, 1e-4 * base.mne);  // rays at edges may pick the neighbour
  EXPECT_NEAR(moved.cr, base.cr, 1e-4);
  EXPECT_GT(base.cd, 0.5);
}

TEST(FaceMetrics, EmptyPredictionIsUndefinedNotAnError) {
  const TriangleMesh gt = test_shapes::geodesic_sphere(8, 0.6);
  const FaceEvaluation e = evaluate_face(gt, TriangleMesh{}, frame_mm(100, Alignment::kDepthOffset));
  EXPECT_FALSE(e.valid());
  EXPECT_TRUE(std::isnan(e.cd));
  // A prediction that misses every ray (far away, no alignment) has CR 0.
  TriangleMesh away = gt;
  for (auto& v : away.vertices) v.y() += 10;
  const FaceEvaluation f = evaluate_face(gt, away, frame_mm(100, Alignment::kNone));
  EXPECT_EQ(f.cr, 0.0);
  EXPECT_FALSE(f.valid());
  EXPECT_THROW(evaluate_face(TriangleMesh{}, gt, frame_mm(100, Alignment::kNone)), Error);
  EXPECT_THROW(evaluate_face(gt, gt, frame_mm(0, Alignment::kNone)), Error);
}

TEST(FaceMetrics, ChamferOfAPointPairAndTheFaceRegion) {
  TriangleMesh a, b;
  a.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  a.faces = {{0, 1, 2}};
  b = a;
  for (auto& v : b.vertices) v.z() += 2;
  std::vector<double> ab, ba;
  EXPECT_DOUBLE_EQ(chamfer_distance(a, b, &ab, &ba), 2.0);
  EXPECT_EQ(ab.size(), 3u);
  EXPECT_TRUE(std::isnan(chamfer_distance(a, TriangleMesh{})));
  TriangleMesh two = a;
  two.vertices.emplace_back(5, 5, 5);
  two.faces.emplace_back(1, 3, 2);
  const TriangleMesh face = face_region(two, {1, 13});  // skin kept, hair dropped
  EXPECT_EQ(face.faces.size(), 1u);
  EXPECT_EQ(face.vertices.size(), 3u);
  EXPECT_THROW(face_region(two, {1}), Error);
}

}  // namespace
}  // namespace rafare::benchmark

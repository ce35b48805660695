#include "rafare/geometry/signed_distance.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <limits>
#include <random>
#include <set>

#include "rafare/core/error.h"
#include "rafare/core/threads.h"
#include "tests/geometry/shapes.h"

namespace rafare::geometry {
namespace {

// Distance of the nearest face plane to the centre: the mesh lies between the
// spheres of this radius and of the circumradius.
double inner_radius(const TriangleMesh& m, const Eigen::Vector3d& c) {
  double r = 1e9;
  const auto n = face_normals(m);
  for (size_t f = 0; f < m.faces.size(); ++f) r = std::min(r, n[f].dot(m.vertices[m.faces[f][0]] - c));
  return r;
}

// Exact SDF of the box [-h, h]^3 centred at c.
double box_sdf(const Eigen::Vector3d& p, const Eigen::Vector3d& c, double h) {
  const Eigen::Vector3d q = (p - c).cwiseAbs().array() - h;
  const double outside = q.cwiseMax(0.0).norm();
  return outside > 0 ? outside : q.maxCoeff();
}

TEST(SignedDistance, TestShapesAreClosedAndOutwardOriented) {
  for (const auto& m : {test_shapes::geodesic_sphere(5), test_shapes::box({-1, -1, -1}, {1, 1, 1}, 3),
                        test_shapes::bumpy_head(6)}) {
    EXPECT_TRUE(is_watertight_and_oriented(m));
    EXPECT_EQ(euler_characteristic(m), 2);
    double volume = 0;  // divergence theorem: positive iff normals point out
    for (const auto& f : m.faces) volume += m.vertices[f[0]].dot(m.vertices[f[1]].cross(m.vertices[f[2]])) / 6;
    EXPECT_GT(volume, 0);
  }
}

TEST(SignedDistance, SphereWithinTessellationBoundsAndSigned) {
  const Eigen::Vector3d c(0.1, -0.05, 0.02);
  const double r = 0.6;
  const TriangleMesh m = test_shapes::geodesic_sphere(12, r, c);
  const double r_in = inner_radius(m, c);
  ASSERT_GT(r_in, 0.99 * r);
  const SignedDistance sdf(m);
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int n = 0; n < 4000; ++n) {
    const Eigen::Vector3d p(u(rng), u(rng), u(rng));
    const double d = sdf(p), rho = (p - c).norm();
    // The ray from c through p crosses the mesh at a radius in [r_in, r].
    EXPECT_GE(d, rho - r - 1e-12);
    EXPECT_LE(d, rho - r_in + 1e-12);
    if (rho > r) EXPECT_GT(d, 0);
    if (rho < r_in) EXPECT_LT(d, 0);
  }
  EXPECT_NEAR(sdf(c), -r, r - r_in);
}

TEST(SignedDistance, BoxIsExactIncludingEdgesAndCornersOnGridNodes) {
  // Box corners on nodes of the 32^3 grid: many nodes sit exactly on the
  // Voronoi boundaries between faces, edges and corners.
  const Eigen::Vector3d c(0, 0, 0);
  const TriangleMesh m = test_shapes::box({-0.5, -0.5, -0.5}, {0.5, 0.5, 0.5}, 4);
  const SignedDistance sdf(m);
  const Grid g = sdf.dense_grid(32);
  for (int i = 0; i < 32; ++i)
    for (int j = 0; j < 32; ++j)
      for (int k = 0; k < 32; ++k) {
        const double want = box_sdf(g.point(i, j, k), c, 0.5);
        ASSERT_NEAR(g.at(i, j, k), want, 1e-6) << i << " " << j << " " << k;
      }
  // Random points near edges and corners.
  std::mt19937 rng(2);
  std::uniform_real_distribution<double> u(-0.8, 0.8);
  for (int n = 0; n < 4000; ++n) {
    const Eigen::Vector3d p(u(rng), u(rng), u(rng));
    EXPECT_NEAR(sdf(p), box_sdf(p, c, 0.5), 1e-12);
  }
}

TEST(SignedDistance, OpenPatchSignBySideAndExactAboveInterior) {
  const TriangleMesh m = test_shapes::planar_patch(0.5, 8);
  const SignedDistance sdf(m);
  std::mt19937 rng(4);
  std::uniform_real_distribution<double> u(-0.45, 0.45), z(-0.9, 0.9);
  for (int n = 0; n < 2000; ++n) {
    const Eigen::Vector3d p(u(rng), u(rng), z(rng));
    EXPECT_NEAR(sdf(p), p.z(), 1e-14);  // normals +z: above is outside
  }
  // Beyond the rim: distance to the square, sign of the side the boundary faces point to.
  std::uniform_real_distribution<double> w(-1, 1);
  for (int n = 0; n < 2000; ++n) {
    const Eigen::Vector3d p(w(rng), w(rng), z(rng));
    if (std::abs(p.z()) < 1e-3) continue;
    const double dx = std::max(std::abs(p.x()) - 0.5, 0.0), dy = std::max(std::abs(p.y()) - 0.5, 0.0);
    const double want = std::sqrt(dx * dx + dy * dy + p.z() * p.z());
    EXPECT_NEAR(sdf(p), p.z() > 0 ? want : -want, 1e-12);
  }
}

TEST(SignedDistance, QueryMatchesOperatorAndBoundedAgrees) {
  const TriangleMesh m = test_shapes::bumpy_head(10);
  const SignedDistance sdf(m);
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(-1, 1);
  std::vector<float> pts(3 * 5000), out(5000);
  for (auto& x : pts) x = u(rng);
  sdf.query(pts.data(), 5000, out.data());
  for (int n = 0; n < 5000; ++n) {
    const Eigen::Vector3d p(pts[3 * n], pts[3 * n + 1], pts[3 * n + 2]);
    const double d = sdf(p);
    ASSERT_EQ(out[n], static_cast<float>(d));
    EXPECT_EQ(sdf.bounded(p, std::abs(d) + 1e-9), d);
    EXPECT_TRUE(std::isinf(sdf.bounded(p, std::abs(d) * 0.999)));
  }
}

// clamped(p, c) is exactly clamp(d, -c, c) on a closed mesh, near and far.
TEST(SignedDistance, ClampedIsTheClampedDistance) {
  const TriangleMesh m = test_shapes::bumpy_head(10);
  const SignedDistance sdf(m);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1, 1);
  int far_inside = 0, far_outside = 0;
  for (int n = 0; n < 5000; ++n) {
    const Eigen::Vector3d p(u(rng), u(rng), u(rng));
    const double d = sdf(p);
    for (double c : {0.04, 0.15}) ASSERT_EQ(sdf.clamped(p, c), std::clamp(d, -c, c)) << p.transpose() << " c " << c;
    far_inside += d < -0.04;
    far_outside += d > 0.04;
  }
  EXPECT_GT(far_inside, 200);
  EXPECT_GT(far_outside, 200);
}

TEST(SignedDistance, NarrowBandIsExactlyTheDenseBand) {
  // The second sphere nearly touches the cube's faces, so the band reaches the grid border.
  for (const auto& [m, band] : {std::make_pair(test_shapes::bumpy_head(8), 0.1),
                                std::make_pair(test_shapes::geodesic_sphere(8, 0.92), 0.15)}) {
    const SignedDistance sdf(m);
    const int R = 40;
    const Grid g = sdf.dense_grid(R);
    const BandSamples b = sdf.narrow_band(R, band);
    EXPECT_EQ(b.resolution, R);
    ASSERT_EQ(b.index.size(), b.d.size());
    std::vector<int64_t> want;
    for (size_t i = 0; i < g.values.size(); ++i)
      if (std::abs(g.values[i]) < band) want.push_back(static_cast<int64_t>(i));
    ASSERT_GT(want.size(), 1000u);
    ASSERT_EQ(b.index, want);  // same nodes, ascending
    for (size_t n = 0; n < b.index.size(); ++n) ASSERT_EQ(b.d[n], g.values[b.index[n]]);
  }
}

TEST(SignedDistance, BoundedNodesEqualsPointQueriesForAnyOrderAndThreadCount) {
  const double inf = std::numeric_limits<double>::infinity();
  for (const auto& m : {test_shapes::bumpy_head(8), test_shapes::box({-0.5, -0.5, -0.5}, {0.5, 0.5, 0.5}, 4),
                        test_shapes::planar_patch(0.5, 8)}) {
    for (const SignRule rule : {SignRule::kPseudoNormal, SignRule::kWindingNumber}) {
      const SignedDistance sdf(m, rule);
      const int R = 37;
      const Grid g(R, 0.0f);  // for node coordinates
      std::mt19937 rng(12);
      std::uniform_int_distribution<int64_t> pick(0, static_cast<int64_t>(R) * R * R - 1);
      std::vector<int64_t> index;  // a dense run plus random nodes, ascending and shuffled
      for (int64_t i = 20000; i < 26000; ++i) index.push_back(i);
      for (int n = 0; n < 6000; ++n) index.push_back(pick(rng));
      std::sort(index.begin(), index.end());
      index.erase(std::unique(index.begin(), index.end()), index.end());
      std::vector<int64_t> shuffled = index;
      std::shuffle(shuffled.begin(), shuffled.end(), rng);
      for (const double bound : {inf, 0.1}) {
        std::vector<float> want(index.size());
        for (size_t n = 0; n < index.size(); ++n) {
          const int64_t idx = index[n];
          want[n] = static_cast<float>(sdf.bounded(g.point(idx / (R * R), (idx / R) % R, idx % R), bound));
        }
        for (const int threads : {1, 2}) {
          set_thread_count(threads);
          std::vector<float> got(index.size()), got_shuffled(index.size());
          sdf.bounded_nodes(R, index.data(), index.size(), bound, got.data());
          ASSERT_EQ(got, want);
          sdf.bounded_nodes(R, shuffled.data(), shuffled.size(), bound, got_shuffled.data());
          for (size_t n = 0; n < shuffled.size(); ++n) {
            const size_t at = std::lower_bound(index.begin(), index.end(), shuffled[n]) - index.begin();
            ASSERT_EQ(got_shuffled[n], want[at]);
          }
        }
        set_thread_count(0);
      }
    }
  }
  const SignedDistance sdf(test_shapes::geodesic_sphere(2));
  const int64_t bad = 8 * 8 * 8;
  float out;
  EXPECT_THROW(sdf.bounded_nodes(8, &bad, 1, 0.1, &out), Error);
}

TEST(SignedDistance, WindingNumberRuleAgreesOnCleanMeshes) {
  const TriangleMesh m = test_shapes::box({-0.5, -0.4, -0.3}, {0.5, 0.4, 0.3}, 3);
  const SignedDistance pn(m), wn(m, SignRule::kWindingNumber);
  EXPECT_EQ(wn.sign_rule(), SignRule::kWindingNumber);
  std::mt19937 rng(6);
  std::uniform_real_distribution<double> u(-0.9, 0.9);
  for (int n = 0; n < 3000; ++n) {
    const Eigen::Vector3d p(u(rng), u(rng), u(rng));
    EXPECT_EQ(pn(p), wn(p));
  }
  // On grid nodes too, except those on a face to rounding (|d| ~ 1e-17), where
  // the exact solid angle of the face itself is +-2 pi by the rounding of its sign.
  const BandSamples a = pn.narrow_band(24, 0.1), b = wn.narrow_band(24, 0.1);
  ASSERT_EQ(a.index, b.index);
  int on_surface = 0;
  for (size_t n = 0; n < a.d.size(); ++n) {
    if (std::abs(a.d[n]) < 1e-9) {
      ++on_surface;
      EXPECT_EQ(std::abs(a.d[n]), std::abs(b.d[n]));
    } else {
      EXPECT_EQ(a.d[n], b.d[n]);
    }
  }
  EXPECT_LT(on_surface, static_cast<int>(a.d.size()) / 4);
}

TEST(SignedDistance, WindingNumberRuleHandlesOverlappingShells) {
  // Two overlapping closed spheres in one mesh: a point inside the first but
  // outside the second, nearest to the second's (buried) surface, is inside
  // the union. The pseudo-normal rule says outside; the winding number does not.
  TriangleMesh a = test_shapes::geodesic_sphere(8, 0.5, {-0.2, 0, 0});
  const TriangleMesh b = test_shapes::geodesic_sphere(8, 0.5, {0.2, 0, 0});
  const int offset = static_cast<int>(a.vertices.size());
  a.vertices.insert(a.vertices.end(), b.vertices.begin(), b.vertices.end());
  for (auto f : b.faces) a.faces.push_back(f.array() + offset);
  const SignedDistance pn(a), wn(a, SignRule::kWindingNumber);
  const Eigen::Vector3d p(-0.35, 0, 0);  // 0.15 inside the first sphere, 0.05 from the second
  EXPECT_GT(pn(p), 0);
  EXPECT_LT(wn(p), 0);
  EXPECT_NEAR(std::abs(wn(p)), 0.05, 2e-3);
  std::mt19937 rng(8);
  std::uniform_real_distribution<double> u(-0.9, 0.9);
  for (int n = 0; n < 2000; ++n) {
    const Eigen::Vector3d q(u(rng), u(rng), u(rng));
    const double ra = (q - Eigen::Vector3d(-0.2, 0, 0)).norm(), rb = (q - Eigen::Vector3d(0.2, 0, 0)).norm();
    if (std::min(ra, rb) < 0.49) EXPECT_LT(wn(q), 0);
    if (std::min(ra, rb) > 0.51) EXPECT_GT(wn(q), 0);
  }
}

TEST(SignedDistance, RejectsBadArguments) {
  const SignedDistance sdf(test_shapes::geodesic_sphere(2));
  EXPECT_THROW(sdf.dense_grid(1), Error);
  EXPECT_THROW(sdf.narrow_band(32, 0), Error);
  EXPECT_THROW(sdf.narrow_band(32, -0.1), Error);
  EXPECT_THROW(SignedDistance{TriangleMesh{}}, Error);
}

}  // namespace
}  // namespace rafare::geometry

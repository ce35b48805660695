#include "rafare/geometry/box_filter.h"

#include <gtest/gtest.h>

#include "rafare/core/error.h"
#include "tests/expect_error.h"
#include "tests/geometry/shapes.h"

namespace rafare::geometry {
namespace {

TEST(BoxFilter, PreservesConstantsEverywhere) {
  Grid g(12, 0.37f);
  for (int k : {1, 3, 5, 7}) {
    const Grid f = box_filter(g, k);
    ASSERT_EQ(f.resolution, 12);
    for (float v : f.values) ASSERT_NEAR(v, 0.37f, 1e-6f);
  }
}

TEST(BoxFilter, PreservesLinearFieldsAwayFromBordersAndClampsAtThem) {
  const int R = 16;
  Grid g(R, 0.0f);
  for (int i = 0; i < R; ++i)
    for (int j = 0; j < R; ++j)
      for (int k = 0; k < R; ++k) g.at(i, j, k) = 0.5f * i - 0.25f * j + 0.125f * k + 1;
  const Grid f = box_filter(g, 5);
  for (int i = 0; i < R; ++i)
    for (int j = 0; j < R; ++j)
      for (int k = 0; k < R; ++k) {
        const bool inner = i >= 2 && j >= 2 && k >= 2 && i < R - 2 && j < R - 2 && k < R - 2;
        if (inner) ASSERT_NEAR(f.at(i, j, k), g.at(i, j, k), 1e-5f);
      }
  // Clamp-to-edge at i = 0 (other axes inner): mean of i over {0,0,0,1,2} is 0.6.
  EXPECT_NEAR(f.at(0, 8, 8), 0.5f * 0.6f - 0.25f * 8 + 0.125f * 8 + 1, 1e-5f);
  // k = 1 is the identity.
  EXPECT_EQ(box_filter(g, 1).values, g.values);
}

TEST(BoxFilter, AveragesAnImpulseOverItsCube) {
  Grid g(9, 0.0f);
  g.at(4, 4, 4) = 27;
  const Grid f = box_filter(g, 3);
  for (int i = 0; i < 9; ++i)
    for (int j = 0; j < 9; ++j)
      for (int k = 0; k < 9; ++k) {
        const bool near = std::abs(i - 4) <= 1 && std::abs(j - 4) <= 1 && std::abs(k - 4) <= 1;
        ASSERT_NEAR(f.at(i, j, k), near ? 1.0f : 0.0f, 1e-6f);
      }
}

TEST(BoxFilter, BandFilterEqualsDenseFilterAtBandNodes) {
  // The second sphere's band reaches the grid border, exercising the clamp.
  for (const auto& [m, band] : {std::make_pair(test_shapes::bumpy_head(8), 0.08),
                                std::make_pair(test_shapes::geodesic_sphere(8, 0.92), 0.15)}) {
    const SignedDistance sdf(m);
    const int R = 36;
    const Grid dense = box_filter(sdf.dense_grid(R), 5);
    const BandSamples b = sdf.narrow_band(R, band);
    ASSERT_GT(b.index.size(), 1000u);
    const std::vector<float> f = box_filter_band(sdf, b, 5);
    ASSERT_EQ(f.size(), b.index.size());
    double max_high = 0;
    for (size_t n = 0; n < f.size(); ++n) {
      ASSERT_NEAR(f[n], dense.values[b.index[n]], 1e-6f) << n;
      max_high = std::max(max_high, std::abs(double(b.d[n]) - f[n]));
    }
    EXPECT_GT(max_high, 0);  // the high-pass target d - box5(d) is not trivially zero
    EXPECT_EQ(box_filter_band(sdf, b, 1), b.d);
  }
}

// The generator filters only the nodes it writes: the same floats, bit for
// bit, whichever subset (the border-clamped band included).
TEST(BoxFilter, BandFilterAtASubsetEqualsTheWholeBandsValues) {
  for (const auto& [m, band] : {std::make_pair(test_shapes::bumpy_head(8), 0.08),
                                std::make_pair(test_shapes::geodesic_sphere(8, 0.92), 0.15)}) {
    const SignedDistance sdf(m);
    const BandSamples b = sdf.narrow_band(40, band);
    const std::vector<float> whole = box_filter_band(sdf, b, 5);
    for (const size_t stride : {1u, 2u, 7u, 97u}) {
      std::vector<size_t> at;
      for (size_t n = stride / 2; n < b.index.size(); n += stride) at.push_back(n);
      at.push_back(b.index.size() - 1);  // the last node (ascending: stride 1 already has it)
      if (at.size() > 1 && at[at.size() - 2] == at.back()) at.pop_back();
      const std::vector<float> part = box_filter_band(sdf, b, 5, at);
      ASSERT_EQ(part.size(), at.size());
      for (size_t t = 0; t < at.size(); ++t) ASSERT_EQ(part[t], whole[at[t]]) << "stride " << stride << " node " << at[t];
    }
    EXPECT_TRUE(box_filter_band(sdf, b, 5, {}).empty());
    rafare::testing::expect_mentions(rafare::testing::error_of([&] { box_filter_band(sdf, b, 5, {3, 2}); }),
                                     {"position 2", "not ascending"});
    rafare::testing::expect_mentions(
        rafare::testing::error_of([&] { box_filter_band(sdf, b, 5, {b.index.size()}); }),
        {std::to_string(b.index.size()), "out of the band"});
  }
}

TEST(BoxFilter, RejectsEvenOrNonPositiveSizes) {
  Grid g(4, 0.0f);
  EXPECT_THROW(box_filter(g, 4), Error);
  EXPECT_THROW(box_filter(g, 0), Error);
  const SignedDistance sdf(test_shapes::geodesic_sphere(2, 0.5));
  EXPECT_THROW(box_filter_band(sdf, sdf.narrow_band(16, 0.2), 2), Error);
}

}  // namespace
}  // namespace rafare::geometry

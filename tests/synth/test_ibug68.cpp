#include "rafare/synth/ibug68.h"

#include <gtest/gtest.h>

#include <set>

#include "rafare/core/error.h"
#include "rafare/face/head_template.h"
#include "rafare/face/morphable_model.h"

using namespace rafare::synth;

// The mapping's anatomy on the model's mean (template frame: x toward the
// subject's left, y up): mirror pairs are mirrored, the chin is lowest, the
// sequences run the way the iBUG scheme runs.
TEST(Ibug68, MirrorPairsAndOrderOnTheMeanFace) {
  const auto& v = ibug68_vertices();
  ASSERT_EQ(v.size(), 68u);
  EXPECT_EQ(std::set<int>(v.begin(), v.end()).size(), 68u);
  const rafare::face::MorphableModel model(0);
  const Eigen::MatrixXd& X = model.mean();
  auto p = [&](int k) { return Eigen::Vector3d(X.row(v[k]).transpose()); };
  for (int k = 0; k < 68; ++k) {
    const int m = ibug68_mirror(k);
    EXPECT_EQ(ibug68_mirror(m), k);
    // Mirrored across x = 0 within 3 mm (the canonical mesh is symmetric).
    EXPECT_NEAR(p(k).x(), -p(m).x(), 0.3) << k << " " << m;
    EXPECT_NEAR(p(k).y(), p(m).y(), 0.3) << k << " " << m;
    if (m == k) EXPECT_NEAR(p(k).x(), 0.0, 0.05) << k;
  }
  // Subject's right is -x: the jaw starts there and the chin is lowest.
  EXPECT_LT(p(0).x(), 0);
  EXPECT_LT(p(36).x(), p(39).x());  // right eye: outer corner, then inner
  EXPECT_LT(p(48).x(), p(54).x());
  for (int k = 0; k < 68; ++k) EXPECT_GE(p(k).y(), p(8).y() - 1e-9) << k;
  for (int k = 0; k < 8; ++k) EXPECT_GT(p(k).y(), p(k + 1).y()) << k;  // down the jaw
  for (int k = 27; k < 30; ++k) EXPECT_GT(p(k).y(), p(k + 1).y());     // down the bridge
  EXPECT_GT(p(30).z(), p(27).z());  // the tip stands out
  EXPECT_GT(p(19).y(), p(37).y());  // brows above eyes
  EXPECT_GT(p(33).y(), p(51).y());  // nose above lips
  EXPECT_GT(p(62).y(), p(66).y());  // upper inner lip above the lower
  EXPECT_GT(p(37).y() + p(38).y(), p(40).y() + p(41).y());  // upper lid above the lower
  EXPECT_THROW(ibug68_mirror(68), rafare::Error);
}

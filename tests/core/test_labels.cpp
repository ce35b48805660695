#include "rafare/core/labels.h"

#include <gtest/gtest.h>

#include <set>

using namespace rafare;

TEST(Labels, FaceMaskIsSkinNoseGlassesEyesBrowsMouthLips) {
  std::set<int> face;
  for (int l = 0; l < kNumLabels; ++l)
    if (is_face_label(l)) face.insert(l);
  EXPECT_EQ(face, (std::set<int>{1, 2, 3, 4, 5, 6, 7, 10, 11, 12}));
  EXPECT_STREQ(kLabelNames[kLowerLip], "l_lip");
  EXPECT_STREQ(kLabelNames[kCloth], "cloth");
}

TEST(Labels, FlipSwapsLeftAndRightAndIsAnInvolution) {
  for (int l = 0; l < kNumLabels; ++l) {
    EXPECT_EQ(flip_label(flip_label(l)), l);
    // Left/right partners share their semantic group, so the input's 4th channel is flip-invariant.
    EXPECT_EQ(kLabelGroup[flip_label(l)], kLabelGroup[l]);
  }
  EXPECT_EQ(flip_label(kLeftEye), kRightEye);
  EXPECT_EQ(flip_label(kRightBrow), kLeftBrow);
  EXPECT_EQ(flip_label(kLeftEar), kRightEar);
  EXPECT_EQ(flip_label(kNose), kNose);
}

TEST(Labels, GroupTableIsTheReleasedOne) {
  const std::array<int, kNumLabels> released = {8, 4, 0, 4, 2, 2, 3, 3, 6, 6, 5, 1, 1, 7, 7, 6, 6, 6, 8};
  EXPECT_EQ(kLabelGroup, released);
}

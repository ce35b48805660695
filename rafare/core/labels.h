#pragma once
// The 19 CelebAMask-HQ face-parsing labels (FACTS.md) and what the method
// derives from them. One table for the renderer, the face model and the loader.
#include <array>
#include <cstdint>

namespace rafare {

enum Label : uint8_t {
  kBackground = 0, kSkin = 1, kNose = 2, kEyeGlasses = 3, kLeftEye = 4, kRightEye = 5,
  kLeftBrow = 6, kRightBrow = 7, kLeftEar = 8, kRightEar = 9, kMouth = 10, kUpperLip = 11,
  kLowerLip = 12, kHair = 13, kHat = 14, kEarRing = 15, kNeckLace = 16, kNeck = 17, kCloth = 18
};
inline constexpr int kNumLabels = 19;
inline constexpr std::array<const char*, kNumLabels> kLabelNames = {
    "bg", "skin", "nose", "eye_g", "l_eye", "r_eye", "l_brow", "r_brow", "l_ear", "r_ear",
    "mouth", "u_lip", "l_lip", "hair", "hat", "ear_r", "neck_l", "neck", "cloth"};

// The binary face mask: skin, nose, eye_g, eyes, brows, mouth, lips; ears,
// hair, neck, cloth and background are off.
inline constexpr bool is_face_label(int label) {
  return (label >= kSkin && label <= kRightBrow) || (label >= kMouth && label <= kLowerLip);
}

// Label -> semantic group of the networks' 4th input channel, whose value is
// group * 20 / 255 (FACTS.md 1).
inline constexpr std::array<int, kNumLabels> kLabelGroup = {8, 4, 0, 4, 2, 2, 3, 3, 6, 6,
                                                            5, 1, 1, 7, 7, 6, 6, 6, 8};

// The label a pixel carries after a horizontal flip: left and right swap
// (4<->5, 6<->7, 8<->9), others stay.
inline constexpr int flip_label(int label) {
  switch (label) {
    case kLeftEye: return kRightEye;
    case kRightEye: return kLeftEye;
    case kLeftBrow: return kRightBrow;
    case kRightBrow: return kLeftBrow;
    case kLeftEar: return kRightEar;
    case kRightEar: return kLeftEar;
    default: return label;
  }
}

}  // namespace rafare

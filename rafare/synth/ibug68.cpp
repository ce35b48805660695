#include "rafare/synth/ibug68.h"

#include <array>

#include "rafare/core/error.h"

namespace rafare::synth {

const std::vector<int>& ibug68_vertices() {
  static const std::vector<int> v{
      // jaw 0-16
      234, 93, 132, 58, 172, 136, 150, 176, 152, 400, 379, 365, 397, 288, 361, 323, 454,
      // right brow 17-21, left brow 22-26
      70, 63, 105, 66, 107, 336, 296, 334, 293, 300,
      // nose bridge 27-30, nostrils 31-35
      168, 197, 5, 4, 98, 97, 2, 326, 327,
      // right eye 36-41, left eye 42-47
      33, 160, 158, 133, 153, 144, 362, 385, 387, 263, 373, 380,
      // outer lip 48-59, inner lip 60-67
      61, 39, 37, 0, 267, 269, 291, 405, 314, 17, 84, 181, 78, 82, 13, 312, 308, 317, 14, 87};
  return v;
}

int ibug68_mirror(int i) {
  if (i < 0 || i >= 68) throw Error("ibug68_mirror: index " + std::to_string(i) + " is outside [0, 67]");
  if (i <= 16) return 16 - i;
  if (i <= 26) return 43 - i;        // 17 <-> 26
  if (i <= 30) return i;             // the bridge
  if (i <= 35) return 66 - i;        // 31 <-> 35
  if (i <= 47) {
    // 36..41 <-> 45, 44, 43, 42, 47, 46
    static const std::array<int, 12> eye{45, 44, 43, 42, 47, 46, 39, 38, 37, 36, 41, 40};
    return eye[i - 36];
  }
  if (i <= 59) {
    static const std::array<int, 12> lip{54, 53, 52, 51, 50, 49, 48, 59, 58, 57, 56, 55};
    return lip[i - 48];
  }
  static const std::array<int, 8> inner{64, 63, 62, 61, 60, 67, 66, 65};
  return inner[i - 60];
}

}  // namespace rafare::synth

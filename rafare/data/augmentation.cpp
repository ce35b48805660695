#include "rafare/data/augmentation.h"

#include <cmath>
#include <string>

#include "rafare/core/error.h"
#include "rafare/core/random.h"

namespace rafare {

static std::string num(double v) {
  std::string s = std::to_string(v);
  while (s.size() > 1 && s.back() == '0') s.pop_back();
  if (!s.empty() && s.back() == '.') s.pop_back();
  return s;
}

void validate(const AugmentOptions& o) {
  if (!(o.pad() >= 0.0 && o.pad() <= 1.0))
    throw Error("augment.pad is " + num(o.pad()) + ", expected a value in [0, 1]");
  if (!(o.flip_prob() >= 0.0 && o.flip_prob() <= 1.0))
    throw Error("augment.flip_prob is " + num(o.flip_prob()) + ", expected a value in [0, 1]");
  if (!(o.scale_min() > 0.0 && std::isfinite(o.scale_max()) && o.scale_min() <= o.scale_max()))
    throw Error("augment.scale_min/scale_max are " + num(o.scale_min()) + "/" + num(o.scale_max()) +
                ", expected 0 < scale_min <= scale_max");
}

std::array<double, 16> Similarity::cube_matrix() const {
  const double fs = flip_sign() * scale;
  return {fs, 0, 0, tx,  //
          0, scale, 0, ty,  //
          0, 0, scale, 0,  //
          0, 0, 0, 1};
}

std::array<double, 6> Similarity::pixel_matrix(int width, int height) const {
  // col = (x+1)/2*(W-1) and x' = f*s*x + tx give col' = f*s*col + (W-1)/2*(1 - f*s + tx);
  // row = (1-y)/2*(H-1) and y' = s*y + ty give row' = s*row + (H-1)/2*(1 - s - ty).
  const double fs = flip_sign() * scale;
  const double hw = 0.5 * (width - 1), hh = 0.5 * (height - 1);
  return {fs, 0, hw * (1.0 - fs + tx),  //
          0, scale, hh * (1.0 - scale - ty)};
}

Similarity draw_similarity(const AugmentOptions& o, std::mt19937_64& rng) {
  Similarity t;
  if (!o.enabled()) return t;
  const double u_flip = uniform01(rng);
  const double u_scale = uniform01(rng);
  const double u_tx = uniform01(rng), u_ty = uniform01(rng);
  t.flip = u_flip < o.flip_prob();
  t.scale = o.scale_min() + (o.scale_max() - o.scale_min()) * u_scale;
  if (o.translate()) {
    const double m = 2.0 * o.pad();
    t.tx = -m + 2.0 * m * u_tx;
    t.ty = -m + 2.0 * m * u_ty;
  }
  return t;
}

}  // namespace rafare

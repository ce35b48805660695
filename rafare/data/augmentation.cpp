#include "rafare/data/augmentation.h"

#include <algorithm>
#include <cmath>
#include <string>
#include <utility>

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
  const std::pair<const char*, double> factors[] = {
      {"brightness", o.brightness()}, {"contrast", o.contrast()}, {"saturation", o.saturation()}};
  for (const auto& [name, v] : factors)
    if (!(v >= 0.0 && v <= 1.0))
      throw Error(std::string("augment.") + name + " is " + num(v) + ", expected a value in [0, 1]");
  if (!(o.hue() >= 0.0 && o.hue() <= 0.5))
    throw Error("augment.hue is " + num(o.hue()) + ", expected a value in [0, 0.5]");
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

namespace {

float grey(const float* p) { return 0.2989f * p[0] + 0.587f * p[1] + 0.114f * p[2]; }
float clamp01(float v) { return std::min(1.0f, std::max(0.0f, v)); }

// torchvision's _rgb2hsv, _hsv2rgb and adjust_hue, for one pixel, in float.
void turn_hue(float* p, float shift) {
  const float r = p[0], g = p[1], b = p[2];
  const float maxc = std::max(r, std::max(g, b)), minc = std::min(r, std::min(g, b));
  const bool eqc = maxc == minc;
  const float cr = maxc - minc;
  const float s = cr / (eqc ? 1.0f : maxc);
  const float div = eqc ? 1.0f : cr;
  const float rc = (maxc - r) / div, gc = (maxc - g) / div, bc = (maxc - b) / div;
  float h = 0.0f;
  if (maxc == r) h = bc - gc;
  else if (maxc == g) h = 2.0f + rc - bc;
  else h = 4.0f + gc - rc;
  h = std::fmod(h / 6.0f + 1.0f, 1.0f);
  h += shift;
  h -= std::floor(h);  // Python's % 1.0
  const float v = maxc;
  const float i6 = std::floor(h * 6.0f), f = h * 6.0f - i6;
  const int i = ((static_cast<int>(i6) % 6) + 6) % 6;
  const float pp = clamp01(v * (1.0f - s)), q = clamp01(v * (1.0f - s * f)), t = clamp01(v * (1.0f - s * (1.0f - f)));
  const float rgb[6][3] = {{v, t, pp}, {q, v, pp}, {pp, v, t}, {pp, q, v}, {t, pp, v}, {v, pp, q}};
  p[0] = rgb[i][0], p[1] = rgb[i][1], p[2] = rgb[i][2];
}

}  // namespace

void ColorJitter::apply(float* rgb, size_t n) const {
  if (brightness != 1.0) {
    const float b = static_cast<float>(brightness);
    for (size_t k = 0; k < 3 * n; ++k) rgb[k] = clamp01(b * rgb[k]);
  }
  if (contrast != 1.0 && n > 0) {
    double sum = 0.0;
    for (size_t i = 0; i < n; ++i) sum += grey(rgb + 3 * i);
    const float m = static_cast<float>(sum / static_cast<double>(n)), c = static_cast<float>(contrast);
    for (size_t k = 0; k < 3 * n; ++k) rgb[k] = clamp01(c * rgb[k] + (1.0f - c) * m);
  }
  if (saturation != 1.0) {
    const float s = static_cast<float>(saturation);
    for (size_t i = 0; i < n; ++i) {
      float* p = rgb + 3 * i;
      const float g = grey(p);
      for (int ch = 0; ch < 3; ++ch) p[ch] = clamp01(s * p[ch] + (1.0f - s) * g);
    }
  }
  if (hue != 0.0) {
    const float h = static_cast<float>(hue);
    for (size_t i = 0; i < n; ++i) turn_hue(rgb + 3 * i, h);
  }
}

ColorJitter draw_color_jitter(const AugmentOptions& o, std::mt19937_64& rng) {
  ColorJitter j;
  if (!o.enabled()) return j;
  const double u_b = uniform01(rng), u_c = uniform01(rng), u_s = uniform01(rng), u_h = uniform01(rng);
  auto factor = [](double v, double u) {
    if (v == 0.0) return 1.0;
    const double lo = std::max(0.0, 1.0 - v);
    return lo + (1.0 + v - lo) * u;
  };
  j.brightness = factor(o.brightness(), u_b);
  j.contrast = factor(o.contrast(), u_c);
  j.saturation = factor(o.saturation(), u_s);
  j.hue = o.hue() == 0.0 ? 0.0 : -o.hue() + 2.0 * o.hue() * u_h;
  return j;
}

}  // namespace rafare

// The colour convention every output shares (pictures, PLY, the ground
// view): occupied cells coloured by height on one perceptual ramp.
#pragma once

#include <algorithm>
#include <cstdint>

namespace helimap::io {

struct Rgb {
  uint8_t r, g, b;
};

// 0..1 -> blue, cyan, green, yellow, red (piecewise linear).
inline Rgb ramp(double t) {
  t = std::clamp(t, 0.0, 1.0);
  static const Rgb stops[] = {{48, 18, 160}, {30, 150, 220}, {40, 190, 90}, {240, 210, 40}, {210, 40, 30}};
  const double s = t * 4;
  const int i = std::min(3, static_cast<int>(s));
  const double f = s - i;
  auto mix = [&](uint8_t a, uint8_t b) { return static_cast<uint8_t>(a + (b - a) * f); };
  return {mix(stops[i].r, stops[i + 1].r), mix(stops[i].g, stops[i + 1].g), mix(stops[i].b, stops[i + 1].b)};
}

}  // namespace helimap::io

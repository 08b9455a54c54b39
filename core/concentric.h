#pragma once
// Shirley and Chiu's concentric map of the square [-1, 1]^2 onto the unit disc, as polar
// coordinates: it keeps strata of the square evenly shaped (and of equal area) on the disc. The
// thin lens's samples and a round area light's take it.
#include <cmath>

namespace prism {

inline void concentricPolar(float a, float b, float& r, float& phi) {
  constexpr float kQuarterPi = 0.78539816f;
  r = 0.0f;
  phi = 0.0f;
  if (a == 0.0f && b == 0.0f) return;
  if (std::fabs(a) > std::fabs(b)) {
    r = a;
    phi = kQuarterPi * (b / a);
  } else {
    r = b;
    phi = 2.0f * kQuarterPi - kQuarterPi * (a / b);
  }
}

}  // namespace prism

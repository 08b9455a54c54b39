#pragma once
// Fresnel reflectance written out again, in double, for the tests' expected values: a test that
// takes its expectation from core/shading/fresnel.h agrees with any bug in it.
#include <algorithm>
#include <cmath>

namespace prism::test {

// Schlick's approximation, F0 + (1 - F0)(1 - cos)^5, from outside (n1 = 1) onto index n.
inline double schlickReference(double cosI, double n) {
  const double f0 = (n - 1) * (n - 1) / ((n + 1) * (n + 1));
  return f0 + (1 - f0) * std::pow(1 - std::min(std::fabs(cosI), 1.0), 5);
}

// The exact unpolarised reflectance from outside (n1 = 1) onto index n > 1 (no total internal
// reflection from this side), through Snell's law sinT = sinI / n.
inline double dielectricReference(double cosI, double n) {
  cosI = std::min(std::fabs(cosI), 1.0);
  const double sinT = std::sqrt(1 - cosI * cosI) / n, cosT = std::sqrt(1 - sinT * sinT);
  const double rs = (cosI - n * cosT) / (cosI + n * cosT), rp = (n * cosI - cosT) / (n * cosI + cosT);
  return 0.5 * (rs * rs + rp * rp);
}

}  // namespace prism::test

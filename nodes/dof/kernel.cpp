#include "nodes/dof/kernel.h"

#include <algorithm>
#include <cmath>

namespace prism::nodes::dof {

constexpr float kPi = 3.14159265358979f;

Bokeh::Bokeh(int b, float rotationDeg) : blades(b) {
  if (isDisc()) return;
  apothem = std::cos(kPi / float(blades));
  for (int k = 0; k < blades; ++k) {
    const float a = (rotationDeg + 90.0f) * kPi / 180.0f + (float(k) + 0.5f) * 2.0f * kPi / float(blades);
    nx.push_back(std::cos(a));
    ny.push_back(std::sin(a));
  }
}

float Bokeh::gauge(float dx, float dy) const {
  if (isDisc()) return std::sqrt(dx * dx + dy * dy);
  float h = -HUGE_VALF;
  for (int k = 0; k < blades; ++k) h = std::max(h, dx * nx[k] - dy * ny[k]);
  return h / apothem;
}

bool Bokeh::chord(float r, float oy, float& lo, float& hi) const {
  if (isDisc()) {
    const float q = r * r - oy * oy;
    if (q <= 0) return false;
    hi = std::sqrt(q);
    lo = -hi;
    return true;
  }
  lo = -HUGE_VALF;
  hi = HUGE_VALF;
  const float a = r * apothem, sy = -oy;
  for (int k = 0; k < blades; ++k) {
    const float rhs = a - ny[k] * sy;
    if (std::fabs(nx[k]) < 1e-6f) {
      if (rhs < 0) return false;
    } else if (nx[k] > 0) {
      hi = std::min(hi, rhs / nx[k]);
    } else {
      lo = std::max(lo, rhs / nx[k]);
    }
  }
  return hi > lo;
}

namespace {

// The part of the shape of radius r within the strip of image row offset oy: its area (the
// strip is one pixel high, so also its mean chord length) and the x of its centroid.
struct Strip {
  double length = 0, centre = 0;
};

// Exact, from F(y) = y sqrt(r^2 - y^2) + r^2 asin(y / r); a disc's strips are centred.
Strip discStrip(float r, int oy) {
  auto F = [r](double y) {
    y = std::clamp(y, -double(r), double(r));
    return y * std::sqrt(std::max(0.0, double(r) * r - y * y)) + double(r) * r * std::asin(y / r);
  };
  return {F(oy + 0.5) - F(oy - 0.5), 0.0};
}

// A polygon's strip, from 64 chords across it.
Strip polygonStrip(const Bokeh& bokeh, float r, int oy) {
  constexpr int kSub = 64;
  Strip s;
  double weighted = 0;
  for (int i = 0; i < kSub; ++i) {
    float lo, hi;
    if (!bokeh.chord(r, float(oy) - 0.5f + (float(i) + 0.5f) / kSub, lo, hi)) continue;
    s.length += double(hi - lo) / kSub;
    weighted += double(hi - lo) / kSub * 0.5 * double(hi + lo);
  }
  if (s.length > 0) s.centre = weighted / s.length;
  return s;
}

}  // namespace

Kernel makeKernel(const Bokeh& bokeh, float r) {
  Kernel k;
  const int K = int(std::ceil(r + 0.5f));
  for (int oy = -K; oy <= K; ++oy) {
    const Strip strip = bokeh.isDisc() ? discStrip(r, oy) : polygonStrip(bokeh, r, oy);
    if (strip.length <= 1e-9) continue;
    // Output x gathers sources q with x - q in [centre - len/2, centre + len/2].
    const double offL = 0.5 - strip.centre - 0.5 * strip.length, offR = 0.5 - strip.centre + 0.5 * strip.length;
    SpanRow row;
    // The kernel is applied as a gather, so the source row is the output row minus the offset.
    row.oy = -oy;
    row.il = int(std::floor(offL));
    row.fl = float(offL - row.il);
    row.ir = int(std::floor(offR));
    row.fr = float(offR - row.ir);
    k.rows.push_back(row);
    k.area += strip.length;
    k.reach = std::max({k.reach, std::abs(oy), std::abs(row.il) + 1, std::abs(row.ir) + 1});
  }
  return k;
}

}  // namespace prism::nodes::dof

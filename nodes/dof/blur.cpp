#include "nodes/dof/blur.h"

#include <algorithm>

#include "nodes/dof/planes.h"

namespace prism::nodes::dof {

namespace {

// Row prefix sums with constant extension on both sides: P[i] = sum of the row before i, `pad`
// entries of 0 on the left and the row's total on the right, `pw` entries per row.
void rowPrefixSums(const std::vector<std::vector<float>>& planes, int w, int h, int pad, int pw,
                   std::vector<std::vector<float>>& prefix) {
  const size_t n = planes.size();
  prefix.resize(n);
  for (auto& pl : prefix) pl.resize(size_t(pw) * h);
  parallelRows(0, h, [&](int y) {
    for (size_t k = 0; k < n; ++k) {
      float* P = prefix[k].data() + size_t(y) * pw;
      const float* row = planes[k].data() + size_t(y) * w;
      double s = 0;
      for (int i = 0; i < pad; ++i) P[i] = 0;
      for (int x = 0; x < w; ++x) {
        P[pad + x] = float(s);
        s += row[x];
      }
      for (int i = pad + w; i < pw; ++i) P[i] = float(s);
    }
  });
}

// How much of the kernel row `r`, applied at output row y, falls inside the frame, per x.
void addFrameWeight(const SpanRow& r, int y, int w, int ox, int oy, float frameW, float frameH,
                    std::vector<float>& norm) {
  // In-frame weight of a source position: the integral of the frame's indicator along a row.
  auto frameIntegral = [frameW](float u) { return std::clamp(u, 0.0f, frameW); };
  const int sy = y + r.oy;
  const float rowIn = std::clamp(frameH - float(oy + sy), 0.0f, 1.0f) * (oy + sy >= 0 ? 1.0f : 0.0f);
  if (rowIn > 0)
    for (int x = 0; x < w; ++x) {
      const float ax = float(ox + x);
      norm[size_t(x)] += rowIn * (frameIntegral(ax + float(r.ir) + r.fr) - frameIntegral(ax + float(r.il) + r.fl));
    }
}

}  // namespace

void blurPlanes(const Kernel& kernel, std::vector<std::vector<float>>& planes, int w, int h, int ox, int oy,
                float frameW, float frameH, std::vector<std::vector<float>>& prefix) {
  const size_t n = planes.size();
  const int pad = kernel.reach + 2, pw = w + 2 * pad + 1;
  rowPrefixSums(planes, w, h, pad, pw, prefix);
  parallelRows(0, h, [&](int y) {
    std::vector<float> acc(n * size_t(w), 0.0f);
    std::vector<float> norm(size_t(w), 0.0f);
    for (const SpanRow& r : kernel.rows) {
      addFrameWeight(r, y, w, ox, oy, frameW, frameH, norm);
      const int sy = y + r.oy;
      if (sy < 0 || sy >= h) continue;
      for (size_t k = 0; k < n; ++k) {
        const float* P = prefix[k].data() + size_t(sy) * pw + pad;
        float* a = acc.data() + k * size_t(w);
        for (int x = 0; x < w; ++x) {
          const float* pr = P + x + r.ir;
          const float* pl = P + x + r.il;
          a[x] += (pr[0] + r.fr * (pr[1] - pr[0])) - (pl[0] + r.fl * (pl[1] - pl[0]));
        }
      }
    }
    for (size_t k = 0; k < n; ++k) {
      float* o = planes[k].data() + size_t(y) * w;
      const float* a = acc.data() + k * size_t(w);
      for (int x = 0; x < w; ++x) o[x] = norm[size_t(x)] > 0 ? float(a[x] / norm[size_t(x)]) : 0.0f;
    }
  });
}

}  // namespace prism::nodes::dof

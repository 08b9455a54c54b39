#pragma once
// What the defocus algorithms share: the row-parallel loop, and the working buffers of layered
// and its in-fill with their bilinear lookup.
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cstddef>
#include <vector>

namespace prism::nodes::dof {

// f(y) for every row in [begin, end), in parallel; the callers' rows are independent.
template <class F>
void parallelRows(int begin, int end, F f) {
  tbb::parallel_for(tbb::blocked_range<int>(begin, end, 4), [&](const tbb::blocked_range<int>& r) {
    for (int y = r.begin(); y != r.end(); ++y) f(y);
  });
}

// A stack of planes at one resolution: `planes` value planes (premultiplied) and one weight.
struct Planes {
  int w = 0, h = 0;
  // Where pixel (0, 0) lies on a grid anchored at the frame (push-pull pairs pixels on it, so that
  // its averages do not depend on where a layer's window happens to start).
  int ox = 0, oy = 0;
  std::vector<std::vector<float>> v;
  std::vector<float> wgt;
  void resize(int w_, int h_, size_t n) {
    w = w_;
    h = h_;
    // Buffers of an earlier layer are kept (fresh pages cost as much as the work) and not
    // cleared: every value is written before it is read.
    v.resize(n);
    for (auto& plane : v) plane.resize(size_t(w) * h);
    wgt.resize(size_t(w) * h);
  }
};

// Bilinear sample of a plane of size w x h at the position of pixel (x, y) of a plane twice or
// `scale` times as fine (pixel centres aligned).
inline void bilinearSetup(int x, int scale, int w, int& i0, int& i1, float& t) {
  const float u = std::clamp((float(x) + 0.5f) / float(scale) - 0.5f, 0.0f, float(w - 1));
  i0 = int(u);
  i1 = std::min(i0 + 1, w - 1);
  t = u - float(i0);
}

}  // namespace prism::nodes::dof

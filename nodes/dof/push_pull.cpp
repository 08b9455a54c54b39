#include "nodes/dof/push_pull.h"

#include <algorithm>
#include <cstring>
#include <string>

#include "core/error.h"

namespace prism::nodes::dof {

namespace {

// `coarse` (half the size of `fine`, rounded up) from the weighted sums of its 2x2 children in
// `fine`, skipping those without `feeds` where given. A pixel known more than once over is not
// more known: its weight is capped at 1 and its values scaled with it.
void pull(const Planes& fine, Planes& coarse, const uint8_t* feeds) {
  const size_t n = fine.v.size();
  parallelRows(0, coarse.h, [&](int y) {
    for (int x = 0; x < coarse.w; ++x) {
      double ws = 0;
      double vs[kMaxFillPlanes] = {0};
      for (int dy = 0; dy < 2; ++dy)
        for (int dx = 0; dx < 2; ++dx) {
          const int fx = 2 * (x + coarse.ox) + dx - fine.ox, fy = 2 * (y + coarse.oy) + dy - fine.oy;
          if (fx < 0 || fy < 0 || fx >= fine.w || fy >= fine.h) continue;
          const size_t i = size_t(fy) * fine.w + fx;
          if (feeds && !feeds[i]) continue;
          ws += fine.wgt[i];
          for (size_t k = 0; k < n; ++k) vs[k] += fine.v[k][i];
        }
      const size_t o = size_t(y) * coarse.w + x;
      if (ws <= 0) {
        coarse.wgt[o] = 0;
        for (size_t k = 0; k < n; ++k) coarse.v[k][o] = 0;
        continue;
      }
      const double wc = std::min(1.0, ws);
      coarse.wgt[o] = float(wc);
      for (size_t k = 0; k < n; ++k) coarse.v[k][o] = float(vs[k] * (wc / ws));
    }
  });
}

// The 1x1 top of the pyramid as a complete value (0 where nothing at all is known).
void completeTop(Planes& top) {
  for (size_t k = 0; k < top.v.size(); ++k) top.v[k][0] = top.wgt[0] > 0 ? top.v[k][0] / top.wgt[0] : 0.0f;
  top.wgt[0] = 1;
}

// The coarse pixels around fine pixel x (both on their grids from their origins) and the weight
// of the second, as bilinearSetup with scale 2.
void coarseTaps(int x, int fineOrigin, int coarseOrigin, int coarseSize, int& i0, int& i1, float& t) {
  const float u =
      std::clamp((float(x + fineOrigin) + 0.5f) / 2.0f - 0.5f - float(coarseOrigin), 0.0f, float(coarseSize - 1));
  i0 = int(u);
  i1 = std::min(i0 + 1, coarseSize - 1);
  t = u - float(i0);
}

// Fills what `fine` leaves open (1 - its weight) from the complete `coarse`, bilinearly.
void push(const Planes& coarse, Planes& fine) {
  const size_t n = fine.v.size();
  parallelRows(0, fine.h, [&](int y) {
    int y0, y1;
    float ty;
    coarseTaps(y, fine.oy, coarse.oy, coarse.h, y0, y1, ty);
    for (int x = 0; x < fine.w; ++x) {
      const size_t i = size_t(y) * fine.w + x;
      const float open = 1.0f - std::min(1.0f, fine.wgt[i]);
      if (open <= 0.0f) continue;
      int x0, x1;
      float tx;
      coarseTaps(x, fine.ox, coarse.ox, coarse.w, x0, x1, tx);
      for (size_t k = 0; k < n; ++k) {
        const auto& cv = coarse.v[k];
        const float a = cv[size_t(y0) * coarse.w + x0] * (1 - tx) + cv[size_t(y0) * coarse.w + x1] * tx;
        const float b = cv[size_t(y1) * coarse.w + x0] * (1 - tx) + cv[size_t(y1) * coarse.w + x1] * tx;
        fine.v[k][i] += open * (a * (1 - ty) + b * ty);
      }
      fine.wgt[i] = 1;
    }
  });
}

}  // namespace

void pushPull(Planes& level0, std::vector<Planes>& levels, const std::vector<uint8_t>& feeds) {
  const size_t n = level0.v.size();
  if (n > kMaxFillPlanes)
    throw Error("defocus: the in-fill takes at most " + std::to_string(kMaxFillPlanes) + " planes, got " +
                std::to_string(n));
  if (levels.empty()) levels.resize(1);
  std::swap(levels[0], level0);
  size_t count = 1;
  while (levels[count - 1].w > 1 || levels[count - 1].h > 1) {
    if (levels.size() <= count) levels.resize(count + 1);
    const Planes& fine = levels[count - 1];
    Planes& coarse = levels[count];
    coarse.ox = fine.ox / 2;
    coarse.oy = fine.oy / 2;
    coarse.resize((fine.ox + fine.w - 1) / 2 - coarse.ox + 1, (fine.oy + fine.h - 1) / 2 - coarse.oy + 1, n);
    pull(fine, coarse, count == 1 ? feeds.data() : nullptr);
    ++count;
  }
  completeTop(levels[count - 1]);
  for (size_t l = count - 1; l-- > 0;) push(levels[l + 1], levels[l]);
  std::swap(levels[0], level0);
}

void holeBand(const std::vector<float>& wgt, int w, int h, int reach, std::vector<uint8_t>& band) {
  std::vector<uint8_t> rows(size_t(w) * h);
  parallelRows(0, h, [&](int y) {
    const float* wr = wgt.data() + size_t(y) * w;
    uint8_t* o = rows.data() + size_t(y) * w;
    int lastOpen = -1 - reach;  // the last open pixel at or left of x
    for (int x = 0; x < w; ++x) {
      if (wr[x] < 1.0f) lastOpen = x;
      o[x] = x - lastOpen <= reach;
    }
    int nextOpen = w + reach;  // the next open pixel at or right of x
    for (int x = w - 1; x >= 0; --x) {
      if (wr[x] < 1.0f) nextOpen = x;
      if (nextOpen - x <= reach) o[x] = 1;
    }
  });
  band.resize(size_t(w) * h);
  parallelRows(0, h, [&](int y) {
    const int y0 = std::max(0, y - reach), y1 = std::min(h - 1, y + reach);
    uint8_t* o = band.data() + size_t(y) * w;
    std::memcpy(o, rows.data() + size_t(y0) * w, size_t(w));
    for (int yy = y0 + 1; yy <= y1; ++yy) {
      const uint8_t* r = rows.data() + size_t(yy) * w;
      for (int x = 0; x < w; ++x) o[x] |= r[x];
    }
  });
}

}  // namespace prism::nodes::dof

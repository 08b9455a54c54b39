#pragma once
// Depth-of-field measurement shared by tests/test_dof.cpp and bench/bench_dof.cpp. Header-only
// because the benches do not link prism_test_support (it brings GoogleTest and OpenImageIO).
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "nodes/dof/dof.h"

namespace prism::test {

// For measuring a defocus against the truth: pixels near a depth discontinuity, where
// neighbours' depths differ by more than 10%, widened by the larger circle of confusion there
// (how far the blur of either side reaches), capped at maxRadius. 1 in the band, else 0.
inline std::vector<uint8_t> depthEdgeBand(const std::vector<float>& depth, int W, int H, const nodes::DefocusLens& lens,
                                          float maxRadius) {
  std::vector<uint8_t> band(depth.size(), 0);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const float d = depth[size_t(y) * W + x];
      float reach = 0;
      bool edge = false;
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const int qx = std::clamp(x + dx, 0, W - 1), qy = std::clamp(y + dy, 0, H - 1);
          const float e = depth[size_t(qy) * W + qx];
          edge = edge || std::fabs(e - d) > 0.1f * std::min(e, d);
          reach = std::max(reach, std::min(maxRadius, std::fabs(lens.signedCoc(e))));
        }
      if (!edge) continue;
      const int r = int(std::ceil(reach)) + 1;
      for (int dy = -r; dy <= r; ++dy)
        for (int dx = -r; dx <= r; ++dx)
          if (dx * dx + dy * dy <= r * r && x + dx >= 0 && y + dy >= 0 && x + dx < W && y + dy < H)
            band[size_t(y + dy) * W + x + dx] = 1;
    }
  return band;
}

}  // namespace prism::test

#pragma once
// The two ways defocus spreads pixels over their circles of confusion (docs/dof.md), each in its
// own file. Both take the clamped signed circle radius per pixel, write every channel of `out`
// and set `reached` where a pixel other than p itself contributes to p.
#include <cstdint>
#include <vector>

#include "nodes/dof/dof.h"
#include "nodes/dof/kernel.h"

namespace prism::nodes::dof {

// gather.cpp: scatter written as a gather, normalised by the weights' sum.
void gather(const std::vector<const float*>& src, const std::vector<float>& coc, int W, int H, float maxRadius,
            const Bokeh& bokeh, const std::vector<float*>& out, std::vector<uint8_t>& reached);

// layered.cpp: depth-sorted layers, each filled behind nearer surfaces, blurred as a whole and
// composited back to front. `depth` (the depth each circle came from) tells which layers are one
// surface; `frame` is the display window in the image's pixels (from 0), on which what must not
// depend on an overscan border is anchored. `out` must be zero on entry.
void layered(const std::vector<const float*>& src, const std::vector<float>& coc, const std::vector<float>& depth,
             const prism::Box& frame, int W, int H, const DefocusSettings& settings, const Bokeh& bokeh,
             const std::vector<float*>& out, std::vector<uint8_t>& reached);

// auto.cpp: per pixel, how much of layered's result auto takes (1) rather than gather's (0):
// 1 within the reach of a depth step whose nearer side is the more blurred, falling to 0 over
// 2 px beyond it. `coc` the signed circles, `depth` the depth they came from.
std::vector<float> autoLayeredWeight(const std::vector<float>& coc, const std::vector<float>& depth, int W, int H);

}  // namespace prism::nodes::dof

#pragma once
// One diffuse bounce of the new lights, gathered in screen space: every visible surface lit by
// them is an emitter for every other (docs/relight.md, "Indirect light"). An approximation of
// what a light group holds beyond its direct light: it sees only what the camera sees, and
// nothing occludes a bounce.
#include "nodes/relight.h"

namespace prism::relight {

// Adds to `out` (R G B planes over the inputs' grid) the light that `radiance` (the new lights'
// diffuse pass: each pixel's outgoing radiance, coverage-weighted) sends to each pixel's surface
// and that surface reflects diffusely: albedo / pi * sum over emitters of
// L cos(receiver) cos(emitter) area / max(r^2, area). Emitters are taken on a grid of at most
// about 4096 pixels, each standing for its cell. Returns the emitters used.
size_t addScreenSpaceBounce(const Camera& camera, const Inputs& in, const Planes3& radiance, const OutPlanes3& out,
                            int threads);

}  // namespace prism::relight

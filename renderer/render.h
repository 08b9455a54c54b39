#pragma once
// The integrator: fills the passes of DESIGN.md for a scene. Only the passes asked for are
// computed: a render asked for N and P alone casts primary rays and nothing else, one asked for a
// light's passes alone shades and shadow-tests that light and not the others. The pass table is
// renderer/passes.h, the demand analysis renderer/plan.h, the shading of a hit
// renderer/integrator.h; render.cpp traces the tiles and writes the planes.
#include "core/image.h"
#include "renderer/scene.h"

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace prism {

struct RenderOptions {
  int spp = 0;                      // 0: the scene's settings.spp
  std::vector<std::string> passes;  // layer names ("beauty" for R G B A); empty: every pass
  int width = 0, height = 0;        // 0: the camera's resolution
  int overscan = -1;                // pixels beyond the frame on each side; -1: settings.overscan
  int threads = 0;                  // 0: all cores
  // Band `tile` of `tiles` (0-based): only the rows renderTileWindow gives are traced and held.
  // Each pixel's samples depend on its place in the whole data window alone, so the bands of a
  // frame put together are the whole render's bits.
  int tile = 0, tiles = 1;
  bool progress = false;            // a progress line on stderr
  uint32_t seed = 0;
  std::string sceneFile;            // named in messages
};

struct RenderStats {
  uint64_t primaryRays = 0;
  uint64_t shadowRays = 0;
  uint64_t shaderCalls = 0;  // emission, ambient and illuminate calls into the models
  uint64_t reflectionRays = 0;
  uint64_t indirectRays = 0;  // hemisphere samples gathered
  uint64_t photons = 0;       // photons stored in the photon map (indirect_method "photon")
  double buildSeconds = 0;   // Embree scene build
  double renderSeconds = 0;  // tracing and shading
  int width = 0, height = 0, spp = 0;
  uint64_t rays() const { return primaryRays + shadowRays + reflectionRays + indirectRays; }
};

struct RenderResult {
  Image image;
  RenderStats stats;
};

// The data window a render with these options fills: the camera's frame grown by the overscan on
// each side (display coordinates; the frame is [0, width) x [0, height)). Throws for a bad size.
Box renderDataWindow(const Scene& scene, const RenderOptions& options);

// Band `tile` of `tiles` of a data window: whole rows, rows [y0 + tile*h/tiles, y0 + (tile+1)*h/tiles)
// with h its height, so bands differ by at most one row and cover it once. Throws naming --tile
// unless 0 <= tile < tiles <= h (every band at least one row).
Box tileWindow(const Box& data, int tile, int tiles);
// The window a render with these options traces and returns: the data window, or its band.
Box renderTileWindow(const Scene& scene, const RenderOptions& options);

// Every pass this scene can produce, in file order ("beauty", "ambient", ..., "motion").
std::vector<std::string> availablePasses(const Scene& scene);
// The channel names this scene can produce, in file order ("R", ..., "motion.v"): what a full
// render writes, but for a scene without curves, whose full render leaves motion out.
std::vector<std::string> passChannels(const Scene& scene);

// What render() allocates for its output: one float per pixel for each channel of the passes
// asked for (the rest of a render, geometry and textures aside, is per tile). Throws what render()
// would for an unknown pass or a bad size.
uint64_t renderPlaneBytes(const Scene& scene, const RenderOptions& options);

// Throws prism::Error for an unknown pass name, listing the valid ones, and, before any work, for
// planes that do not fit in the memory available (core/memory.h).
RenderResult render(const Scene& scene, const RenderOptions& options);

}  // namespace prism

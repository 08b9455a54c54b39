#pragma once
// Motion blur from motion vectors (docs/motion-blur.md): the API the vectorblur node, its tests
// and the bench call, on images in memory.
//
// What it assumes, in one place:
// - Each pixel sees one opaque surface point, whose screen path through the shutter is known
//   from two vectors: where the point is one frame earlier and one frame later. Between them the
//   path is the parabola through the three positions (`Curved`) or the two straight halves
//   (`Linear`); with a pass that has only one direction the other is its negative (constant
//   velocity).
// - What a pixel shows at time t is the nearest (smallest depth) of the surfaces whose points
//   land on it at t: scatter, written as a gather. The candidates looked at per time are the
//   pixel itself, the point its own motion brings there, and the point the neighbourhood's
//   longest motion brings there (McGuire et al. 2012's tile and neighbour maximum: one dominant
//   motion per 16x16 tile's neighbourhood). Two different motions that both reach a pixel other
//   than its own and the dominant one are not seen.
// - Where no candidate lands on the pixel (a moving surface uncovers what was behind it at the
//   frame), the farthest candidate stands in for the hidden background: the background is taken
//   to continue behind the foreground.
// - Past the data window's edge its edge pixels go on, as in zdefocus's gather.
#include "core/image.h"

#include <cstddef>
#include <vector>

namespace prism::nodes::motion {

// Per pixel of the data window, where the surface point the pixel sees at the frame lies one
// frame earlier (`prev`) and one frame later (`next`), relative to the pixel, in pixels, x right
// and y DOWN (the data window's rows, whatever the pass's own convention was).
struct MotionPlanes {
  std::vector<float> prevX, prevY, nextX, nextY;
};

// Each renderer's vectors in those terms (n pixels each).
// prism's motion pass (docs/passes.md): u v toward the next frame, Nuke's forward vectors, +v up;
// `bu`, `bv` toward the previous frame in the same terms, or null for a steady motion (-u, -v).
MotionPlanes fromPrismMotion(const float* u, const float* v, const float* bu, const float* bv, size_t n);
// Cycles' Vector pass (kernel/geom/primitive.h, primitive_motion_vector): X Y = previous position
// - current, Z W = current - next, raster pixels with y up. Both pairs point back in time (on a
// steady motion X Y = Z W), so Z W is NOT toward the next frame as make_motion.py's note says.
// `Z`, `W` null: a steady motion from X Y alone.
MotionPlanes fromCyclesVector(const float* X, const float* Y, const float* Z, const float* W, size_t n);

enum class MotionPath { Curved, Linear };

struct VectorBlurSettings {
  // In frames, relative to the frame: [-0.25, 0.25] is a 180-degree shutter centred on it.
  float shutterOpen = -0.25f, shutterClose = 0.25f;
  int samples = 32;          // times per pixel, stratified over the shutter and jittered per pixel
  float maxLength = 64.0f;   // pixels: a path reaching further from its pixel is shortened to this
  MotionPath path = MotionPath::Curved;
  int threads = 0;           // 0: all cores
};

struct VectorBlurStats {
  size_t movingPixels = 0;     // pixels that some motion reaches
  size_t uncoveredSamples = 0; // times at which no candidate covered the pixel (filled from behind)
  size_t clampedPixels = 0;    // pixels whose path was shortened to max_length
};

// Every channel of `image` blurred over the shutter. `depth` is on the image's data window;
// smaller is nearer; non-finite or <= 0 is infinitely far. Where no motion reaches a pixel it is
// copied bit for bit.
Image vectorBlur(const Image& image, const MotionPlanes& motion, const std::vector<float>& depth,
                 const VectorBlurSettings& settings, VectorBlurStats* stats = nullptr);

}  // namespace prism::nodes::motion

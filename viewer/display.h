#pragma once
// What the page shows of a float image: 8-bit RGBA made on the server with the same OpenColorIO
// transform as `prism run`'s PNG previews (core/color.h), so what the page shows is what a
// preview file would hold; false colour for data layers; error maps between two images.
#include "core/color.h"
#include "core/image.h"

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace prism::view {

struct DisplayOptions {
  std::string layer;    // "" or "beauty": R G B A
  std::string channel;  // "": the layer's colour; else one channel of it ("A", "Z"), shown grey
  bool falseColour = false;  // a single channel through a colour ramp over its range
  float exposure = 0;        // stops, before the display transform
  float gamma = 1;           // after it: v^(1/gamma)
  DisplayView displayView;
  // The values a false-colour ramp's ends (and a position's axes) stand for; unset: the 1st and
  // 99th percentiles of the finite values, so that a few far values (Cycles' depth of the sky,
  // 1e10) do not flatten the rest.
  std::optional<double> low, high;
};

struct Picture {
  int width = 0, height = 0;
  std::vector<uint8_t> rgba;  // row-major, top row first
  // For false colour and error maps: the values the ramp's ends stand for.
  std::string mode;  // "colour", "grey", "false", "normal", "error"
  double low = 0, high = 0, mean = 0;
};

// The display window of `image` (the frame, as previews show it).
Picture renderPicture(const Image& image, const DisplayOptions& options);
// The same picture through the display transform pixel by pixel, never the per-channel
// thresholds renderPicture uses where it can: what a test holds renderPicture equal to.
Picture renderPictureExactly(const Image& image, const DisplayOptions& options);
// Whether renderPicture takes the thresholds for these options (a per-channel, rising transform).
bool usesThresholds(const DisplayOptions& options);

// A layer's magnitude over a picture of the same frame, in red: each pixel goes toward red by
// 0.75 min(1, m / high), m the mean magnitude of `channels` of `image` there, high the value
// given or else the 99th percentile of m over the frame (a relight's residual, which says where
// the relight cannot be trusted; docs/view.md). Returns the `high` used. Throws where the frames'
// sizes differ.
double overlayMagnitude(Picture& picture, const Image& image, const std::vector<std::string>& channels,
                        std::optional<double> high);

enum class ErrorMetric { Absolute, Squared, Relative };
ErrorMetric parseErrorMetric(const std::string& name);  // "abs", "squared", "relative"; throws otherwise
// Per pixel the metric of a against b averaged over the layer's colour channels (or the one
// channel), in false colour from 0 to its largest finite value; `mean` is over the frame.
// `layerB`: B's layer where it is named otherwise than A's (relit's "beauty" against a Cycles
// render's "ViewLayer.Combined"); empty: A's. Channels pair by name within the two layers.
Picture renderDifference(const Image& a, const Image& b, const DisplayOptions& options, ErrorMetric metric,
                         const std::string& layerB = {});

// The float values of what the page shows of a layer (its R G B, its X Y Z, the one channel
// picked, or a data layer's first channel), binned over one range for all of them: the smallest to
// the largest finite value short of 1e9 (a renderer's "nothing here", Cycles' sky depth), or with
// `log` the log2 of the positive ones (stops). What falls outside is counted apart.
struct Histogram {
  std::vector<std::string> channels;
  std::vector<std::vector<uint32_t>> counts;  // per channel, `bins` each
  double low = 0, high = 0;                  // the range binned; with log, in log2 of the value
  bool log = false;
  // Per channel: with log, the values at or below 0; NaN and infinities; values of 1e9 or more.
  std::vector<uint64_t> notPositive, nonFinite, far;
};
Histogram histogramOf(const Image& image, const std::string& layer, const std::string& channel, int bins, bool log);

// The ramp used for false colour and error maps, t in [0, 1] (the page draws its scale with it).
void rampColour(float t, uint8_t rgb[3]);

// PNG of 8-bit RGBA (libdeflate at `level`); one of the transports the page may ask for.
std::vector<uint8_t> encodePng(const Picture& p, int level = 1);

}  // namespace prism::view

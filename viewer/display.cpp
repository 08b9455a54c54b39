#include "viewer/display.h"

#include "core/error.h"

#include <libdeflate.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <memory>
#include <mutex>

namespace prism::view {

namespace {

uint8_t to8(float v) { return uint8_t(std::lround(std::fmin(1.0f, std::fmax(0.0f, v)) * 255.0f)); }

Image layerOf(const Image& image, const std::string& layer) {
  const Image framed = image.isFullFrame() ? image : conformTo(image, image.displayWindow());
  return framed.layer(layer == "beauty" ? "" : layer);
}

const std::vector<float>& plane(const Image& layer, const std::string& channel, const std::string& layerName) {
  const Channel* c = layer.find(channel);
  if (!c) {
    std::string list;
    for (const auto& ch : layer.channels()) list += (list.empty() ? "" : ", ") + ch.name;
    throw Error("layer '" + layerName + "' has no channel '" + channel + "' (it has " + list + ")");
  }
  return *c->data;
}

// Finite range of a plane, for the ramp's ends.
std::pair<double, double> finiteRange(const std::vector<float>& v) {
  double lo = HUGE_VAL, hi = -HUGE_VAL;
  for (float x : v)
    if (std::isfinite(x)) lo = std::min(lo, double(x)), hi = std::max(hi, double(x));
  if (lo > hi) lo = hi = 0;
  return {lo, hi};
}

// Values this far out are a renderer's "nothing here" (Cycles' Depth of the background is 1e10;
// see ../shared/DESIGN.md), not a distance to scale by: the automatic range leaves them out and
// they show at the ramp's end. A sky covers far more than the 1% a percentile would drop.
constexpr double kFarMarker = 1e9;

// At most 65536 of `v`'s values, evenly strided, that `keep` accepts: a percentile needs no more.
template <class Keep>
std::vector<float> stridedSample(const std::vector<float>& v, Keep&& keep) {
  const size_t stride = std::max<size_t>(1, v.size() / 65536);
  std::vector<float> sample;
  for (size_t i = 0; i < v.size(); i += stride)
    if (keep(v[i])) sample.push_back(v[i]);
  return sample;
}

// The q-quantile of a non-empty `sample` (reordered).
double quantile(std::vector<float>& sample, double q) {
  auto k = sample.begin() + std::ptrdiff_t(q * double(sample.size() - 1));
  std::nth_element(sample.begin(), k, sample.end());
  return double(*k);
}

// The range a ramp spans: what the options say, else the 1st to the 99th percentile of the finite
// values short of kFarMarker (stridedSample), else, where those are equal (a constant, a plane of
// two values), the whole finite range.
std::pair<double, double> rampRange(const std::vector<float>& v, const DisplayOptions& o) {
  std::pair<double, double> r = finiteRange(v);
  if (!o.low || !o.high) {
    std::vector<float> sample =
        stridedSample(v, [](float x) { return std::isfinite(x) && std::fabs(x) < kFarMarker; });
    if (!sample.empty()) {
      const double lo = quantile(sample, 0.01), hi = quantile(sample, 0.99);
      if (hi > lo) r = {lo, hi};
    }
  }
  if (o.low) r.first = *o.low;
  if (o.high) r.second = *o.high;
  return r;
}

void ramped(const std::vector<float>& v, double lo, double hi, Picture& p) {
  const double span = hi > lo ? hi - lo : 1;
  for (size_t i = 0; i < v.size(); ++i) {
    uint8_t* o = p.rgba.data() + i * 4;
    if (!std::isfinite(v[i])) {
      o[0] = 255, o[1] = 0, o[2] = 255;  // non-finite stands out in magenta
    } else {
      rampColour(float((v[i] - lo) / span), o);
    }
    o[3] = 255;
  }
}

// The exact path: packed RGB through exposure, the display transform (clamped, NaN to 0, as for
// previews) and gamma, to 8 bits. Every picture's bytes come from here, directly or through the
// thresholds below, which are found by running this on probe values.
void exactLevels(std::vector<float>& rgb, int width, int height, const DisplayOptions& o, uint8_t* out, size_t stride) {
  const float gain = std::exp2(o.exposure);
  for (float& v : rgb) v *= gain;
  applyDisplayTransform(rgb.data(), width, height, o.displayView);
  const bool plain = o.gamma == 1.0f;
  const float inv = 1.0f / o.gamma;
  const size_t n = size_t(width) * size_t(height);
  tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 1 << 14), [&](const tbb::blocked_range<size_t>& range) {
    for (size_t i = range.begin(); i < range.end(); ++i)
      for (int c = 0; c < 3; ++c) out[i * stride + c] = to8(plain ? rgb[i * 3 + c] : std::pow(rgb[i * 3 + c], inv));
  });
}

// Floats in an order-preserving unsigned key: -inf < ... < -0 < +0 < ... < +inf.
uint32_t keyOf(float v) {
  uint32_t u;
  std::memcpy(&u, &v, 4);
  return (u & 0x80000000u) ? ~u : (u | 0x80000000u);
}
float floatOf(uint32_t key) {
  const uint32_t u = (key & 0x80000000u) ? (key ^ 0x80000000u) : ~key;
  float v;
  std::memcpy(&v, &u, 4);
  return v;
}

// Where a display transform maps each channel on its own and never down (sRGB, a gamma, any
// per-channel curve), a channel's 8-bit value is fixed by 255 thresholds: the smallest float
// reaching each level, found by bisection over float keys through the exact path itself. A
// pixel then costs a table look-up instead of the transform, and gets the same byte. Transforms
// that mix channels, or that a sampled check finds not monotonic, take the exact path.
class Quantizer {
 public:
  static std::shared_ptr<const Quantizer> forOptions(const DisplayOptions& o) {
    static std::mutex mutex;
    static std::map<std::string, std::shared_ptr<const Quantizer>> made;
    const std::string key = o.displayView.display + "|" + o.displayView.view + "|" + o.displayView.look + "|" +
                            std::to_string(o.exposure) + "|" + std::to_string(o.gamma);
    std::lock_guard<std::mutex> lock(mutex);
    if (auto it = made.find(key); it != made.end()) return it->second;
    std::shared_ptr<const Quantizer> q;
    if (displayTransformIsPerChannel(o.displayView)) {
      auto built = std::make_shared<Quantizer>(o);
      if (built->monotonic_) q = built;
    }
    if (made.size() > 32) made.clear();
    return made[key] = q;
  }

  explicit Quantizer(const DisplayOptions& o) {
    // Bisection for every level of every channel at once: one transform call per round.
    const uint32_t lo0 = keyOf(-std::numeric_limits<float>::max()), hi0 = keyOf(std::numeric_limits<float>::max()) + 1;
    std::array<std::array<uint32_t, 255>, 3> lo, hi;
    for (auto& a : lo) a.fill(lo0);
    for (auto& a : hi) a.fill(hi0);
    std::vector<float> rgb(255 * 3);
    std::vector<uint8_t> level(255 * 3);
    for (int round = 0; round < 34; ++round) {
      for (int k = 0; k < 255; ++k)
        for (int c = 0; c < 3; ++c) rgb[size_t(k) * 3 + c] = floatOf(std::min(lo[c][k] + (hi[c][k] - lo[c][k]) / 2, hi0 - 1));
      exactLevels(rgb, 255, 1, o, level.data(), 3);
      for (int k = 0; k < 255; ++k)
        for (int c = 0; c < 3; ++c) {
          if (lo[c][k] >= hi[c][k]) continue;
          const uint32_t mid = lo[c][k] + (hi[c][k] - lo[c][k]) / 2;
          if (level[size_t(k) * 3 + c] >= k + 1) hi[c][k] = mid;
          else lo[c][k] = mid + 1;
        }
    }
    for (int c = 0; c < 3; ++c) thresholds_[c] = lo[c];
    // Infinities and NaN, through the exact path.
    for (int s = 0; s < 3; ++s) {
      const float v = s == 0 ? -HUGE_VALF : s == 1 ? HUGE_VALF : std::numeric_limits<float>::quiet_NaN();
      std::vector<float> one = {v, v, v};
      uint8_t out[3];
      exactLevels(one, 1, 1, o, out, 3);
      for (int c = 0; c < 3; ++c) special_[c][s] = out[c];
    }
    monotonic_ = check(o);
    if (!monotonic_) return;
    // A table on the key's top 16 bits holds the level at each bucket's start; a pixel steps
    // over the few thresholds inside its bucket (near 0.5 about half the buckets hold one), which
    // costs far less than a binary search's unpredictable branches.
    for (int c = 0; c < 3; ++c) {
      table_[c].resize(65536);
      for (uint32_t b = 0; b < 65536; ++b) table_[c][b] = uint8_t(search(c, b << 16));
    }
  }

  uint8_t operator()(int c, float v) const {
    uint32_t u;
    std::memcpy(&u, &v, 4);
    if ((u & 0x7f800000u) == 0x7f800000u) return special_[c][(u & 0x007fffffu) ? 2 : (u >> 31) ? 0 : 1];
    const uint32_t key = keyOf(v);
    unsigned level = table_[c][key >> 16];
    while (level < 255 && thresholds_[c][level] <= key) ++level;
    return uint8_t(level);
  }

 private:
  int search(int c, uint32_t key) const {
    return int(std::upper_bound(thresholds_[c].begin(), thresholds_[c].end(), key) - thresholds_[c].begin());
  }
  // The thresholds must rise, and the levels they give must be the exact path's at sampled
  // floats over the whole range and densely over the values pictures hold.
  bool check(const DisplayOptions& o) const {
    for (int c = 0; c < 3; ++c)
      if (!std::is_sorted(thresholds_[c].begin(), thresholds_[c].end())) return false;
    std::vector<float> samples;
    const uint32_t lo = keyOf(-std::numeric_limits<float>::max()), hi = keyOf(std::numeric_limits<float>::max());
    for (uint32_t i = 0; i < 8192; ++i) samples.push_back(floatOf(lo + uint32_t(uint64_t(hi - lo) * i / 8191)));
    for (int i = 0; i < 8192; ++i) samples.push_back(-0.5f + 4.0f * float(i) / 8191.0f);
    std::vector<float> rgb;
    for (float v : samples) rgb.insert(rgb.end(), {v, v, v});
    std::vector<uint8_t> exact(samples.size() * 3);
    exactLevels(rgb, int(samples.size()), 1, o, exact.data(), 3);
    for (size_t i = 0; i < samples.size(); ++i)
      for (int c = 0; c < 3; ++c)
        if (search(c, keyOf(samples[i])) != exact[i * 3 + c]) return false;
    return true;
  }

  std::array<std::array<uint32_t, 255>, 3> thresholds_;
  std::array<std::vector<uint8_t>, 3> table_;
  uint8_t special_[3][3] = {};  // -inf, +inf, NaN
  bool monotonic_ = false;
};

// Linear RGB planes through exposure, the display transform and gamma, into 8-bit RGBA.
void displayed(const float* r, const float* g, const float* b, const DisplayOptions& o, Picture& p, bool exact) {
  const size_t n = size_t(p.width) * size_t(p.height);
  const float* planes[3] = {r, g, b};
  if (const auto q = exact ? nullptr : Quantizer::forOptions(o)) {
    tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 1 << 14), [&](const tbb::blocked_range<size_t>& range) {
      for (size_t i = range.begin(); i < range.end(); ++i) {
        uint8_t* out = p.rgba.data() + i * 4;
        for (int c = 0; c < 3; ++c) out[c] = (*q)(c, planes[c][i]);
        out[3] = 255;
      }
    });
    return;
  }
  std::vector<float> rgb(n * 3);
  tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 1 << 14), [&](const tbb::blocked_range<size_t>& range) {
    for (size_t i = range.begin(); i < range.end(); ++i)
      for (int c = 0; c < 3; ++c) rgb[i * 3 + c] = planes[c][i];
  });
  exactLevels(rgb, p.width, p.height, o, p.rgba.data(), 4);
  for (size_t i = 0; i < n; ++i) p.rgba[i * 4 + 3] = 255;
}

}  // namespace

void rampColour(float t, uint8_t rgb[3]) {
  // A short perceptual ramp (dark blue, cyan, green, yellow, red): readable ends, no grey.
  static const float stops[5][3] = {{0.05f, 0.03f, 0.35f}, {0.0f, 0.6f, 0.9f}, {0.1f, 0.8f, 0.2f},
                                    {0.98f, 0.85f, 0.1f}, {0.85f, 0.05f, 0.05f}};
  t = std::fmin(1.0f, std::fmax(0.0f, std::isnan(t) ? 0.0f : t)) * 4.0f;
  const int i = std::min(3, int(t));
  const float f = t - float(i);
  for (int c = 0; c < 3; ++c) rgb[c] = to8(stops[i][c] * (1 - f) + stops[i + 1][c] * f);
}

namespace {

Picture picture(const Image& image, const DisplayOptions& o, bool exact) {
  const Image l = layerOf(image, o.layer);
  Picture p;
  p.width = l.width();
  p.height = l.height();
  p.rgba.assign(size_t(p.width) * size_t(p.height) * 4, 0);
  const std::string name = o.layer.empty() ? "beauty" : o.layer;
  if (!o.channel.empty()) {
    const auto& v = plane(l, o.channel, name);
    if (o.falseColour) {
      std::tie(p.low, p.high) = rampRange(v, o);
      ramped(v, p.low, p.high, p);
      p.mode = "false";
    } else {
      displayed(v.data(), v.data(), v.data(), o, p, exact);
      p.mode = "grey";
    }
    return p;
  }
  if (l.find("R") && l.find("G") && l.find("B")) {
    displayed(l.find("R")->data->data(), l.find("G")->data->data(), l.find("B")->data->data(), o, p, exact);
    p.mode = "colour";
    return p;
  }
  if (l.find("X") && l.find("Y") && l.find("Z")) {
    // N and P: each axis over its own range (a normal's over [-1, 1]), straight to the screen.
    const bool normal = name == "N" || name.find("normal") != std::string::npos;
    const std::vector<float>* axes[3] = {&plane(l, "X", name), &plane(l, "Y", name), &plane(l, "Z", name)};
    for (int c = 0; c < 3; ++c) {
      auto [lo, hi] = normal ? std::pair<double, double>(-1, 1) : rampRange(*axes[c], o);
      const double span = hi > lo ? hi - lo : 1;
      if (c == 0) p.low = lo, p.high = hi;
      for (size_t i = 0; i < axes[c]->size(); ++i) {
        const float v = (*axes[c])[i];
        p.rgba[i * 4 + c] = std::isfinite(v) ? to8(float((v - lo) / span)) : 0;
        p.rgba[i * 4 + 3] = 255;
      }
    }
    p.mode = normal ? "normal" : "position";
    return p;
  }
  // Any other layer (depth's Z, zdepth's Y, a material id): its first channel in false colour.
  const auto& v = *l.channels().front().data;
  std::tie(p.low, p.high) = rampRange(v, o);
  ramped(v, p.low, p.high, p);
  p.mode = "false";
  return p;
}

}  // namespace

Picture renderPicture(const Image& image, const DisplayOptions& o) { return picture(image, o, false); }

double overlayMagnitude(Picture& p, const Image& image, const std::vector<std::string>& channels,
                        std::optional<double> high) {
  // The node's result may hold more than the layer (what else was asked of it): the layer alone.
  Image layer(image.dataWindow(), image.displayWindow());
  for (const auto& c : channels) layer.addChannel(c, image.channel(c).data);
  const Image frame = conformTo(layer, layer.displayWindow());
  if (frame.width() != p.width || frame.height() != p.height)
    throw Error("overlay: the layer's frame is " + std::to_string(frame.width()) + "x" + std::to_string(frame.height()) +
                ", the picture's " + std::to_string(p.width) + "x" + std::to_string(p.height));
  const size_t n = size_t(p.width) * size_t(p.height);
  std::vector<float> m(n, 0.0f);
  for (const auto& c : frame.channels())
    for (size_t i = 0; i < n; ++i) {
      const float v = (*c.data)[i];
      if (std::isfinite(v)) m[i] += std::fabs(v) / float(channels.size());
    }
  double top = 0;
  if (high) {
    top = *high;
  } else if (std::vector<float> sample = stridedSample(m, [](float) { return true; }); !sample.empty()) {
    top = quantile(sample, 0.99);
  }
  if (!(top > 0)) return top;  // nothing to show: the picture as it was
  constexpr float kRed[3] = {255.0f, 32.0f, 32.0f};
  for (size_t i = 0; i < n; ++i) {
    const float t = 0.75f * std::min(1.0f, float(m[i] / top));
    if (t <= 0) continue;
    for (int c = 0; c < 3; ++c) {
      uint8_t& v = p.rgba[4 * i + size_t(c)];
      v = uint8_t(std::lround(float(v) * (1 - t) + kRed[c] * t));
    }
  }
  return top;
}
Picture renderPictureExactly(const Image& image, const DisplayOptions& o) { return picture(image, o, true); }
bool usesThresholds(const DisplayOptions& o) { return Quantizer::forOptions(o) != nullptr; }

Histogram histogramOf(const Image& image, const std::string& layer, const std::string& channel, int bins, bool log) {
  if (bins < 1 || bins > 4096) throw Error("histogram: expected 1 to 4096 bins, got " + std::to_string(bins));
  const Image l = layerOf(image, layer);
  const std::string name = layer.empty() ? "beauty" : layer;
  Histogram h;
  h.log = log;
  if (!channel.empty()) h.channels = {channel};
  else if (l.find("R") && l.find("G") && l.find("B")) h.channels = {"R", "G", "B"};
  else if (l.find("X") && l.find("Y") && l.find("Z")) h.channels = {"X", "Y", "Z"};
  else h.channels = {l.channels().front().name};
  std::vector<const std::vector<float>*> planes;
  for (const auto& c : h.channels) planes.push_back(&plane(l, c, name));
  // What a value is binned as, or nothing where it is counted apart.
  const auto binned = [&](float v, size_t c, bool count) -> std::optional<double> {
    if (!std::isfinite(v)) { if (count) ++h.nonFinite[c]; return std::nullopt; }
    if (std::fabs(v) >= kFarMarker) { if (count) ++h.far[c]; return std::nullopt; }
    if (log && !(v > 0)) { if (count) ++h.notPositive[c]; return std::nullopt; }
    return log ? std::log2(double(v)) : double(v);
  };
  const size_t n = planes.size();
  h.notPositive.assign(n, 0);
  h.nonFinite.assign(n, 0);
  h.far.assign(n, 0);
  double lo = HUGE_VAL, hi = -HUGE_VAL;
  for (size_t c = 0; c < n; ++c)
    for (float v : *planes[c])
      if (const auto x = binned(v, c, true)) lo = std::min(lo, *x), hi = std::max(hi, *x);
  if (lo > hi) lo = hi = 0;
  // One value everywhere still has a bin to be counted in.
  if (!(hi > lo)) hi = lo + (log ? 1.0 : std::max(1.0, std::fabs(lo)) * 1e-6);
  h.low = lo;
  h.high = hi;
  h.counts.assign(n, std::vector<uint32_t>(size_t(bins), 0));
  for (size_t c = 0; c < n; ++c)
    for (float v : *planes[c])
      if (const auto x = binned(v, c, false)) {
        const auto k = int64_t(std::floor((*x - lo) / (hi - lo) * bins));
        ++h.counts[c][size_t(std::clamp<int64_t>(k, 0, bins - 1))];
      }
  return h;
}

ErrorMetric parseErrorMetric(const std::string& name) {
  if (name == "abs" || name == "absolute") return ErrorMetric::Absolute;
  if (name == "squared") return ErrorMetric::Squared;
  if (name == "relative") return ErrorMetric::Relative;
  throw Error("metric '" + name + "': expected abs, squared or relative");
}

Picture renderDifference(const Image& a, const Image& b, const DisplayOptions& o, ErrorMetric metric,
                         const std::string& layerB) {
  const std::string bLayer = layerB.empty() ? o.layer : layerB;
  const Image la = layerOf(a, o.layer), lb = layerOf(b, bLayer);
  if (la.width() != lb.width() || la.height() != lb.height())
    throw Error("A is " + std::to_string(la.width()) + "x" + std::to_string(la.height()) + " and B " +
                std::to_string(lb.width()) + "x" + std::to_string(lb.height()) + ": a difference needs one size");
  std::vector<std::string> channels;
  if (!o.channel.empty()) channels = {o.channel};
  else if (la.find("R") && la.find("G") && la.find("B")) channels = {"R", "G", "B"};
  else for (const auto& c : la.channels()) channels.push_back(c.name);
  const std::string name = o.layer.empty() ? "beauty" : o.layer;
  const size_t n = size_t(la.width()) * size_t(la.height());
  std::vector<float> err(n, 0.0f);
  for (const auto& c : channels) {
    const auto& pa = plane(la, c, name);
    const auto& pb = plane(lb, c, bLayer.empty() ? "beauty" : bLayer);
    for (size_t i = 0; i < n; ++i) {
      const float d = pa[i] - pb[i];
      // tev's relative error: against B (the reference) with a floor so black does not divide by 0.
      const float e = metric == ErrorMetric::Absolute ? std::fabs(d)
                      : metric == ErrorMetric::Squared ? d * d
                                                       : std::fabs(d) / (std::fabs(pb[i]) + 0.01f);
      err[i] += e / float(channels.size());
    }
  }
  Picture p;
  p.width = la.width();
  p.height = la.height();
  p.rgba.assign(n * 4, 0);
  double sum = 0, hi = 0;
  size_t finite = 0;
  for (float e : err)
    if (std::isfinite(e)) sum += e, hi = std::max(hi, double(e)), ++finite;
  p.low = 0;
  p.high = hi;
  p.mean = finite ? sum / double(finite) : 0;
  ramped(err, 0, hi > 0 ? hi : 1, p);
  p.mode = "error";
  return p;
}

namespace {

void put32(std::vector<uint8_t>& out, uint32_t v) {
  for (int s = 24; s >= 0; s -= 8) out.push_back(uint8_t(v >> s));
}

void chunk(std::vector<uint8_t>& out, const char* type, const uint8_t* data, size_t size) {
  put32(out, uint32_t(size));
  const size_t start = out.size();
  out.insert(out.end(), type, type + 4);
  out.insert(out.end(), data, data + size);
  put32(out, uint32_t(libdeflate_crc32(0, out.data() + start, size + 4)));
}

}  // namespace

std::vector<uint8_t> encodePng(const Picture& p, int level) {
  // Filter 0 on every row: the encode is timed against raw transfer, and filtering would add
  // its own pass (docs/view.md).
  const size_t row = size_t(p.width) * 4;
  std::vector<uint8_t> raw((row + 1) * size_t(p.height));
  for (int y = 0; y < p.height; ++y) {
    raw[size_t(y) * (row + 1)] = 0;
    std::copy_n(p.rgba.data() + size_t(y) * row, row, raw.data() + size_t(y) * (row + 1) + 1);
  }
  libdeflate_compressor* c = libdeflate_alloc_compressor(level);
  if (!c) throw Error("cannot allocate a deflate compressor");
  std::vector<uint8_t> z(libdeflate_zlib_compress_bound(c, raw.size()));
  z.resize(libdeflate_zlib_compress(c, raw.data(), raw.size(), z.data(), z.size()));
  libdeflate_free_compressor(c);
  std::vector<uint8_t> out = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  std::vector<uint8_t> ihdr;
  put32(ihdr, uint32_t(p.width));
  put32(ihdr, uint32_t(p.height));
  ihdr.insert(ihdr.end(), {8, 6, 0, 0, 0});  // 8-bit RGBA, deflate, filter 0, no interlace
  chunk(out, "IHDR", ihdr.data(), ihdr.size());
  chunk(out, "IDAT", z.data(), z.size());
  chunk(out, "IEND", nullptr, 0);
  return out;
}

}  // namespace prism::view

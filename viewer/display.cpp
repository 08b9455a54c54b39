#include "viewer/display.h"

#include "core/error.h"

#include <libdeflate.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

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

// Linear RGB planes through exposure, the display transform and gamma, into 8-bit RGBA.
void displayed(const float* r, const float* g, const float* b, const DisplayOptions& o, Picture& p) {
  const size_t n = size_t(p.width) * size_t(p.height);
  std::vector<float> rgb(n * 3);
  const float gain = std::exp2(o.exposure);
  tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 1 << 14), [&](const tbb::blocked_range<size_t>& range) {
    for (size_t i = range.begin(); i < range.end(); ++i) {
      rgb[i * 3 + 0] = r[i] * gain;
      rgb[i * 3 + 1] = g[i] * gain;
      rgb[i * 3 + 2] = b[i] * gain;
    }
  });
  applyDisplayTransform(rgb.data(), p.width, p.height, o.displayView);
  const bool plain = o.gamma == 1.0f;
  const float inv = 1.0f / o.gamma;
  tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 1 << 14), [&](const tbb::blocked_range<size_t>& range) {
    for (size_t i = range.begin(); i < range.end(); ++i) {
      uint8_t* out = p.rgba.data() + i * 4;
      for (int c = 0; c < 3; ++c) out[c] = to8(plain ? rgb[i * 3 + c] : std::pow(rgb[i * 3 + c], inv));
      out[3] = 255;
    }
  });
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

Picture renderPicture(const Image& image, const DisplayOptions& o) {
  const Image l = layerOf(image, o.layer);
  Picture p;
  p.width = l.width();
  p.height = l.height();
  p.rgba.assign(size_t(p.width) * size_t(p.height) * 4, 0);
  const std::string name = o.layer.empty() ? "beauty" : o.layer;
  if (!o.channel.empty()) {
    const auto& v = plane(l, o.channel, name);
    if (o.falseColour) {
      std::tie(p.low, p.high) = finiteRange(v);
      ramped(v, p.low, p.high, p);
      p.mode = "false";
    } else {
      displayed(v.data(), v.data(), v.data(), o, p);
      p.mode = "grey";
    }
    return p;
  }
  if (l.find("R") && l.find("G") && l.find("B")) {
    displayed(l.find("R")->data->data(), l.find("G")->data->data(), l.find("B")->data->data(), o, p);
    p.mode = "colour";
    return p;
  }
  if (l.find("X") && l.find("Y") && l.find("Z")) {
    // N and P: each axis over its own range (a normal's over [-1, 1]), straight to the screen.
    const bool normal = name == "N" || name.find("normal") != std::string::npos;
    const std::vector<float>* axes[3] = {&plane(l, "X", name), &plane(l, "Y", name), &plane(l, "Z", name)};
    for (int c = 0; c < 3; ++c) {
      auto [lo, hi] = normal ? std::pair<double, double>(-1, 1) : finiteRange(*axes[c]);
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
  std::tie(p.low, p.high) = finiteRange(v);
  ramped(v, p.low, p.high, p);
  p.mode = "false";
  return p;
}

ErrorMetric parseErrorMetric(const std::string& name) {
  if (name == "abs" || name == "absolute") return ErrorMetric::Absolute;
  if (name == "squared") return ErrorMetric::Squared;
  if (name == "relative") return ErrorMetric::Relative;
  throw Error("metric '" + name + "': expected abs, squared or relative");
}

Picture renderDifference(const Image& a, const Image& b, const DisplayOptions& o, ErrorMetric metric) {
  const Image la = layerOf(a, o.layer), lb = layerOf(b, o.layer);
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
    const auto& pb = plane(lb, c, name);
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

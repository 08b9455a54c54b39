#include "core/image.h"

#include "core/error.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace prism {

std::pair<std::string, std::string> splitChannelName(const std::string& name) {
  auto dot = name.rfind('.');
  if (dot == std::string::npos) return {"", name};
  return {name.substr(0, dot), name.substr(dot + 1)};
}

std::string joinChannelName(const std::string& layer, const std::string& channel) {
  return layer.empty() ? channel : layer + "." + channel;
}

Box unionOf(const Box& a, const Box& b) {
  if (a.empty()) return b;
  if (b.empty()) return a;
  return {std::min(a.x0, b.x0), std::min(a.y0, b.y0), std::max(a.x1, b.x1), std::max(a.y1, b.y1)};
}

Box intersectionOf(const Box& a, const Box& b) {
  Box r{std::max(a.x0, b.x0), std::max(a.y0, b.y0), std::min(a.x1, b.x1), std::min(a.y1, b.y1)};
  return r.empty() ? Box{} : r;
}

std::string describeBox(const Box& b) {
  return std::to_string(b.width()) + "x" + std::to_string(b.height()) + " at (" + std::to_string(b.x0) + ", " +
         std::to_string(b.y0) + ")";
}

Image::Image(int width, int height) : Image(Box{0, 0, width, height}, Box{0, 0, width, height}) {}

Image::Image(const Box& dataWindow, const Box& displayWindow)
    : width_(dataWindow.width()), height_(dataWindow.height()), data_(dataWindow), display_(displayWindow) {
  if (width_ <= 0 || height_ <= 0)
    throw Error("image size must be positive, got " + std::to_string(width_) + "x" + std::to_string(height_));
  if (display_.empty()) throw Error("an image's display window must not be empty, got " + describeBox(display_));
}

void Image::setDisplayWindow(const Box& display) {
  if (display.empty()) throw Error("an image's display window must not be empty, got " + describeBox(display));
  display_ = display;
}

std::vector<std::string> Image::channelNames() const {
  std::vector<std::string> names;
  names.reserve(channels_.size());
  for (const auto& c : channels_) names.push_back(c.name);
  return names;
}

void Image::addChannel(const std::string& name, ChannelData data) {
  if (!data || data->size() != pixelCount())
    throw Error("channel '" + name + "' has " + std::to_string(data ? data->size() : 0) +
                " values, expected " + std::to_string(pixelCount()));
  if (find(name)) throw Error("channel '" + name + "' exists already");
  channels_.push_back({name, std::move(data)});
}

void Image::addChannel(const std::string& name, std::vector<float> data) {
  addChannel(name, std::make_shared<const std::vector<float>>(std::move(data)));
}

const Channel* Image::find(const std::string& name) const {
  for (const auto& c : channels_)
    if (c.name == name) return &c;
  return nullptr;
}

const Channel& Image::channel(const std::string& name) const {
  if (const Channel* c = find(name)) return *c;
  throw Error("no channel '" + name + "'");
}

std::vector<std::string> Image::layerNames() const {
  std::vector<std::string> layers;
  for (const auto& c : channels_) {
    std::string l = splitChannelName(c.name).first;
    bool seen = false;
    for (const auto& x : layers) seen = seen || x == l;
    if (!seen) layers.push_back(l);
  }
  return layers;
}

bool Image::hasLayer(const std::string& layer) const {
  for (const auto& c : channels_)
    if (splitChannelName(c.name).first == layer) return true;
  return false;
}

Image Image::layer(const std::string& layer) const {
  Image out(data_, display_);
  out.camera = camera;
  out.attributes = attributes;
  for (const auto& c : channels_) {
    auto [l, ch] = splitChannelName(c.name);
    if (l == layer) out.addChannel(ch, c.data);
  }
  if (out.empty()) throw Error("no layer '" + layer + "'");
  return out;
}

void Image::addLayer(const std::string& layer, const Image& other) {
  if (other.dataWindow() != data_)
    throw Error("layer '" + layer + "' has data window " + describeBox(other.dataWindow()) + ", expected " +
                describeBox(data_));
  for (const auto& c : other.channels()) addChannel(joinChannelName(layer, c.name), c.data);
  if (!camera) camera = other.camera;
  if (attributes.empty()) attributes = other.attributes;
}

Image conformTo(const Image& image, const Box& window) {
  if (image.dataWindow() == window) return image;
  Image out(window, image.displayWindow());
  out.camera = image.camera;
  out.attributes = image.attributes;
  const Box& from = image.dataWindow();
  const Box overlap = intersectionOf(from, window);
  const size_t ow = size_t(window.width());
  for (const auto& c : image.channels()) {
    std::vector<float> v(out.pixelCount(), 0.0f);
    if (!overlap.empty())
      for (int y = overlap.y0; y < overlap.y1; ++y)
        std::copy_n(c.data->data() + size_t(y - from.y0) * size_t(from.width()) + size_t(overlap.x0 - from.x0),
                    size_t(overlap.width()), v.data() + size_t(y - window.y0) * ow + size_t(overlap.x0 - window.x0));
    out.addChannel(c.name, std::move(v));
  }
  return out;
}

ChannelStats channelStats(const std::vector<float>& data) {
  ChannelStats s;
  float lo = std::numeric_limits<float>::infinity(), hi = -lo;
  double sum = 0;
  size_t finite = 0;
  for (float v : data) {
    if (!std::isfinite(v)) {
      ++s.nonFinite;
      continue;
    }
    lo = std::min(lo, v);
    hi = std::max(hi, v);
    sum += v;
    ++finite;
  }
  if (finite) {
    s.min = lo;
    s.max = hi;
    s.mean = sum / double(finite);
  }
  return s;
}

}  // namespace prism

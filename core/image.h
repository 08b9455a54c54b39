#pragma once
// The image every part of prism passes around: a resolution, named float channels and the camera
// that made it. Channels follow the `layer.channel` convention ("diffuse.R"; the beauty is plain
// "R G B A"). Each channel is its own shared, immutable buffer, so picking, renaming and merging
// layers shares pixels instead of copying them.
#include "core/camera.h"

#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace prism {

using ChannelData = std::shared_ptr<const std::vector<float>>;

struct Channel {
  std::string name;
  ChannelData data;
};

// "diffuse.R" -> {"diffuse", "R"}; "R" -> {"", "R"}; "a.b.R" -> {"a.b", "R"}.
std::pair<std::string, std::string> splitChannelName(const std::string& name);
std::string joinChannelName(const std::string& layer, const std::string& channel);

// A rectangle of pixels, [x0, x1) x [y0, y1), in the coordinates of the display window: x right,
// y down, pixel (0, 0) the top left of the frame (EXR's convention; Nuke's format and bbox are the
// same two rectangles with y up).
struct Box {
  int x0 = 0, y0 = 0, x1 = 0, y1 = 0;
  int width() const { return x1 - x0; }
  int height() const { return y1 - y0; }
  bool empty() const { return x1 <= x0 || y1 <= y0; }
  bool contains(int x, int y) const { return x >= x0 && x < x1 && y >= y0 && y < y1; }
  bool operator==(const Box& o) const { return x0 == o.x0 && y0 == o.y0 && x1 == o.x1 && y1 == o.y1; }
  bool operator!=(const Box& o) const { return !(*this == o); }
};
Box unionOf(const Box& a, const Box& b);         // the smallest box holding both; empty boxes add nothing
Box intersectionOf(const Box& a, const Box& b);  // empty when they do not overlap
std::string describeBox(const Box& b);           // "64x48 at (10, 8)"

// Pixels live in the data window (the bbox); the display window is the frame they belong to (the
// format). A render or a plain file has both the same; a crop or an overscan render does not.
// Channel buffers hold the data window, row by row from its top left.
class Image {
 public:
  Image() = default;
  // Data and display window both [0, width) x [0, height).
  Image(int width, int height);
  Image(const Box& dataWindow, const Box& displayWindow);

  // The data window's size: what every channel buffer holds.
  int width() const { return width_; }
  int height() const { return height_; }
  const Box& dataWindow() const { return data_; }
  const Box& displayWindow() const { return display_; }
  // Whether the pixels are the whole frame and nothing more (the only case older code knew).
  bool isFullFrame() const { return data_ == display_; }
  // Moves the frame, keeping the pixels (a reformat that only changes the format).
  void setDisplayWindow(const Box& display);
  size_t pixelCount() const { return size_t(width_) * size_t(height_); }
  bool empty() const { return channels_.empty(); }

  const std::vector<Channel>& channels() const { return channels_; }
  std::vector<std::string> channelNames() const;

  // Throws if the name exists already or the buffer has the wrong size.
  void addChannel(const std::string& name, ChannelData data);
  void addChannel(const std::string& name, std::vector<float> data);

  const Channel* find(const std::string& name) const;
  const Channel& channel(const std::string& name) const;  // throws naming the channel

  // Layers in channel order; the beauty layer is "".
  std::vector<std::string> layerNames() const;
  bool hasLayer(const std::string& layer) const;
  // The channels of one layer with the layer prefix removed ("diffuse" -> R G B).
  Image layer(const std::string& layer) const;
  // Adds every channel of `other`, prefixed with `layer` (empty: as named).
  void addLayer(const std::string& layer, const Image& other);

  std::optional<Camera> camera;
  // String attributes of the file header that travel with the pixels ("prism:materials",
  // "prism:lights": the scene's materials and lights as JSON, for relight nodes).
  std::map<std::string, std::string> attributes;

 private:
  int width_ = 0, height_ = 0;
  Box data_, display_;
  std::vector<Channel> channels_;
};

// `image` with the data window `window` (same display window): pixels outside the image's data
// window are 0, pixels outside `window` are left out. The image itself, buffers shared, when its
// data window is `window` already. Ops that combine inputs with different data windows call it
// where they need one grid (Nuke's rule: outside its data window an image is 0).
Image conformTo(const Image& image, const Box& window);

// Statistics a user needs to trust a pass: range and how many values are not finite.
struct ChannelStats {
  float min = 0, max = 0;
  double mean = 0;
  size_t nonFinite = 0;
};
ChannelStats channelStats(const std::vector<float>& data);

}  // namespace prism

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

class Image {
 public:
  Image() = default;
  Image(int width, int height);

  int width() const { return width_; }
  int height() const { return height_; }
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
  std::vector<Channel> channels_;
};

// Statistics a user needs to trust a pass: range and how many values are not finite.
struct ChannelStats {
  float min = 0, max = 0;
  double mean = 0;
  size_t nonFinite = 0;
};
ChannelStats channelStats(const std::vector<float>& data);

}  // namespace prism

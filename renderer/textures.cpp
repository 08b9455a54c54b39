#include "renderer/textures.h"

#include "core/error.h"
#include "core/oiio.h"

#include <cmath>

namespace prism {

struct Textures::Impl {
  const oiio::Api* api = nullptr;
  void* system = nullptr;
  std::vector<void*> handles;  // null: no texture
  std::vector<oiio::TextureInfo> info;
};

namespace {
float srgbToLinear(float v) {
  return v <= 0.04045f ? v / 12.92f : std::pow((v + 0.055f) / 1.055f, 2.4f);
}
}  // namespace

Textures::Textures(const std::vector<std::string>& files) : impl_(new Impl) {
  bool any = false;
  for (const auto& f : files) any = any || !f.empty();
  // A scene without textures never loads OpenImageIO.
  if (any) {
    impl_->api = &oiio::api();
    impl_->system = impl_->api->createTextureSystem();
  }
  for (const auto& f : files) {
    oiio::TextureInfo info;
    void* handle = nullptr;
    if (!f.empty()) {
      std::string error;
      handle = impl_->api->textureHandle(impl_->system, f, info, error);
      if (!handle) {
        impl_->api->destroyTextureSystem(impl_->system);
        delete impl_;
        throw Error(f + ": cannot read texture: " + error);
      }
    }
    impl_->handles.push_back(handle);
    impl_->info.push_back(info);
  }
}

Textures::~Textures() {
  if (impl_->system) impl_->api->destroyTextureSystem(impl_->system);
  delete impl_;
}

glm::vec3 Textures::lookup(int index, glm::vec2 uv) const {
  if (index < 0 || !impl_->handles[index]) return glm::vec3(1.0f);
  float rgb[3] = {1, 1, 1};
  const int n = impl_->info[index].channels;
  // OIIO's t runs down the image; uv's v runs up.
  impl_->api->texture(impl_->system, impl_->handles[index], n, uv.x, 1.0f - uv.y, rgb);
  if (n == 1) rgb[1] = rgb[2] = rgb[0];
  glm::vec3 c(rgb[0], rgb[1], rgb[2]);
  if (impl_->info[index].eightBit) c = {srgbToLinear(c.x), srgbToLinear(c.y), srgbToLinear(c.z)};
  return c;
}

}  // namespace prism

#include "renderer/textures.h"

#include "core/error.h"
#include "core/oiio.h"

#include <cmath>
#include <filesystem>
#include <mutex>
#include <set>

namespace fs = std::filesystem;

namespace prism {

struct Textures::Impl {
  const oiio::Api* api = nullptr;
  void* system = nullptr;
  std::vector<void*> handles;  // null: no texture
  std::vector<oiio::TextureInfo> info;
  std::vector<std::string> files;
};

namespace {
float srgbToLinear(float v) {
  return v <= 0.04045f ? v / 12.92f : std::pow((v + 0.055f) / 1.055f, 2.4f);
}

// "path#size#mtime" of the files decoded in full: a graph checks its scene's textures when it is
// validated and the renderer again when it runs, and a big texture should be decoded once.
std::string stamp(const std::string& file) {
  std::error_code ec;
  const auto size = fs::file_size(file, ec);
  const auto time = fs::last_write_time(file, ec).time_since_epoch().count();
  return file + "#" + std::to_string(size) + "#" + std::to_string(time);
}
}  // namespace

void checkTextureFiles(const std::vector<std::string>& files) {
  static std::mutex mutex;
  static std::set<std::string> decoded;
  for (const auto& f : files) {
    if (f.empty()) continue;
    const std::string key = stamp(f);
    {
      std::lock_guard<std::mutex> lock(mutex);
      if (decoded.count(key)) continue;
    }
    std::string error;
    if (!oiio::api().decodeAll(f, error)) throw Error(f + ": cannot read texture: " + error);
    std::lock_guard<std::mutex> lock(mutex);
    decoded.insert(key);
  }
}

Textures::Textures(const std::vector<std::string>& files) : impl_(new Impl) {
  try {
    checkTextureFiles(files);
  } catch (...) {
    delete impl_;
    throw;
  }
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
    impl_->files.push_back(f);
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
  if (!impl_->api->texture(impl_->system, impl_->handles[index], n, uv.x, 1.0f - uv.y, rgb))
    throw Error(impl_->files[index] + ": cannot read texture: " + impl_->api->textureError(impl_->system));
  if (n == 1) rgb[1] = rgb[2] = rgb[0];
  glm::vec3 c(rgb[0], rgb[1], rgb[2]);
  if (impl_->info[index].eightBit) c = {srgbToLinear(c.x), srgbToLinear(c.y), srgbToLinear(c.z)};
  return c;
}

}  // namespace prism

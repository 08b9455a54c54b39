#include "renderer/textures.h"

#include "core/error.h"

#include <OpenImageIO/texture.h>

#include <cmath>

namespace prism {

struct Textures::Impl {
  std::shared_ptr<OIIO::TextureSystem> system;
  std::vector<OIIO::ustring> names;
  std::vector<bool> srgb;
  std::vector<int> channels;
};

namespace {
float srgbToLinear(float v) {
  return v <= 0.04045f ? v / 12.92f : std::pow((v + 0.055f) / 1.055f, 2.4f);
}
}  // namespace

Textures::Textures(const std::vector<std::string>& files) : impl_(new Impl) {
  bool any = false;
  for (const auto& f : files) any = any || !f.empty();
  if (any) impl_->system = std::shared_ptr<OIIO::TextureSystem>(
      OIIO::TextureSystem::create(false), [](OIIO::TextureSystem* t) { OIIO::TextureSystem::destroy(t); });
  for (const auto& f : files) {
    impl_->names.emplace_back(f);
    bool srgb = false;
    int channels = 3;
    if (!f.empty()) {
      const OIIO::ImageSpec* spec = impl_->system->imagespec(impl_->names.back());
      if (!spec) throw Error(f + ": cannot read texture: " + impl_->system->geterror());
      srgb = spec->format.basetype == OIIO::TypeDesc::UINT8;
      channels = std::min(3, spec->nchannels);
    }
    impl_->srgb.push_back(srgb);
    impl_->channels.push_back(channels);
  }
}

Textures::~Textures() { delete impl_; }

glm::vec3 Textures::lookup(int index, glm::vec2 uv) const {
  if (index < 0 || impl_->names[index].empty()) return glm::vec3(1.0f);
  OIIO::TextureOpt opt;
  opt.swrap = opt.twrap = OIIO::TextureOpt::WrapPeriodic;
  float rgb[3] = {1, 1, 1};
  const int n = impl_->channels[index];
  // OIIO's t runs down the image; uv's v runs up.
  impl_->system->texture(impl_->names[index], opt, uv.x, 1.0f - uv.y, 0, 0, 0, 0, n, rgb);
  if (n == 1) rgb[1] = rgb[2] = rgb[0];
  glm::vec3 c(rgb[0], rgb[1], rgb[2]);
  if (impl_->srgb[index]) c = {srgbToLinear(c.x), srgbToLinear(c.y), srgbToLinear(c.z)};
  return c;
}

}  // namespace prism

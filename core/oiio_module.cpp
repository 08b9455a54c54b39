// The only translation unit that includes OpenImageIO: built as libprism_oiio.so and loaded by
// core/oiio.cpp on first use (see oiio.h for why).
#include "core/oiio.h"

#include <OpenImageIO/imageio.h>
#include <OpenImageIO/texture.h>

namespace {

using prism::oiio::PlanarPixels;
using prism::oiio::TextureInfo;

// Opens the file and fills `out`'s size and channel names; null with `error` set where it cannot.
std::unique_ptr<OIIO::ImageInput> openWithHeader(const std::string& file, PlanarPixels& out, std::string& error) {
  auto in = OIIO::ImageInput::open(file);
  if (!in) {
    error = OIIO::geterror();
    return nullptr;
  }
  const OIIO::ImageSpec& spec = in->spec();
  out.width = spec.width;
  out.height = spec.height;
  out.channels.clear();
  for (int c = 0; c < spec.nchannels; ++c)
    out.channels.push_back(c < int(spec.channelnames.size()) ? spec.channelnames[c] : "C" + std::to_string(c));
  return in;
}

bool readHeader(const std::string& file, PlanarPixels& out, std::string& error) {
  return openWithHeader(file, out, error) != nullptr;
}

bool read(const std::string& file, PlanarPixels& out, std::string& error) {
  auto in = openWithHeader(file, out, error);
  if (!in) return false;
  const size_t n = out.channels.size(), npix = size_t(out.width) * size_t(out.height);
  std::vector<float> pixels(npix * n);
  if (!in->read_image(0, 0, 0, int(n), OIIO::TypeDesc::FLOAT, pixels.data())) {
    error = in->geterror();
    return false;
  }
  out.planes.assign(n, std::vector<float>(npix));
  for (size_t c = 0; c < n; ++c)
    for (size_t i = 0; i < npix; ++i) out.planes[c][i] = pixels[i * n + c];
  return true;
}

bool writeRgb8(const std::string& formatName, const std::string& path, int width, int height, const float* rgb,
               std::string& error) {
  auto out = OIIO::ImageOutput::create(formatName);
  if (!out) {
    error = "no image writer for this file type: " + OIIO::geterror();
    return false;
  }
  OIIO::ImageSpec spec(width, height, 3, OIIO::TypeDesc::UINT8);
  if (!out->open(path, spec) || !out->write_image(OIIO::TypeDesc::FLOAT, rgb) || !out->close()) {
    error = out->geterror();
    return false;
  }
  return true;
}

void* createTextureSystem() { return OIIO::TextureSystem::create(false); }

void destroyTextureSystem(void* system) { OIIO::TextureSystem::destroy(static_cast<OIIO::TextureSystem*>(system)); }

void* textureHandle(void* system, const std::string& file, TextureInfo& info, std::string& error) {
  auto* ts = static_cast<OIIO::TextureSystem*>(system);
  const OIIO::ustring name(file);
  const OIIO::ImageSpec* spec = ts->imagespec(name);
  if (!spec) {
    error = ts->geterror();
    return nullptr;
  }
  info.eightBit = spec->format.basetype == OIIO::TypeDesc::UINT8;
  info.channels = std::min(3, spec->nchannels);
  return ts->get_texture_handle(name);
}

void texture(void* system, void* handle, int channels, float s, float t, float* result) {
  auto* ts = static_cast<OIIO::TextureSystem*>(system);
  OIIO::TextureOpt opt;
  opt.swrap = opt.twrap = OIIO::TextureOpt::WrapPeriodic;
  ts->texture(static_cast<OIIO::TextureSystem::TextureHandle*>(handle), ts->get_perthread_info(), opt, s, t, 0, 0,
              0, 0, channels, result);
}

const prism::oiio::Api kApi = {prism::oiio::kApiVersion, readHeader, read, writeRgb8, createTextureSystem,
                               destroyTextureSystem, textureHandle, texture};

}  // namespace

extern "C" __attribute__((visibility("default"))) const prism::oiio::Api* prism_oiio_api() { return &kApi; }

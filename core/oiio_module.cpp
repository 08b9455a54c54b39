// The only translation unit that includes OpenImageIO: built as libprism_oiio.so and loaded by
// core/oiio.cpp on first use (see oiio.h for why).
#include "core/oiio.h"

#include "core/exr_header.h"

#include <OpenImageIO/imageio.h>
#include <OpenImageIO/texture.h>

#include <algorithm>

namespace {

using prism::oiio::PlanarPixels;
using prism::oiio::TextureInfo;

// OpenImageIO reads EXR files (whatever their name) through OpenEXR, which trusts the sizes in
// the header; the same check as core/image_io's.
bool exrHeaderIsSound(const std::string& file, std::string& error) {
  const std::string problem = prism::exrHeaderProblem(file);
  if (!problem.empty()) error = "damaged EXR header: " + problem;
  return problem.empty();
}

// Opens the file and fills `out`'s size and channel names; null with `error` set where it cannot.
std::unique_ptr<OIIO::ImageInput> openWithHeader(const std::string& file, PlanarPixels& out, std::string& error) {
  if (!exrHeaderIsSound(file, error)) return nullptr;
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
  if (!exrHeaderIsSound(file, error)) return nullptr;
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

bool texture(void* system, void* handle, int channels, float s, float t, float* result) {
  auto* ts = static_cast<OIIO::TextureSystem*>(system);
  OIIO::TextureOpt opt;
  opt.swrap = opt.twrap = OIIO::TextureOpt::WrapPeriodic;
  return ts->texture(static_cast<OIIO::TextureSystem::TextureHandle*>(handle), ts->get_perthread_info(), opt, s, t,
                     0, 0, 0, 0, channels, result);
}

std::string textureError(void* system) {
  std::string e = static_cast<OIIO::TextureSystem*>(system)->geterror();
  return e.empty() ? "the texture system could not read it" : e;
}

bool decodeAll(const std::string& file, std::string& error) {
  if (!exrHeaderIsSound(file, error)) return false;
  auto in = OIIO::ImageInput::open(file);
  if (!in) {
    error = OIIO::geterror();
    return false;
  }
  auto fail = [&] {
    error = in->geterror();
    if (error.empty()) error = "cannot decode its pixels";
    return false;
  };
  for (int level = 0; level == 0 || in->seek_subimage(0, level); ++level) {
    const OIIO::ImageSpec spec = in->spec();
    const int nc = spec.nchannels, x0 = spec.x, x1 = spec.x + spec.width, y1 = spec.y + spec.height;
    // Tiled files are read a row of tiles at a time, others 64 scanlines at a time.
    const int band = spec.tile_width > 0 ? std::max(1, spec.tile_height) : 64;
    std::vector<float> buffer(size_t(spec.width) * size_t(band) * size_t(nc));
    for (int y = spec.y; y < y1; y += band) {
      const int yend = std::min(y + band, y1);
      const bool ok = spec.tile_width > 0
                          ? in->read_tiles(0, level, x0, x1, y, yend, spec.z, spec.z + 1, 0, nc, OIIO::TypeDesc::FLOAT,
                                           buffer.data())
                          : in->read_scanlines(0, level, y, yend, spec.z, 0, nc, OIIO::TypeDesc::FLOAT, buffer.data());
      if (!ok) return fail();
    }
  }
  return true;
}

const prism::oiio::Api kApi = {prism::oiio::kApiVersion, readHeader,   read,    writeRgb8,    createTextureSystem,
                               destroyTextureSystem,     textureHandle, texture, textureError, decodeAll};

}  // namespace

extern "C" __attribute__((visibility("default"))) const prism::oiio::Api* prism_oiio_api() { return &kApi; }

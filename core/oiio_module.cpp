// The only translation unit that includes OpenImageIO: built as libprism_oiio.so and loaded by
// core/oiio.cpp on first use (see oiio.h for why).
#include "core/oiio.h"

#include "core/exr_header.h"

#include <OpenImageIO/filter.h>
#include <OpenImageIO/imagebuf.h>
#include <OpenImageIO/imagebufalgo.h>
#include <OpenImageIO/imageio.h>
#include <OpenImageIO/texture.h>

#include <Imath/ImathMatrix.h>

#include <algorithm>
#include <exception>

namespace {

using prism::oiio::Algorithm;
using prism::oiio::PixelsView;
using prism::oiio::PlanarPixels;
using prism::oiio::TextureInfo;
using prism::oiio::Window;
using prism::oiio::WindowedPixels;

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

OIIO::ROI roiOf(const Window& w) { return OIIO::ROI(w.x, w.x + w.width, w.y, w.y + w.height); }

// The ImageBuf the input is: its data window and full (display) window, its channels interleaved.
OIIO::ImageBuf bufferOf(const PixelsView& in) {
  const int nc = int(in.channels.size());
  OIIO::ImageSpec spec(in.data.width, in.data.height, nc, OIIO::TypeDesc::FLOAT);
  spec.x = in.data.x;
  spec.y = in.data.y;
  spec.full_x = in.display.x;
  spec.full_y = in.display.y;
  spec.full_width = in.display.width;
  spec.full_height = in.display.height;
  spec.channelnames = in.channels;
  // Only premult and unpremult look at it; ImageSpec would otherwise guess from the names.
  spec.alpha_channel = in.alphaChannel;
  spec.z_channel = -1;
  OIIO::ImageBuf buf(spec);
  float* p = static_cast<float*>(buf.localpixels());
  const size_t npix = size_t(in.data.width) * size_t(in.data.height);
  for (size_t c = 0; c < size_t(nc); ++c)
    for (size_t i = 0; i < npix; ++i) p[i * nc + c] = in.planes[c][i];
  return buf;
}

bool planesOf(const OIIO::ImageBuf& buf, WindowedPixels& out, std::string& error) {
  const OIIO::ImageSpec& spec = buf.spec();
  out.data = {spec.x, spec.y, spec.width, spec.height};
  out.display = {spec.full_x, spec.full_y, spec.full_width, spec.full_height};
  out.channels = spec.channelnames;
  const size_t nc = size_t(spec.nchannels), npix = size_t(spec.width) * size_t(spec.height);
  std::vector<float> pixels(npix * nc);
  if (!buf.get_pixels(buf.roi(), OIIO::TypeDesc::FLOAT, pixels.data())) {
    error = buf.geterror();
    return false;
  }
  out.planes.assign(nc, std::vector<float>(npix));
  for (size_t c = 0; c < nc; ++c)
    for (size_t i = 0; i < npix; ++i) out.planes[c][i] = pixels[i * nc + c];
  return true;
}

double numberOr(const Algorithm& a, const std::string& key, double fallback) {
  auto it = a.numbers.find(key);
  return it == a.numbers.end() ? fallback : it->second;
}

std::string stringOr(const Algorithm& a, const std::string& key, const std::string& fallback = {}) {
  auto it = a.strings.find(key);
  return it == a.strings.end() ? fallback : it->second;
}

// Each operation is the call oiiotool makes for its command, so a node equals the command.
bool runOne(const Algorithm& a, const OIIO::ImageBuf& src, OIIO::ImageBuf& dst,
            std::map<std::string, double>& counters, std::string& error) {
  namespace IBA = OIIO::ImageBufAlgo;
  const int nt = a.threads;
  const std::string filter = stringOr(a, "filter");
  if (a.name == "blur") {
    OIIO::ImageBuf kernel = IBA::make_kernel("gaussian", float(numberOr(a, "width", 1)), float(numberOr(a, "height", 1)));
    if (kernel.has_error()) {
      error = kernel.geterror();
      return false;
    }
    return IBA::convolve(dst, src, kernel, true, {}, nt);
  }
  if (a.name == "median")
    return IBA::median_filter(dst, src, int(numberOr(a, "width", 3)), int(numberOr(a, "height", 3)), {}, nt);
  if (a.name == "fixnan") {
    const std::string mode = stringOr(a, "mode", "box3");
    int fixed = 0;
    const bool ok = IBA::fixNonFinite(dst, src, mode == "black" ? IBA::NONFINITE_BLACK : IBA::NONFINITE_BOX3,
                                      &fixed, {}, nt);
    counters["pixels_fixed"] = fixed;
    return ok;
  }
  if (a.name == "premult") return IBA::premult(dst, src, {}, nt);
  if (a.name == "unpremult") return IBA::unpremult(dst, src, {}, nt);
  if (a.name == "crop") return IBA::crop(dst, src, roiOf(a.box), nt);
  if (a.name == "resize") {
    // As oiiotool --resize: the destination's windows are set first, then filled.
    OIIO::ImageSpec spec = src.spec();
    spec.x = a.box.x;
    spec.y = a.box.y;
    spec.width = a.box.width;
    spec.height = a.box.height;
    spec.full_x = a.display.x;
    spec.full_y = a.display.y;
    spec.full_width = a.display.width;
    spec.full_height = a.display.height;
    dst.reset(spec);
    return IBA::resize(dst, src, filter, 0.0f, dst.roi(), nt);
  }
  if (a.name == "fit") {
    // As oiiotool --fit: the destination starts as the format, and fit() places the image in it.
    OIIO::ImageSpec spec = src.spec();
    spec.x = spec.full_x = a.display.x;
    spec.y = spec.full_y = a.display.y;
    spec.width = spec.full_width = a.display.width;
    spec.height = spec.full_height = a.display.height;
    dst.reset(spec);
    return IBA::fit(dst, src, filter, 0.0f, stringOr(a, "fillmode", "letterbox"), numberOr(a, "exact", 0) != 0,
                    {}, nt);
  }
  if (a.name == "warp") {
    if (a.matrix.size() != 9) {
      error = "internal: warp needs 9 matrix values";
      return false;
    }
    Imath::M33f M;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) M[r][c] = a.matrix[size_t(r * 3 + c)];
    return IBA::warp(dst, src, M, filter, 0.0f, false, OIIO::ImageBuf::WrapBlack, {}, nt);
  }
  error = "internal: no image algorithm '" + a.name + "'";
  return false;
}

bool runAlgorithm(const Algorithm& a, const PixelsView& in, WindowedPixels& out, std::map<std::string, double>& counters,
                  std::string& error) {
  try {
    if (in.channels.size() != in.planes.size() || in.channels.empty()) {
      error = "internal: an algorithm needs one plane per channel and at least one channel";
      return false;
    }
    const OIIO::ImageBuf src = bufferOf(in);
    OIIO::ImageBuf dst;
    if (!runOne(a, src, dst, counters, error)) {
      if (error.empty()) error = dst.geterror();
      if (error.empty()) error = "ImageBufAlgo could not run " + a.name;
      return false;
    }
    return planesOf(dst, out, error);
  } catch (const std::exception& e) {
    error = e.what();
    return false;
  }
}

std::vector<std::string> filterNames() {
  std::vector<std::string> names;
  for (int i = 0; i < OIIO::Filter2D::num_filters(); ++i) names.push_back(OIIO::Filter2D::get_filterdesc(i).name);
  return names;
}

const prism::oiio::Api kApi = {prism::oiio::kApiVersion, readHeader,   read,    writeRgb8,    createTextureSystem,
                               destroyTextureSystem,     textureHandle, texture, textureError, decodeAll,
                               runAlgorithm,             filterNames};

}  // namespace

extern "C" __attribute__((visibility("default"))) const prism::oiio::Api* prism_oiio_api() { return &kApi; }

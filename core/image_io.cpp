#include "core/image_io.h"

#include "core/color.h"
#include "core/error.h"
#include "core/exr_header.h"
#include "core/files.h"
#include "core/header_keys.h"
#include "core/memory.h"
#include "core/oiio.h"
#include "core/output_path.h"
#include "core/plane.h"

#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfFloatAttribute.h>
#include <OpenEXR/ImfFrameBuffer.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfInputFile.h>
#include <OpenEXR/ImfMatrixAttribute.h>
#include <OpenEXR/ImfName.h>
#include <OpenEXR/ImfOutputFile.h>
#include <OpenEXR/ImfStandardAttributes.h>
#include <OpenEXR/ImfThreading.h>
#include <OpenEXR/ImfVecAttribute.h>
#include <OpenEXR/openexr.h>
#include <Imath/half.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/info.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <mutex>
#include <set>

namespace fs = std::filesystem;

namespace prism {

static_assert(kMaxExrChannelName == size_t(Imf::Name::MAX_LENGTH), "OpenEXR's name limit changed");

namespace {

void initExrThreads() {
  static std::once_flag once;
  std::call_once(once, [] { Imf::setGlobalThreadCount(std::max(1, tbb::info::default_concurrency())); });
}

Imf::Compression parseCompression(const std::string& name, const std::string& file) {
  static const std::pair<const char*, Imf::Compression> table[] = {
      {"none", Imf::NO_COMPRESSION},   {"rle", Imf::RLE_COMPRESSION},
      {"zips", Imf::ZIPS_COMPRESSION}, {"zip", Imf::ZIP_COMPRESSION},
      {"piz", Imf::PIZ_COMPRESSION},   {"pxr24", Imf::PXR24_COMPRESSION},
      {"b44", Imf::B44_COMPRESSION},   {"b44a", Imf::B44A_COMPRESSION},
      {"dwaa", Imf::DWAA_COMPRESSION}, {"dwab", Imf::DWAB_COMPRESSION}};
  for (const auto& [n, c] : table)
    if (name == n) return c;
  throw Error(file + ": unknown EXR compression '" + name +
              "', expected none, rle, zips, zip, piz, pxr24, b44, b44a, dwaa or dwab");
}

Imath::M44f toImath(const glm::mat4& m) {
  // glm's column-major storage of a column-vector matrix is the same sequence of floats as
  // Imath's row-major storage of the row-vector matrix OpenEXR's attributes use.
  Imath::M44f r;
  std::memcpy(&r.x[0][0], &m[0][0], sizeof(float) * 16);
  return r;
}

Imath::V3f toImath(const glm::vec3& v) { return {v.x, v.y, v.z}; }
glm::vec3 toGlm(const Imath::V3f& v) { return {v.x, v.y, v.z}; }

void addCameraAttributes(Imf::Header& h, const Camera& c) {
  Imf::addWorldToCamera(h, toImath(c.worldToCamera()));
  Imf::addWorldToNDC(h, toImath(c.worldToNDC()));
  Imf::addFocus(h, c.effectiveFocusDistance());
  h.insert(header::kCameraPosition, Imf::V3fAttribute(toImath(c.position)));
  h.insert(header::kCameraTarget, Imf::V3fAttribute(toImath(c.target)));
  h.insert(header::kCameraUp, Imf::V3fAttribute(toImath(c.up)));
  h.insert(header::kFovY, Imf::FloatAttribute(c.fovY));
  h.insert(header::kNear, Imf::FloatAttribute(c.near));
  h.insert(header::kFar, Imf::FloatAttribute(c.far));
  h.insert(header::kFocalLength, Imf::FloatAttribute(c.focalLengthMm()));
  h.insert(header::kApertureRadius, Imf::FloatAttribute(c.apertureRadius));
  h.insert(header::kFocusDistance, Imf::FloatAttribute(c.focusDistance));
}

template <class A>
const A* attr(const Imf::Header& h, const char* name) {
  return h.findTypedAttribute<A>(name);
}

std::optional<Camera> readCameraAttributes(const Imf::Header& h, int width, int height) {
  auto pos = attr<Imf::V3fAttribute>(h, header::kCameraPosition);
  auto tgt = attr<Imf::V3fAttribute>(h, header::kCameraTarget);
  auto up = attr<Imf::V3fAttribute>(h, header::kCameraUp);
  auto fov = attr<Imf::FloatAttribute>(h, header::kFovY);
  auto nr = attr<Imf::FloatAttribute>(h, header::kNear);
  auto fr = attr<Imf::FloatAttribute>(h, header::kFar);
  if (!pos || !tgt || !up || !fov || !nr || !fr) return std::nullopt;
  Camera c;
  c.position = toGlm(pos->value());
  c.target = toGlm(tgt->value());
  c.up = toGlm(up->value());
  c.fovY = fov->value();
  c.near = nr->value();
  c.far = fr->value();
  c.width = width;
  c.height = height;
  if (auto a = attr<Imf::FloatAttribute>(h, header::kApertureRadius)) c.apertureRadius = a->value();
  if (auto f = attr<Imf::FloatAttribute>(h, header::kFocusDistance)) c.focusDistance = f->value();
  return c;
}

// Writes through `writer` to a temporary sibling of `file` (core/output_path.h), then renames it
// over `file`, or over the regular file `file` links to.
template <class Writer>
void writeAtomically(const std::string& file, Writer&& writer) {
  // Resolved and checked before any folder is made, so a refused output creates nothing.
  const std::string target = outputTarget(file);
  ensureParentDirectory(target);
  removeStaleTemporaries(target);
  const fs::path tmp = temporaryPathFor(target);
  std::error_code ec;
  // Whatever is at our own temporary name is a leftover; a link there must not be written through.
  fs::remove(tmp, ec);
  try {
    writer(tmp.string());
    // The write may have taken a while: the output must still be something we may replace.
    if (const std::string problem = outputPathProblem(target); !problem.empty()) throw Error(file + ": " + problem);
    fs::rename(tmp, target, ec);
    if (ec) throw Error(file + ": cannot move the written file into place: " + ec.message());
  } catch (...) {
    fs::remove(tmp, ec);
    throw;
  }
}

// Canonical order of channels within a layer; unknown names keep their (alphabetical) order after.
int channelRank(const std::string& c) {
  static const char* const order[] = {"R", "G", "B", "A", "X", "Y", "Z"};
  for (int i = 0; i < 7; ++i)
    if (c == order[i]) return i;
  return 7;
}

// Decodes the channels `names` of a scanline EXR of float channels into `planes` through the
// OpenEXRCore chunk API, chunks in parallel on TBB. Imf::InputFile's path copies every value out
// of its line buffer through a per-value Xdr call; Core unpacks straight into the planes, and a
// six-layer 1080p zip read took ~0.35 s of CPU this way against ~0.65 s (the rest is zlib).
// Returns false, having read nothing, for files it does not cover: tiled, other pixel types, and
// compressions OpenEXRCore 3.1.5 does not decode right. It answers DWAA and DWAB with "Feature not
// yet implemented", and gives the float channels of a B44 or B44A file back wrong, without an
// error (values off by up to 98 times in tests/test_exr_files.cpp, where Imf gives every bit).
bool readExrChunks(const std::string& file, const Imf::Header& h, const std::vector<std::string>& names,
                   const std::vector<std::shared_ptr<std::vector<float>>>& planes) {
  if (h.hasTileDescription()) return false;
  switch (h.compression()) {
    case Imf::DWAA_COMPRESSION: case Imf::DWAB_COMPRESSION: case Imf::B44_COMPRESSION: case Imf::B44A_COMPRESSION:
      return false;
    default:
      break;
  }
  for (const auto& n : names)
    if (h.channels().findChannel(n)->type != Imf::FLOAT) return false;
  auto check = [&](exr_result_t r, const char* what) {
    if (r != EXR_ERR_SUCCESS) throw Error(file + ": cannot read EXR: " + what + ": " + exr_get_default_error_message(r));
  };
  struct Context {
    exr_context_t ctx = nullptr;
    ~Context() { exr_finish(&ctx); }
  } c;
  exr_context_initializer_t init = EXR_DEFAULT_CONTEXT_INITIALIZER;
  init.error_handler_fn = [](exr_const_context_t, exr_result_t, const char*) {};  // reported by `check`
  check(exr_start_read(&c.ctx, file.c_str(), &init), "open");
  exr_storage_t storage;
  check(exr_get_storage(c.ctx, 0, &storage), "storage");
  if (storage != EXR_STORAGE_SCANLINE) return false;
  exr_attr_box2i_t dw;
  int32_t chunks = 0, linesPerChunk = 0;
  check(exr_get_data_window(c.ctx, 0, &dw), "data window");
  check(exr_get_chunk_count(c.ctx, 0, &chunks), "chunk count");
  check(exr_get_scanlines_per_chunk(c.ctx, 0, &linesPerChunk), "scanlines per chunk");
  const size_t w = size_t(dw.max.x - dw.min.x + 1);
  std::map<std::string, float*> target;
  for (size_t i = 0; i < names.size(); ++i) target[names[i]] = planes[i]->data();
  // One pipeline per thread, updated chunk by chunk, so its buffers are allocated once: freeing
  // and reallocating them per chunk faulted in ~75k fresh pages per file.
  struct Pipeline {
    exr_const_context_t ctx = nullptr;
    exr_decode_pipeline_t dec = EXR_DECODE_PIPELINE_INITIALIZER;
    bool started = false;
    ~Pipeline() {
      if (started) exr_decoding_destroy(ctx, &dec);
    }
  };
  tbb::enumerable_thread_specific<Pipeline> pipelines;
  tbb::parallel_for(0, chunks, [&](int chunk) {
    Pipeline& p = pipelines.local();
    exr_chunk_info_t info;
    check(exr_read_scanline_chunk_info(c.ctx, 0, dw.min.y + chunk * linesPerChunk, &info), "chunk table");
    if (!p.started) {
      p.ctx = c.ctx;
      check(exr_decoding_initialize(c.ctx, 0, &info, &p.dec), "decoder");
      p.started = true;
    } else {
      check(exr_decoding_update(c.ctx, 0, &info, &p.dec), "decoder");
    }
    for (int16_t k = 0; k < p.dec.channel_count; ++k) {
      exr_coding_channel_info_t& ch = p.dec.channels[k];
      auto t = target.find(ch.channel_name);
      ch.decode_to_ptr = t == target.end() ? nullptr
                                           : reinterpret_cast<uint8_t*>(t->second + size_t(info.start_y - dw.min.y) * w);
      ch.user_pixel_stride = sizeof(float);
      ch.user_line_stride = int32_t(w * sizeof(float));
      ch.user_bytes_per_element = sizeof(float);
      ch.user_data_type = EXR_PIXEL_FLOAT;
    }
    check(exr_decoding_choose_default_routines(c.ctx, 0, &p.dec), "decoder");
    check(exr_decoding_run(c.ctx, 0, &p.dec), "decode");
  });
  return true;
}

}  // namespace

bool isExrPath(const std::string& file) {
  std::string ext = fs::path(file).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
  return ext == ".exr";
}

void ensureParentDirectory(const std::string& file) {
  fs::path parent = fs::path(file).parent_path();
  if (parent.empty()) return;
  std::error_code ec;
  fs::create_directories(parent, ec);
  if (ec) throw Error(file + ": cannot create folder " + parent.string() + ": " + ec.message());
}

void checkExrHeader(const std::string& file) {
  if (const std::string problem = exrHeaderProblem(file); !problem.empty())
    throw Error(file + ": damaged EXR header: " + problem);
}

namespace {
void sortChannelsCanonically(std::vector<std::string>& names) {
  // OpenEXR stores channels sorted by name (A B G R); put each layer back in R G B A order.
  std::stable_sort(names.begin(), names.end(), [](const std::string& x, const std::string& y) {
    auto [lx, cx] = splitChannelName(x);
    auto [ly, cy] = splitChannelName(y);
    if (lx != ly) return lx < ly;
    return channelRank(cx) < channelRank(cy);
  });
}
}  // namespace

ImageHeader readImageHeader(const std::string& file) {
  requireInputFile(file);
  ImageHeader header;
  if (isExrPath(file)) {
    checkExrHeader(file);  // other names: OpenImageIO's module checks
    try {
      Imf::InputFile in(file.c_str());
      const Imath::Box2i dw = in.header().dataWindow();
      header.width = dw.max.x - dw.min.x + 1;
      header.height = dw.max.y - dw.min.y + 1;
      for (auto it = in.header().channels().begin(); it != in.header().channels().end(); ++it)
        header.channels.push_back(it.name());
    } catch (const std::exception& e) {
      throw Error(file + ": cannot read EXR: " + e.what());
    }
    sortChannelsCanonically(header.channels);
    return header;
  }
  oiio::PlanarPixels pixels;
  std::string error;
  if (!oiio::api().readHeader(file, pixels, error)) throw Error(file + ": cannot read image: " + error);
  header.width = pixels.width;
  header.height = pixels.height;
  header.channels = std::move(pixels.channels);
  return header;
}

Image readExr(const std::string& file, const std::function<bool(const std::string&)>& wanted) {
  initExrThreads();
  requireInputFile(file);
  checkExrHeader(file);
  try {
    Imf::InputFile in(file.c_str());
    const Imf::Header& h = in.header();
    const Imath::Box2i dw = h.dataWindow();
    const int w = dw.max.x - dw.min.x + 1, hgt = dw.max.y - dw.min.y + 1;
    Image image(w, hgt);
    std::vector<std::string> names;
    for (auto it = h.channels().begin(); it != h.channels().end(); ++it) {
      if (wanted && !wanted(it.name())) continue;
      if (it.channel().xSampling != 1 || it.channel().ySampling != 1)
        throw Error(file + ": channel '" + it.name() + "' is subsampled, which prism does not read");
      names.push_back(it.name());
    }
    sortChannelsCanonically(names);
    checkMemory(planeBytes(names.size(), uint64_t(w), uint64_t(hgt)), file,
                "decoding " + std::to_string(names.size()) + " channels of " + std::to_string(w) + "x" +
                    std::to_string(hgt));
    // Mapped in parallel, before decoding: see core/plane.h for why this is worth a step.
    const auto buffers = newPlanes(names.size(), image.pixelCount());
    Imf::FrameBuffer fb;
    for (size_t i = 0; i < names.size(); ++i) {
      const std::string& name = names[i];
      const auto& buf = buffers[i];
      char* base = reinterpret_cast<char*>(buf->data()) -
                   (ptrdiff_t(dw.min.x) + ptrdiff_t(dw.min.y) * w) * ptrdiff_t(sizeof(float));
      fb.insert(name, Imf::Slice(Imf::FLOAT, base, sizeof(float), sizeof(float) * size_t(w)));
    }
    if (!readExrChunks(file, h, names, buffers)) {
      in.setFrameBuffer(fb);
      in.readPixels(dw.min.y, dw.max.y);
    }
    for (size_t i = 0; i < names.size(); ++i) image.addChannel(names[i], ChannelData(buffers[i]));
    image.camera = readCameraAttributes(h, w, hgt);
    for (auto it = h.begin(); it != h.end(); ++it)
      if (auto s = dynamic_cast<const Imf::StringAttribute*>(&it.attribute()))
        if (std::string(it.name()).rfind(header::kPrefix, 0) == 0) image.attributes[it.name()] = s->value();
    return image;
  } catch (const Error&) {
    throw;
  } catch (const std::exception& e) {
    throw Error(file + ": cannot read EXR: " + e.what());
  }
}

void checkExrWriteOptions(const ExrWriteOptions& options, const std::string& file) {
  parseCompression(options.compression, file);
}

void writeExr(const Image& image, const std::string& file, const ExrWriteOptions& options) {
  initExrThreads();
  if (image.empty()) throw Error(file + ": nothing to write: the image has no channels");
  std::set<std::string> names;
  for (const auto& c : image.channels()) {
    if (c.name.size() > kMaxExrChannelName)
      throw Error(file + ": cannot write EXR: channel name \"" + c.name.substr(0, 60) + "...\" is " +
                  std::to_string(c.name.size()) + " bytes, and OpenEXR stores at most " +
                  std::to_string(kMaxExrChannelName));
    if (!names.insert(c.name).second)
      throw Error(file + ": cannot write EXR: two channels are named \"" + c.name + "\"");
  }
  const Imf::Compression compression = parseCompression(options.compression, file);
  const int w = image.width(), h = image.height();
  writeAtomically(file, [&](const std::string& tmp) {
    try {
      Imf::Header header(w, h);
      header.compression() = compression;
      if (image.camera) addCameraAttributes(header, *image.camera);
      for (const auto& [name, value] : image.attributes) header.insert(name, Imf::StringAttribute(value));
      const Imf::PixelType type = options.pixelType == PixelType::Half ? Imf::HALF : Imf::FLOAT;
      std::vector<std::vector<half>> halves;
      Imf::FrameBuffer fb;
      for (const auto& c : image.channels()) {
        header.channels().insert(c.name, Imf::Channel(type));
        if (type == Imf::HALF) {
          halves.emplace_back(c.data->begin(), c.data->end());
          fb.insert(c.name, Imf::Slice(Imf::HALF, reinterpret_cast<char*>(halves.back().data()),
                                       sizeof(half), sizeof(half) * size_t(w)));
        } else {
          // OpenEXR's Slice takes a non-const pointer but only reads through it when writing.
          char* base = reinterpret_cast<char*>(const_cast<float*>(c.data->data()));
          fb.insert(c.name, Imf::Slice(Imf::FLOAT, base, sizeof(float), sizeof(float) * size_t(w)));
        }
      }
      Imf::OutputFile out(tmp.c_str(), header);
      out.setFrameBuffer(fb);
      out.writePixels(h);
    } catch (const std::exception& e) {
      throw Error(file + ": cannot write EXR: " + e.what());
    }
  });
}

Image readImage(const std::string& file) {
  if (isExrPath(file)) return readExr(file);
  requireInputFile(file);
  oiio::PlanarPixels pixels;
  std::string error;
  if (!oiio::api().readHeader(file, pixels, error)) throw Error(file + ": cannot read image: " + error);
  // OpenImageIO decodes interleaved, then the values are copied into planes: twice the channels.
  checkMemory(planeBytes(2 * pixels.channels.size(), uint64_t(pixels.width), uint64_t(pixels.height)), file,
              "decoding " + std::to_string(pixels.channels.size()) + " channels of " + std::to_string(pixels.width) +
                  "x" + std::to_string(pixels.height));
  pixels = {};
  if (!oiio::api().read(file, pixels, error)) throw Error(file + ": cannot read image: " + error);
  Image image(pixels.width, pixels.height);
  for (size_t c = 0; c < pixels.channels.size(); ++c) image.addChannel(pixels.channels[c], std::move(pixels.planes[c]));
  return image;
}

void writeDisplayImage(const Image& image, const std::string& file) {
  const Channel* r = image.find("R");
  const Channel* g = image.find("G");
  const Channel* b = image.find("B");
  if (!r || !g || !b) throw Error(file + ": a display image needs R, G and B channels");
  const size_t n = image.pixelCount();
  std::vector<float> rgb(n * 3);
  for (size_t i = 0; i < n; ++i) {
    rgb[i * 3 + 0] = (*r->data)[i];
    rgb[i * 3 + 1] = (*g->data)[i];
    rgb[i * 3 + 2] = (*b->data)[i];
  }
  applyDisplayTransform(rgb.data(), image.width(), image.height());
  const oiio::Api& api = oiio::api();
  writeAtomically(file, [&](const std::string& tmp) {
    std::string error;
    if (!api.writeRgb8(file, tmp, image.width(), image.height(), rgb.data(), error))
      throw Error(file + ": cannot write image: " + error);
  });
}

}  // namespace prism

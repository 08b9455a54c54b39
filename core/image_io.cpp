#include "core/image_io.h"

#include "core/camera.h"
#include "core/color.h"
#include "core/error.h"
#include "core/exr_header.h"
#include "core/exr_zip.h"
#include "core/files.h"
#include "core/header_keys.h"
#include "core/json_reader.h"
#include "core/memory.h"
#include "core/oiio.h"
#include "core/output_path.h"
#include "core/plane.h"

#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfDeepFrameBuffer.h>
#include <OpenEXR/ImfDeepScanLineInputPart.h>
#include <OpenEXR/ImfDeepTiledInputPart.h>
#include <OpenEXR/ImfFloatAttribute.h>
#include <OpenEXR/ImfFrameBuffer.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfInputPart.h>
#include <OpenEXR/ImfMatrixAttribute.h>
#include <OpenEXR/ImfMultiPartInputFile.h>
#include <OpenEXR/ImfMultiPartOutputFile.h>
#include <OpenEXR/ImfName.h>
#include <OpenEXR/ImfOutputFile.h>
#include <OpenEXR/ImfOutputPart.h>
#include <OpenEXR/ImfPartType.h>
#include <OpenEXR/ImfStandardAttributes.h>
#include <OpenEXR/ImfStringAttribute.h>
#include <OpenEXR/ImfThreading.h>
#include <OpenEXR/ImfVecAttribute.h>
#include <OpenEXR/openexr.h>
#include <Imath/half.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/info.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_pipeline.h>

#include <algorithm>
#include <cstring>
#include <numeric>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <set>

namespace fs = std::filesystem;

namespace prism {

static_assert(kMaxExrChannelName == size_t(Imf::Name::MAX_LENGTH), "OpenEXR's name limit changed");

const char* const kBeautyPartNames[2] = {"rgba", "beauty"};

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
  // The film back that makes the stored focal length this field of view's: a Blender camera's
  // real lens. prism's own renders store the 24 mm one, which round-off alone would move.
  if (auto f = attr<Imf::FloatAttribute>(h, header::kFocalLength); f && f->value() > 0 && std::isfinite(f->value())) {
    const float film = 2.0f * f->value() * c.tanHalfFov();
    if (std::fabs(film - Camera::kFilmHeightMm) > 1e-4f * Camera::kFilmHeightMm) c.filmHeightMm = film;
  }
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

// An OpenEXRCore context, finished when it goes out of scope (whatever threw meanwhile).
struct ExrCoreContext {
  exr_context_t ctx = nullptr;
  ExrCoreContext() = default;
  ExrCoreContext(const ExrCoreContext&) = delete;
  ExrCoreContext& operator=(const ExrCoreContext&) = delete;
  ~ExrCoreContext() {
    if (ctx) exr_finish(&ctx);
  }
};

// Decodes the channels `names` of a scanline EXR part of float channels into `planes` through the
// OpenEXRCore chunk API, chunks in parallel on TBB. Imf::InputFile's path copies every value out
// of its line buffer through a per-value Xdr call; Core unpacks straight into the planes, and a
// six-layer 1080p zip read took ~0.35 s of CPU this way against ~0.65 s (the rest is zlib).
// ZIP and ZIPS chunks are inflated by libdeflate (core/exr_zip.h) instead of Core's zlib; for them
// half and uint channels come this way too, converted to float by Core as Imf converts them.
// Returns false, having read nothing, for parts it does not cover: tiled, other pixel types, and
// compressions OpenEXRCore 3.1.5 does not decode right. It answers DWAA and DWAB with "Feature not
// yet implemented", and gives the float channels of a B44 or B44A file back wrong, without an
// error (values off by up to 98 times in tests/test_exr_files.cpp, where Imf gives every bit).
// Also false where Core will not open the file at all.
bool readExrChunks(const std::string& file, int part, const Imf::Header& h, const std::vector<std::string>& names,
                   const std::vector<std::shared_ptr<std::vector<float>>>& planes) {
  if (h.hasTileDescription()) return false;
  switch (h.compression()) {
    case Imf::DWAA_COMPRESSION: case Imf::DWAB_COMPRESSION: case Imf::B44_COMPRESSION: case Imf::B44A_COMPRESSION:
      return false;
    default:
      break;
  }
  const bool zip = h.compression() == Imf::ZIP_COMPRESSION || h.compression() == Imf::ZIPS_COMPRESSION;
  for (const auto& n : names)
    if (h.channels().findChannel(n)->type != Imf::FLOAT && !zip) return false;
  auto check = [&](exr_result_t r, const char* what) {
    if (r != EXR_ERR_SUCCESS) throw Error(file + ": cannot read EXR: " + what + ": " + exr_get_default_error_message(r));
  };
  ExrCoreContext c;
  exr_context_initializer_t init = EXR_DEFAULT_CONTEXT_INITIALIZER;
  init.error_handler_fn = [](exr_const_context_t, exr_result_t, const char*) {};  // reported by `check`
  // Core checks every part's header when it opens a file, and stricter than the C++ library: it
  // refuses a multi-part file with a deep part that Imf::MultiPartOutputFile wrote ("Missing
  // required attribute in part header"). The C++ library, which opened the file already, reads it.
  if (exr_start_read(&c.ctx, file.c_str(), &init) != EXR_ERR_SUCCESS) return false;
  exr_storage_t storage;
  check(exr_get_storage(c.ctx, part, &storage), "storage");
  if (storage != EXR_STORAGE_SCANLINE) return false;
  exr_attr_box2i_t dw;
  int32_t chunks = 0, linesPerChunk = 0;
  check(exr_get_data_window(c.ctx, part, &dw), "data window");
  // The planes are sized by the C++ library's reading of the header; Core decodes by its own. They
  // must agree, or Core's rows would land outside the planes (exr_header.cpp refuses the one way
  // known to part them, a data window given twice).
  const Imath::Box2i imf = h.dataWindow();
  if (dw.min.x != imf.min.x || dw.min.y != imf.min.y || dw.max.x != imf.max.x || dw.max.y != imf.max.y)
    throw Error(file + ": cannot read EXR: OpenEXR's two readers disagree on the data window of part " +
                std::to_string(part) + "; the header is damaged");
  check(exr_get_chunk_count(c.ctx, part, &chunks), "chunk count");
  check(exr_get_scanlines_per_chunk(c.ctx, part, &linesPerChunk), "scanlines per chunk");
  const size_t w = size_t(dw.max.x - dw.min.x + 1);
  std::map<std::string, float*> target;
  for (size_t i = 0; i < names.size(); ++i) target[names[i]] = planes[i]->data();
  // One pipeline per thread, updated chunk by chunk, so its buffers are allocated once: freeing
  // and reallocating them per chunk faulted in ~75k fresh pages per file.
  struct Pipeline {
    exr_const_context_t ctx = nullptr;
    int part = 0;
    exr_decode_pipeline_t dec = EXR_DECODE_PIPELINE_INITIALIZER;
    exrzip::Decoder inflater;
    bool started = false;
    ~Pipeline() {
      if (started) exr_decoding_destroy(ctx, &dec);
    }
  };
  tbb::enumerable_thread_specific<Pipeline> pipelines;
  tbb::parallel_for(0, chunks, [&](int chunk) {
    Pipeline& p = pipelines.local();
    exr_chunk_info_t info;
    check(exr_read_scanline_chunk_info(c.ctx, part, dw.min.y + chunk * linesPerChunk, &info), "chunk table");
    if (!p.started) {
      p.ctx = c.ctx;
      p.part = part;
      check(exr_decoding_initialize(c.ctx, part, &info, &p.dec), "decoder");
      p.started = true;
    } else {
      check(exr_decoding_update(c.ctx, part, &info, &p.dec), "decoder");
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
    check(exr_decoding_choose_default_routines(c.ctx, part, &p.dec), "decoder");
    if (zip) {
      p.dec.decoding_user_data = &p.inflater;
      p.dec.decompress_fn = [](exr_decode_pipeline_t* d) -> exr_result_t {
        auto* inflater = static_cast<exrzip::Decoder*>(d->decoding_user_data);
        return inflater->decode(static_cast<const uint8_t*>(d->packed_buffer), d->chunk.packed_size,
                                static_cast<uint8_t*>(d->unpacked_buffer), d->chunk.unpacked_size)
                   ? EXR_ERR_SUCCESS
                   : EXR_ERR_CORRUPT_CHUNK;
      };
    }
    check(exr_decoding_run(c.ctx, part, &p.dec), "decode");
  });
  return true;
}

// A part as the zip writer packs it.
struct ZipPart {
  Imath::Box2i dw;
  int linesPerChunk = 0, chunks = 0;
  bool half = false;
  std::vector<const float*> channels;  // in the file's (sorted) order
};

// Chunk `chunk` of `part` as EXR stores it before compression: line by line, each line the
// channels one after another, into the first bytes of `raw` (grown, never shrunk); returns how
// many. EXR's bytes are little-endian, as this machine's are.
size_t packChunk(const ZipPart& part, int chunk, std::vector<uint8_t>& raw) {
  const size_t w = size_t(part.dw.max.x - part.dw.min.x + 1);
  const int y0 = chunk * part.linesPerChunk;
  const int lines = std::min(part.linesPerChunk, part.dw.max.y - part.dw.min.y + 1 - y0);
  const size_t n = size_t(lines) * part.channels.size() * w * (part.half ? 2 : 4);
  if (raw.size() < n) raw.resize(n);
  uint8_t* at = raw.data();
  for (int y = y0; y < y0 + lines; ++y)
    for (const float* plane : part.channels) {
      const float* row = plane + size_t(y) * w;
      if (part.half) {
        for (size_t x = 0; x < w; ++x, at += 2) {
          const uint16_t bits = half(row[x]).bits();  // Imath's rounding, as Imf's HALF slices
          std::memcpy(at, &bits, 2);
        }
      } else {
        std::memcpy(at, row, w * 4);
        at += w * 4;
      }
    }
  return n;
}

// Writes scanline parts with ZIP or ZIPS compression through OpenEXRCore, each chunk packed and
// compressed here (core/exr_zip.h) on TBB and written in order, as Core requires. Imf's writer
// runs zlib on its own two-thread pool and so cannot use libdeflate; Core's encoding pipeline
// could take a compress routine, but it also writes each chunk as it finishes, and chunks must
// reach the file in order, so the packing is done here too. `headers` give the parts' windows,
// compression, channels (all of one pixel type, half or float) and the other attributes, which
// are copied across (those prism writes: strings, floats, 3-vectors, 4x4 matrices); `planes`
// give each part's channel values by the names in its header, at the data window's size.
void writeZipExr(const std::string& tmp, const std::string& file, const std::vector<Imf::Header>& headers,
                 const std::vector<std::vector<std::pair<std::string, const float*>>>& planes) {
  auto check = [&](exr_result_t r, const char* what) {
    if (r != EXR_ERR_SUCCESS) throw Error(file + ": cannot write EXR: " + what + ": " + exr_get_default_error_message(r));
  };
  ExrCoreContext c;
  exr_context_initializer_t init = EXR_DEFAULT_CONTEXT_INITIALIZER;
  init.error_handler_fn = [](exr_const_context_t, exr_result_t, const char*) {};  // reported by `check`
  check(exr_start_write(&c.ctx, tmp.c_str(), EXR_WRITE_FILE_DIRECTLY, &init), "open");
  // Names up to 255 bytes, as Imf writes them; the file's long-names flag is set only if one is
  // longer than 31.
  check(exr_set_longname_support(c.ctx, 1), "long names");
  std::vector<ZipPart> layout(headers.size());
  static const std::set<std::string> required = {"channels", "compression", "dataWindow", "displayWindow",
                                                 "lineOrder", "pixelAspectRatio", "screenWindowCenter",
                                                 "screenWindowWidth", "name", "type"};
  for (size_t p = 0; p < headers.size(); ++p) {
    const Imf::Header& h = headers[p];
    int idx = 0;
    check(exr_add_part(c.ctx, h.hasName() ? h.name().c_str() : nullptr, EXR_STORAGE_SCANLINE, &idx), "part");
    const Imath::Box2i& dw = h.dataWindow();
    const Imath::Box2i& disp = h.displayWindow();
    const exr_attr_box2i_t cdw{{dw.min.x, dw.min.y}, {dw.max.x, dw.max.y}};
    const exr_attr_box2i_t cdisp{{disp.min.x, disp.min.y}, {disp.max.x, disp.max.y}};
    const exr_attr_v2f_t center{h.screenWindowCenter().x, h.screenWindowCenter().y};
    check(exr_initialize_required_attr(c.ctx, idx, &cdisp, &cdw, h.pixelAspectRatio(), &center, h.screenWindowWidth(),
                                       EXR_LINEORDER_INCREASING_Y,
                                       h.compression() == Imf::ZIPS_COMPRESSION ? EXR_COMPRESSION_ZIPS
                                                                                : EXR_COMPRESSION_ZIP),
          "header");
    ZipPart& l = layout[p];
    l.dw = dw;
    for (auto ch = h.channels().begin(); ch != h.channels().end(); ++ch) {
      l.half = ch.channel().type == Imf::HALF;
      check(exr_add_channel(c.ctx, idx, ch.name(), l.half ? EXR_PIXEL_HALF : EXR_PIXEL_FLOAT,
                            ch.channel().pLinear ? EXR_PERCEPTUALLY_LINEAR : EXR_PERCEPTUALLY_LOGARITHMIC, 1, 1),
            "channel");
    }
    for (auto it = h.begin(); it != h.end(); ++it) {
      const char* name = it.name();
      if (required.count(name)) continue;
      const Imf::Attribute& a = it.attribute();
      if (auto s = dynamic_cast<const Imf::StringAttribute*>(&a)) {
        check(exr_attr_set_string(c.ctx, idx, name, s->value().c_str()), name);
      } else if (auto f = dynamic_cast<const Imf::FloatAttribute*>(&a)) {
        check(exr_attr_set_float(c.ctx, idx, name, f->value()), name);
      } else if (auto v = dynamic_cast<const Imf::V3fAttribute*>(&a)) {
        const exr_attr_v3f_t cv{v->value().x, v->value().y, v->value().z};
        check(exr_attr_set_v3f(c.ctx, idx, name, &cv), name);
      } else if (auto m = dynamic_cast<const Imf::M44fAttribute*>(&a)) {
        exr_attr_m44f_t cm;
        std::memcpy(cm.m, m->value().getValue(), sizeof(cm.m));
        check(exr_attr_set_m44f(c.ctx, idx, name, &cm), name);
      } else {
        throw Error(file + ": cannot write EXR: attribute '" + std::string(name) + "' of type " + a.typeName() +
                    " has no zip writer copy (internal error)");
      }
    }
    // The order Core stores the channels in is the order a chunk packs them in.
    const exr_attr_chlist_t* list = nullptr;
    check(exr_get_channels(c.ctx, idx, &list), "channels");
    for (int k = 0; k < list->num_channels; ++k) {
      const std::string n = list->entries[k].name.str;
      auto at = std::find_if(planes[p].begin(), planes[p].end(), [&](const auto& e) { return e.first == n; });
      if (at == planes[p].end()) throw Error(file + ": cannot write EXR: channel " + n + " has no data (internal error)");
      l.channels.push_back(at->second);
    }
  }
  check(exr_write_header(c.ctx), "header");
  // Known once the header is written: Core computes the chunk table then.
  for (size_t p = 0; p < layout.size(); ++p) {
    check(exr_get_scanlines_per_chunk(c.ctx, int(p), &layout[p].linesPerChunk), "scanlines per chunk");
    check(exr_get_chunk_count(c.ctx, int(p), &layout[p].chunks), "chunk count");
  }

  // Every chunk of every part, in file order; a token is one chunk in flight. Packing and
  // compression run on all cores, writing in order on one; buffers are pooled across chunks so
  // that a chunk maps no fresh memory.
  struct Item {
    int part = 0, chunk = 0;
    size_t size = 0;
    std::vector<uint8_t>* out = nullptr;
  };
  struct Worker {
    exrzip::Encoder encoder;
    std::vector<uint8_t> raw;
  };
  tbb::enumerable_thread_specific<Worker> workers;
  std::mutex poolMutex;
  std::vector<std::unique_ptr<std::vector<uint8_t>>> pool;
  std::vector<std::vector<uint8_t>*> idle;
  size_t part = 0;
  int chunk = 0;
  const size_t tokens = size_t(2 * std::max(1, tbb::info::default_concurrency()));
  tbb::parallel_pipeline(
      tokens,
      tbb::make_filter<void, Item>(tbb::filter_mode::serial_in_order,
                                   [&](tbb::flow_control& fc) -> Item {
                                     while (part < layout.size() && chunk >= layout[part].chunks) {
                                       ++part;
                                       chunk = 0;
                                     }
                                     if (part >= layout.size()) {
                                       fc.stop();
                                       return {};
                                     }
                                     Item item{int(part), chunk++};
                                     std::lock_guard<std::mutex> lock(poolMutex);
                                     if (idle.empty()) {
                                       pool.push_back(std::make_unique<std::vector<uint8_t>>());
                                       idle.push_back(pool.back().get());
                                     }
                                     item.out = idle.back();
                                     idle.pop_back();
                                     return item;
                                   }) &
          tbb::make_filter<Item, Item>(tbb::filter_mode::parallel,
                                       [&](Item item) -> Item {
                                         Worker& wk = workers.local();
                                         const size_t n = packChunk(layout[size_t(item.part)], item.chunk, wk.raw);
                                         item.size = wk.encoder.encode(wk.raw.data(), n, *item.out);
                                         return item;
                                       }) &
          tbb::make_filter<Item, void>(tbb::filter_mode::serial_in_order, [&](Item item) {
            const ZipPart& l = layout[size_t(item.part)];
            check(exr_write_scanline_chunk(c.ctx, item.part, l.dw.min.y + item.chunk * l.linesPerChunk,
                                           item.out->data(), item.size),
                  "chunk");
            std::lock_guard<std::mutex> lock(poolMutex);
            idle.push_back(item.out);
          }));
  exr_result_t r = exr_finish(&c.ctx);
  c.ctx = nullptr;
  check(r, "finish");
}

// The display window is the frame every preview, conform and reformat allocates, whatever the
// data window holds: a 641-byte file of 4x4 pixels in a 30000x30000 frame took 22 GB. Frames are
// held to the documented maximum, a render's resolution's.
void checkDisplayWindow(const Box& display, const std::string& file) {
  if (display.width() > kMaxResolution || display.height() > kMaxResolution)
    throw Error(file + ": the EXR's display window " + describeBox(display) + " is larger than " +
                std::to_string(kMaxResolution) + " a side, prism's largest frame");
}

bool isBeautyPartName(const std::string& name) {
  return std::find(std::begin(kBeautyPartNames), std::end(kBeautyPartNames), name) != std::end(kBeautyPartNames);
}

Box toBox(const Imath::Box2i& b) { return {b.min.x, b.min.y, b.max.x + 1, b.max.y + 1}; }

// A header's window as a Box, refused by name when empty or so far out that sizes and unions of
// windows would overflow an int (a damaged or hostile header; OpenEXR accepts any box).
Box toBox(const Imath::Box2i& b, const std::string& file, const char* what) {
  constexpr int kLimit = 1 << 30;
  const bool inRange = b.min.x >= -kLimit && b.min.y >= -kLimit && b.max.x < kLimit && b.max.y < kLimit;
  if (!inRange || b.min.x > b.max.x || b.min.y > b.max.y)
    throw Error(file + ": the EXR's " + what + " [" + std::to_string(b.min.x) + ", " + std::to_string(b.min.y) +
                "] - [" + std::to_string(b.max.x) + ", " + std::to_string(b.max.y) +
                "] is empty or beyond 2^30 pixels from the origin");
  return toBox(b);
}
Imath::Box2i toImath(const Box& b) { return {{b.x0, b.y0}, {b.x1 - 1, b.y1 - 1}}; }

// "part 'diffuse'" (a multi-part file's parts all have names; a single part may have none).
std::string partLabel(const Imf::Header& h, int part) {
  return "part " + (h.hasName() ? "'" + h.name() + "'" : std::to_string(part));
}

// One channel of the file as prism names it.
struct PartChannel {
  int part = 0;
  std::string stored;  // its name inside its part
  std::string name;    // prism's: layer.channel
};

// What the headers of every part say prism reads from the file, in canonical channel order.
struct ExrLayout {
  Imath::Box2i dataWindow;
  std::vector<PartChannel> channels;
  std::vector<bool> deep;  // per part
};

ExrLayout exrLayout(const std::string& file, const Imf::MultiPartInputFile& in, const ExrReadOptions& options) {
  ExrLayout layout;
  const int parts = in.parts();
  std::map<std::string, size_t> byName;
  for (int p = 0; p < parts; ++p) {
    const Imf::Header& h = in.header(p);
    if (p == 0) {
      layout.dataWindow = h.dataWindow();
    } else if (h.dataWindow() != layout.dataWindow) {
      throw Error(file + ": " + partLabel(h, p) + " has data window " + describeBox(toBox(h.dataWindow())) + " but " +
                  partLabel(in.header(0), 0) + " has " + describeBox(toBox(layout.dataWindow)) +
                  "; prism reads the parts of a file only when they share one data window");
    }
    const bool deep = h.hasType() && Imf::isDeepData(h.type());
    layout.deep.push_back(deep);
    if (deep) {
      const std::string what = (parts > 1 ? partLabel(h, p) : std::string("the file")) + " is deep (" + h.type() + ")";
      if (options.deep == DeepMode::Refuse)
        throw DeepExrError(file + ": " + what + ", and prism reads deep images only flattened: set deep: \"flatten\" "
                                             "to composite each pixel's samples front to back");
      for (const char* needed : {"A", "Z"})
        if (!h.channels().findChannel(needed))
          throw DeepExrError(file + ": " + what + " but has no " + needed + " channel, which flattening needs (" +
                             (std::string(needed) == "A" ? "each sample's coverage, for \"over\"" : "each sample's depth, to sort them") +
                             ")");
    }
    const std::string prefix = parts > 1 && h.hasName() && !isBeautyPartName(h.name()) ? h.name() : "";
    for (auto it = h.channels().begin(); it != h.channels().end(); ++it) {
      const std::string stored = it.name();
      const std::string given = splitChannelName(stored).first.empty() ? joinChannelName(prefix, stored) : stored;
      // ".R" splits into no layer and R: it is the beauty's R, and a file holding both R and .R has
      // one channel twice, which surfaced as "channel 'R' exists already", naming no file.
      const auto [layer, channel] = splitChannelName(given);
      const std::string name = joinChannelName(layer, channel);
      const auto [at, fresh] = byName.emplace(name, layout.channels.size());
      if (!fresh && layout.channels[at->second].part == p) {
        const PartChannel& other = layout.channels[at->second];
        throw Error(file + ": " + partLabel(h, p) + " has channels '" + clipInput(other.stored) + "' and '" +
                    clipInput(stored) + "', which are both channel '" + clipInput(channel) + "' of " +
                    (layer.empty() ? std::string("the beauty") : "layer '" + clipInput(layer) + "'") +
                    " (a dot with no layer name before it names no layer); prism reads each channel once");
      }
      if (!fresh) {
        const PartChannel& other = layout.channels[at->second];
        throw Error(file + ": channel '" + name + "' comes from two parts: " + partLabel(in.header(other.part), other.part) +
                    " (as '" + other.stored + "') and " + partLabel(h, p) + " (as '" + stored +
                    "'); a part's name is the layer of its unprefixed channels, so it must not be another part's layer");
      }
      layout.channels.push_back({p, stored, name});
    }
  }
  // OpenEXR stores channels sorted by name (A B G R); put each layer back in R G B A order.
  std::stable_sort(layout.channels.begin(), layout.channels.end(), [](const PartChannel& x, const PartChannel& y) {
    auto [lx, cx] = splitChannelName(x.name);
    auto [ly, cy] = splitChannelName(y.name);
    if (lx != ly) return lx < ly;
    return channelRank(cx) < channelRank(cy);
  });
  return layout;
}

// Rows of a deep scanline part read at once: the sample buffers hold this band only.
constexpr int kDeepBandRows = 64;

// Flattens the deep part `part` into `planes` (one per name of `names`, the data window's size):
// per pixel the samples sorted by Z (stable, so equal depths keep the file's order) and composited
// front to back, out += T·sample, T *= 1 − A, which is "over" of premultiplied samples; Z and ZBack
// are the front sample's, and 0 where a pixel has no sample. Volumes that overlap in depth are not
// split as OpenEXR's "Interpreting Deep Pixels" describes: each sample counts whole at its Z.
void flattenDeepPart(const std::string& file, Imf::MultiPartInputFile& in, int part,
                     const std::vector<std::string>& names, const std::vector<std::shared_ptr<std::vector<float>>>& planes) {
  const Imf::Header& h = in.header(part);
  const Imath::Box2i dw = h.dataWindow();
  const size_t w = size_t(dw.max.x - dw.min.x + 1);
  std::vector<std::string> reads = names;
  const auto indexOf = [&](const std::string& n) {
    const auto it = std::find(reads.begin(), reads.end(), n);
    if (it != reads.end()) return size_t(it - reads.begin());
    reads.push_back(n);
    return reads.size() - 1;
  };
  const size_t ia = indexOf("A"), iz = indexOf("Z");
  std::vector<bool> depth(reads.size());
  for (size_t c = 0; c < reads.size(); ++c) depth[c] = reads[c] == "Z" || reads[c] == "ZBack";

  // Reads the samples of `box` (readCounts after the frame buffer is set, then readSamples) and
  // composites them into the planes.
  const auto flattenBox = [&](const Imath::Box2i& box, const auto& readCounts, const auto& readSamples) {
    const size_t bw = size_t(box.max.x - box.min.x + 1), bh = size_t(box.max.y - box.min.y + 1);
    const ptrdiff_t origin = ptrdiff_t(box.min.x) + ptrdiff_t(box.min.y) * ptrdiff_t(bw);
    std::vector<unsigned> counts(bw * bh);
    std::vector<std::vector<float*>> pointers(reads.size(), std::vector<float*>(bw * bh));
    Imf::DeepFrameBuffer fb;
    fb.insertSampleCountSlice(Imf::Slice(Imf::UINT, reinterpret_cast<char*>(counts.data()) - origin * ptrdiff_t(sizeof(unsigned)),
                                         sizeof(unsigned), sizeof(unsigned) * bw));
    for (size_t c = 0; c < reads.size(); ++c)
      fb.insert(reads[c], Imf::DeepSlice(Imf::FLOAT, reinterpret_cast<char*>(pointers[c].data()) - origin * ptrdiff_t(sizeof(float*)),
                                         sizeof(float*), sizeof(float*) * bw, sizeof(float)));
    readCounts(fb);
    const uint64_t total = std::accumulate(counts.begin(), counts.end(), uint64_t(0));
    // Counts come from compressed data: a small file may claim billions of samples.
    checkMemory(planeBytes(reads.size(), total, 1), file,
                "flattening " + std::to_string(total) + " deep samples of " + std::to_string(reads.size()) +
                    " channels in " + describeBox(toBox(box)));
    std::vector<std::vector<float>> samples(reads.size(), std::vector<float>(total));
    for (size_t c = 0; c < reads.size(); ++c)
      for (size_t i = 0, offset = 0; i < counts.size(); offset += counts[i++]) pointers[c][i] = samples[c].data() + offset;
    readSamples();
    std::vector<uint32_t> order;
    std::vector<float> sum(names.size());
    for (size_t by = 0, i = 0, offset = 0; by < bh; ++by)
      for (size_t bx = 0; bx < bw; offset += counts[i++], ++bx) {
        const size_t n = counts[i];
        const float* z = samples[iz].data() + offset;
        const float* a = samples[ia].data() + offset;
        order.resize(n);
        std::iota(order.begin(), order.end(), 0u);
        std::stable_sort(order.begin(), order.end(), [&](uint32_t x, uint32_t y) { return z[x] < z[y]; });
        std::fill(sum.begin(), sum.end(), 0.0f);
        float transmitted = 1.0f;
        for (uint32_t k : order) {
          for (size_t c = 0; c < names.size(); ++c)
            if (!depth[c]) sum[c] += transmitted * samples[c][offset + k];
          transmitted *= 1.0f - a[k];
        }
        const size_t pixel = (size_t(box.min.y - dw.min.y) + by) * w + size_t(box.min.x - dw.min.x) + bx;
        for (size_t c = 0; c < names.size(); ++c)
          (*planes[c])[pixel] = !depth[c] ? sum[c] : n ? samples[c][offset + order[0]] : 0.0f;
      }
  };
  if (h.type() == Imf::DEEPSCANLINE) {
    Imf::DeepScanLineInputPart src(in, part);
    for (int y0 = dw.min.y; y0 <= dw.max.y; y0 += kDeepBandRows) {
      const int y1 = std::min(dw.max.y, y0 + kDeepBandRows - 1);
      flattenBox(Imath::Box2i({dw.min.x, y0}, {dw.max.x, y1}),
                 [&](const Imf::DeepFrameBuffer& fb) {
                   src.setFrameBuffer(fb);
                   src.readPixelSampleCounts(y0, y1);
                 },
                 [&] { src.readPixels(y0, y1); });
    }
  } else {
    // A row of tiles at a time, as the scanline case reads a band of rows.
    Imf::DeepTiledInputPart src(in, part);
    const int last = src.numXTiles(0) - 1;
    for (int ty = 0; ty < src.numYTiles(0); ++ty) {
      const Imath::Box2i row(src.dataWindowForTile(0, ty).min, src.dataWindowForTile(last, ty).max);
      flattenBox(row,
                 [&](const Imf::DeepFrameBuffer& fb) {
                   src.setFrameBuffer(fb);
                   src.readPixelSampleCounts(0, last, ty, ty);
                 },
                 [&] { src.readTiles(0, last, ty, ty); });
    }
  }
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

ImageHeader readImageHeader(const std::string& file, const ExrReadOptions& options) {
  requireInputFile(file);
  ImageHeader header;
  if (isExrPath(file)) {
    checkExrHeader(file);  // other names: OpenImageIO's module checks
    try {
      Imf::MultiPartInputFile in(file.c_str());
      const ExrLayout layout = exrLayout(file, in, options);
      header.width = layout.dataWindow.max.x - layout.dataWindow.min.x + 1;
      header.height = layout.dataWindow.max.y - layout.dataWindow.min.y + 1;
      header.dataWindow = toBox(layout.dataWindow, file, "data window");
      header.displayWindow = toBox(in.header(0).displayWindow(), file, "display window");
      checkDisplayWindow(header.displayWindow, file);
      for (const auto& c : layout.channels) header.channels.push_back(c.name);
    } catch (const Error&) {
      throw;
    } catch (const std::exception& e) {
      throw Error(file + ": cannot read EXR: " + e.what());
    }
    return header;
  }
  oiio::PlanarPixels pixels;
  std::string error;
  if (!oiio::api().readHeader(file, pixels, error)) throw Error(file + ": cannot read image: " + error);
  header.width = pixels.width;
  header.height = pixels.height;
  header.dataWindow = header.displayWindow = Box{0, 0, pixels.width, pixels.height};
  header.channels = std::move(pixels.channels);
  return header;
}

Image readExr(const std::string& file, const std::function<bool(const std::string&)>& wanted,
              const ExrReadOptions& options) {
  initExrThreads();
  requireInputFile(file);
  checkExrHeader(file);
  try {
    Imf::MultiPartInputFile in(file.c_str());
    const ExrLayout layout = exrLayout(file, in, options);
    const Imath::Box2i dw = layout.dataWindow;
    const int w = dw.max.x - dw.min.x + 1, hgt = dw.max.y - dw.min.y + 1;
    const Box display = toBox(in.header(0).displayWindow(), file, "display window");
    checkDisplayWindow(display, file);
    Image image(toBox(dw, file, "data window"), display);
    std::vector<const PartChannel*> picked;
    for (const auto& c : layout.channels) {
      if (wanted && !wanted(c.name)) continue;
      const Imf::Channel* ch = in.header(c.part).channels().findChannel(c.stored);
      if (ch->xSampling != 1 || ch->ySampling != 1)
        throw Error(file + ": channel '" + c.name + "' is subsampled, which prism does not read");
      picked.push_back(&c);
    }
    checkMemory(planeBytes(picked.size(), uint64_t(w), uint64_t(hgt)), file,
                "decoding " + std::to_string(picked.size()) + " channels of " + std::to_string(w) + "x" +
                    std::to_string(hgt));
    // Mapped in parallel, before decoding: see core/plane.h for why this is worth a step.
    const auto buffers = newPlanes(picked.size(), image.pixelCount());
    for (int part = 0; part < in.parts(); ++part) {
      std::vector<std::string> stored;
      std::vector<std::shared_ptr<std::vector<float>>> planes;
      for (size_t i = 0; i < picked.size(); ++i)
        if (picked[i]->part == part) {
          stored.push_back(picked[i]->stored);
          planes.push_back(buffers[i]);
        }
      if (stored.empty()) continue;  // nothing asked of it: not decoded
      const Imf::Header& h = in.header(part);
      if (layout.deep[size_t(part)]) {
        flattenDeepPart(file, in, part, stored, planes);
        continue;
      }
      if (readExrChunks(file, part, h, stored, planes)) continue;
      Imf::FrameBuffer fb;
      for (size_t i = 0; i < stored.size(); ++i) {
        char* base = reinterpret_cast<char*>(planes[i]->data()) -
                     (ptrdiff_t(dw.min.x) + ptrdiff_t(dw.min.y) * w) * ptrdiff_t(sizeof(float));
        fb.insert(stored[i], Imf::Slice(Imf::FLOAT, base, sizeof(float), sizeof(float) * size_t(w)));
      }
      Imf::InputPart src(in, part);
      src.setFrameBuffer(fb);
      src.readPixels(dw.min.y, dw.max.y);
    }
    for (size_t i = 0; i < picked.size(); ++i) image.addChannel(picked[i]->name, ChannelData(buffers[i]));
    // Writers put the camera and prism's attributes in every part (prism does) or in the first.
    for (int part = 0; part < in.parts(); ++part) {
      const Imf::Header& h = in.header(part);
      // The camera's resolution is the display window's: an overscan render's camera is the frame's.
      if (!image.camera) image.camera = readCameraAttributes(h, display.width(), display.height());
      for (auto it = h.begin(); it != h.end(); ++it)
        if (auto s = dynamic_cast<const Imf::StringAttribute*>(&it.attribute()))
          if (const std::string name = it.name();
              name.rfind(header::kPrefix, 0) == 0 || name.rfind(header::kCryptomattePrefix, 0) == 0)
            image.attributes.emplace(name, s->value());
    }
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
  const Box& dw = image.dataWindow();
  // Slices are addressed by file coordinates: the buffer's first value is the data window's origin.
  const ptrdiff_t origin = ptrdiff_t(dw.x0) + ptrdiff_t(dw.y0) * w;
  // Each part: its name (none for a single part) and its channels as stored in it.
  struct Part {
    std::string name;
    std::vector<std::pair<std::string, const Channel*>> channels;
  };
  std::vector<Part> parts;
  if (options.parts == ExrParts::Single) {
    parts.push_back({});
    for (const auto& c : image.channels()) parts[0].channels.push_back({c.name, &c});
  } else {
    std::map<std::string, std::string> layerOfPart;
    const std::vector<std::string> layers = image.layerNames();
    // OpenEXR writes a file of one part as a single-part file, whose name readers ignore: there the
    // channels keep their layer.
    const bool unprefixed = layers.size() > 1;
    for (const auto& layer : layers) {
      Part part{layer.empty() ? kBeautyPartNames[0] : layer, {}};
      if (auto [at, fresh] = layerOfPart.emplace(part.name, layer); !fresh)
        throw Error(file + ": cannot write EXR: layer '" + (layer.empty() ? at->second : layer) + "' would be part '" +
                    part.name + "', the beauty's part; rename the layer (shuffle) or write parts: \"single\"");
      for (const auto& c : image.channels()) {
        const auto [l, name] = splitChannelName(c.name);
        if (l != layer) continue;
        // Unprefixed inside its part, unless the part's name reads as the beauty's: there the
        // prefix stays, so that a reader gives the layer back under its own name.
        part.channels.push_back({layer.empty() || (unprefixed && !isBeautyPartName(layer)) ? name : c.name, &c});
      }
      parts.push_back(std::move(part));
    }
  }
  writeAtomically(file, [&](const std::string& tmp) {
    try {
      const Imf::PixelType type = options.pixelType == PixelType::Half ? Imf::HALF : Imf::FLOAT;
      std::vector<Imf::Header> headers;
      for (const auto& part : parts) {
        Imf::Header header(toImath(image.displayWindow()), toImath(dw));
        header.compression() = compression;
        if (!part.name.empty()) {
          header.setName(part.name);
          header.setType(Imf::SCANLINEIMAGE);
        }
        if (image.camera) addCameraAttributes(header, *image.camera);
        for (const auto& [name, value] : image.attributes) header.insert(name, Imf::StringAttribute(value));
        for (const auto& [name, c] : part.channels) header.channels().insert(name, Imf::Channel(type));
        headers.push_back(std::move(header));
      }
      if (compression == Imf::ZIP_COMPRESSION || compression == Imf::ZIPS_COMPRESSION) {
        std::vector<std::vector<std::pair<std::string, const float*>>> planes;
        for (const auto& part : parts) {
          planes.emplace_back();
          for (const auto& [name, c] : part.channels) planes.back().push_back({name, c->data->data()});
        }
        writeZipExr(tmp, file, headers, planes);
        return;
      }
      std::vector<std::vector<half>> halves;
      std::vector<Imf::FrameBuffer> buffers;
      for (const auto& part : parts) {
        Imf::FrameBuffer fb;
        for (const auto& [name, c] : part.channels) {
          if (type == Imf::HALF) {
            halves.emplace_back(c->data->begin(), c->data->end());
            fb.insert(name, Imf::Slice(Imf::HALF, reinterpret_cast<char*>(halves.back().data() - origin),
                                       sizeof(half), sizeof(half) * size_t(w)));
          } else {
            // OpenEXR's Slice takes a non-const pointer but only reads through it when writing.
            char* base = reinterpret_cast<char*>(const_cast<float*>(c->data->data()) - origin);
            fb.insert(name, Imf::Slice(Imf::FLOAT, base, sizeof(float), sizeof(float) * size_t(w)));
          }
        }
        buffers.push_back(std::move(fb));
      }
      if (options.parts == ExrParts::Single) {
        Imf::OutputFile out(tmp.c_str(), headers[0]);
        out.setFrameBuffer(buffers[0]);
        out.writePixels(h);  // from the data window's first line
        return;
      }
      Imf::MultiPartOutputFile out(tmp.c_str(), headers.data(), int(headers.size()));
      for (size_t p = 0; p < headers.size(); ++p) {
        Imf::OutputPart part(out, int(p));
        part.setFrameBuffer(buffers[p]);
        part.writePixels(h);
      }
    } catch (const Error&) {
      throw;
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

uint64_t displayImageBytes(const Box& display) {
  return planeBytes(3, uint64_t(display.width()), uint64_t(display.height()), sizeof(float) + 1);
}

void writeDisplayImage(const Image& image, const std::string& file) {
  const Channel* r = image.find("R");
  const Channel* g = image.find("G");
  const Channel* b = image.find("B");
  if (!r || !g || !b) throw Error(file + ": a display image needs R, G and B channels");
  // Filled from the data window straight into the frame's interleaved buffer: conforming the planes
  // to the display window first cost three more frame-sized planes, which for a few pixels in a
  // 30000x30000 frame was 11 GB of the 22 GB that took the machine.
  const Box& display = image.displayWindow();
  const int w = display.width(), h = display.height();
  checkMemory(displayImageBytes(display), file,
              "writing the " + std::to_string(w) + "x" + std::to_string(h) + " display image (its frame, the display window)");
  std::vector<float> rgb(size_t(w) * size_t(h) * 3, 0.0f);
  const Box& data = image.dataWindow();
  const Box overlap = intersectionOf(data, display);
  for (int y = overlap.y0; y < overlap.y1; ++y)
    for (int x = overlap.x0; x < overlap.x1; ++x) {
      const size_t from = size_t(y - data.y0) * size_t(data.width()) + size_t(x - data.x0);
      float* to = rgb.data() + (size_t(y - display.y0) * size_t(w) + size_t(x - display.x0)) * 3;
      to[0] = (*r->data)[from];
      to[1] = (*g->data)[from];
      to[2] = (*b->data)[from];
    }
  applyDisplayTransform(rgb.data(), w, h);
  const oiio::Api& api = oiio::api();
  writeAtomically(file, [&](const std::string& tmp) {
    std::string error;
    if (!api.writeRgb8(file, tmp, w, h, rgb.data(), error))
      throw Error(file + ": cannot write image: " + error);
  });
}

std::optional<std::string> readExrStringAttribute(const std::string& file, const std::string& name) {
  std::error_code ec;
  if (!fs::is_regular_file(file, ec) || !exrHeaderProblem(file).empty()) return std::nullopt;
  try {
    initExrThreads();
    Imf::MultiPartInputFile in(file.c_str());
    if (auto a = in.header(0).findTypedAttribute<Imf::StringAttribute>(name.c_str())) return a->value();
  } catch (const std::exception&) {
  }
  return std::nullopt;
}

std::string exrIncompleteReason(const std::string& file) {
  std::error_code ec;
  if (!fs::is_regular_file(file, ec)) return "not a regular file";
  const uint64_t size = fs::file_size(file, ec);
  if (ec) return "cannot stat: " + ec.message();
  if (const std::string problem = exrHeaderProblem(file); !problem.empty()) return "damaged EXR header: " + problem;
  ExrCoreContext c;
  exr_context_initializer_t init = EXR_DEFAULT_CONTEXT_INITIALIZER;
  init.error_handler_fn = [](exr_const_context_t, exr_result_t, const char*) {};
  if (exr_start_read(&c.ctx, file.c_str(), &init) != EXR_ERR_SUCCESS) {
    // Core refuses some files the C++ library reads (a multi-part file with a deep part that Imf
    // wrote): those are decoded through, which a truncated chunk fails.
    c.ctx = nullptr;
    try {
      ExrReadOptions options;
      options.deep = DeepMode::Flatten;
      readExr(file, {}, options);
      return {};
    } catch (const std::exception& e) {
      return e.what();
    }
  }
  int parts = 0;
  if (exr_get_count(c.ctx, &parts) != EXR_ERR_SUCCESS || parts < 1) return "no parts";
  // A chunk is there when its table entry leads to a chunk header that reads back with the
  // chunk's own coordinates and its data, and its sample counts for a deep part, end within the
  // file. The header alone is written first, so a truncated file has it. OpenEXRCore 3.1 checks
  // the end itself (a chunk cut by one byte is refused before the test below); the test stays for
  // a Core that does not.
  const auto present = [&](exr_result_t r, const exr_chunk_info_t& info, int part, const std::string& which) {
    const std::string where = "part " + std::to_string(part) + ", " + which;
    if (r != EXR_ERR_SUCCESS) return where + ": " + exr_get_default_error_message(r);
    const uint64_t end = std::max(info.data_offset + info.packed_size,
                                  info.sample_count_table_size ? info.sample_count_data_offset + info.sample_count_table_size : 0);
    if (end > size)
      return where + ": ends at byte " + std::to_string(end) + " of a " + std::to_string(size) + "-byte file";
    return std::string();
  };
  for (int part = 0; part < parts; ++part) {
    exr_storage_t storage;
    if (exr_get_storage(c.ctx, part, &storage) != EXR_ERR_SUCCESS) return "part " + std::to_string(part) + ": storage";
    exr_chunk_info_t info;
    if (storage == EXR_STORAGE_SCANLINE || storage == EXR_STORAGE_DEEP_SCANLINE) {
      exr_attr_box2i_t dw;
      int32_t lines = 0;
      if (exr_get_data_window(c.ctx, part, &dw) != EXR_ERR_SUCCESS ||
          exr_get_scanlines_per_chunk(c.ctx, part, &lines) != EXR_ERR_SUCCESS || lines < 1)
        return "part " + std::to_string(part) + ": cannot read its chunk layout";
      for (int64_t y = dw.min.y; y <= dw.max.y; y += lines) {
        const std::string problem = present(exr_read_scanline_chunk_info(c.ctx, part, int(y), &info), info, part,
                                            "the chunk of line " + std::to_string(y));
        if (!problem.empty()) return problem;
      }
      continue;
    }
    int32_t levelsX = 0, levelsY = 0;
    uint32_t tileX, tileY;
    exr_tile_level_mode_t mode;
    exr_tile_round_mode_t round;
    if (exr_get_tile_levels(c.ctx, part, &levelsX, &levelsY) != EXR_ERR_SUCCESS ||
        exr_get_tile_descriptor(c.ctx, part, &tileX, &tileY, &mode, &round) != EXR_ERR_SUCCESS)
      return "part " + std::to_string(part) + ": cannot read its tile layout";
    for (int ly = 0; ly < levelsY; ++ly)
      for (int lx = 0; lx < levelsX; ++lx) {
        if (mode != EXR_TILE_RIPMAP_LEVELS && lx != ly) continue;  // mipmaps: one level in x and y
        int32_t levelW = 0, levelH = 0, tileW = 0, tileH = 0;
        if (exr_get_level_sizes(c.ctx, part, lx, ly, &levelW, &levelH) != EXR_ERR_SUCCESS ||
            exr_get_tile_sizes(c.ctx, part, lx, ly, &tileW, &tileH) != EXR_ERR_SUCCESS || tileW < 1 || tileH < 1)
          return "part " + std::to_string(part) + ": cannot read its tile sizes";
        const int countX = (levelW + tileW - 1) / tileW, countY = (levelH + tileH - 1) / tileH;
        for (int ty = 0; ty < countY; ++ty)
          for (int tx = 0; tx < countX; ++tx) {
            const std::string problem =
                present(exr_read_tile_chunk_info(c.ctx, part, tx, ty, lx, ly, &info), info, part,
                        "tile (" + std::to_string(tx) + ", " + std::to_string(ty) + ") of level (" +
                            std::to_string(lx) + ", " + std::to_string(ly) + ")");
            if (!problem.empty()) return problem;
          }
      }
  }
  return {};
}

bool exrReadsToItsEnd(const std::string& file) { return exrIncompleteReason(file).empty(); }

void writeTextAtomically(const std::string& file, const std::string& text) {
  writeAtomically(file, [&](const std::string& tmp) {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    out << text;
    out.close();
    if (!out) throw Error(file + ": cannot write");
  });
}

}  // namespace prism

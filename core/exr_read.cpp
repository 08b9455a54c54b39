// EXR reading: the headers of every part named as prism names channels (exrLayout), and the rows
// of a frame decoded on demand (ExrRowReader), of which readExr is the whole frame.
#include "core/camera.h"
#include "core/error.h"
#include "core/exr_header.h"
#include "core/exr_internal.h"
#include "core/exr_stream.h"
#include "core/exr_zip.h"
#include "core/files.h"
#include "core/header_keys.h"
#include "core/json_reader.h"
#include "core/memory.h"
#include "core/plane.h"

#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfFloatAttribute.h>
#include <OpenEXR/ImfFrameBuffer.h>
#include <OpenEXR/ImfInputPart.h>
#include <OpenEXR/ImfPartType.h>
#include <OpenEXR/ImfStringAttribute.h>
#include <OpenEXR/ImfThreading.h>
#include <OpenEXR/ImfVecAttribute.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/info.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <map>
#include <mutex>

namespace fs = std::filesystem;

namespace prism {

const char* const kBeautyPartNames[2] = {"rgba", "beauty"};

namespace exrio {

void initThreads() {
  static std::once_flag once;
  std::call_once(once, [] { Imf::setGlobalThreadCount(std::max(1, tbb::info::default_concurrency())); });
}

void checkDisplayWindow(const Box& display, const std::string& file) {
  // A 641-byte file of 4x4 pixels in a 30000x30000 frame took 22 GB: frames are held to the
  // documented maximum, a render's resolution's.
  if (display.width() > kMaxResolution || display.height() > kMaxResolution)
    throw Error(file + ": the EXR's display window " + describeBox(display) + " is larger than " +
                std::to_string(kMaxResolution) + " a side, prism's largest frame");
}

bool isBeautyPartName(const std::string& name) {
  return std::find(std::begin(kBeautyPartNames), std::end(kBeautyPartNames), name) != std::end(kBeautyPartNames);
}

Box toBox(const Imath::Box2i& b) { return {b.min.x, b.min.y, b.max.x + 1, b.max.y + 1}; }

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

std::string partLabel(const Imf::Header& h, int part) {
  return "part " + (h.hasName() ? "'" + h.name() + "'" : std::to_string(part));
}

namespace {

// Canonical order of channels within a layer; unknown names keep their (alphabetical) order after.
int channelRank(const std::string& c) {
  static const char* const order[] = {"R", "G", "B", "A", "X", "Y", "Z"};
  for (int i = 0; i < 7; ++i)
    if (c == order[i]) return i;
  return 7;
}

}  // namespace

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

}  // namespace exrio

using namespace exrio;

namespace {

template <class A>
const A* attr(const Imf::Header& h, const char* name) {
  return h.findTypedAttribute<A>(name);
}

glm::vec3 toGlm(const Imath::V3f& v) { return {v.x, v.y, v.z}; }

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

// One OpenEXRCore decoding pipeline per thread and part, kept from call to call so that its
// buffers are allocated once: freeing and reallocating them per chunk faulted in ~75k fresh pages
// per file.
struct Pipeline {
  exr_const_context_t ctx = nullptr;
  exr_decode_pipeline_t dec = EXR_DECODE_PIPELINE_INITIALIZER;
  exrzip::Decoder inflater;
  std::vector<float> scratch;  // a chunk only partly asked for, decoded whole
  bool started = false;
  Pipeline() = default;
  Pipeline(const Pipeline&) = delete;
  Pipeline& operator=(const Pipeline&) = delete;
  ~Pipeline() {
    if (started) exr_decoding_destroy(ctx, &dec);
  }
};

}  // namespace

struct ExrRowReader::State {
  std::string file;
  std::unique_ptr<Imf::MultiPartInputFile> in;
  ExrLayout layout;
  Box data, display;
  std::vector<std::string> names;
  std::optional<Camera> camera;
  std::map<std::string, std::string> attributes;
  // OpenEXRCore's view of the file, opened by the first part it decodes; declared before the
  // pipelines, which must go first.
  bool coreTried = false;
  CoreContext core;
  struct CorePart {
    bool checked = false, usable = false;
    int32_t linesPerChunk = 0, chunks = 0;
    tbb::enumerable_thread_specific<Pipeline> pipelines;
  };
  std::vector<std::unique_ptr<CorePart>> coreParts;

  bool decodeCore(int part, const std::vector<std::string>& names,
                  const std::vector<std::shared_ptr<std::vector<float>>>& planes, int y0, int y1);
};

ExrRowReader::ExrRowReader(const std::string& file, const ExrReadOptions& options) : s_(std::make_unique<State>()) {
  initThreads();
  requireInputFile(file);
  checkExrHeader(file);
  State& s = *s_;
  s.file = file;
  try {
    s.in = std::make_unique<Imf::MultiPartInputFile>(file.c_str());
    s.layout = exrLayout(file, *s.in, options);
    s.display = toBox(s.in->header(0).displayWindow(), file, "display window");
    checkDisplayWindow(s.display, file);
    s.data = toBox(s.layout.dataWindow, file, "data window");
    for (const auto& c : s.layout.channels) s.names.push_back(c.name);
    // Writers put the camera and prism's attributes in every part (prism does) or in the first.
    for (int part = 0; part < s.in->parts(); ++part) {
      const Imf::Header& h = s.in->header(part);
      // The camera's resolution is the display window's: an overscan render's camera is the frame's.
      if (!s.camera) s.camera = readCameraAttributes(h, s.display.width(), s.display.height());
      for (auto it = h.begin(); it != h.end(); ++it)
        if (auto str = dynamic_cast<const Imf::StringAttribute*>(&it.attribute()))
          if (const std::string name = it.name();
              name.rfind(header::kPrefix, 0) == 0 || name.rfind(header::kCryptomattePrefix, 0) == 0)
            s.attributes.emplace(name, str->value());
    }
    for (int part = 0; part < s.in->parts(); ++part) s.coreParts.push_back(std::make_unique<State::CorePart>());
  } catch (const Error&) {
    throw;
  } catch (const std::exception& e) {
    throw Error(file + ": cannot read EXR: " + e.what());
  }
}

ExrRowReader::~ExrRowReader() = default;

const Box& ExrRowReader::dataWindow() const { return s_->data; }
const Box& ExrRowReader::displayWindow() const { return s_->display; }
const std::vector<std::string>& ExrRowReader::channels() const { return s_->names; }

// Decodes rows [y0, y1) of the channels `names` of a scanline part into `planes` (the data
// window's width by y1 - y0 rows) through the OpenEXRCore chunk API, the chunks the rows touch in
// parallel on TBB, each straight into the planes where all its rows are asked for. Imf::InputFile's
// path copies every value out of its line buffer through a per-value Xdr call; Core unpacks
// straight into the planes, and a six-layer 1080p zip read took ~0.35 s of CPU this way against
// ~0.65 s (the rest is zlib). ZIP and ZIPS chunks are inflated by libdeflate (core/exr_zip.h)
// instead of Core's zlib; for them half and uint channels come this way too, converted to float by
// Core as Imf converts them. Returns false, having read nothing, for parts it does not cover:
// tiled, other pixel types, and compressions OpenEXRCore 3.1.5 does not decode right. It answers
// DWAA and DWAB with "Feature not yet implemented", and gives the float channels of a B44 or B44A
// file back wrong, without an error (values off by up to 98 times in tests/test_exr_files.cpp,
// where Imf gives every bit). Also false where Core will not open the file at all.
bool ExrRowReader::State::decodeCore(int part, const std::vector<std::string>& names,
                                     const std::vector<std::shared_ptr<std::vector<float>>>& planes, int y0, int y1) {
  const Imf::Header& h = in->header(part);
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
  if (!coreTried) {
    coreTried = true;
    exr_context_initializer_t init = EXR_DEFAULT_CONTEXT_INITIALIZER;
    init.error_handler_fn = [](exr_const_context_t, exr_result_t, const char*) {};  // reported by `check`
    // Core checks every part's header when it opens a file, and stricter than the C++ library: it
    // refuses a multi-part file with a deep part that Imf::MultiPartOutputFile wrote ("Missing
    // required attribute in part header"). The C++ library, which opened the file already, reads it.
    if (exr_start_read(&core.ctx, file.c_str(), &init) != EXR_ERR_SUCCESS) core.ctx = nullptr;
  }
  if (!core.ctx) return false;
  CorePart& cp = *coreParts[size_t(part)];
  if (!cp.checked) {
    cp.checked = true;
    exr_storage_t storage;
    check(exr_get_storage(core.ctx, part, &storage), "storage");
    if (storage != EXR_STORAGE_SCANLINE) return false;
    exr_attr_box2i_t dw;
    check(exr_get_data_window(core.ctx, part, &dw), "data window");
    // The planes are sized by the C++ library's reading of the header; Core decodes by its own.
    // They must agree, or Core's rows would land outside the planes (exr_header.cpp refuses the
    // one way known to part them, a data window given twice).
    const Imath::Box2i imf = h.dataWindow();
    if (dw.min.x != imf.min.x || dw.min.y != imf.min.y || dw.max.x != imf.max.x || dw.max.y != imf.max.y)
      throw Error(file + ": cannot read EXR: OpenEXR's two readers disagree on the data window of part " +
                  std::to_string(part) + "; the header is damaged");
    check(exr_get_chunk_count(core.ctx, part, &cp.chunks), "chunk count");
    check(exr_get_scanlines_per_chunk(core.ctx, part, &cp.linesPerChunk), "scanlines per chunk");
    if (cp.linesPerChunk < 1) throw Error(file + ": cannot read EXR: part " + std::to_string(part) + " has no lines per chunk");
    cp.usable = true;
  }
  if (!cp.usable) return false;
  const Imath::Box2i dw = h.dataWindow();
  const size_t w = size_t(dw.max.x - dw.min.x + 1);
  std::map<std::string, size_t> target;
  for (size_t i = 0; i < names.size(); ++i) target[names[i]] = i;
  const int first = (y0 - dw.min.y) / cp.linesPerChunk, last = (y1 - 1 - dw.min.y) / cp.linesPerChunk;
  exr_context_t ctx = core.ctx;
  tbb::parallel_for(first, last + 1, [&](int chunk) {
    Pipeline& p = cp.pipelines.local();
    exr_chunk_info_t info;
    check(exr_read_scanline_chunk_info(ctx, part, dw.min.y + chunk * cp.linesPerChunk, &info), "chunk table");
    const int cy0 = info.start_y, cy1 = info.start_y + info.height;
    if (info.height < 1 || cy0 >= y1 || cy1 <= y0)
      throw Error(file + ": cannot read EXR: the chunk of line " + std::to_string(dw.min.y + chunk * cp.linesPerChunk) +
                  " of part " + std::to_string(part) + " claims lines " + std::to_string(cy0) + " to " + std::to_string(cy1));
    if (!p.started) {
      p.ctx = ctx;
      check(exr_decoding_initialize(ctx, part, &info, &p.dec), "decoder");
      p.started = true;
    } else {
      check(exr_decoding_update(ctx, part, &info, &p.dec), "decoder");
    }
    // A chunk inside the rows decodes straight into the planes; one that reaches past them into
    // scratch, one plane of the chunk's lines per channel, whose rows asked for are copied.
    const bool whole = cy0 >= y0 && cy1 <= y1;
    const size_t lines = size_t(info.height);
    if (!whole && p.scratch.size() < names.size() * lines * w) p.scratch.resize(names.size() * lines * w);
    for (int16_t k = 0; k < p.dec.channel_count; ++k) {
      exr_coding_channel_info_t& ch = p.dec.channels[k];
      auto t = target.find(ch.channel_name);
      float* to = t == target.end() ? nullptr
                  : whole           ? planes[t->second]->data() + size_t(cy0 - y0) * w
                                    : p.scratch.data() + t->second * lines * w;
      ch.decode_to_ptr = reinterpret_cast<uint8_t*>(to);
      ch.user_pixel_stride = sizeof(float);
      ch.user_line_stride = int32_t(w * sizeof(float));
      ch.user_bytes_per_element = sizeof(float);
      ch.user_data_type = EXR_PIXEL_FLOAT;
    }
    check(exr_decoding_choose_default_routines(ctx, part, &p.dec), "decoder");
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
    check(exr_decoding_run(ctx, part, &p.dec), "decode");
    if (whole) return;
    const int from = std::max(cy0, y0), to = std::min(cy1, y1);
    for (size_t i = 0; i < names.size(); ++i)
      std::memcpy(planes[i]->data() + size_t(from - y0) * w, p.scratch.data() + (i * lines + size_t(from - cy0)) * w,
                  size_t(to - from) * w * sizeof(float));
  });
  return true;
}

Image ExrRowReader::rows(int y0, int y1, const std::function<bool(const std::string&)>& wanted) {
  State& s = *s_;
  const std::string& file = s.file;
  if (!(s.data.y0 <= y0 && y0 < y1 && y1 <= s.data.y1))
    throw Error(file + ": cannot read rows [" + std::to_string(y0) + ", " + std::to_string(y1) +
                ") of the EXR: its data window " + describeBox(s.data) + " has rows [" + std::to_string(s.data.y0) +
                ", " + std::to_string(s.data.y1) + ")");
  try {
    const int w = s.data.width(), rows = y1 - y0;
    Image image(Box{s.data.x0, y0, s.data.x1, y1}, s.display);
    std::vector<const PartChannel*> picked;
    for (const auto& c : s.layout.channels) {
      if (wanted && !wanted(c.name)) continue;
      const Imf::Channel* ch = s.in->header(c.part).channels().findChannel(c.stored);
      if (ch->xSampling != 1 || ch->ySampling != 1)
        throw Error(file + ": channel '" + c.name + "' is subsampled, which prism does not read");
      picked.push_back(&c);
    }
    checkMemory(planeBytes(picked.size(), uint64_t(w), uint64_t(rows)), file,
                "decoding " + std::to_string(picked.size()) + " channels of " + std::to_string(w) + "x" +
                    std::to_string(rows));
    // Mapped in parallel, before decoding: see core/plane.h for why this is worth a step.
    const auto buffers = newPlanes(picked.size(), image.pixelCount());
    for (int part = 0; part < s.in->parts(); ++part) {
      std::vector<std::string> stored;
      std::vector<std::shared_ptr<std::vector<float>>> planes;
      for (size_t i = 0; i < picked.size(); ++i)
        if (picked[i]->part == part) {
          stored.push_back(picked[i]->stored);
          planes.push_back(buffers[i]);
        }
      if (stored.empty()) continue;  // nothing asked of it: not decoded
      if (s.layout.deep[size_t(part)]) {
        flattenDeepRows(file, *s.in, part, stored, planes, y0, y1);
        continue;
      }
      if (s.decodeCore(part, stored, planes, y0, y1)) continue;
      // Imf decodes the chunks (a tiled part: the rows of tiles) the lines touch and copies only
      // those lines into the frame buffer, which is addressed by file coordinates.
      Imf::FrameBuffer fb;
      for (size_t i = 0; i < stored.size(); ++i) {
        char* base = reinterpret_cast<char*>(planes[i]->data()) -
                     (ptrdiff_t(s.data.x0) + ptrdiff_t(y0) * w) * ptrdiff_t(sizeof(float));
        fb.insert(stored[i], Imf::Slice(Imf::FLOAT, base, sizeof(float), sizeof(float) * size_t(w)));
      }
      Imf::InputPart src(*s.in, part);
      src.setFrameBuffer(fb);
      src.readPixels(y0, y1 - 1);
    }
    for (size_t i = 0; i < picked.size(); ++i) image.addChannel(picked[i]->name, ChannelData(buffers[i]));
    image.camera = s.camera;
    image.attributes = s.attributes;
    return image;
  } catch (const Error&) {
    throw;
  } catch (const std::exception& e) {
    throw Error(file + ": cannot read EXR: " + e.what());
  }
}

void checkExrHeader(const std::string& file) {
  if (const std::string problem = exrHeaderProblem(file); !problem.empty())
    throw Error(file + ": damaged EXR header: " + problem);
}

Image readExr(const std::string& file, const std::function<bool(const std::string&)>& wanted,
              const ExrReadOptions& options) {
  ExrRowReader reader(file, options);
  return reader.rows(reader.dataWindow().y0, reader.dataWindow().y1, wanted);
}

std::optional<std::string> readExrStringAttribute(const std::string& file, const std::string& name) {
  std::error_code ec;
  if (!fs::is_regular_file(file, ec) || !exrHeaderProblem(file).empty()) return std::nullopt;
  try {
    initThreads();
    Imf::MultiPartInputFile in(file.c_str());
    if (auto a = in.header(0).findTypedAttribute<Imf::StringAttribute>(name.c_str())) return a->value();
  } catch (const std::exception&) {
  }
  return std::nullopt;
}

}  // namespace prism

// EXR writing: ExrRowWriter, which packs and compresses each chunk as soon as its rows are in, and
// writeExr, which is that writer given the whole frame at once.
#include "core/camera.h"
#include "core/error.h"
#include "core/exr_internal.h"
#include "core/exr_stream.h"
#include "core/exr_zip.h"
#include "core/header_keys.h"

#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfFloatAttribute.h>
#include <OpenEXR/ImfFrameBuffer.h>
#include <OpenEXR/ImfMatrixAttribute.h>
#include <OpenEXR/ImfMultiPartOutputFile.h>
#include <OpenEXR/ImfName.h>
#include <OpenEXR/ImfOutputFile.h>
#include <OpenEXR/ImfOutputPart.h>
#include <OpenEXR/ImfPartType.h>
#include <OpenEXR/ImfStandardAttributes.h>
#include <OpenEXR/ImfStringAttribute.h>
#include <OpenEXR/ImfVecAttribute.h>
#include <Imath/half.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/info.h>
#include <tbb/parallel_pipeline.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <deque>
#include <filesystem>
#include <mutex>
#include <set>

#include <fcntl.h>
#include <unistd.h>

namespace fs = std::filesystem;

namespace prism {

static_assert(kMaxExrChannelName == size_t(Imf::Name::MAX_LENGTH), "OpenEXR's name limit changed");

using namespace exrio;

namespace {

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

// A part of the file: its name (none for a single part) and its channels as stored in it, each
// with its index among the frame's channels.
struct WritePart {
  std::string name;
  std::vector<std::pair<std::string, size_t>> channels;
};

// Where the chunks of a later part wait while an earlier part is still being written: a file in the
// output's folder (the disk the output needs anyway, not /tmp) with no name, so that nothing is left
// of it whatever ends the process.
class SpillFile {
 public:
  SpillFile(const std::string& folder, const std::string& file) : file_(file) {
    fd_ = ::open(folder.c_str(), O_TMPFILE | O_RDWR | O_CLOEXEC, 0600);
    if (fd_ < 0) {
      // A file system without O_TMPFILE: a named file unlinked at once.
      std::string name = (fs::path(folder) / ".prism-spill-XXXXXX").string();
      fd_ = ::mkostemp(name.data(), O_CLOEXEC);
      if (fd_ >= 0) ::unlink(name.c_str());
    }
    if (fd_ < 0) throw Error(file_ + ": cannot write EXR: cannot make a scratch file in " + folder + ": " + std::strerror(errno));
  }
  ~SpillFile() { ::close(fd_); }
  SpillFile(const SpillFile&) = delete;
  SpillFile& operator=(const SpillFile&) = delete;
  // Appends `n` bytes; returns where they start.
  uint64_t append(const void* data, size_t n) {
    const uint64_t at = end_;
    for (size_t done = 0; done < n;) {
      const ssize_t r = ::pwrite(fd_, static_cast<const char*>(data) + done, n - done, off_t(at + done));
      if (r < 0 && errno == EINTR) continue;
      if (r <= 0) throw Error(file_ + ": cannot write EXR: writing its scratch file: " + std::strerror(r < 0 ? errno : ENOSPC));
      done += size_t(r);
    }
    end_ += n;
    return at;
  }
  void read(uint64_t at, void* data, size_t n) const {
    for (size_t done = 0; done < n;) {
      const ssize_t r = ::pread(fd_, static_cast<char*>(data) + done, n - done, off_t(at + done));
      if (r < 0 && errno == EINTR) continue;
      if (r <= 0) throw Error(file_ + ": cannot write EXR: reading its scratch file back: " + std::strerror(r < 0 ? errno : EIO));
      done += size_t(r);
    }
  }

 private:
  std::string file_;
  int fd_ = -1;
  uint64_t end_ = 0;
};

// Rows given and not yet written, as the appends gave them (their buffers shared, not copied).
struct Band {
  int y0 = 0, y1 = 0;
  std::vector<const float*> planes;  // per frame channel, the band's first row
  std::vector<ChannelData> keep;
};

// A part as the zip writer packs it.
struct ZipPart {
  Imath::Box2i dw;
  int linesPerChunk = 0, chunks = 0;
  bool half = false;
  std::vector<size_t> channels;  // frame channel indices, in the file's (sorted) order
  int written = 0;               // chunks in the file
  std::vector<std::pair<uint64_t, size_t>> spilled;  // the chunks after those, in the scratch file
};

// Chunk `chunk` of `part` as EXR stores it before compression: line by line, each line the
// channels one after another, into the first bytes of `raw` (grown, never shrunk); returns how
// many. EXR's bytes are little-endian, as this machine's are.
size_t packChunk(const ZipPart& part, int chunk, const std::deque<Band>& bands, std::vector<uint8_t>& raw) {
  const size_t w = size_t(part.dw.max.x - part.dw.min.x + 1);
  const int y0 = part.dw.min.y + chunk * part.linesPerChunk;
  const int lines = std::min(part.linesPerChunk, part.dw.max.y + 1 - y0);
  const size_t n = size_t(lines) * part.channels.size() * w * (part.half ? 2 : 4);
  if (raw.size() < n) raw.resize(n);
  uint8_t* at = raw.data();
  auto band = std::upper_bound(bands.begin(), bands.end(), y0, [](int y, const Band& b) { return y < b.y1; });
  for (int y = y0; y < y0 + lines; ++y) {
    while (band->y1 <= y) ++band;
    for (size_t c : part.channels) {
      const float* row = band->planes[c] + size_t(y - band->y0) * w;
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
  }
  return n;
}

// A band of a part held back for the Imf writer: its rows as the file's pixel type, channel by
// channel.
struct ImfSegment {
  int y0 = 0, y1 = 0;
  uint64_t at = 0;
};

}  // namespace

struct ExrRowWriter::State {
  std::string file;
  ExrFrame frame;
  ExrWriteOptions options;
  Imf::Compression compression = Imf::ZIP_COMPRESSION;
  bool zip = false;
  std::vector<WritePart> parts;
  std::vector<Imf::Header> headers;
  int next = 0;      // the row the next append starts at
  size_t current = 0;  // the first part the file does not hold whole: later parts' data waits in `spill`
  bool spent = false;
  // Declared first, so destroyed last: after the writers below have closed the temporary.
  std::unique_ptr<AtomicOutput> out;
  std::unique_ptr<SpillFile> spill;

  // ZIP and ZIPS, through OpenEXRCore.
  CoreContext core;
  std::vector<ZipPart> zipParts;
  int encoded = 0;  // chunks packed and stored (in the file or the scratch file) of every part
  std::deque<Band> bands;
  struct Worker {
    exrzip::Encoder encoder;
    std::vector<uint8_t> raw;
  };
  tbb::enumerable_thread_specific<Worker> workers;
  std::mutex poolMutex;
  std::vector<std::unique_ptr<std::vector<uint8_t>>> pool;
  std::vector<std::vector<uint8_t>*> idle;

  // The other compressions, through the C++ library, which buffers and compresses its own chunks.
  std::unique_ptr<Imf::OutputFile> single;
  std::unique_ptr<Imf::MultiPartOutputFile> multi;
  std::vector<int> imfWritten;                   // rows in the file, per part
  std::vector<std::vector<ImfSegment>> segments;  // rows in the scratch file, per part

  void check(exr_result_t r, const char* what) const {
    if (r != EXR_ERR_SUCCESS) throw Error(file + ": cannot write EXR: " + what + ": " + exr_get_default_error_message(r));
  }
  SpillFile& spillFile() {
    if (!spill) spill = std::make_unique<SpillFile>(out->folder(), file);
    return *spill;
  }
  void openZip();
  void appendZip(int y0, int y1);
  void storeZipChunk(size_t part, int chunk, const uint8_t* data, size_t size);
  void appendImf(const Band& band);
  void writeImfRows(size_t part, int y0, int y1, const std::vector<const void*>& rows);
  // Closes and removes the temporary; every later call throws.
  void abandon() {
    spent = true;
    bands.clear();
    single.reset();
    multi.reset();
    if (core.ctx) {
      exr_finish(&core.ctx);
      core.ctx = nullptr;
    }
    spill.reset();
    if (out) out->discard();
  }
};

// Scanline parts with ZIP or ZIPS compression go through OpenEXRCore, each chunk packed and
// compressed here (core/exr_zip.h) on TBB and written in order, as Core requires. Imf's writer
// runs zlib on its own two-thread pool and so cannot use libdeflate; Core's encoding pipeline
// could take a compress routine, but it also writes each chunk as it finishes, and chunks must
// reach the file in order, so the packing is done here too. The headers give the parts' windows,
// compression, channels (all of one pixel type, half or float) and the other attributes, which
// are copied across (those prism writes: strings, floats, 3-vectors, 4x4 matrices).
void ExrRowWriter::State::openZip() {
  exr_context_initializer_t init = EXR_DEFAULT_CONTEXT_INITIALIZER;
  init.error_handler_fn = [](exr_const_context_t, exr_result_t, const char*) {};  // reported by `check`
  check(exr_start_write(&core.ctx, out->temporary().c_str(), EXR_WRITE_FILE_DIRECTLY, &init), "open");
  // Names up to 255 bytes, as Imf writes them; the file's long-names flag is set only if one is
  // longer than 31.
  check(exr_set_longname_support(core.ctx, 1), "long names");
  zipParts.resize(headers.size());
  static const std::set<std::string> required = {"channels", "compression", "dataWindow", "displayWindow",
                                                 "lineOrder", "pixelAspectRatio", "screenWindowCenter",
                                                 "screenWindowWidth", "name", "type"};
  for (size_t p = 0; p < headers.size(); ++p) {
    const Imf::Header& h = headers[p];
    int idx = 0;
    check(exr_add_part(core.ctx, h.hasName() ? h.name().c_str() : nullptr, EXR_STORAGE_SCANLINE, &idx), "part");
    const Imath::Box2i& dw = h.dataWindow();
    const Imath::Box2i& disp = h.displayWindow();
    const exr_attr_box2i_t cdw{{dw.min.x, dw.min.y}, {dw.max.x, dw.max.y}};
    const exr_attr_box2i_t cdisp{{disp.min.x, disp.min.y}, {disp.max.x, disp.max.y}};
    const exr_attr_v2f_t center{h.screenWindowCenter().x, h.screenWindowCenter().y};
    check(exr_initialize_required_attr(core.ctx, idx, &cdisp, &cdw, h.pixelAspectRatio(), &center,
                                       h.screenWindowWidth(), EXR_LINEORDER_INCREASING_Y,
                                       h.compression() == Imf::ZIPS_COMPRESSION ? EXR_COMPRESSION_ZIPS
                                                                                : EXR_COMPRESSION_ZIP),
          "header");
    ZipPart& l = zipParts[p];
    l.dw = dw;
    for (auto ch = h.channels().begin(); ch != h.channels().end(); ++ch) {
      l.half = ch.channel().type == Imf::HALF;
      check(exr_add_channel(core.ctx, idx, ch.name(), l.half ? EXR_PIXEL_HALF : EXR_PIXEL_FLOAT,
                            ch.channel().pLinear ? EXR_PERCEPTUALLY_LINEAR : EXR_PERCEPTUALLY_LOGARITHMIC, 1, 1),
            "channel");
    }
    for (auto it = h.begin(); it != h.end(); ++it) {
      const char* name = it.name();
      if (required.count(name)) continue;
      const Imf::Attribute& a = it.attribute();
      if (auto s = dynamic_cast<const Imf::StringAttribute*>(&a)) {
        check(exr_attr_set_string(core.ctx, idx, name, s->value().c_str()), name);
      } else if (auto f = dynamic_cast<const Imf::FloatAttribute*>(&a)) {
        check(exr_attr_set_float(core.ctx, idx, name, f->value()), name);
      } else if (auto v = dynamic_cast<const Imf::V3fAttribute*>(&a)) {
        const exr_attr_v3f_t cv{v->value().x, v->value().y, v->value().z};
        check(exr_attr_set_v3f(core.ctx, idx, name, &cv), name);
      } else if (auto m = dynamic_cast<const Imf::M44fAttribute*>(&a)) {
        exr_attr_m44f_t cm;
        std::memcpy(cm.m, m->value().getValue(), sizeof(cm.m));
        check(exr_attr_set_m44f(core.ctx, idx, name, &cm), name);
      } else {
        throw Error(file + ": cannot write EXR: attribute '" + std::string(name) + "' of type " + a.typeName() +
                    " has no zip writer copy (internal error)");
      }
    }
    // The order Core stores the channels in is the order a chunk packs them in.
    const exr_attr_chlist_t* list = nullptr;
    check(exr_get_channels(core.ctx, idx, &list), "channels");
    for (int k = 0; k < list->num_channels; ++k) {
      const std::string n = list->entries[k].name.str;
      const auto& named = parts[p].channels;
      auto at = std::find_if(named.begin(), named.end(), [&](const auto& e) { return e.first == n; });
      if (at == named.end()) throw Error(file + ": cannot write EXR: channel " + n + " has no data (internal error)");
      l.channels.push_back(at->second);
    }
  }
  check(exr_write_header(core.ctx), "header");
  // Known once the header is written: Core computes the chunk table then.
  for (size_t p = 0; p < zipParts.size(); ++p) {
    check(exr_get_scanlines_per_chunk(core.ctx, int(p), &zipParts[p].linesPerChunk), "scanlines per chunk");
    check(exr_get_chunk_count(core.ctx, int(p), &zipParts[p].chunks), "chunk count");
  }
}

// Core takes the parts one after another, each chunk by chunk in order. A chunk of the part being
// written goes to the file; one of a later part waits in the scratch file, and is moved to the file
// when every part before its own is whole.
void ExrRowWriter::State::storeZipChunk(size_t part, int chunk, const uint8_t* data, size_t size) {
  ZipPart& l = zipParts[part];
  if (chunk != l.written + int(l.spilled.size()))
    throw Error(file + ": cannot write EXR: chunk " + std::to_string(chunk) + " of part " + std::to_string(part) +
                " out of order (internal error)");
  if (part > current) {
    l.spilled.push_back({spillFile().append(data, size), size});
    return;
  }
  check(exr_write_scanline_chunk(core.ctx, int(part), l.dw.min.y + chunk * l.linesPerChunk, data, size), "chunk");
  ++l.written;
  std::vector<uint8_t> back;
  while (current < zipParts.size() && zipParts[current].written == zipParts[current].chunks) {
    if (++current == zipParts.size()) break;
    ZipPart& now = zipParts[current];
    for (const auto& [at, n] : now.spilled) {
      back.resize(n);
      spill->read(at, back.data(), n);
      check(exr_write_scanline_chunk(core.ctx, int(current), now.dw.min.y + now.written * now.linesPerChunk,
                                     back.data(), n),
            "chunk");
      ++now.written;
    }
    now.spilled.clear();
  }
}

// Packs and compresses the chunks rows [.., y1) complete, of every part, in file order: a token is
// one chunk in flight. Packing and compression run on all cores, storing in order on one; buffers
// are pooled across chunks so that a chunk maps no fresh memory.
void ExrRowWriter::State::appendZip(int, int y1) {
  const ZipPart& first = zipParts[0];
  const int ready = y1 == frame.data.y1 ? first.chunks : (y1 - frame.data.y0) / first.linesPerChunk;
  if (ready > encoded) {
    struct Item {
      int part = 0, chunk = 0;
      size_t size = 0;
      std::vector<uint8_t>* out = nullptr;
    };
    size_t part = 0;
    int chunk = encoded;
    const size_t tokens = size_t(2 * std::max(1, tbb::info::default_concurrency()));
    tbb::parallel_pipeline(
        tokens,
        tbb::make_filter<void, Item>(tbb::filter_mode::serial_in_order,
                                     [&](tbb::flow_control& fc) -> Item {
                                       if (chunk >= ready) {
                                         ++part;
                                         chunk = encoded;
                                       }
                                       if (part >= zipParts.size()) {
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
                                           const size_t n =
                                               packChunk(zipParts[size_t(item.part)], item.chunk, bands, wk.raw);
                                           item.size = wk.encoder.encode(wk.raw.data(), n, *item.out);
                                           return item;
                                         }) &
            tbb::make_filter<Item, void>(tbb::filter_mode::serial_in_order, [&](Item item) {
              storeZipChunk(size_t(item.part), item.chunk, item.out->data(), item.size);
              std::lock_guard<std::mutex> lock(poolMutex);
              idle.push_back(item.out);
            }));
    encoded = ready;
  }
  // Rows every part has packed are let go.
  const int done = frame.data.y0 + encoded * first.linesPerChunk;
  while (!bands.empty() && bands.front().y1 <= done) bands.pop_front();
}

// Rows [y0, y1) of `part`, each channel's rows (in the part's order) as the file's pixel type,
// through the C++ library, which copies them into its line buffers.
void ExrRowWriter::State::writeImfRows(size_t part, int y0, int y1, const std::vector<const void*>& rows) {
  const int w = frame.data.width();
  const bool half = options.pixelType == PixelType::Half;
  const size_t bytes = half ? sizeof(::half) : sizeof(float);
  // Slices are addressed by file coordinates: the buffer's first value is (data.x0, y0).
  const ptrdiff_t origin = (ptrdiff_t(frame.data.x0) + ptrdiff_t(y0) * w) * ptrdiff_t(bytes);
  Imf::FrameBuffer fb;
  for (size_t c = 0; c < parts[part].channels.size(); ++c) {
    // OpenEXR's Slice takes a non-const pointer but only reads through it when writing.
    char* base = const_cast<char*>(static_cast<const char*>(rows[c])) - origin;
    fb.insert(parts[part].channels[c].first,
              Imf::Slice(half ? Imf::HALF : Imf::FLOAT, base, bytes, bytes * size_t(w)));
  }
  if (single) {
    single->setFrameBuffer(fb);
    single->writePixels(y1 - y0);
  } else {
    Imf::OutputPart out(*multi, int(part));
    out.setFrameBuffer(fb);
    out.writePixels(y1 - y0);
  }
  imfWritten[part] = y1;
}

// Each part's rows go to the file when every part before it is whole (the whole frame given at once
// is written as writeExr always wrote it, part after part), and to the scratch file otherwise.
void ExrRowWriter::State::appendImf(const Band& band) {
  const size_t w = size_t(frame.data.width()), n = size_t(band.y1 - band.y0);
  const bool toHalf = options.pixelType == PixelType::Half;
  for (size_t p = 0; p < parts.size(); ++p) {
    const auto& channels = parts[p].channels;
    // The rows as stored: floats as given, or converted to half (Imath's rounding, as Imf's).
    std::vector<std::vector<half>> halves;
    std::vector<const void*> rows;
    for (const auto& [name, c] : channels) {
      if (toHalf) {
        halves.emplace_back(band.planes[c], band.planes[c] + n * w);
        rows.push_back(halves.back().data());
      } else {
        rows.push_back(band.planes[c]);
      }
    }
    const size_t rowBytes = w * n * (toHalf ? sizeof(half) : sizeof(float));
    if (p > current) {
      ImfSegment segment{band.y0, band.y1, 0};
      for (size_t c = 0; c < rows.size(); ++c) {
        const uint64_t at = spillFile().append(rows[c], rowBytes);
        if (c == 0) segment.at = at;
      }
      segments[p].push_back(segment);
      continue;
    }
    if (p == current && !segments[p].empty()) {
      std::vector<uint8_t> back;
      for (const ImfSegment& s : segments[p]) {
        const size_t bytes = w * size_t(s.y1 - s.y0) * (toHalf ? sizeof(half) : sizeof(float));
        back.resize(bytes * channels.size());
        spill->read(s.at, back.data(), back.size());
        std::vector<const void*> held;
        for (size_t c = 0; c < channels.size(); ++c) held.push_back(back.data() + c * bytes);
        writeImfRows(p, s.y0, s.y1, held);
      }
      segments[p].clear();
    }
    writeImfRows(p, band.y0, band.y1, rows);
    if (imfWritten[p] == frame.data.y1) ++current;
  }
}

// Runs `body`; whatever it throws gives the writer up (its temporary removed) and reaches the
// caller naming the file.
template <class Body>
void giveUpOnError(ExrRowWriter::State& s, Body&& body) {
  try {
    body();
  } catch (const Error&) {
    s.abandon();
    throw;
  } catch (const std::exception& e) {
    s.abandon();
    throw Error(s.file + ": cannot write EXR: " + e.what());
  }
}

ExrRowWriter::ExrRowWriter(const std::string& file, const ExrFrame& frame, const ExrWriteOptions& options)
    : s_(std::make_unique<State>()) {
  initThreads();
  State& s = *s_;
  s.file = file;
  s.frame = frame;
  s.options = options;
  if (frame.channels.empty()) throw Error(file + ": nothing to write: the image has no channels");
  std::set<std::string> names;
  for (const auto& c : frame.channels) {
    if (c.size() > kMaxExrChannelName)
      throw Error(file + ": cannot write EXR: channel name \"" + c.substr(0, 60) + "...\" is " +
                  std::to_string(c.size()) + " bytes, and OpenEXR stores at most " +
                  std::to_string(kMaxExrChannelName));
    if (!names.insert(c).second) throw Error(file + ": cannot write EXR: two channels are named \"" + c + "\"");
  }
  s.compression = parseCompression(options.compression, file);
  s.zip = s.compression == Imf::ZIP_COMPRESSION || s.compression == Imf::ZIPS_COMPRESSION;
  if (frame.data.empty())
    throw Error(file + ": cannot write EXR: the data window " + describeBox(frame.data) + " holds no pixels");
  if (options.parts == ExrParts::Single) {
    s.parts.push_back({});
    for (size_t i = 0; i < frame.channels.size(); ++i) s.parts[0].channels.push_back({frame.channels[i], i});
  } else {
    // Layers in channel order, as Image::layerNames gives them.
    std::vector<std::string> layers;
    for (const auto& c : frame.channels)
      if (const std::string l = splitChannelName(c).first; std::find(layers.begin(), layers.end(), l) == layers.end())
        layers.push_back(l);
    std::map<std::string, std::string> layerOfPart;
    // OpenEXR writes a file of one part as a single-part file, whose name readers ignore: there the
    // channels keep their layer.
    const bool unprefixed = layers.size() > 1;
    for (const auto& layer : layers) {
      WritePart part{layer.empty() ? kBeautyPartNames[0] : layer, {}};
      if (auto [at, fresh] = layerOfPart.emplace(part.name, layer); !fresh)
        throw Error(file + ": cannot write EXR: layer '" + (layer.empty() ? at->second : layer) + "' would be part '" +
                    part.name + "', the beauty's part; rename the layer (shuffle) or write parts: \"single\"");
      for (size_t i = 0; i < frame.channels.size(); ++i) {
        const auto [l, name] = splitChannelName(frame.channels[i]);
        if (l != layer) continue;
        // Unprefixed inside its part, unless the part's name reads as the beauty's: there the
        // prefix stays, so that a reader gives the layer back under its own name.
        part.channels.push_back({layer.empty() || (unprefixed && !isBeautyPartName(layer)) ? name : frame.channels[i], i});
      }
      s.parts.push_back(std::move(part));
    }
  }
  s.next = frame.data.y0;
  // Resolved and checked before any folder is made, so a refused output creates nothing.
  s.out = std::make_unique<AtomicOutput>(file);
  giveUpOnError(s, [&] {
    const Imf::PixelType type = options.pixelType == PixelType::Half ? Imf::HALF : Imf::FLOAT;
    for (const auto& part : s.parts) {
      Imf::Header header(toImath(frame.display), toImath(frame.data));
      header.compression() = s.compression;
      if (!part.name.empty()) {
        header.setName(part.name);
        header.setType(Imf::SCANLINEIMAGE);
      }
      if (frame.camera) addCameraAttributes(header, *frame.camera);
      for (const auto& [name, value] : frame.attributes) header.insert(name, Imf::StringAttribute(value));
      for (const auto& [name, c] : part.channels) header.channels().insert(name, Imf::Channel(type));
      s.headers.push_back(std::move(header));
    }
    if (s.zip) {
      s.openZip();
    } else {
      if (options.parts == ExrParts::Single)
        s.single = std::make_unique<Imf::OutputFile>(s.out->temporary().c_str(), s.headers[0]);
      else
        s.multi = std::make_unique<Imf::MultiPartOutputFile>(s.out->temporary().c_str(), s.headers.data(),
                                                             int(s.headers.size()));
      s.imfWritten.assign(s.parts.size(), frame.data.y0);
      s.segments.resize(s.parts.size());
    }
  });
}

ExrRowWriter::~ExrRowWriter() {
  if (s_ && !s_->spent) s_->abandon();
}

int ExrRowWriter::nextRow() const { return s_->next; }

void ExrRowWriter::append(const Image& rows) {
  State& s = *s_;
  const std::string& file = s.file;
  if (s.spent) throw Error(file + ": cannot write EXR: the writer was given up after an error, or finished");
  giveUpOnError(s, [&] {
    const Box& d = s.frame.data;
    const Box& got = rows.dataWindow();
    if (got.x0 != d.x0 || got.x1 != d.x1 || got.y0 != s.next || got.y1 <= got.y0 || got.y1 > d.y1)
      throw Error(file + ": cannot write EXR: rows " + describeBox(got) + " given where the next are rows from " +
                  std::to_string(s.next) + " of the data window " + describeBox(d));
    Band band{got.y0, got.y1, {}, {}};
    for (const auto& name : s.frame.channels) {
      const Channel* c = rows.find(name);
      if (!c) throw Error(file + ": cannot write EXR: rows from " + std::to_string(got.y0) + " have no channel '" + name + "'");
      band.planes.push_back(c->data->data());
      band.keep.push_back(c->data);
    }
    s.next = got.y1;
    if (s.zip) {
      s.bands.push_back(std::move(band));
      s.appendZip(got.y0, got.y1);
    } else {
      s.appendImf(band);
    }
  });
}

void ExrRowWriter::finish() {
  State& s = *s_;
  const std::string& file = s.file;
  if (s.spent) throw Error(file + ": cannot write EXR: the writer was given up after an error, or finished");
  giveUpOnError(s, [&] {
    if (s.next != s.frame.data.y1)
      throw Error(file + ": cannot write EXR: rows " + std::to_string(s.next) + " to " +
                  std::to_string(s.frame.data.y1 - 1) + " of the data window " + describeBox(s.frame.data) +
                  " were never given; nothing was written");
    if (s.zip) {
      const exr_result_t r = exr_finish(&s.core.ctx);
      s.core.ctx = nullptr;
      s.check(r, "finish");
    } else {
      s.single.reset();
      s.multi.reset();
    }
    s.spill.reset();
    s.out->commit();
    s.spent = true;
  });
}

void checkExrWriteOptions(const ExrWriteOptions& options, const std::string& file) {
  parseCompression(options.compression, file);
}

void writeExr(const Image& image, const std::string& file, const ExrWriteOptions& options) {
  ExrFrame frame{image.dataWindow(), image.displayWindow(), image.channelNames(), image.camera, image.attributes};
  ExrRowWriter writer(file, frame, options);
  writer.append(image);
  writer.finish();
}

}  // namespace prism

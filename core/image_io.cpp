// Image I/O apart from EXR's pixels, which core/exr_read.cpp and core/exr_write.cpp decode and encode
// (core/exr_stream.h: by bands of rows): EXR headers for callers that want no pixels, other formats
// and display images through OpenImageIO, whether an EXR reads to its end, and the atomic write
// every output goes through.
#include "core/image_io.h"

#include "core/color.h"
#include "core/error.h"
#include "core/exr_header.h"
#include "core/exr_internal.h"
#include "core/exr_stream.h"
#include "core/files.h"
#include "core/memory.h"
#include "core/oiio.h"
#include "core/output_path.h"

#include <OpenEXR/openexr.h>

#include <algorithm>
#include <filesystem>
#include <fstream>

namespace fs = std::filesystem;

namespace prism {

using namespace exrio;

namespace exrio {

AtomicOutput::AtomicOutput(const std::string& file) : file_(file) {
  // Resolved and checked before any folder is made, so a refused output creates nothing.
  target_ = outputTarget(file);
  ensureParentDirectory(target_);
  removeStaleTemporaries(target_);
  tmp_ = temporaryPathFor(target_);
  std::error_code ec;
  // Whatever is at our own temporary name is a leftover; a link there must not be written through.
  fs::remove(tmp_, ec);
}

AtomicOutput::~AtomicOutput() { discard(); }

std::string AtomicOutput::folder() const {
  const fs::path parent = fs::path(tmp_).parent_path();
  return parent.empty() ? std::string(".") : parent.string();
}

void AtomicOutput::commit() {
  // The write may have taken a while: the output must still be something we may replace.
  if (const std::string problem = outputPathProblem(target_); !problem.empty()) throw Error(file_ + ": " + problem);
  std::error_code ec;
  fs::rename(tmp_, target_, ec);
  if (ec) throw Error(file_ + ": cannot move the written file into place: " + ec.message());
  done_ = true;
}

void AtomicOutput::discard() {
  if (done_) return;
  std::error_code ec;
  fs::remove(tmp_, ec);
  done_ = true;
}

}  // namespace exrio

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

ImageHeader readImageHeader(const std::string& file, const ExrReadOptions& options) {
  requireInputFile(file);
  ImageHeader header;
  if (isExrPath(file)) {
    // The headers read and checked as every read of the file reads and checks them.
    const ExrRowReader reader(file, options);
    header.dataWindow = reader.dataWindow();
    header.displayWindow = reader.displayWindow();
    header.width = header.dataWindow.width();
    header.height = header.dataWindow.height();
    header.channels = reader.channels();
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

std::string exrIncompleteReason(const std::string& file) {
  std::error_code ec;
  if (!fs::is_regular_file(file, ec)) return "not a regular file";
  const uint64_t size = fs::file_size(file, ec);
  if (ec) return "cannot stat: " + ec.message();
  if (const std::string problem = exrHeaderProblem(file); !problem.empty()) return "damaged EXR header: " + problem;
  CoreContext c;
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
// EXR by bands of rows (core/exr_stream.h, issue 33): a band read is bit for bit the same rows of
// readExr for every kind of file (every compression, half, float and uint, tiled, multi-part, deep
// flattened, chunks stored out of order), whatever rows it starts and ends at; a band written is
// part of a file byte for byte what writeExr writes; a truncated input fails naming its file and a
// writer given up leaves nothing, and no earlier file damaged.
#include "core/error.h"
#include "core/exr_stream.h"
#include "core/image_io.h"
#include "tests/support.h"

#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfDeepFrameBuffer.h>
#include <OpenEXR/ImfDeepScanLineOutputFile.h>
#include <OpenEXR/ImfDeepTiledOutputFile.h>
#include <OpenEXR/ImfFrameBuffer.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfMultiPartOutputFile.h>
#include <OpenEXR/ImfOutputPart.h>
#include <OpenEXR/ImfPartType.h>
#include <OpenEXR/ImfTiledOutputPart.h>
#include <OpenEXR/openexr.h>
#include <Imath/half.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <set>

namespace fs = std::filesystem;
using namespace prism;
using namespace prism::test;

namespace {

// A data window off the origin, inside a larger frame, of a height no chunk size divides (ZIPS 1,
// ZIP 16, PIZ, B44 and DWAA 32 rows a chunk).
const Box kData{5, 3, 5 + 61, 3 + 45};
const Box kDisplay{0, 0, 80, 60};

Imath::Box2i toImathBox(const Box& b) { return {{b.x0, b.y0}, {b.x1 - 1, b.y1 - 1}}; }

// Row ranges (from the data window's top) that start and end inside chunks, on their edges, a
// single row at either end, and the whole window.
std::vector<std::pair<int, int>> rowRanges() {
  const int h = kData.height();
  return {{0, 1}, {0, 16}, {3, 20}, {15, 17}, {16, 32}, {17, 45}, {31, 33}, {h - 1, h}, {0, h}};
}

// Values that differ per channel and pixel, noisy where `noisy` (so a codec meets both).
Image testImage(const Box& data = kData, const Box& display = kDisplay) {
  Image image(data, display);
  const char* names[] = {"R", "G", "B", "A", "diffuse.R", "diffuse.G", "diffuse.B", "depth.Z"};
  std::mt19937 rng(33);
  std::uniform_real_distribution<float> noise(0.0f, 1.0f);
  for (int c = 0; c < 8; ++c) {
    std::vector<float> v(image.pixelCount());
    for (int y = 0; y < data.height(); ++y)
      for (int x = 0; x < data.width(); ++x)
        v[size_t(y) * size_t(data.width()) + size_t(x)] =
            c == 2 || c == 5 ? noise(rng) * 4.0f : 0.01f * float(c + 1) + 0.013f * float(x) + 0.1f * float(y);
    image.addChannel(names[c], std::move(v));
  }
  image.attributes["prism:materials"] = "{\"m\": 1}";
  Camera camera;
  camera.position = {1, 2, 3};
  camera.width = display.width();
  camera.height = display.height();
  image.camera = camera;
  return image;
}

// The value of channel `name` at pixel (x, y) of the frame (not of the data window).
float pixel(const Image& image, const std::string& name, int x, int y) {
  const Box& d = image.dataWindow();
  return (*image.channel(name).data)[size_t(y - d.y0) * size_t(d.width()) + size_t(x - d.x0)];
}

bool sameBits(const float* a, const float* b, size_t n) { return std::memcmp(a, b, n * sizeof(float)) == 0; }

// `band` holds rows [y0, y1) of `whole` exactly: windows, channels, every bit, camera and attributes.
void expectRowsOf(const Image& whole, const Image& band, int y0, int y1, const std::string& label) {
  const Box want{whole.dataWindow().x0, y0, whole.dataWindow().x1, y1};
  ASSERT_EQ(band.dataWindow(), want) << label;
  EXPECT_EQ(band.displayWindow(), whole.displayWindow()) << label;
  ASSERT_EQ(band.channelNames(), whole.channelNames()) << label;
  const size_t w = size_t(whole.width());
  for (const auto& c : whole.channels()) {
    const float* from = c.data->data() + size_t(y0 - whole.dataWindow().y0) * w;
    EXPECT_TRUE(sameBits(from, band.channel(c.name).data->data(), size_t(y1 - y0) * w))
        << label << " " << c.name << " rows [" << y0 << ", " << y1 << ")";
  }
  EXPECT_EQ(band.attributes, whole.attributes) << label;
  ASSERT_EQ(band.camera.has_value(), whole.camera.has_value()) << label;
  if (whole.camera) {
    EXPECT_EQ(band.camera->position, whole.camera->position) << label;
  }
}

// Every range of rowRanges() read through one reader against readExr of the whole file.
void expectBandsMatchReadExr(const std::string& file, const std::string& label,
                             const std::function<bool(const std::string&)>& wanted = {},
                             const ExrReadOptions& options = {}) {
  const Image whole = readExr(file, wanted, options);
  ExrRowReader reader(file, options);
  EXPECT_EQ(reader.dataWindow(), whole.dataWindow()) << label;
  EXPECT_EQ(reader.displayWindow(), whole.displayWindow()) << label;
  const int top = whole.dataWindow().y0, h = whole.height();
  for (auto [a, b] : rowRanges()) {
    if (b > h) continue;
    expectRowsOf(whole, reader.rows(top + a, top + b, wanted), top + a, top + b, label);
  }
}

std::string readBytes(const std::string& file) {
  std::ifstream in(file, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

std::set<std::string> filesIn(const std::string& dir) {
  std::set<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) names.insert(e.path().filename().string());
  return names;
}

ExrFrame frameOf(const Image& image) {
  return {image.dataWindow(), image.displayWindow(), image.channelNames(), image.camera, image.attributes};
}

// Rows [y0, y1) of `image` as an image of their own (buffers copied).
Image rowsOf(const Image& image, int y0, int y1) {
  const Box& d = image.dataWindow();
  Image band(Box{d.x0, y0, d.x1, y1}, image.displayWindow());
  const size_t w = size_t(d.width());
  for (const auto& c : image.channels()) {
    const float* from = c.data->data() + size_t(y0 - d.y0) * w;
    band.addChannel(c.name, std::vector<float>(from, from + size_t(y1 - y0) * w));
  }
  return band;
}

// Writes `image` through an ExrRowWriter in bands of the given heights, repeated until the rows run out.
void writeInBands(const Image& image, const std::string& file, const ExrWriteOptions& options,
                  const std::vector<int>& heights) {
  ExrRowWriter writer(file, frameOf(image), options);
  const Box& d = image.dataWindow();
  for (size_t k = 0; writer.nextRow() < d.y1; ++k) {
    const int y = writer.nextRow();
    writer.append(rowsOf(image, y, std::min(d.y1, y + heights[k % heights.size()])));
  }
  writer.finish();
}

// A file written by Imf alone: one part per spec, its pattern values as the stored type.
struct PartSpec {
  std::string name;
  std::vector<std::string> channels;
  Imf::PixelType type = Imf::FLOAT;
  Imf::Compression compression = Imf::ZIP_COMPRESSION;
  bool tiled = false;
  Imf::LineOrder order = Imf::INCREASING_Y;
};

float pattern(int c, int x, int y) { return 0.25f * float(c) + 0.5f * float(x % 7) + float(y % 11); }

void writeWithImf(const std::string& file, const std::vector<PartSpec>& specs) {
  std::vector<Imf::Header> headers;
  for (const auto& s : specs) {
    Imf::Header h(toImathBox(kDisplay), toImathBox(kData));
    if (specs.size() > 1) h.setName(s.name);
    h.setType(s.tiled ? Imf::TILEDIMAGE : Imf::SCANLINEIMAGE);
    if (s.tiled) h.setTileDescription(Imf::TileDescription(16, 8));
    h.compression() = s.compression;
    h.lineOrder() = s.order;
    for (const auto& n : s.channels) h.channels().insert(n, Imf::Channel(s.type));
    headers.push_back(h);
  }
  Imf::MultiPartOutputFile out(file.c_str(), headers.data(), int(headers.size()));
  const int w = kData.width(), h = kData.height();
  for (size_t p = 0; p < specs.size(); ++p) {
    const PartSpec& s = specs[p];
    const size_t size = s.type == Imf::HALF ? 2 : 4;
    std::vector<std::vector<char>> planes;
    Imf::FrameBuffer fb;
    for (size_t c = 0; c < s.channels.size(); ++c) {
      planes.emplace_back(size_t(w) * size_t(h) * size);
      for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
          const float v = pattern(int(p * 10 + c), x, y);
          char* at = planes.back().data() + (size_t(y) * size_t(w) + size_t(x)) * size;
          if (s.type == Imf::HALF) {
            const half hv(v);
            std::memcpy(at, &hv, 2);
          } else if (s.type == Imf::UINT) {
            const unsigned u = unsigned(v * 4.0f);
            std::memcpy(at, &u, 4);
          } else {
            std::memcpy(at, &v, 4);
          }
        }
      char* base = planes.back().data() - (ptrdiff_t(kData.x0) + ptrdiff_t(kData.y0) * w) * ptrdiff_t(size);
      fb.insert(s.channels[c], Imf::Slice(s.type, base, size, size * size_t(w)));
    }
    if (s.tiled) {
      Imf::TiledOutputPart part(out, int(p));
      part.setFrameBuffer(fb);
      part.writeTiles(0, part.numXTiles(0) - 1, 0, part.numYTiles(0) - 1);
    } else {
      Imf::OutputPart part(out, int(p));
      part.setFrameBuffer(fb);
      part.writePixels(h);
    }
  }
}

}  // namespace

// Every compression prism writes, in float and half, single part and one part per layer: each
// range of rows is the same bits as readExr's, and readExr's whole frame is what was written (so
// the two cannot agree by both being wrong on a lossless codec).
TEST(ExrStream, RowsAreReadExrsRowsForEveryCompression) {
  const std::string dir = scratchDir();
  const Image image = testImage();
  for (const char* compression : {"none", "rle", "zips", "zip", "piz", "pxr24", "b44", "b44a", "dwaa", "dwab"})
    for (PixelType type : {PixelType::Float, PixelType::Half})
      for (ExrParts parts : {ExrParts::Single, ExrParts::PerLayer}) {
        const std::string label = std::string(compression) + (type == PixelType::Half ? " half" : " float") +
                                  (parts == ExrParts::PerLayer ? " per layer" : "");
        const std::string file = dir + "/" + std::to_string(std::hash<std::string>()(label)) + ".exr";
        ExrWriteOptions options;
        options.compression = compression;
        options.pixelType = type;
        options.parts = parts;
        writeExr(image, file, options);
        expectBandsMatchReadExr(file, label);
        // Two layers of four: the parts and channels not asked for are skipped alike.
        expectBandsMatchReadExr(file, label + " (diffuse, depth)", [](const std::string& n) {
          return n.rfind("diffuse.", 0) == 0 || n == "depth.Z";
        });
        const std::string c = compression;
        if (type == PixelType::Float && (c == "none" || c == "zip" || c == "zips" || c == "piz" || c == "rle")) {
          const Image back = readExr(file);
          for (const auto& ch : image.channels())
            EXPECT_TRUE(sameBits(ch.data->data(), back.channel(ch.name).data->data(), image.pixelCount()))
                << label << " " << ch.name;
        }
      }
}

// Files from OpenEXR's own writer: half, float and uint channels (zip: OpenEXRCore's path with
// libdeflate; piz: Imf's), tiled parts, and a multi-part file mixing them all.
TEST(ExrStream, RowsOfImfFilesTiledMultiPartAndUint) {
  const std::string dir = scratchDir();
  for (Imf::PixelType type : {Imf::FLOAT, Imf::HALF, Imf::UINT})
    for (Imf::Compression compression : {Imf::ZIP_COMPRESSION, Imf::ZIPS_COMPRESSION, Imf::PIZ_COMPRESSION,
                                         Imf::NO_COMPRESSION, Imf::B44_COMPRESSION})
      for (bool tiled : {false, true}) {
        const std::string label = std::to_string(int(type)) + "/" + std::to_string(int(compression)) +
                                  (tiled ? " tiled" : " scanline");
        const std::string file = dir + "/t" + std::to_string(int(type)) + "_" + std::to_string(int(compression)) +
                                 (tiled ? "_tiled" : "") + ".exr";
        writeWithImf(file, {{"", {"R", "G", "B"}, type, compression, tiled}});
        expectBandsMatchReadExr(file, label);
        // The values written: the band code and the whole frame cannot both be off.
        ExrRowReader reader(file);
        const Image band = reader.rows(kData.y0 + 9, kData.y0 + 27);
        const float want = type == Imf::UINT ? float(unsigned(pattern(1, 4, 9) * 4.0f)) : pattern(1, 4, 9);
        EXPECT_EQ(pixel(band, "G", kData.x0 + 4, kData.y0 + 9), want) << label;
        EXPECT_EQ(pixel(band, "B", kData.x0 + 60, kData.y0 + 26), type == Imf::UINT ? float(unsigned(pattern(2, 60, 26) * 4.0f))
                                                                                   : pattern(2, 60, 26))
            << label;
      }
  const std::string multi = dir + "/multi.exr";
  writeWithImf(multi, {{"rgba", {"R", "G", "B", "A"}, Imf::HALF, Imf::PIZ_COMPRESSION},
                       {"diffuse", {"R", "G", "B"}, Imf::FLOAT, Imf::ZIP_COMPRESSION},
                       {"depth", {"Z"}, Imf::FLOAT, Imf::ZIPS_COMPRESSION, true},
                       {"spec", {"R", "G", "B"}, Imf::HALF, Imf::DWAA_COMPRESSION}});
  expectBandsMatchReadExr(multi, "multi-part");
  EXPECT_EQ(ExrRowReader(multi).channels(), readImageHeader(multi).channels);
  EXPECT_EQ(ExrRowReader(multi).rows(kData.y0 + 2, kData.y0 + 5).channelNames(), readExr(multi).channelNames());
}

namespace {

// A deep file of kData's window: each pixel 0 to 3 samples of R, A and Z in no depth order;
// scanline or in 4x4 tiles, ZIPS (a chunk a row) or RLE.
void writeDeep(const std::string& file, bool tiled, Imf::Compression compression) {
  const int w = kData.width(), h = kData.height();
  const size_t n = size_t(w) * size_t(h);
  std::vector<unsigned> counts(n);
  std::vector<std::vector<float>> values(3);
  for (size_t i = 0; i < n; ++i) {
    counts[i] = unsigned((i * 7 + i / 13) % 4);
    for (unsigned k = 0; k < counts[i]; ++k) {
      values[0].push_back(0.1f * float(k + 1) + 0.001f * float(i % 97));
      values[1].push_back(0.2f + 0.15f * float(k));
      values[2].push_back(float((k * 5 + i) % 7) + 1.0f);
    }
  }
  const char* names[] = {"R", "A", "Z"};
  std::vector<std::vector<float*>> pointers(3, std::vector<float*>(n));
  for (size_t c = 0; c < 3; ++c)
    for (size_t i = 0, offset = 0; i < n; offset += counts[i++]) pointers[c][i] = values[c].data() + offset;
  const ptrdiff_t origin = ptrdiff_t(kData.x0) + ptrdiff_t(kData.y0) * w;
  Imf::DeepFrameBuffer fb;
  fb.insertSampleCountSlice(Imf::Slice(Imf::UINT, reinterpret_cast<char*>(counts.data() - origin), sizeof(unsigned),
                                       sizeof(unsigned) * size_t(w)));
  for (size_t c = 0; c < 3; ++c)
    fb.insert(names[c], Imf::DeepSlice(Imf::FLOAT, reinterpret_cast<char*>(pointers[c].data() - origin), sizeof(float*),
                                       sizeof(float*) * size_t(w), sizeof(float)));
  Imf::Header header(toImathBox(kDisplay), toImathBox(kData));
  header.setType(tiled ? Imf::DEEPTILE : Imf::DEEPSCANLINE);
  header.compression() = compression;
  if (tiled) header.setTileDescription(Imf::TileDescription(4, 4));
  for (const char* c : names) header.channels().insert(c, Imf::Channel(Imf::FLOAT));
  if (tiled) {
    Imf::DeepTiledOutputFile out(file.c_str(), header);
    out.setFrameBuffer(fb);
    out.writeTiles(0, out.numXTiles() - 1, 0, out.numYTiles() - 1);
  } else {
    Imf::DeepScanLineOutputFile out(file.c_str(), header);
    out.setFrameBuffer(fb);
    out.writePixels(h);
  }
}

}  // namespace

TEST(ExrStream, RowsOfDeepFilesFlattenAsReadExrFlattens) {
  const std::string dir = scratchDir();
  ExrReadOptions flatten;
  flatten.deep = DeepMode::Flatten;
  for (bool tiled : {false, true})
    for (Imf::Compression compression : {Imf::ZIPS_COMPRESSION, Imf::RLE_COMPRESSION}) {
      const std::string file = dir + "/deep" + (tiled ? "_tiled" : "") + std::to_string(int(compression)) + ".exr";
      writeDeep(file, tiled, compression);
      const std::string label = std::string(tiled ? "deep tiled" : "deep scanline") + " " + std::to_string(int(compression));
      expectBandsMatchReadExr(file, label, {}, flatten);
      // Something was composited: a flattened R of zeros everywhere would match too.
      const Image whole = readExr(file, {}, flatten);
      float sum = 0;
      for (float v : plane(whole, "R")) sum += v;
      EXPECT_GT(sum, 1.0f) << label;
    }
  const std::string file = dir + "/deep0.exr";
  writeDeep(file, false, Imf::ZIPS_COMPRESSION);
  EXPECT_THROW(ExrRowReader{file}, DeepExrError);
}

namespace {

// The data offsets of a scanline part's chunks, in chunk order, as its chunk table gives them.
std::vector<uint64_t> chunkOffsets(const std::string& file) {
  exr_context_t ctx = nullptr;
  exr_context_initializer_t init = EXR_DEFAULT_CONTEXT_INITIALIZER;
  std::vector<uint64_t> offsets;
  if (exr_start_read(&ctx, file.c_str(), &init) != EXR_ERR_SUCCESS) return offsets;
  int32_t chunks = 0, lines = 1;
  exr_get_chunk_count(ctx, 0, &chunks);
  exr_get_scanlines_per_chunk(ctx, 0, &lines);
  for (int c = 0; c < chunks; ++c) {
    exr_chunk_info_t info;
    if (exr_read_scanline_chunk_info(ctx, 0, kData.y0 + c * lines, &info) == EXR_ERR_SUCCESS)
      offsets.push_back(info.data_offset);
  }
  exr_finish(&ctx);
  return offsets;
}

}  // namespace

// DECREASING_Y stores the last rows' chunk first; RANDOM_Y (tiled) stores tiles in any order, as a
// renderer finishes them. Rows are found through the chunk table, not by walking the file.
TEST(ExrStream, ChunksStoredOutOfOrderReadRight) {
  const std::string dir = scratchDir();
  struct Case {
    const char* name;
    Imf::Compression compression;
    bool tiled;
    Imf::LineOrder order;
  };
  const Case cases[] = {{"zip_decreasing", Imf::ZIP_COMPRESSION, false, Imf::DECREASING_Y},
                        {"piz_decreasing", Imf::PIZ_COMPRESSION, false, Imf::DECREASING_Y},
                        {"none_decreasing", Imf::NO_COMPRESSION, false, Imf::DECREASING_Y},
                        {"zip_tiled_random", Imf::ZIP_COMPRESSION, true, Imf::RANDOM_Y},
                        {"zip_tiled_decreasing", Imf::ZIP_COMPRESSION, true, Imf::DECREASING_Y}};
  for (const Case& c : cases) {
    const std::string file = dir + "/" + c.name + ".exr";
    writeWithImf(file, {{"", {"R", "G"}, Imf::FLOAT, c.compression, c.tiled, c.order}});
    if (!c.tiled) {
      // The file is what the test says: its first rows' chunk lies after its last rows'.
      const auto offsets = chunkOffsets(file);
      ASSERT_GE(offsets.size(), 2u) << c.name;
      EXPECT_GT(offsets.front(), offsets.back()) << c.name;
    }
    ExrRowReader reader(file);
    for (auto [a, b] : rowRanges()) {
      const Image band = reader.rows(kData.y0 + a, kData.y0 + b);
      bool right = true;
      for (int y = band.dataWindow().y0; y < band.dataWindow().y1; ++y)
        for (int x = kData.x0; x < kData.x1; ++x)
          right = right && pixel(band, "R", x, y) == pattern(0, x - kData.x0, y - kData.y0) &&
                  pixel(band, "G", x, y) == pattern(1, x - kData.x0, y - kData.y0);
      EXPECT_TRUE(right) << c.name << " rows [" << a << ", " << b << ")";
    }
    expectBandsMatchReadExr(file, c.name);
  }
}

// A file cut part way through its chunks (a copy that ran out of disk): the rows whose chunks are
// gone fail naming the file, through Core (zip, zips, piz) and Imf (dwaa) alike, and a writer fed from it
// leaves neither its output nor a temporary, and an earlier file at that path as it was.
TEST(ExrStream, TruncatedFileFailsNamingItAndTheWriterLeavesNothing) {
  const std::string dir = scratchDir();
  const Image image = testImage();
  for (const char* compression : {"zip", "zips", "piz", "dwaa"})
    for (ExrParts parts : {ExrParts::Single, ExrParts::PerLayer}) {
      const std::string label = std::string(compression) + (parts == ExrParts::PerLayer ? " per layer" : "");
      const std::string sub = dir + "/" + compression + (parts == ExrParts::PerLayer ? "_layers" : "");
      fs::create_directories(sub);
      const std::string whole = sub + "/whole.exr", cut = sub + "/cut.exr";
      ExrWriteOptions options;
      options.compression = compression;
      writeExr(image, whole, options);
      // Cut inside the last chunk: the rows before it read, and a writer gets them first.
      const std::string bytes = readBytes(whole);
      const auto offsets = chunkOffsets(whole);
      ASSERT_GE(offsets.size(), 2u) << label;
      writeText(cut, bytes.substr(0, offsets.back() + 10));
      const std::string message = errorOf([&] { readExr(cut); });
      EXPECT_NE(message.find(cut), std::string::npos) << label << ": " << message;

      // An earlier output at the path, and a writer (one part per layer: later parts wait in a
      // scratch file) fed band by band from the cut file until it fails.
      const std::string output = sub + "/out.exr";
      writeText(output, "an earlier frame");
      ExrWriteOptions outOptions;
      outOptions.parts = parts;
      std::string failure;
      int rowsWritten = 0;
      try {
        ExrRowReader reader(cut);
        ExrRowWriter writer(output, frameOf(image), outOptions);
        for (int y = kData.y0; y < kData.y1; y += 5) {
          writer.append(reader.rows(y, std::min(kData.y1, y + 5)));
          rowsWritten = writer.nextRow() - kData.y0;
        }
        writer.finish();
      } catch (const Error& e) {
        failure = e.what();
      }
      std::printf("%s: %s\n", label.c_str(), failure.c_str());
      EXPECT_NE(failure.find(cut), std::string::npos) << label << ": " << failure;
      EXPECT_GT(rowsWritten, 0) << label << ": the writer never got rows, so it had nothing to leave";
      EXPECT_EQ(readText(output), "an earlier frame") << label;
      EXPECT_EQ(filesIn(sub), (std::set<std::string>{"whole.exr", "cut.exr", "out.exr"})) << label;
    }
}

// Bands of 1, 7, 16, 17 rows, all rows and irregular ones give the file writeExr writes, byte for
// byte: ZIP and ZIPS (OpenEXRCore and libdeflate) and the other compressions (Imf), float and half,
// one part and one part per layer. Read back, the pixels are the image's (lossless codecs) or
// readExr's of writeExr's file (all).
TEST(ExrStream, WriterInBandsWritesWriteExrsBytes) {
  const std::string dir = scratchDir();
  const Image image = testImage();
  const std::vector<std::vector<int>> bandings = {{1}, {7}, {16}, {17}, {kData.height()}, {3, 1, 20, 2, 9}};
  for (const char* compression : {"zip", "zips", "none", "rle", "piz", "pxr24", "b44", "dwaa"})
    for (PixelType type : {PixelType::Float, PixelType::Half})
      for (ExrParts parts : {ExrParts::Single, ExrParts::PerLayer}) {
        const std::string label = std::string(compression) + (type == PixelType::Half ? " half" : " float") +
                                  (parts == ExrParts::PerLayer ? " per layer" : "");
        ExrWriteOptions options;
        options.compression = compression;
        options.pixelType = type;
        options.parts = parts;
        const std::string reference = dir + "/reference.exr";
        writeExr(image, reference, options);
        const std::string want = readBytes(reference);
        const Image wantPixels = readExr(reference);
        for (const auto& bands : bandings) {
          const std::string file = dir + "/banded.exr";
          writeInBands(image, file, options, bands);
          EXPECT_TRUE(readBytes(file) == want) << label << ", bands of " << bands[0] << (bands.size() > 1 ? "..." : "");
          const Image back = readExr(file);
          expectRowsOf(wantPixels, back, kData.y0, kData.y1, label);
        }
        EXPECT_EQ(filesIn(dir), (std::set<std::string>{"reference.exr", "banded.exr"})) << label;
      }
  // The reference is the image itself, not only writeExr's file: float zip decodes to every bit.
  ExrWriteOptions zip;
  writeInBands(image, dir + "/zip.exr", zip, {7});
  const Image back = readExr(dir + "/zip.exr");
  for (const auto& ch : image.channels())
    EXPECT_TRUE(sameBits(ch.data->data(), back.channel(ch.name).data->data(), image.pixelCount())) << ch.name;
}

// finish() before the last row throws naming the file and leaves nothing: no output, no temporary.
TEST(ExrStream, FinishWithRowsMissingThrowsAndLeavesNothing) {
  const std::string dir = scratchDir();
  const Image image = testImage();
  for (const char* compression : {"zip", "piz"})
    for (ExrParts parts : {ExrParts::Single, ExrParts::PerLayer}) {
      const std::string file = dir + "/out.exr";
      ExrWriteOptions options;
      options.compression = compression;
      options.parts = parts;
      ExrRowWriter writer(file, frameOf(image), options);
      writer.append(rowsOf(image, kData.y0, kData.y0 + 20));
      const std::string message = errorOf([&] { writer.finish(); });
      EXPECT_NE(message.find(file), std::string::npos) << compression << ": " << message;
      EXPECT_NE(message.find("never given"), std::string::npos) << compression << ": " << message;
      EXPECT_TRUE(filesIn(dir).empty()) << compression;
      // Spent: it takes no more rows and does not finish later.
      EXPECT_THROW(writer.append(rowsOf(image, kData.y0 + 20, kData.y1)), Error);
      EXPECT_THROW(writer.finish(), Error);
      EXPECT_TRUE(filesIn(dir).empty()) << compression;
    }
  // A writer destroyed unfinished (an exception upstream) removes its temporary too.
  {
    ExrRowWriter writer(dir + "/dropped.exr", frameOf(image));
    writer.append(rowsOf(image, kData.y0, kData.y0 + 33));
    EXPECT_FALSE(filesIn(dir).empty());  // the temporary, while it writes
  }
  EXPECT_TRUE(filesIn(dir).empty());
}

// Rows out of order, of another width or without a channel are refused naming the file.
TEST(ExrStream, WriterRefusesRowsThatAreNotTheNext) {
  const std::string dir = scratchDir();
  const Image image = testImage();
  const std::string file = dir + "/out.exr";
  const auto refuses = [&](const std::function<void(ExrRowWriter&)>& feed, const char* what) {
    ExrRowWriter writer(file, frameOf(image));
    writer.append(rowsOf(image, kData.y0, kData.y0 + 4));
    const std::string message = errorOf([&] { feed(writer); });
    EXPECT_NE(message.find(file), std::string::npos) << what << ": " << message;
  };
  refuses([&](ExrRowWriter& w) { w.append(rowsOf(image, kData.y0 + 5, kData.y0 + 9)); }, "a gap");
  refuses([&](ExrRowWriter& w) { w.append(rowsOf(image, kData.y0, kData.y0 + 4)); }, "rows again");
  refuses([&](ExrRowWriter& w) { w.append(Image(Box{0, kData.y0 + 4, 10, kData.y0 + 6}, kDisplay)); }, "narrower");
  refuses([&](ExrRowWriter& w) {
    Image band = rowsOf(image, kData.y0 + 4, kData.y0 + 8);
    Image missing(band.dataWindow(), band.displayWindow());
    missing.addChannel("R", band.channel("R").data);
    w.append(missing);
  }, "a channel missing");
  EXPECT_TRUE(filesIn(dir).empty());
}

// What writeExr refuses, the constructor refuses, before it makes the output's folder.
TEST(ExrStream, WriterChecksLikeWriteExrBeforeCreatingAnything) {
  const std::string dir = scratchDir();
  const std::string file = dir + "/sub/out.exr";
  ExrFrame frame{kData, kDisplay, {"R", "G"}, std::nullopt, {}};
  const auto refused = [&](const ExrFrame& f, const ExrWriteOptions& o, const std::string& words) {
    const std::string message = errorOf([&] { ExrRowWriter writer(file, f, o); });
    EXPECT_NE(message.find(file), std::string::npos) << message;
    EXPECT_NE(message.find(words), std::string::npos) << message;
    EXPECT_FALSE(fs::exists(dir + "/sub")) << message;
  };
  ExrFrame twice = frame;
  twice.channels.push_back("R");
  refused(twice, {}, "two channels are named \"R\"");
  ExrFrame longName = frame;
  longName.channels.push_back(std::string(300, 'x'));
  refused(longName, {}, "at most 255");
  ExrWriteOptions unknown;
  unknown.compression = "lzw";
  refused(frame, unknown, "unknown EXR compression 'lzw'");
  ExrFrame none = frame;
  none.channels.clear();
  refused(none, {}, "no channels");
  ExrFrame beauty = frame;
  beauty.channels = {"R", "rgba.R"};
  ExrWriteOptions perLayer;
  perLayer.parts = ExrParts::PerLayer;
  refused(beauty, perLayer, "the beauty's part");
  // And the same words from writeExr, which is this writer given the whole frame.
  EXPECT_NE(errorOf([&] { writeExr(testImage(), file, unknown); }).find("unknown EXR compression"), std::string::npos);
}

// Rows outside the data window, or none, are refused naming the file.
TEST(ExrStream, ReaderRefusesRowsOutsideTheDataWindow) {
  const std::string dir = scratchDir();
  const std::string file = dir + "/in.exr";
  writeExr(testImage(), file);
  ExrRowReader reader(file);
  for (auto [a, b] : std::vector<std::pair<int, int>>{{kData.y0 - 1, kData.y0 + 2},
                                                      {kData.y1 - 2, kData.y1 + 1},
                                                      {kData.y0 + 4, kData.y0 + 4},
                                                      {kData.y0 + 6, kData.y0 + 5}}) {
    const std::string message = errorOf([&] { reader.rows(a, b); });
    EXPECT_NE(message.find(file), std::string::npos) << a << " " << b << ": " << message;
  }
  // The reader still reads after a refusal.
  EXPECT_EQ(reader.rows(kData.y1 - 1, kData.y1).height(), 1);
}

// ZIP and ZIPS through libdeflate (core/exr_zip.h): prism's zip files are read bit for bit by
// stock OpenEXR (Imf) and OpenImageIO, and files stock OpenEXR wrote decode through prism's
// libdeflate reader to exactly what Imf decodes from them: half, float and uint channels, width 1,
// heights that are not a multiple of a chunk, data windows off the origin. A damaged chunk is an
// error naming the file.
#include "core/error.h"
#include "core/exr_zip.h"
#include "core/image_io.h"
#include "tests/support.h"

#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfFrameBuffer.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfInputFile.h>
#include <OpenEXR/ImfMultiPartInputFile.h>
#include <OpenEXR/ImfInputPart.h>
#include <OpenEXR/ImfOutputFile.h>
#include <OpenEXR/openexr.h>
#include <OpenImageIO/imageio.h>
#include <Imath/half.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <fstream>
#include <iterator>
#include <random>

using namespace prism;
using namespace prism::test;

namespace {

// OpenEXR 3.1's own byte steps (internal_zip.c, apply_zip_impl and undo_zip_impl, scalar).
std::vector<uint8_t> referenceSplit(const std::vector<uint8_t>& raw) {
  std::vector<uint8_t> out(raw.size());
  if (raw.empty()) return out;
  uint8_t* t1 = out.data();
  uint8_t* t2 = t1 + (raw.size() + 1) / 2;
  for (size_t i = 0; i < raw.size();) {
    *(t1++) = raw[i++];
    if (i < raw.size()) *(t2++) = raw[i++];
  }
  int p = out[0];
  for (size_t i = 1; i < out.size(); ++i) {
    const int d = int(out[i]) - p + (128 + 256);
    p = out[i];
    out[i] = uint8_t(d);
  }
  return out;
}

std::vector<uint8_t> randomBytes(size_t n, unsigned seed) {
  std::mt19937 rng(seed);
  std::vector<uint8_t> v(n);
  for (auto& b : v) b = uint8_t(rng());
  return v;
}

TEST(ExrZip, ByteStepsMatchOpenExrsAndUndoThemselves) {
  for (size_t n : {size_t(0), size_t(1), size_t(2), size_t(3), size_t(15), size_t(16), size_t(17), size_t(31),
                   size_t(32), size_t(33), size_t(34), size_t(1000), size_t(4097), size_t(368640)}) {
    const std::vector<uint8_t> raw = randomBytes(n, unsigned(n));
    std::vector<uint8_t> split(n), back(n);
    exrzip::split(raw.data(), n, split.data());
    EXPECT_EQ(split, referenceSplit(raw)) << n << " bytes";
    exrzip::merge(split.data(), n, back.data());
    EXPECT_EQ(back, raw) << n << " bytes";
  }
}

TEST(ExrZip, EncoderStoresIncompressibleChunksRawAndDecoderTakesThemBack) {
  exrzip::Encoder encoder;
  exrzip::Decoder decoder;
  for (size_t n : {size_t(1), size_t(2), size_t(64), size_t(100000)}) {
    const std::vector<uint8_t> noise = randomBytes(n, 7);
    std::vector<uint8_t> stored, back(n);
    const size_t size = encoder.encode(noise.data(), n, stored);
    EXPECT_LE(size, n);
    ASSERT_TRUE(decoder.decode(stored.data(), size, back.data(), n)) << n;
    EXPECT_EQ(back, noise) << n;
    const std::vector<uint8_t> flat(n, 3);
    const size_t flatSize = encoder.encode(flat.data(), n, stored);
    if (n >= 64) {
      EXPECT_LT(flatSize, n / 4);
    }
    ASSERT_TRUE(decoder.decode(stored.data(), flatSize, back.data(), n)) << n;
    EXPECT_EQ(back, flat) << n;
  }
}

// Values whose low mantissa bits are all in use (a wrong byte shows) but that vary smoothly
// enough to compress, so that chunks are zlib streams and not stored raw (checked below).
float value(int channel, int x, int y) {
  return 0.37f * float(x) - 1.3f * float(y) + 0.01f * float(channel) + 0.001f * float((x * 7 + y * 3) % 5) + 0.1234567f;
}

struct Window {
  const char* label;
  Imath::Box2i dw;
};
const Window kWindows[] = {
    {"64x48", {{0, 0}, {63, 47}}},
    {"width 1, 37 lines", {{0, 0}, {0, 36}}},
    {"17x33 at (-3, 5)", {{-3, 5}, {13, 37}}},
    {"1x1", {{4, 9}, {4, 9}}},
    {"256x20 at (10, -4)", {{10, -4}, {265, 15}}},  // zips lines long enough to be compressed
};

// A file written by stock OpenEXR (Imf, zlib), channels A, B, C of `type`.
void writeStock(const std::string& file, const Imath::Box2i& dw, Imf::PixelType type, Imf::Compression compression) {
  Imf::Header h(Imath::Box2i({0, 0}, {63, 47}), dw);
  h.compression() = compression;
  const int w = dw.max.x - dw.min.x + 1, ht = dw.max.y - dw.min.y + 1;
  const char* names[] = {"A", "B", "C"};
  std::vector<std::vector<float>> f(3);
  std::vector<std::vector<half>> hf(3);
  std::vector<std::vector<uint32_t>> u(3);
  Imf::FrameBuffer fb;
  const ptrdiff_t origin = ptrdiff_t(dw.min.x) + ptrdiff_t(dw.min.y) * w;
  for (int c = 0; c < 3; ++c) {
    h.channels().insert(names[c], Imf::Channel(type));
    for (int y = 0; y < ht; ++y)
      for (int x = 0; x < w; ++x) {
        const float v = value(c, x, y);
        f[size_t(c)].push_back(v);
        hf[size_t(c)].push_back(half(v));
        u[size_t(c)].push_back(uint32_t(std::abs(v) * 1000.0f) + (uint32_t(x) << 20));
      }
    char* base = type == Imf::HALF    ? reinterpret_cast<char*>(hf[size_t(c)].data() - origin)
                 : type == Imf::UINT ? reinterpret_cast<char*>(u[size_t(c)].data() - origin)
                                     : reinterpret_cast<char*>(f[size_t(c)].data() - origin);
    const size_t bytes = type == Imf::HALF ? 2 : 4;
    fb.insert(names[c], Imf::Slice(type, base, bytes, bytes * size_t(w)));
  }
  Imf::OutputFile out(file.c_str(), h);
  out.setFrameBuffer(fb);
  out.writePixels(ht);
}

// Every channel of part 0 as floats, decoded by stock OpenEXR (Imf, zlib).
std::map<std::string, std::vector<float>> readStock(const std::string& file, int part = 0) {
  Imf::MultiPartInputFile in(file.c_str());
  const Imf::Header& h = in.header(part);
  const Imath::Box2i dw = h.dataWindow();
  const int w = dw.max.x - dw.min.x + 1, ht = dw.max.y - dw.min.y + 1;
  std::map<std::string, std::vector<float>> planes;
  Imf::FrameBuffer fb;
  const ptrdiff_t origin = ptrdiff_t(dw.min.x) + ptrdiff_t(dw.min.y) * w;
  for (auto it = h.channels().begin(); it != h.channels().end(); ++it) {
    auto& p = planes[it.name()];
    p.assign(size_t(w) * size_t(ht), -1.0f);
    fb.insert(it.name(), Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(p.data() - origin), 4, 4 * size_t(w)));
  }
  Imf::InputPart src(in, part);
  src.setFrameBuffer(fb);
  src.readPixels(dw.min.y, dw.max.y);
  return planes;
}

bool sameBits(const std::vector<float>& a, const std::vector<float>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}

// The file offset and stored size of the first chunk of part 0, whose data window starts at line y.
std::pair<uint64_t, uint64_t> firstChunk(const std::string& file, int y = 0) {
  exr_context_t ctx = nullptr;
  EXPECT_EQ(exr_start_read(&ctx, file.c_str(), nullptr), EXR_ERR_SUCCESS);
  exr_chunk_info_t info{};
  EXPECT_EQ(exr_read_scanline_chunk_info(ctx, 0, y, &info), EXR_ERR_SUCCESS);
  exr_finish(&ctx);
  return {info.data_offset, info.packed_size};
}

TEST(ExrZip, StockZipFilesDecodeThroughLibdeflateAsImfDecodesThem) {
  const std::string dir = scratchDir();
  for (Imf::Compression compression : {Imf::ZIP_COMPRESSION, Imf::ZIPS_COMPRESSION})
    for (Imf::PixelType type : {Imf::HALF, Imf::FLOAT, Imf::UINT})
      for (const Window& win : kWindows) {
        const std::string label = std::string(compression == Imf::ZIP_COMPRESSION ? "zip " : "zips ") +
                                  (type == Imf::HALF ? "half " : type == Imf::UINT ? "uint " : "float ") + win.label;
        const std::string file = dir + "/stock.exr";
        writeStock(file, win.dw, type, compression);
        const size_t lines = compression == Imf::ZIP_COMPRESSION ? 16 : 1;
        const size_t raw = std::min(lines, size_t(win.dw.max.y - win.dw.min.y + 1)) *
                           size_t(win.dw.max.x - win.dw.min.x + 1) * 3 * (type == Imf::HALF ? 2 : 4);
        if (raw > 2048) {  // a line or two of a few pixels may not shrink
          EXPECT_LT(firstChunk(file, win.dw.min.y).second, raw) << label;
        }
        const auto want = readStock(file);
        const Image got = readExr(file);
        EXPECT_EQ(got.dataWindow().x0, win.dw.min.x) << label;
        EXPECT_EQ(got.dataWindow().y1, win.dw.max.y + 1) << label;
        for (const auto& [name, plane] : want) EXPECT_TRUE(sameBits(*got.channel(name).data, plane)) << label << " " << name;
      }
}

Image testImage(const Imath::Box2i& dw) {
  const int w = dw.max.x - dw.min.x + 1, ht = dw.max.y - dw.min.y + 1;
  Image image(Box{dw.min.x, dw.min.y, dw.max.x + 1, dw.max.y + 1}, Box{0, 0, 64, 48});
  int c = 0;
  for (const char* name : {"diffuse.R", "diffuse.G", "diffuse.B", "Z"}) {
    std::vector<float> v;
    for (int y = 0; y < ht; ++y)
      for (int x = 0; x < w; ++x) v.push_back(value(c, x, y));
    image.addChannel(name, std::move(v));
    ++c;
  }
  return image;
}

TEST(ExrZip, PrismZipFilesReadBitForBitInStockOpenExrAndOpenImageIO) {
  const std::string dir = scratchDir();
  for (const char* compression : {"zip", "zips"})
    for (PixelType type : {PixelType::Half, PixelType::Float})
      for (const Window& win : kWindows) {
        const std::string label = std::string(compression) + (type == PixelType::Half ? " half " : " float ") + win.label;
        const std::string file = dir + "/prism.exr";
        const Image image = testImage(win.dw);
        ExrWriteOptions options;
        options.compression = compression;
        options.pixelType = type;
        writeExr(image, file, options);
        // The chunks are zlib streams, not stored raw: the libdeflate path is what is tested.
        const size_t lines = std::string(compression) == "zip" ? 16 : 1;
        const size_t raw = std::min(lines, size_t(win.dw.max.y - win.dw.min.y + 1)) *
                           size_t(win.dw.max.x - win.dw.min.x + 1) * 4 * (type == PixelType::Half ? 2 : 4);
        if (raw > 2048) {  // a line or two of a few pixels may not shrink
          EXPECT_LT(firstChunk(file, win.dw.min.y).second, raw) << label;
        }
        const auto stock = readStock(file);
        ASSERT_EQ(stock.size(), image.channels().size()) << label;
        for (const auto& ch : image.channels()) {
          std::vector<float> want = *ch.data;
          if (type == PixelType::Half)
            for (float& v : want) v = float(half(v));
          EXPECT_TRUE(sameBits(stock.at(ch.name), want)) << label << " " << ch.name;
          EXPECT_TRUE(sameBits(*readExr(file).channel(ch.name).data, want)) << label << " " << ch.name;
        }
        // OpenImageIO reads it too, with the compression named, and the same values.
        auto in = OIIO::ImageInput::open(file);
        ASSERT_TRUE(in) << label << ": " << OIIO::geterror();
        const OIIO::ImageSpec& spec = in->spec();
        EXPECT_EQ(spec.get_string_attribute("compression"), compression) << label;
        EXPECT_EQ(spec.x, win.dw.min.x) << label;
        EXPECT_EQ(spec.y, win.dw.min.y) << label;
        std::vector<float> pixels(size_t(spec.width) * size_t(spec.height) * size_t(spec.nchannels));
        ASSERT_TRUE(in->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::FLOAT, pixels.data())) << label;
        for (int c = 0; c < spec.nchannels; ++c) {
          std::vector<float> plane;
          for (size_t i = 0; i < size_t(spec.width) * size_t(spec.height); ++i)
            plane.push_back(pixels[i * size_t(spec.nchannels) + size_t(c)]);
          EXPECT_TRUE(sameBits(plane, stock.at(spec.channelnames[size_t(c)]))) << label << " " << spec.channelnames[size_t(c)];
        }
      }
}

TEST(ExrZip, PrismZipPerLayerPartsAndCameraReadInStockOpenExr) {
  const std::string dir = scratchDir();
  Image image = testImage({{0, 0}, {63, 47}});
  image.camera = Camera{};
  image.attributes["prism:note"] = "kept";
  ExrWriteOptions options;
  options.parts = ExrParts::PerLayer;
  const std::string file = dir + "/parts.exr";
  writeExr(image, file, options);
  Imf::MultiPartInputFile in(file.c_str());
  ASSERT_EQ(in.parts(), 2);
  for (int p = 0; p < 2; ++p) {
    EXPECT_EQ(in.header(p).compression(), Imf::ZIP_COMPRESSION);
    const auto planes = readStock(file, p);
    for (const auto& [name, plane] : planes) {
      const std::string full = in.header(p).name() == "diffuse" ? "diffuse." + name : name;
      EXPECT_TRUE(sameBits(plane, *image.channel(full).data)) << in.header(p).name() << " " << name;
    }
  }
  const Image back = readExr(file);
  ASSERT_TRUE(back.camera);
  EXPECT_EQ(back.attributes.at("prism:note"), "kept");
  auto names = back.channelNames(), want = image.channelNames();
  std::sort(names.begin(), names.end());
  std::sort(want.begin(), want.end());
  EXPECT_EQ(names, want);
  for (const auto& n : want) EXPECT_TRUE(sameBits(*back.channel(n).data, *image.channel(n).data)) << n;
}

TEST(ExrZip, DamagedZipChunkIsAnErrorNamingTheFile) {
  const std::string dir = scratchDir();
  const std::string file = dir + "/damaged.exr";
  Image image(64, 48);
  for (const char* name : {"R", "G", "B"}) {
    std::vector<float> v(image.pixelCount());
    for (size_t i = 0; i < v.size(); ++i) v[i] = float(i % 64) * 0.25f + float(name[0]);
    image.addChannel(name, std::move(v));
  }
  // libdeflate checks the stream's Adler-32, so damage anywhere in it is found, not decoded.
  for (const std::string what : {"garbage inside the stream", "stream cut short", "bad zlib header"}) {
    writeExr(image, file);
    const auto [offset, size] = firstChunk(file);
    ASSERT_GT(size, 40u);
    ASSERT_LT(size, 64u * 16u * 3u * 4u);  // compressed, not stored raw
    {
      std::fstream f(file, std::ios::in | std::ios::out | std::ios::binary);
      if (what == "stream cut short") {
        // The chunk's size field (just before its data) claims fewer bytes than the stream needs.
        const uint32_t shorter = uint32_t(size / 2);
        f.seekp(std::streamoff(offset - 4));
        f.write(reinterpret_cast<const char*>(&shorter), 4);
      } else if (what == "bad zlib header") {
        f.seekp(std::streamoff(offset));
        f.write("\xff\xff", 2);
      } else {
        f.seekp(std::streamoff(offset + size / 2));
        const std::string junk(8, '\xa5');
        f.write(junk.data(), std::streamsize(junk.size()));
      }
    }
    try {
      readExr(file);
      ADD_FAILURE() << what << ": read without an error";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(file), std::string::npos) << what << ": " << e.what();
      std::printf("%s: %s\n", what.c_str(), e.what());
    }
  }
}


// Random damage anywhere after the header: an error or an image, never a crash (the sanitizer
// build checks the reads stay inside their buffers).
TEST(ExrZip, RandomlyDamagedZipFilesFailCleanly) {
  const std::string dir = scratchDir();
  const std::string clean = dir + "/clean.exr", file = dir + "/damaged.exr";
  for (const char* compression : {"zip", "zips"}) {
    ExrWriteOptions options;
    options.compression = compression;
    // Smooth values, so that every chunk is a zlib stream (noise would be stored raw).
    Image image(Box{-3, 5, 14, 38}, Box{0, 0, 64, 48});
    for (const char* name : {"A", "B", "C"}) {
      std::vector<float> v(image.pixelCount());
      for (size_t i = 0; i < v.size(); ++i) v[i] = float(i % 17) * 0.5f + float(name[0]);
      image.addChannel(name, std::move(v));
    }
    writeExr(image, clean, options);
    std::ifstream in(clean, std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const uint64_t offset = firstChunk(clean, 5).first;
    ASSERT_GT(offset, 8u);
    std::mt19937 rng(12);
    int errors = 0;
    for (int round = 0; round < 150; ++round) {
      std::string damaged = bytes;
      const int flips = 1 + int(rng() % 4);
      for (int k = 0; k < flips; ++k)
        damaged[size_t(offset - 8 + rng() % (damaged.size() - offset + 8))] = char(rng());
      std::ofstream(file, std::ios::binary | std::ios::trunc) << damaged;
      try {
        readExr(file);
      } catch (const Error& e) {
        ++errors;
        EXPECT_NE(std::string(e.what()).find(file), std::string::npos) << e.what();
      }
    }
    EXPECT_GT(errors, 100) << compression;
  }
}

}  // namespace

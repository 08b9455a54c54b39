// Every EXR a pipeline sends (issue 12): multi-part files read whole and written one part per
// layer, every compression in half and float through a write and a read, and deep files refused
// or flattened. The files are made here with OpenEXR's own output API, as a renderer would.
#include "core/error.h"
#include "core/image_io.h"
#include "tests/support.h"

#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfDeepFrameBuffer.h>
#include <OpenEXR/ImfDeepScanLineOutputFile.h>
#include <OpenEXR/ImfDeepScanLineOutputPart.h>
#include <OpenEXR/ImfDeepTiledOutputFile.h>
#include <OpenEXR/ImfFrameBuffer.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfMultiPartInputFile.h>
#include <OpenEXR/ImfMultiPartOutputFile.h>
#include <OpenEXR/ImfOutputPart.h>
#include <OpenEXR/ImfPartType.h>
#include <OpenEXR/ImfTiledOutputPart.h>
#include <Imath/half.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <numeric>
#include <random>

namespace fs = std::filesystem;
using namespace prism;
using namespace prism::test;
using nlohmann::json;

namespace {

constexpr int kW = 64, kH = 48;

// A value per pixel that differs between channels, so a channel read from the wrong place shows.
float pattern(int channel, int x, int y) { return 0.01f * float(channel + 1) + 0.001f * float(x) + 0.1f * float(y); }

std::vector<float> patternPlane(int channel, int w = kW, int h = kH) {
  std::vector<float> v(size_t(w) * size_t(h));
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) v[size_t(y) * size_t(w) + size_t(x)] = pattern(channel, x, y);
  return v;
}

// One part of a multi-part file written with OpenEXR's API: its name, channels (as stored in it)
// and the pattern index of each channel.
struct PartSpec {
  std::string name;
  std::vector<std::pair<std::string, int>> channels;
  Imf::PixelType type = Imf::FLOAT;
  Imf::Compression compression = Imf::ZIP_COMPRESSION;
  bool tiled = false;
  Imath::Box2i dataWindow{{0, 0}, {kW - 1, kH - 1}};
};

void writeMultiPart(const std::string& file, const std::vector<PartSpec>& specs) {
  std::vector<Imf::Header> headers;
  for (const auto& s : specs) {
    Imf::Header h(Imath::Box2i({0, 0}, {kW - 1, kH - 1}), s.dataWindow);
    h.setName(s.name);
    h.setType(s.tiled ? Imf::TILEDIMAGE : Imf::SCANLINEIMAGE);
    if (s.tiled) h.setTileDescription(Imf::TileDescription(16, 16));
    h.compression() = s.compression;
    for (const auto& [name, _] : s.channels) h.channels().insert(name, Imf::Channel(s.type));
    headers.push_back(h);
  }
  Imf::MultiPartOutputFile out(file.c_str(), headers.data(), int(headers.size()));
  for (size_t p = 0; p < specs.size(); ++p) {
    const PartSpec& s = specs[p];
    const Imath::Box2i& dw = s.dataWindow;
    const int w = dw.max.x - dw.min.x + 1, h = dw.max.y - dw.min.y + 1;
    std::vector<std::vector<float>> floats;
    std::vector<std::vector<half>> halves;
    Imf::FrameBuffer fb;
    for (const auto& [name, index] : s.channels) {
      floats.push_back(patternPlane(index, w, h));
      char* base;
      size_t size = sizeof(float);
      if (s.type == Imf::HALF) {
        halves.emplace_back(floats.back().begin(), floats.back().end());
        base = reinterpret_cast<char*>(halves.back().data());
        size = sizeof(half);
      } else {
        base = reinterpret_cast<char*>(floats.back().data());
      }
      base -= (ptrdiff_t(dw.min.x) + ptrdiff_t(dw.min.y) * w) * ptrdiff_t(size);
      fb.insert(name, Imf::Slice(s.type, base, size, size * size_t(w)));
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

std::string writeGraph(const std::string& dir, const json& nodes) {
  const std::string file = dir + "/graph.json";
  writeText(file, json{{"prism_graph", 1}, {"nodes", nodes}}.dump(2));
  return file;
}

bool sameBits(const std::vector<float>& a, const std::vector<float>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}

// A Nuke-style file: the beauty in part "rgba" (half, piz: OpenEXR's C++ path), a layer per part
// with unprefixed channels (float zip: OpenEXRCore's path; one part tiled), and a part whose
// channels carry their own layer.
std::vector<PartSpec> nukeStyleParts() {
  std::vector<PartSpec> parts(4);
  parts[0] = {"rgba", {{"R", 0}, {"G", 1}, {"B", 2}, {"A", 3}}, Imf::HALF, Imf::PIZ_COMPRESSION};
  parts[1] = {"diffuse", {{"R", 4}, {"G", 5}, {"B", 6}}};
  parts[2] = {"depth", {{"Z", 7}}, Imf::FLOAT, Imf::ZIPS_COMPRESSION, true};
  parts[3] = {"aovs", {{"spec.R", 8}, {"spec.G", 9}, {"spec.B", 10}}};
  return parts;
}

}  // namespace

TEST(ExrFiles, EveryPartOfAMultiPartFileIsRead) {
  const std::string dir = scratchDir(), file = dir + "/parts.exr";
  writeMultiPart(file, nukeStyleParts());
  const ImageHeader header = readImageHeader(file);
  EXPECT_EQ(header.width, kW);
  EXPECT_EQ(header.height, kH);
  const std::vector<std::string> expected = {"R",       "G",      "B",      "A",      "depth.Z",
                                             "diffuse.R", "diffuse.G", "diffuse.B", "spec.R", "spec.G", "spec.B"};
  EXPECT_EQ(header.channels, expected);
  const Image image = readExr(file);
  EXPECT_EQ(image.channelNames(), expected);
  const std::pair<const char*, int> sources[] = {{"diffuse.R", 4}, {"diffuse.G", 5}, {"diffuse.B", 6},
                                                 {"depth.Z", 7},   {"spec.R", 8},    {"spec.B", 10}};
  for (const auto& [name, index] : sources) EXPECT_TRUE(sameBits(*image.channel(name).data, patternPlane(index))) << name;
  for (int c = 0; c < 4; ++c) {
    const std::vector<float> plane = patternPlane(c);
    const std::vector<half> halves(plane.begin(), plane.end());
    EXPECT_TRUE(sameBits(*image.channel(expected[size_t(c)]).data, std::vector<float>(halves.begin(), halves.end())))
        << expected[size_t(c)];
  }
  // The same image as a single part naming its layers.
  Image single(kW, kH);
  for (const auto& c : image.channels()) single.addChannel(c.name, c.data);
  writeExr(single, dir + "/single.exr");
  const Image again = readExr(dir + "/single.exr");
  ASSERT_EQ(again.channelNames(), expected);
  for (const auto& c : again.channels()) EXPECT_TRUE(sameBits(*c.data, *image.channel(c.name).data)) << c.name;
}

TEST(ExrFiles, OnlyTheDemandedChannelsOfEachPartAreDecoded) {
  const std::string dir = scratchDir(), file = dir + "/parts.exr";
  writeMultiPart(file, nukeStyleParts());
  const Image some = readExr(file, [](const std::string& n) { return n == "diffuse.G" || n == "depth.Z"; });
  EXPECT_EQ(some.channelNames(), (std::vector<std::string>{"depth.Z", "diffuse.G"}));
  EXPECT_TRUE(sameBits(*some.channel("diffuse.G").data, patternPlane(5)));
  EXPECT_TRUE(sameBits(*some.channel("depth.Z").data, patternPlane(7)));
  // Through a graph: one layer of one part.
  const std::string graph = writeGraph(dir, {{"r", {{"op", "read"}, {"file", file}}},
                                             {"w", {{"op", "write"}, {"input", "r.diffuse"}, {"file", dir + "/d.exr"}}}});
  auto r = runPrism("run " + graph + " -q --stats");
  ASSERT_EQ(r.status, 0) << r.output;
  const Image d = readExr(dir + "/d.exr");
  EXPECT_EQ(d.channelNames(), (std::vector<std::string>{"R", "G", "B"}));
  EXPECT_TRUE(sameBits(*d.channel("B").data, patternPlane(6)));
}

TEST(ExrFiles, WritePerLayerMakesOnePartPerLayer) {
  const std::string dir = scratchDir(), src = dir + "/src.exr";
  Image image(kW, kH);
  const char* names[] = {"R", "G", "B", "A", "diffuse.R", "diffuse.G", "diffuse.B", "cycles.View.Emit.R", "beauty.Y"};
  for (int i = 0; i < 9; ++i) image.addChannel(names[i], patternPlane(i));
  writeExr(image, src);
  const std::string graph =
      writeGraph(dir, {{"r", {{"op", "read"}, {"file", src}}},
                       {"w", {{"op", "write"}, {"input", "r"}, {"file", dir + "/parts.exr"}, {"parts", "per_layer"}}}});
  auto r = runPrism("run " + graph + " -q");
  ASSERT_EQ(r.status, 0) << r.output;
  {
    Imf::MultiPartInputFile in((dir + "/parts.exr").c_str());
    ASSERT_EQ(in.parts(), 4);
    std::map<std::string, std::vector<std::string>> parts;
    for (int p = 0; p < in.parts(); ++p)
      for (auto it = in.header(p).channels().begin(); it != in.header(p).channels().end(); ++it)
        parts[in.header(p).name()].push_back(it.name());
    EXPECT_EQ(parts["rgba"], (std::vector<std::string>{"A", "B", "G", "R"}));
    EXPECT_EQ(parts["diffuse"], (std::vector<std::string>{"B", "G", "R"}));
    EXPECT_EQ(parts["cycles.View.Emit"], (std::vector<std::string>{"R"}));
    // A part named like the beauty keeps its layer on its channels, so it reads back as itself.
    EXPECT_EQ(parts["beauty"], (std::vector<std::string>{"beauty.Y"}));
  }
  const Image back = readExr(dir + "/parts.exr");
  EXPECT_EQ(back.channelNames(), readExr(src).channelNames());
  for (int i = 0; i < 9; ++i) EXPECT_TRUE(sameBits(*back.channel(names[i]).data, patternPlane(i))) << names[i];
  // The default is today's single part.
  const std::string single = writeGraph(dir, {{"r", {{"op", "read"}, {"file", src}}},
                                              {"w", {{"op", "write"}, {"input", "r"}, {"file", dir + "/one.exr"}}}});
  ASSERT_EQ(runPrism("run " + single + " -q").status, 0);
  EXPECT_EQ(Imf::MultiPartInputFile((dir + "/one.exr").c_str()).parts(), 1);
  // One layer makes a file of one part, a single-part file whose name readers ignore: its channels
  // keep their layer.
  Image diffuse(kW, kH);
  for (const char* c : {"diffuse.R", "diffuse.G"}) diffuse.addChannel(c, patternPlane(4));
  ExrWriteOptions perLayer;
  perLayer.parts = ExrParts::PerLayer;
  writeExr(diffuse, dir + "/diffuse.exr", perLayer);
  EXPECT_EQ(readExr(dir + "/diffuse.exr").channelNames(), (std::vector<std::string>{"diffuse.R", "diffuse.G"}));
  // A layer that would take the beauty's part name is refused before anything is written.
  Image clash(kW, kH);
  clash.addChannel("R", patternPlane(0));
  clash.addChannel("rgba.R", patternPlane(1));
  try {
    writeExr(clash, dir + "/clash.exr", perLayer);
    ADD_FAILURE() << "a layer named rgba beside the beauty was written";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find(dir + "/clash.exr: cannot write EXR: layer 'rgba' would be part 'rgba', the beauty's part"),
              std::string::npos)
        << e.what();
  }
  EXPECT_FALSE(fs::exists(dir + "/clash.exr"));
  // per_layer is for one EXR.
  const std::string png = writeGraph(
      dir, {{"r", {{"op", "read"}, {"file", src}}},
            {"w", {{"op", "write"}, {"input", "r"}, {"file", dir + "/p.png"}, {"parts", "per_layer"}}}});
  auto p = runPrism("run " + png + " -q");
  EXPECT_EQ(p.status, 2) << p.output;
  EXPECT_NE(p.output.find("node 'w': parameter 'parts'"), std::string::npos) << p.output;
}

TEST(ExrFiles, PartNamedLikeAnotherPartsLayerIsRefused) {
  const std::string dir = scratchDir(), file = dir + "/clash.exr";
  // Part "diffuse" gives diffuse.R from its R, and part "aovs" stores diffuse.R itself.
  writeMultiPart(file, {{"diffuse", {{"R", 0}}}, {"aovs", {{"diffuse.R", 1}, {"spec.R", 2}}}});
  const std::string graph = writeGraph(dir, {{"r", {{"op", "read"}, {"file", file}}},
                                             {"w", {{"op", "write"}, {"input", "r"}, {"file", dir + "/out/o.exr"}}}});
  auto r = runPrism("run " + graph + " -q");
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find(graph + ": node 'r': parameter 'file': " + file +
                          ": channel 'diffuse.R' comes from two parts: part 'diffuse' (as 'R') and part 'aovs' (as "
                          "'diffuse.R')"),
            std::string::npos)
      << r.output;
  EXPECT_FALSE(fs::exists(dir + "/out"));
  EXPECT_THROW(readExr(file), Error);
}

TEST(ExrFiles, PartsOfDifferentDataWindowsAreRefused) {
  const std::string dir = scratchDir(), file = dir + "/windows.exr";
  std::vector<PartSpec> parts = {{"rgba", {{"R", 0}}}, {"crop", {{"R", 1}}}};
  parts[1].dataWindow = Imath::Box2i({8, 4}, {39, 27});
  writeMultiPart(file, parts);
  const std::string graph = writeGraph(dir, {{"r", {{"op", "read"}, {"file", file}}},
                                             {"w", {{"op", "write"}, {"input", "r"}, {"file", dir + "/out/o.exr"}}}});
  auto r = runPrism("run " + graph + " -q");
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find(graph + ": node 'r': parameter 'file': " + file +
                          ": part 'crop' has data window 32x24 at (8, 4) but part 'rgba' has 64x48 at (0, 0)"),
            std::string::npos)
      << r.output;
  EXPECT_FALSE(fs::exists(dir + "/out"));
}

namespace {

// 64x48: gradients (R, G, up to 8 for HDR), noise (B, and a layer's channel), a smooth alpha and
// a depth, so each codec meets smooth areas, edges and values it cannot predict.
Image codecImage() {
  Image image(kW, kH);
  std::mt19937 rng(12);
  std::uniform_real_distribution<float> noise(0.0f, 1.0f);
  std::vector<std::vector<float>> planes(6, std::vector<float>(size_t(kW) * kH));
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) {
      const size_t i = size_t(y) * kW + size_t(x);
      planes[0][i] = float(x) / float(kW - 1);
      planes[1][i] = 8.0f * float(y) / float(kH - 1);
      planes[2][i] = noise(rng);
      planes[3][i] = 0.5f + 0.5f * std::sin(0.2f * float(x) + 0.1f * float(y));
      planes[4][i] = 1.0f + 99.0f * float(x + y) / float(kW + kH - 2);
      planes[5][i] = noise(rng) * planes[0][i] * 4.0f;
    }
  const char* names[] = {"R", "G", "B", "A", "depth.Z", "spec.R"};
  for (int c = 0; c < 6; ++c) image.addChannel(names[c], planes[size_t(c)]);
  return image;
}

// The largest error relative to the value's own size, or to 1 where the value is smaller: the
// quantisers of the lossy codecs err relative to the value (pxr24 keeps 15 of float's 23 mantissa
// bits, half keeps 10) except near 0.
double relativeError(const std::vector<float>& got, const std::vector<float>& want) {
  double worst = 0;
  for (size_t i = 0; i < got.size(); ++i) {
    const double d = std::fabs(double(got[i]) - double(want[i]));
    worst = std::max(worst, std::isfinite(d) ? d / std::max(1.0, std::fabs(double(want[i]))) : HUGE_VAL);
  }
  return worst;
}

}  // namespace

// Lossless codecs give every bit back (in half: the half values written); the lossy ones stay
// within a bound on |read - written| / max(1, |written|) set from what they measured on this image
// (docs/graph-format.md lists them): pxr24 keeps 15 of float's 23 mantissa bits (measured 1.45e-5,
// 2^-16 = 1.53e-5 the most rounding can lose); b44 and b44a on half 4.9e-4 on the smooth gradient
// and 0.188 on the noise (a 4x4 block of noise spans much of its 6-bit steps); dwaa and dwab
// 0.0176 on R G B (noise included), and DWA compresses other channels (A, Z) losslessly. b44 keeps
// float channels as they are, pxr24 half ones.
TEST(ExrFiles, EveryCompressionRoundTripsInHalfAndFloat) {
  const std::string dir = scratchDir();
  const Image image = codecImage();
  struct Case {
    const char* compression;
    double floatBound, halfBound;  // 0: exact
    bool colourOnly;               // lossy on R, G and B alone
  };
  const Case cases[] = {{"none", 0, 0, false},   {"rle", 0, 0, false},  {"zips", 0, 0, false},
                        {"zip", 0, 0, false},    {"piz", 0, 0, false},  {"pxr24", 2e-5, 0, false},
                        {"b44", 0, 0.25, false}, {"b44a", 0, 0.25, false}, {"dwaa", 0.025, 0.025, true},
                        {"dwab", 0.025, 0.025, true}};
  for (const Case& c : cases)
    for (PixelType type : {PixelType::Float, PixelType::Half}) {
      const std::string label = std::string(c.compression) + (type == PixelType::Half ? " half" : " float");
      const std::string file = dir + "/" + c.compression + (type == PixelType::Half ? "_half" : "_float") + ".exr";
      ExrWriteOptions options;
      options.compression = c.compression;
      options.pixelType = type;
      writeExr(image, file, options);
      Image back;
      try {
        back = readExr(file);
      } catch (const std::exception& e) {
        ADD_FAILURE() << label << ": " << e.what();
        continue;
      }
      ASSERT_EQ(back.channelNames(), image.channelNames()) << label;
      double worst = 0;
      for (const auto& ch : image.channels()) {
        std::vector<float> want = *ch.data;
        if (type == PixelType::Half)
          for (float& v : want) v = float(half(v));
        const std::vector<float>& got = *back.channel(ch.name).data;
        const std::string suffix = splitChannelName(ch.name).second;
        const bool lossy = !c.colourOnly || suffix == "R" || suffix == "G" || suffix == "B";
        const double bound = !lossy ? 0 : type == PixelType::Half ? c.halfBound : c.floatBound;
        const double error = relativeError(got, want);
        if (bound == 0) EXPECT_TRUE(sameBits(got, want)) << label << " " << ch.name << ": relative error " << error;
        else EXPECT_LE(error, bound) << label << " " << ch.name;
        worst = std::max(worst, error);
      }
      std::printf("%-12s worst relative error %.3g\n", label.c_str(), worst);
    }
}

namespace {

struct DeepSample {
  float z, r, a;
};
constexpr int kDeepW = 5, kDeepH = 3;

// Pixel (0, 0) holds two samples stored back first; the others 0 to 3 samples in no depth order.
std::vector<std::vector<DeepSample>> deepPixels() {
  std::vector<std::vector<DeepSample>> pixels(kDeepW * kDeepH);
  pixels[0] = {{5.0f, 0.2f, 0.4f}, {1.0f, 0.5f, 0.5f}};
  for (size_t i = 1; i < pixels.size(); ++i)
    for (size_t k = 0; k < i % 4; ++k)
      pixels[i].push_back({float((k * 7 + i) % 5) + 1.0f, 0.1f * float(k + 1) + 0.01f * float(i), 0.3f + 0.2f * float(k)});
  return pixels;
}

// The samples of deepPixels() in channels R, Z and (withAlpha) A, as a frame buffer over the
// vectors it holds.
struct DeepBuffers {
  explicit DeepBuffers(bool withAlpha) {
    const auto pixels = deepPixels();
    if (withAlpha) names.push_back("A");
    values.resize(names.size());
    for (const auto& p : pixels) {
      counts.push_back(unsigned(p.size()));
      for (const auto& s : p) {
        values[0].push_back(s.r);
        values[1].push_back(s.z);
        if (withAlpha) values[2].push_back(s.a);
      }
    }
    pointers.assign(names.size(), std::vector<float*>(pixels.size()));
    for (size_t c = 0; c < names.size(); ++c)
      for (size_t i = 0, offset = 0; i < pixels.size(); offset += counts[i++]) pointers[c][i] = values[c].data() + offset;
    fb.insertSampleCountSlice(
        Imf::Slice(Imf::UINT, reinterpret_cast<char*>(counts.data()), sizeof(unsigned), sizeof(unsigned) * kDeepW));
    for (size_t c = 0; c < names.size(); ++c)
      fb.insert(names[c], Imf::DeepSlice(Imf::FLOAT, reinterpret_cast<char*>(pointers[c].data()), sizeof(float*),
                                         sizeof(float*) * kDeepW, sizeof(float)));
  }
  void addChannels(Imf::Header& header) const {
    for (const auto& n : names) header.channels().insert(n, Imf::Channel(Imf::FLOAT));
  }
  std::vector<std::string> names = {"R", "Z"};
  std::vector<unsigned> counts;
  std::vector<std::vector<float>> values;
  std::vector<std::vector<float*>> pointers;
  Imf::DeepFrameBuffer fb;
};

// A deep file, scanline or in 2x2 tiles (partial at the edges).
void writeDeep(const std::string& file, bool tiled, bool withAlpha = true) {
  const DeepBuffers deep(withAlpha);
  Imf::Header header(kDeepW, kDeepH);
  header.setType(tiled ? Imf::DEEPTILE : Imf::DEEPSCANLINE);
  header.compression() = Imf::ZIPS_COMPRESSION;
  if (tiled) header.setTileDescription(Imf::TileDescription(2, 2));
  deep.addChannels(header);
  if (tiled) {
    Imf::DeepTiledOutputFile out(file.c_str(), header);
    out.setFrameBuffer(deep.fb);
    out.writeTiles(0, out.numXTiles() - 1, 0, out.numYTiles() - 1);
  } else {
    Imf::DeepScanLineOutputFile out(file.c_str(), header);
    out.setFrameBuffer(deep.fb);
    out.writePixels(kDeepH);
  }
}

// Front to back over of premultiplied samples, computed here sample by sample after a sort.
void expectFlattened(const Image& image) {
  ASSERT_EQ(image.width(), kDeepW);
  ASSERT_EQ(image.height(), kDeepH);
  // By hand: the front sample (Z 1: R 0.5, A 0.5) over the back one (R 0.2, A 0.4).
  EXPECT_FLOAT_EQ(at(image, "R", 0, 0), 0.5f + 0.5f * 0.2f);
  EXPECT_FLOAT_EQ(at(image, "A", 0, 0), 0.5f + 0.5f * 0.4f);
  EXPECT_FLOAT_EQ(at(image, "Z", 0, 0), 1.0f);
  const auto pixels = deepPixels();
  for (int y = 0; y < kDeepH; ++y)
    for (int x = 0; x < kDeepW; ++x) {
      auto samples = pixels[size_t(y) * kDeepW + size_t(x)];
      std::stable_sort(samples.begin(), samples.end(), [](const DeepSample& a, const DeepSample& b) { return a.z < b.z; });
      float r = 0, a = 0, t = 1;
      for (const auto& s : samples) {
        r += t * s.r;
        a += t * s.a;
        t *= 1 - s.a;
      }
      EXPECT_NEAR(at(image, "R", x, y), r, 1e-6) << x << "," << y;
      EXPECT_NEAR(at(image, "A", x, y), a, 1e-6) << x << "," << y;
      EXPECT_EQ(at(image, "Z", x, y), samples.empty() ? 0.0f : samples[0].z) << x << "," << y;
    }
}

}  // namespace

TEST(ExrFiles, DeepFilesAreFlattenedFrontToBack) {
  const std::string dir = scratchDir();
  for (bool tiled : {false, true}) {
    const std::string file = dir + (tiled ? "/deep_tiled.exr" : "/deep.exr");
    writeDeep(file, tiled);
    ExrReadOptions flatten;
    flatten.deep = DeepMode::Flatten;
    EXPECT_EQ(readImageHeader(file, flatten).channels, (std::vector<std::string>{"R", "A", "Z"}));
    SCOPED_TRACE(file);
    expectFlattened(readExr(file, {}, flatten));
    // R alone still reads the A and Z it is composited with.
    const Image r = readExr(file, [](const std::string& n) { return n == "R"; }, flatten);
    ASSERT_EQ(r.channelNames(), (std::vector<std::string>{"R"}));
    EXPECT_FLOAT_EQ(at(r, "R", 0, 0), 0.6f);
    // Through a graph.
    const std::string graph = writeGraph(
        dir, {{"r", {{"op", "read"}, {"file", file}, {"deep", "flatten"}}},
              {"w", {{"op", "write"}, {"input", "r"}, {"file", dir + "/flat.exr"}}}});
    auto run = runPrism("run " + graph + " -q");
    ASSERT_EQ(run.status, 0) << run.output;
    expectFlattened(readExr(dir + "/flat.exr"));
  }
}

TEST(ExrFiles, DeepFileIsRefusedWithoutFlatten) {
  const std::string dir = scratchDir(), file = dir + "/deep.exr";
  writeDeep(file, false);
  const std::string graph = writeGraph(dir, {{"r", {{"op", "read"}, {"file", file}}},
                                             {"w", {{"op", "write"}, {"input", "r"}, {"file", dir + "/out/o.exr"}}}});
  auto r = runPrism("run " + graph + " -q");
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find(graph + ": node 'r': parameter 'deep': " + file +
                          ": the file is deep (deepscanline), and prism reads deep images only flattened: set deep: "
                          "\"flatten\""),
            std::string::npos)
      << r.output;
  EXPECT_FALSE(fs::exists(dir + "/out"));
  EXPECT_THROW(readExr(file), DeepExrError);
}

TEST(ExrFiles, DeepFileWithoutAlphaIsRefusedUnderFlatten) {
  const std::string dir = scratchDir(), file = dir + "/deep.exr";
  writeDeep(file, true, false);
  const std::string graph = writeGraph(dir, {{"r", {{"op", "read"}, {"file", file}, {"deep", "flatten"}}},
                                             {"w", {{"op", "write"}, {"input", "r"}, {"file", dir + "/out/o.exr"}}}});
  auto r = runPrism("run " + graph + " -q");
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find(graph + ": node 'r': parameter 'deep': " + file +
                          ": the file is deep (deeptile) but has no A channel, which flattening needs"),
            std::string::npos)
      << r.output;
  EXPECT_FALSE(fs::exists(dir + "/out"));
}

TEST(ExrFiles, DeepPartBesideFlatPartsIsFlattenedUnderItsName) {
  const std::string dir = scratchDir(), file = dir + "/mixed.exr";
  {
    const DeepBuffers deep(true);
    std::vector<Imf::Header> headers(2, Imf::Header(kDeepW, kDeepH));
    headers[0].setName("rgba");
    headers[0].setType(Imf::SCANLINEIMAGE);
    headers[0].channels().insert("G", Imf::Channel(Imf::FLOAT));
    headers[1].setName("fg");
    headers[1].setType(Imf::DEEPSCANLINE);
    headers[1].compression() = Imf::ZIPS_COMPRESSION;
    deep.addChannels(headers[1]);
    Imf::MultiPartOutputFile out(file.c_str(), headers.data(), 2);
    std::vector<float> green = patternPlane(3, kDeepW, kDeepH);
    Imf::FrameBuffer fb;
    fb.insert("G", Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(green.data()), sizeof(float), sizeof(float) * kDeepW));
    Imf::OutputPart flat(out, 0);
    flat.setFrameBuffer(fb);
    flat.writePixels(kDeepH);
    Imf::DeepScanLineOutputPart samples(out, 1);
    samples.setFrameBuffer(deep.fb);
    samples.writePixels(kDeepH);
  }
  ExrReadOptions flatten;
  flatten.deep = DeepMode::Flatten;
  const Image image = readExr(file, {}, flatten);
  EXPECT_EQ(image.channelNames(), (std::vector<std::string>{"G", "fg.R", "fg.A", "fg.Z"}));
  EXPECT_TRUE(sameBits(*image.channel("G").data, patternPlane(3, kDeepW, kDeepH)));
  expectFlattened(image.layer("fg"));
  try {
    readImageHeader(file);
    ADD_FAILURE() << "a deep part was read without flatten";
  } catch (const DeepExrError& e) {
    EXPECT_NE(std::string(e.what()).find(file + ": part 'fg' is deep (deepscanline)"), std::string::npos) << e.what();
  }
}

// Bad input files and unsafe outputs (issue 15). Each case is refused before any work with a
// message naming the file (or the graph node and parameter), exit 2, nothing written and earlier
// outputs intact; `prism diff` compares NaN and Inf by a stated rule.
#include "core/image_io.h"
#include "tests/support.h"

#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfFrameBuffer.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfOutputFile.h>
#include <OpenImageIO/imageio.h>
#include <gtest/gtest.h>

#include <signal.h>
#include <spawn.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <thread>

namespace fs = std::filesystem;
using namespace prism;
using namespace prism::test;
using nlohmann::json;

namespace {

// A scene of one textured plane filling the frame and a mesh.
json texturedScene(const std::string& texture) {
  return {{"prism_scene", 1},
          {"camera", {{"from", {0, 0.5, 6}}, {"to", {0, 0.5, 0}}, {"resolution", {40, 30}}}},
          {"materials", {{"m", {{"model", "lambert"}}}, {"tex", {{"model", "lambert"}, {"texture", texture}}}}},
          {"lights", {{{"type", "point"}, {"name", "key"}, {"from", {2, 3, 3}}, {"intensity", 10}}}},
          {"objects",
           {{{"type", "mesh"}, {"file", "tetra.obj"}, {"material", "m"}, {"transform", {{"translate", {-1.5, 0, 0}}}}},
            {{"type", "plane"}, {"size", 2}, {"material", "tex"}, {"transform", {{"rotate", {90, 0, 0}}}}}}}};
}

// A noise texture (incompressible, so 60% of the file holds only part of the pixels).
void writeNoiseTexture(const std::string& file, OIIO::TypeDesc type) {
  const int w = 64, h = 64;
  std::vector<float> px(size_t(w) * h * 3);
  uint32_t s = 12345;
  for (auto& v : px) {
    s = s * 1664525u + 1013904223u;
    v = float(s >> 8) / float(1 << 24);
  }
  auto out = OIIO::ImageOutput::create(file);
  ASSERT_TRUE(out);
  ASSERT_TRUE(out->open(file, OIIO::ImageSpec(w, h, 3, type)));
  ASSERT_TRUE(out->write_image(OIIO::TypeDesc::FLOAT, px.data()));
  ASSERT_TRUE(out->close());
}

void truncateTo(const std::string& file, double fraction) {
  const std::string bytes = readText(file);
  std::ofstream(file, std::ios::binary | std::ios::trunc).write(bytes.data(), std::streamsize(bytes.size() * fraction));
}

std::string sceneDir(const std::string& dir, const std::string& texture) {
  fs::copy(sourcePath("tests/data/render_tetra.obj"), dir + "/tetra.obj");
  writeText(dir + "/scene.json", texturedScene(texture).dump());
  return dir + "/scene.json";
}

std::string writeGraph(const std::string& dir, const json& nodes) {
  const std::string file = dir + "/bad.json";
  writeText(file, json{{"prism_graph", 1}, {"nodes", nodes}}.dump(2));
  return file;
}

// Every output the graph names goes under out/, which a refused graph must not create; `early` is
// a valid write that a graph refused late (while running) would already have written.
CommandResult runGraph(const std::string& dir, json nodes, const std::string& outDir = "") {
  nodes["early"] = {{"op", "write"}, {"input", "early_src"}, {"file", "early.exr"}};
  nodes["early_src"] = {{"op", "constant"}, {"width", 4}, {"height", 4}};
  return runPrism("run " + writeGraph(dir, nodes) + " --out-dir " + (outDir.empty() ? dir + "/out" : outDir) + " -q");
}

void writeExrWithLayers(const std::string& file, const std::vector<std::string>& layers) {
  const int w = 2, h = 2;
  static std::vector<float> px(size_t(w) * h, 0.5f);
  Imf::Header header(w, h);
  Imf::FrameBuffer fb;
  for (const auto& l : layers)
    for (const char* c : {".R", ".G", ".B"}) {
      header.channels().insert(l + c, Imf::Channel(Imf::FLOAT));
      fb.insert(l + c, Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(px.data()), sizeof(float), sizeof(float) * w));
    }
  Imf::OutputFile out(file.c_str(), header);
  out.setFrameBuffer(fb);
  out.writePixels(h);
}

Image smallImage(float value) {
  Image img(4, 2);
  img.addChannel("R", std::vector<float>(8, value));
  return img;
}

bool contains(const CommandResult& r, const std::string& s) { return r.output.find(s) != std::string::npos; }

}  // namespace

// Case 5: OpenImageIO's texture system reads a truncated file lazily and renders whatever its
// buffers held, exit 0. Every texture is decoded in full once before anything renders.
TEST(HardeningFiles, TruncatedTexturesAreAnErrorNamingTheFile) {
  const std::string root = scratchDir();
  for (const char* ext : {"png", "exr"}) {
    SCOPED_TRACE(ext);
    const std::string dir = root + "/" + ext;
    fs::create_directories(dir);
    const std::string tex = dir + "/tex." + ext;
    writeNoiseTexture(tex, std::string(ext) == "png" ? OIIO::TypeDesc::UINT8 : OIIO::TypeDesc::HALF);
    const std::string scene = sceneDir(dir, "tex." + std::string(ext));
    // Whole, it renders.
    auto good = runPrism("render " + scene + " -o " + dir + "/good.exr -q");
    ASSERT_EQ(good.status, 0) << good.output;
    truncateTo(tex, 0.6);
    auto r = runPrism("render " + scene + " -o " + dir + "/out.exr -q");
    EXPECT_EQ(r.status, 2) << r.output;
    EXPECT_TRUE(contains(r, tex + ": cannot read texture")) << r.output;
    EXPECT_FALSE(fs::exists(dir + "/out.exr"));
    // A graph finds it while it is validated, before its first write.
    auto g = runGraph(dir, {{"r", {{"op", "render"}, {"scene", scene}}},
                            {"w", {{"op", "write"}, {"input", "r"}, {"file", "r.exr"}}}});
    EXPECT_EQ(g.status, 2) << g.output;
    EXPECT_TRUE(contains(g, "bad.json: node 'r': parameter 'scene': " + tex + ": cannot read texture")) << g.output;
    EXPECT_FALSE(fs::exists(dir + "/out")) << g.output;
  }
}

// Case 9: NaN equals NaN and +Inf equals +Inf; any other non-finite pair fails the tolerance, and
// a PSNR is infinite only for equal images.
TEST(HardeningFiles, DiffComparesNonFiniteValues) {
  const std::string dir = scratchDir();
  std::vector<float> v = {1, NAN, INFINITY, -INFINITY, 2, 3, 4, 5};
  Image a(4, 2);
  a.addChannel("R", v);
  a.addChannel("G", std::vector<float>(8, 1.0f));
  writeExr(a, dir + "/nan.exr");
  auto same = runPrism("diff " + dir + "/nan.exr " + dir + "/nan.exr --max-abs 0");
  EXPECT_EQ(same.status, 0) << same.output;
  EXPECT_TRUE(contains(same, "3 pixels non-finite in both, 0 where only one is")) << same.output;
  EXPECT_FALSE(contains(same, "over tolerance")) << same.output;

  // NaN against a number, +Inf against -Inf: two mismatched pixels, over any tolerance.
  std::vector<float> w = v;
  w[1] = 1.0f;
  w[2] = -INFINITY;
  Image b(4, 2);
  b.addChannel("R", w);
  b.addChannel("G", std::vector<float>(8, 1.0f));
  writeExr(b, dir + "/other.exr");
  auto diff = runPrism("diff " + dir + "/nan.exr " + dir + "/other.exr --max-abs 1e9");
  EXPECT_EQ(diff.status, 1) << diff.output;
  EXPECT_TRUE(contains(diff, "1 pixels non-finite in both, 2 where only one is")) << diff.output;
  EXPECT_FALSE(contains(diff, "inf\n")) << diff.output;

  // Finite images that differ against a black reference: no PSNR, never an infinite one.
  writeExr(smallImage(0.0f), dir + "/black.exr");
  writeExr(smallImage(0.5f), dir + "/grey.exr");
  auto black = runPrism("diff " + dir + "/black.exr " + dir + "/grey.exr");
  EXPECT_EQ(black.status, 0) << black.output;
  EXPECT_FALSE(contains(black, "inf")) << black.output;
}

// Case 10: a layer name is image data; with separate: true it must not pick the folder.
TEST(HardeningFiles, SeparateWriteRefusesLayerNamesThatAreNotAFileName) {
  const std::string dir = scratchDir();
  fs::create_directories(dir + "/a/b");
  const std::string outDir = dir + "/a/b/out";
  for (const std::string& layer : {std::string("../../ESCAPED"), dir + "/abs/ABS", std::string("..")}) {
    SCOPED_TRACE(layer);
    const std::string src = dir + "/layers.exr";
    writeExrWithLayers(src, {"good", layer});
    auto r = runGraph(dir, {{"src", {{"op", "read"}, {"file", src}}},
                            {"w", {{"op", "write"}, {"input", "src"}, {"file", "{layer}.exr"}, {"separate", true}}}},
                      outDir);
    EXPECT_EQ(r.status, 2) << r.output;
    EXPECT_TRUE(contains(r, "bad.json: node 'w': parameter 'file': layer " + json(layer).dump())) << r.output;
    EXPECT_FALSE(fs::exists(outDir)) << r.output;
    EXPECT_FALSE(fs::exists(dir + "/a/ESCAPED.exr"));
    EXPECT_FALSE(fs::exists(dir + "/abs"));
    EXPECT_FALSE(fs::exists(dir + "/a/b/....exr"));
  }
  // Dots inside a name are fine: it stays one file in the folder.
  writeExrWithLayers(dir + "/dots.exr", {"cycles.ViewLayer.DiffDir"});
  auto ok = runGraph(dir, {{"src", {{"op", "read"}, {"file", dir + "/dots.exr"}}},
                           {"w", {{"op", "write"}, {"input", "src"}, {"file", "{layer}.exr"}, {"separate", true}}}},
                     outDir);
  EXPECT_EQ(ok.status, 0) << ok.output;
  EXPECT_TRUE(fs::is_regular_file(outDir + "/cycles.ViewLayer.DiffDir.exr"));
}

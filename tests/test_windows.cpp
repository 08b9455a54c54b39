// Data and display windows (Nuke's bbox and format) through files, the graph and the renderer:
// an EXR's windows survive a read and a write, per-pixel ops combine over the union of their
// inputs' data windows with 0 outside each, inputs of different frames are refused, and an
// overscan render (and what relight and zdefocus make of it) equals the plain one in its frame.
#include "core/graph/engine.h"
#include "core/image_io.h"
#include "nodes/nodes.h"
#include "renderer/render.h"
#include "renderer/scene.h"
#include "core/json_reader.h"
#include "tests/support.h"

#include <OpenImageIO/imageio.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>

namespace fs = std::filesystem;
using namespace prism;
using namespace prism::test;
using json = nlohmann::json;

namespace {

const Box kFrame{0, 0, 64, 48};
const Box kCrop{10, 8, 42, 32};  // 32x24 at (10, 8)

// Distinct values per display pixel, so a shifted or cropped pixel cannot pass for the right one.
float fullValue(int x, int y, int c) { return float(x) + 100.0f * float(y) + 0.25f * float(c); }
float cropValue(int x, int y, int c) { return 1000.0f + float(x) * 3.0f + float(y) * 7.0f + float(c); }

Image makeImage(const Box& data, const Box& display, float (*value)(int, int, int)) {
  Image im(data, display);
  const char* names[] = {"R", "G", "B"};
  for (int c = 0; c < 3; ++c) {
    std::vector<float> v(im.pixelCount());
    for (int y = data.y0; y < data.y1; ++y)
      for (int x = data.x0; x < data.x1; ++x)
        v[size_t(y - data.y0) * size_t(data.width()) + size_t(x - data.x0)] = value(x, y, c);
    im.addChannel(names[c], std::move(v));
  }
  return im;
}

// The value of channel `name` at display pixel (x, y); 0 outside the data window.
float atDisplay(const Image& im, const std::string& name, int x, int y) {
  const Box& d = im.dataWindow();
  if (!d.contains(x, y)) return 0.0f;
  return (*im.channel(name).data)[size_t(y - d.y0) * size_t(d.width()) + size_t(x - d.x0)];
}

struct OiioWindows {
  Box data, display;
};
OiioWindows oiioWindows(const std::string& file) {
  auto in = OIIO::ImageInput::open(file);
  EXPECT_TRUE(in) << file;
  if (!in) return {};
  const OIIO::ImageSpec& s = in->spec();
  return {{s.x, s.y, s.x + s.width, s.y + s.height},
          {s.full_x, s.full_y, s.full_x + s.full_width, s.full_y + s.full_height}};
}

graph::RunResult runGraph(const std::string& dir, const json& nodes) {
  graph::LoadOptions lo;
  lo.outDir = dir + "/out";
  graph::Graph g = graph::parseGraph(json{{"prism_graph", 1}, {"nodes", nodes}}, dir + "/graph.json",
                                     nodes::builtinOps(), lo);
  return graph::run(g);
}

bool sameBits(float a, float b) { return std::memcmp(&a, &b, sizeof a) == 0; }

// Every channel of `plain` equals `over` at the same display pixel, to the bit, inside `region`.
void expectEqualInside(const Image& plain, const Image& over, const Box& region, const std::string& what) {
  ASSERT_EQ(plain.channelNames(), over.channelNames()) << what;
  size_t compared = 0, differ = 0;
  std::string first;
  for (const auto& c : plain.channels())
    for (int y = region.y0; y < region.y1; ++y)
      for (int x = region.x0; x < region.x1; ++x) {
        const float a = atDisplay(plain, c.name, x, y), b = atDisplay(over, c.name, x, y);
        ++compared;
        if (!sameBits(a, b)) {
          if (!differ++)
            first = c.name + " at (" + std::to_string(x) + ", " + std::to_string(y) + "): " + std::to_string(a) +
                    " vs " + std::to_string(b);
        }
      }
  EXPECT_EQ(differ, 0u) << what << ": " << differ << " of " << compared << " values differ; first " << first;
  EXPECT_GT(compared, 0u);
}

json lecture() { return readJsonFile(sourcePath("graphs/scenes/lecture.json")); }
std::string lecturePath() { return sourcePath("graphs/scenes/lecture.json"); }

constexpr int kW = 48, kH = 36, kOverscan = 6;

}  // namespace

TEST(ExrWindows, ACropKeepsItsWindowsThroughReadAndWrite) {
  const std::string dir = scratchDir();
  const std::string crop = dir + "/crop.exr";
  writeExr(makeImage(kCrop, kFrame, cropValue), crop);
  const OiioWindows written = oiioWindows(crop);
  EXPECT_EQ(written.data, kCrop) << describeBox(written.data);
  EXPECT_EQ(written.display, kFrame) << describeBox(written.display);

  const ImageHeader header = readImageHeader(crop);
  EXPECT_EQ(header.dataWindow, kCrop) << describeBox(header.dataWindow);
  EXPECT_EQ(header.displayWindow, kFrame) << describeBox(header.displayWindow);
  const Image back = readExr(crop);
  EXPECT_EQ(back.dataWindow(), kCrop) << describeBox(back.dataWindow());
  EXPECT_EQ(back.displayWindow(), kFrame);
  EXPECT_EQ(atDisplay(back, "G", 10, 8), cropValue(10, 8, 1));
  EXPECT_EQ(atDisplay(back, "B", 41, 31), cropValue(41, 31, 2));

  // Through a graph: read, then write as float and as half.
  runGraph(dir, {{"in", {{"op", "read"}, {"file", crop}}},
                 {"f", {{"op", "write"}, {"input", "in"}, {"file", "float.exr"}}},
                 {"h", {{"op", "write"}, {"input", "in"}, {"file", "half.exr"}, {"pixel_type", "half"}}}});
  for (const char* name : {"float.exr", "half.exr"}) {
    const std::string out = dir + "/out/" + name;
    const OiioWindows w = oiioWindows(out);
    EXPECT_EQ(w.data, kCrop) << name << ": " << describeBox(w.data);
    EXPECT_EQ(w.display, kFrame) << name << ": " << describeBox(w.display);
    const Image again = readExr(out);
    EXPECT_EQ(atDisplay(again, "R", 20, 15), cropValue(20, 15, 0)) << name;
    EXPECT_EQ(atDisplay(again, "R", 41, 8), cropValue(41, 8, 0)) << name;
  }
}

TEST(GraphWindows, AddOfACropAndAFullFrameIsTheFrameWithTheCropAddedInPlace) {
  const std::string dir = scratchDir();
  writeExr(makeImage(kFrame, kFrame, fullValue), dir + "/full.exr");
  writeExr(makeImage(kCrop, kFrame, cropValue), dir + "/crop.exr");
  // A second crop beside the first: the union is larger than either input's window.
  const Box corner{50, 36, 60, 44};
  writeExr(makeImage(corner, kFrame, cropValue), dir + "/corner.exr");
  runGraph(dir, {{"full", {{"op", "read"}, {"file", dir + "/full.exr"}}},
                 {"crop", {{"op", "read"}, {"file", dir + "/crop.exr"}}},
                 {"corner", {{"op", "read"}, {"file", dir + "/corner.exr"}}},
                 {"sum", {{"op", "add"}, {"inputs", {"crop", "full"}}}},
                 // A graded crop stays a crop: its offset must not reach beyond the crop's window.
                 {"lifted", {{"op", "grade"}, {"input", "crop"}, {"offset", 0.5}}},
                 {"chain", {{"op", "add"}, {"inputs", {"full", "lifted"}}}},
                 {"chain_g", {{"op", "grade"}, {"input", "chain"}, {"gain", 2}}},
                 {"crops", {{"op", "add"}, {"inputs", {"crop", "corner"}}}},
                 {"w1", {{"op", "write"}, {"input", "sum"}, {"file", "sum.exr"}}},
                 {"w2", {{"op", "write"}, {"input", "chain_g"}, {"file", "chain.exr"}}},
                 {"w3", {{"op", "write"}, {"input", "crops"}, {"file", "crops.exr"}}}});
  const Image sum = readExr(dir + "/out/sum.exr");
  EXPECT_EQ(sum.dataWindow(), kFrame) << describeBox(sum.dataWindow());
  const Image chain = readExr(dir + "/out/chain.exr");
  EXPECT_EQ(chain.dataWindow(), kFrame) << describeBox(chain.dataWindow());
  const char* names[] = {"R", "G", "B"};
  size_t wrong = 0;
  for (int c = 0; c < 3; ++c)
    for (int y = 0; y < kFrame.y1; ++y)
      for (int x = 0; x < kFrame.x1; ++x) {
        const bool in = kCrop.contains(x, y);
        const float crop = in ? cropValue(x, y, c) : 0.0f;
        wrong += !sameBits(atDisplay(sum, names[c], x, y), crop + fullValue(x, y, c));
        const float lifted = in ? crop + 0.5f : 0.0f;
        wrong += !sameBits(atDisplay(chain, names[c], x, y), (fullValue(x, y, c) + lifted) * 2.0f);
      }
  EXPECT_EQ(wrong, 0u);

  const Image crops = readExr(dir + "/out/crops.exr");
  EXPECT_EQ(crops.dataWindow(), unionOf(kCrop, corner)) << describeBox(crops.dataWindow());
  EXPECT_EQ(crops.displayWindow(), kFrame);
  EXPECT_EQ(atDisplay(crops, "R", 11, 9), cropValue(11, 9, 0));
  EXPECT_EQ(atDisplay(crops, "R", 55, 40), cropValue(55, 40, 0));
  EXPECT_EQ(atDisplay(crops, "R", 45, 20), 0.0f);  // in the union, in neither crop
}

TEST(GraphWindows, InputsOfDifferentDisplayWindowsAreRefused) {
  const std::string dir = scratchDir();
  writeExr(makeImage(kFrame, kFrame, fullValue), dir + "/full.exr");
  // The same pixels in another frame: matching them up would move or crop them.
  writeExr(makeImage(kCrop, Box{0, 0, 48, 32}, cropValue), dir + "/other.exr");
  const std::string file = dir + "/bad.json";
  writeText(file, json{{"prism_graph", 1},
                       {"nodes",
                        {{"full", {{"op", "read"}, {"file", "full.exr"}}},
                         {"other", {{"op", "read"}, {"file", "other.exr"}}},
                         {"sum", {{"op", "multiply"}, {"a", "full"}, {"b", "other"}}},
                         {"w", {{"op", "write"}, {"input", "sum"}, {"file", "sum.exr"}}}}}}
                      .dump());
  const auto r = runPrism("run " + file + " --out-dir " + dir + "/out -q");
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find(file + ": node 'sum': parameter 'b' ('other'): has display window 48x32 at (0, 0) but "
                                 "parameter 'a' ('full') has display window 64x48 at (0, 0)"),
            std::string::npos)
      << r.output;
  EXPECT_FALSE(fs::exists(dir + "/out")) << r.output;
}

TEST(Overscan, TheFrameRendersTheSameBitsWithAndWithoutABorder) {
  const Scene scene = parseScene(lecture(), lecturePath());
  RenderOptions o;
  o.width = kW;
  o.height = kH;
  o.spp = 4;  // several samples: each pixel's random sequence must not depend on the border
  o.overscan = 0;
  const Image plain = render(scene, o).image;
  o.overscan = kOverscan;
  const Image over = render(scene, o).image;
  const Box frame{0, 0, kW, kH};
  EXPECT_EQ(plain.dataWindow(), frame);
  EXPECT_EQ(over.displayWindow(), frame);
  EXPECT_EQ(over.dataWindow(), (Box{-kOverscan, -kOverscan, kW + kOverscan, kH + kOverscan}))
      << describeBox(over.dataWindow());
  ASSERT_TRUE(over.camera);
  EXPECT_EQ(over.camera->width, kW);
  expectEqualInside(plain, over, frame, "overscan render vs plain render in the frame");
  // The border holds the scene beyond the frame, not zeros: the ground plane spans the frame's width.
  double border = 0;
  for (int y = 0; y < kH; ++y)
    border += std::fabs(atDisplay(over, "R", -3, y)) + std::fabs(atDisplay(over, "R", kW + 2, y));
  EXPECT_GT(border, 0.0);
}

TEST(Overscan, SceneSettingAndWrittenFileCarryTheBorder) {
  const std::string dir = scratchDir();
  json scene = lecture();
  scene["settings"]["overscan"] = 3;
  scene["camera"]["resolution"] = {40, 30};
  const std::string sceneFile = dir + "/scene.json";
  writeText(sceneFile, scene.dump());
  runGraph(dir, {{"passes", {{"op", "render"}, {"scene", sceneFile}}},
                 {"w", {{"op", "write"}, {"input", "passes.beauty"}, {"file", "beauty.exr"}}},
                 {"p", {{"op", "write"}, {"input", "passes.beauty"}, {"file", "beauty.png"}}}});
  const OiioWindows w = oiioWindows(dir + "/out/beauty.exr");
  EXPECT_EQ(w.data, (Box{-3, -3, 43, 33})) << describeBox(w.data);
  EXPECT_EQ(w.display, (Box{0, 0, 40, 30})) << describeBox(w.display);
  // A preview shows the frame.
  const OiioWindows png = oiioWindows(dir + "/out/beauty.png");
  EXPECT_EQ(png.data, (Box{0, 0, 40, 30})) << describeBox(png.data);

  scene["settings"]["overscan"] = -1;
  writeText(sceneFile, scene.dump());
  const auto r = runPrism("render " + sceneFile + " -o " + dir + "/x.exr");
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("overscan"), std::string::npos) << r.output;
}

// relight is per pixel (without screen-space shadows): on an overscan render it gives the frame's
// pixels of the plain render's relight, bit for bit.
TEST(Overscan, RelightOfAnOverscanRenderEqualsThePlainOneInTheFrame) {
  const std::string dir = scratchDir();
  const json lights = json::array({{{"type", "point"}, {"name", "key"}, {"from", {3, 5, 5}}, {"intensity", 32}},
                                   {{"type", "ambient"}, {"name", "fill"}, {"intensity", 0.1}}});
  auto nodesFor = [&](int overscan) {
    json passes = {{"op", "render"}, {"scene", lecturePath()}, {"width", kW}, {"height", kH},
                   {"spp", 1}, {"overscan", overscan}};
    return json{{"passes", passes},
                {"relit", {{"op", "relight"}, {"N", "passes.N"}, {"P", "passes.P"}, {"albedo", "passes.albedo"},
                           {"id", "passes.material"}, {"beauty", "passes.beauty"},
                           {"old_diffuse", "passes.diffuse_key"}, {"old_specular", "passes.specular_key"},
                           {"lights", lights}}},
                {"w", {{"op", "write"}, {"input", "relit"}, {"file", "relit.exr"}}}};
  };
  fs::create_directories(dir + "/plain");
  fs::create_directories(dir + "/over");
  runGraph(dir + "/plain", nodesFor(0));
  runGraph(dir + "/over", nodesFor(kOverscan));
  const Image plain = readExr(dir + "/plain/out/relit.exr");
  const Image over = readExr(dir + "/over/out/relit.exr");
  EXPECT_EQ(over.dataWindow(), (Box{-kOverscan, -kOverscan, kW + kOverscan, kH + kOverscan}));
  EXPECT_EQ(over.displayWindow(), (Box{0, 0, kW, kH}));
  expectEqualInside(plain, over, Box{0, 0, kW, kH}, "relight of overscan vs plain render");
}

// zdefocus spreads pixels over their neighbours, so the frame's edge sees the border's pixels
// where the plain render had none: the two agree away from the edge. Layered's in-fill works on
// a pyramid of the whole data window, so it is compared with a tolerance (docs/dof.md).
TEST(Overscan, ZdefocusOfAnOverscanRenderAgreesInsideTheFrame) {
  const std::string dir = scratchDir();
  const double maxRadius = 4;
  auto nodesFor = [&](int overscan, const std::string& method) {
    json passes = {{"op", "render"}, {"scene", sourcePath("graphs/scenes/dof_pinhole.json")}, {"width", kW},
                   {"height", kH}, {"spp", 1}, {"overscan", overscan}};
    return json{{"sharp", passes},
                {"dof", {{"op", "zdefocus"}, {"image", "sharp.beauty"}, {"depth", "sharp.depth"}, {"aperture", 0.3},
                         {"max_radius", maxRadius}, {"method", method}}},
                {"w", {{"op", "write"}, {"input", "dof"}, {"file", "dof.exr"}}}};
  };
  for (const std::string method : {"gather", "layered"}) {
    const std::string p = dir + "/plain_" + method, o = dir + "/over_" + method;
    fs::create_directories(p);
    fs::create_directories(o);
    runGraph(p, nodesFor(0, method));
    runGraph(o, nodesFor(kOverscan, method));
    const Image plain = readExr(p + "/out/dof.exr"), over = readExr(o + "/out/dof.exr");
    EXPECT_EQ(over.dataWindow(), (Box{-kOverscan, -kOverscan, kW + kOverscan, kH + kOverscan}));
    const int m = int(maxRadius) + 1;
    double maxErr = 0, peak = 0, edgeErr = 0;
    for (const auto& c : plain.channels())
      for (int y = 0; y < kH; ++y)
        for (int x = 0; x < kW; ++x) {
          const double a = atDisplay(plain, c.name, x, y), b = atDisplay(over, c.name, x, y);
          peak = std::max(peak, std::fabs(a));
          const bool inner = x >= m && y >= m && x < kW - m && y < kH - m;
          (inner ? maxErr : edgeErr) = std::max(inner ? maxErr : edgeErr, std::fabs(a - b));
        }
    std::printf("[ figure ] zdefocus %s, overscan %d vs plain: max |diff| %.3g inside (peak %.3g), %.3g within %d px "
                "of the edge\n",
                method.c_str(), kOverscan, maxErr, peak, edgeErr, m);
    EXPECT_GT(peak, 0.1);
    if (method == "gather") EXPECT_EQ(maxErr, 0.0) << method;
    else EXPECT_LE(maxErr, 1e-5 * peak) << method;
  }
}

// fresnel_mix is per pixel too: its view directions are the frame's, border or not.
TEST(Overscan, FresnelMixOfAnOverscanRenderEqualsThePlainOneInTheFrame) {
  const std::string dir = scratchDir();
  auto nodesFor = [&](int overscan) {
    json passes = {{"op", "render"}, {"scene", sourcePath("graphs/scenes/fresnel.json")}, {"width", kW},
                   {"height", kH}, {"spp", 1}, {"overscan", overscan}};
    return json{{"passes", passes},
                {"mixed", {{"op", "fresnel_mix"}, {"a", "passes.local"}, {"b", "passes.reflected"}, {"N", "passes.N"},
                           {"P", "passes.P"}, {"id", "passes.material"}}},
                {"w", {{"op", "write"}, {"input", "mixed"}, {"file", "mixed.exr"}}}};
  };
  fs::create_directories(dir + "/plain");
  fs::create_directories(dir + "/over");
  runGraph(dir + "/plain", nodesFor(0));
  runGraph(dir + "/over", nodesFor(kOverscan));
  const Image plain = readExr(dir + "/plain/out/mixed.exr");
  const Image over = readExr(dir + "/over/out/mixed.exr");
  EXPECT_EQ(over.dataWindow(), (Box{-kOverscan, -kOverscan, kW + kOverscan, kH + kOverscan}));
  expectEqualInside(plain, over, Box{0, 0, kW, kH}, "fresnel_mix of overscan vs plain render");
}

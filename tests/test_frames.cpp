// Frame sequences (issue 13): frame numbers in paths, frame ranges, animation curves in scenes,
// and graphs run once per frame with --skip-existing and --skip-bad-frames.
#include "core/animation.h"
#include "core/error.h"
#include "core/frames.h"
#include "core/image_io.h"
#include "renderer/render.h"
#include "renderer/scene.h"
#include "tests/support.h"

#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfFrameBuffer.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfTiledOutputFile.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

namespace fs = std::filesystem;
using namespace prism;
using prism::test::errorOf;
using nlohmann::json;

namespace {

json scene(const json& keyFrom) {
  return {{"prism_scene", 1},
          {"camera", {{"from", {0, 1, 5}}, {"to", {0, 0.5, 0}}, {"resolution", {24, 18}}}},
          {"settings", {{"frames", {1, 24}}}},
          {"materials", {{"m", {{"model", "lambert"}}}}},
          {"lights", {{{"type", "point"}, {"name", "key"}, {"from", keyFrom}, {"intensity", 10}}}},
          {"objects", {{{"type", "sphere"}, {"center", {0, 0.5, 0}}, {"radius", 0.5}, {"material", "m"}},
                       {{"type", "plane"}, {"material", "m"}}}}};
}

Image renderAt(const json& s, std::optional<int> frame) {
  RenderOptions o;
  o.passes = {"diffuse"};
  return render(parseScene(s, "anim.json", frame), o).image;
}

}  // namespace

TEST(FramePaths, EachSpellingPadsAsDocumented) {
  EXPECT_EQ(framePath("beauty.####.exr", 7), "beauty.0007.exr");
  EXPECT_EQ(framePath("beauty.####.exr", 12345), "beauty.12345.exr");
  EXPECT_EQ(framePath("beauty.#.exr", 7), "beauty.7.exr");  // Nuke's one digit, not oiiotool's four
  EXPECT_EQ(framePath("beauty.@@@.exr", 7), "beauty.007.exr");
  EXPECT_EQ(framePath("beauty.%04d.exr", 7), "beauty.0007.exr");
  EXPECT_EQ(framePath("beauty.%d.exr", 1001), "beauty.1001.exr");
  EXPECT_EQ(framePath("beauty.####.exr", -7), "beauty.-0007.exr");
  EXPECT_EQ(framePath("shot/####/beauty.####.exr", 3), "shot/0003/beauty.0003.exr");
  EXPECT_TRUE(hasFramePattern("a.%03d.exr"));
  EXPECT_FALSE(hasFramePattern("a.exr"));
  EXPECT_FALSE(hasFramePattern("100%.exr"));
  EXPECT_EQ(framePath("100%.exr", 3), "100%.exr");
}

TEST(FrameRanges, RangesStepsAndListsParseAndRoundTrip) {
  EXPECT_EQ(parseFrameRange("1001-1004", "--frames"), (std::vector<int>{1001, 1002, 1003, 1004}));
  EXPECT_EQ(parseFrameRange("1-10x3", "--frames"), (std::vector<int>{1, 4, 7, 10}));
  EXPECT_EQ(parseFrameRange("5", "--frames"), (std::vector<int>{5}));
  EXPECT_EQ(parseFrameRange("-2-1", "--frames"), (std::vector<int>{-2, -1, 0, 1}));
  EXPECT_EQ(parseFrameRange("1-3,2-5,9", "--frames"), (std::vector<int>{1, 2, 3, 4, 5, 9}));
  EXPECT_EQ(formatFrameRange({1, 2, 3, 5, 7, 8}), "1-3,5,7-8");
  EXPECT_EQ(parseFrameRange(formatFrameRange({1, 2, 3, 5, 7, 8}), "x"), (std::vector<int>{1, 2, 3, 5, 7, 8}));
  for (const char* bad : {"", "a-b", "5-1", "1-10x0", "1-10x-2", "1..5", "1-", "99999999", "1-5,"}) {
    const std::string e = errorOf([&] { parseFrameRange(bad, "--frames"); });
    EXPECT_EQ(e.rfind("--frames: expected frames as A-B", 0), 0u) << bad << ": " << e;
  }
}

// At a key the animated scene is the still scene with the key's value, bit for bit; between two
// keys a linear curve is the still scene with the interpolated value.
TEST(Animation, CurvesAtAndBetweenKeysEqualTheStillScene) {
  const json curve = {{"keys", {{1, {2, 3, 3}}, {11, {-2, 3, 1}}}}};
  const Image atKey = renderAt(scene(curve), 11);
  const Image still = renderAt(scene({-2, 3, 1}), std::nullopt);
  EXPECT_EQ(test::compareLayers(atKey, "diffuse", still, "diffuse").maxAbs, 0.0);
  const Image between = renderAt(scene(curve), 6);
  const Image stillMid = renderAt(scene({0, 3, 2}), std::nullopt);
  EXPECT_EQ(test::compareLayers(between, "diffuse", stillMid, "diffuse").maxAbs, 0.0);
  // Past the last key the curve holds; without a frame, the scene's first frame is taken.
  EXPECT_EQ(test::compareLayers(renderAt(scene(curve), 40), "diffuse", still, "diffuse").maxAbs, 0.0);
  EXPECT_EQ(test::compareLayers(renderAt(scene(curve), std::nullopt), "diffuse", renderAt(scene({2, 3, 3}), 1),
                                "diffuse").maxAbs,
            0.0);
  EXPECT_GT(test::compareLayers(between, "diffuse", still, "diffuse").maxAbs, 0.01);
}

TEST(Animation, StepAndSmoothInterpolate) {
  const json keys = {{0, 0.0}, {10, 10.0}, {20, 0.0}};
  const auto valueAt = [&](const std::string& interp, double frame) {
    const json s = {{"camera", {{"fov", {{"keys", keys}, {"interp", interp}}}}}};
    return evaluateCurves(s, frame, "c.json")["camera"]["fov"].get<double>();
  };
  EXPECT_EQ(valueAt("step", 9.5), 0.0);
  EXPECT_EQ(valueAt("step", 10), 10.0);
  EXPECT_EQ(valueAt("linear", 15), 5.0);
  // Smooth passes through the keys, is flat at the middle key (its neighbours are level) and eases.
  EXPECT_DOUBLE_EQ(valueAt("smooth", 10), 10.0);
  EXPECT_NEAR(valueAt("smooth", 9.9), 10.0, 1e-2);
  EXPECT_DOUBLE_EQ(valueAt("smooth", 5), 5.0);  // symmetric Hermite with both tangents 0
  EXPECT_LT(valueAt("smooth", 2), valueAt("linear", 2));
}

TEST(Animation, MalformedCurvesAreRefusedNamingTheJsonPath) {
  const auto refused = [](const json& from) {
    return errorOf([&] { parseScene(scene(from), "anim.json", 1); });
  };
  EXPECT_NE(refused({{"keys", {{5, {0, 1, 2}}, {3, {0, 1, 2}}}}}).find(
                "anim.json: $.lights[0].from.keys[1]: expected keys in increasing frame order, got frame 3 after 5"),
            std::string::npos);
  EXPECT_NE(refused({{"keys", {{1, {0, 1, 2}}, {3, 4}}}}).find("$.lights[0].from.keys[1]: expected a value of the same shape"),
            std::string::npos);
  EXPECT_NE(refused({{"keys", json::array()}}).find("$.lights[0].from.keys: expected an array of one or more"),
            std::string::npos);
  EXPECT_NE(refused({{"keys", {{1, {0, 1, 2}}}}, {"interp", "cubic"}}).find("$.lights[0].from.interp: expected"),
            std::string::npos);
  // The value still meets the field's own check: a point needs three numbers.
  EXPECT_NE(refused({{"keys", {{1, {0, 1}}}}}).find("anim.json: $.lights[0].from:"), std::string::npos);
  json badRange = scene({1, 2, 3});
  badRange["settings"]["frames"] = {10, 1};
  EXPECT_NE(errorOf([&] { parseScene(badRange, "anim.json"); }).find("$.settings.frames: expected [first, last]"),
            std::string::npos);
}

TEST(RenderFrames, EachFrameIsWrittenToItsNumberedFile) {
  const std::string dir = test::scratchDir();
  test::writeText(dir + "/anim.json", scene({{"keys", {{1, {2, 3, 3}}, {3, {-2, 3, 1}}}}}).dump());
  auto r = test::runPrism("render " + dir + "/anim.json -o " + dir + "/b.####.exr --frames 1-3 --passes diffuse -q");
  ASSERT_EQ(r.status, 0) << r.output;
  const Image first = readExr(dir + "/b.0001.exr"), last = readExr(dir + "/b.0003.exr");
  EXPECT_GT(test::compareLayers(first, "diffuse", last, "diffuse").maxAbs, 0.01);
  EXPECT_EQ(last.attributes.at("prism:frame"), "3");
  auto still = test::runPrism("render " + dir + "/anim.json -o " + dir + "/still.exr --frame 3 --passes diffuse -q");
  ASSERT_EQ(still.status, 0) << still.output;
  EXPECT_EQ(test::compareLayers(readExr(dir + "/still.exr"), "diffuse", last, "diffuse").maxAbs, 0.0);
  // Several frames into one name would replace each other.
  auto clash = test::runPrism("render " + dir + "/anim.json -o " + dir + "/one.exr --frames 1-3 -q");
  EXPECT_EQ(clash.status, 2);
  EXPECT_NE(clash.output.find("one.exr: --frames renders 3 frames, so --output needs a frame number pattern"),
            std::string::npos)
      << clash.output;
  EXPECT_FALSE(fs::exists(dir + "/one.exr"));
}

// A sequence run: per-frame inputs and outputs, current frames skipped, bad frames reported.
TEST(RunFrames, SkipExistingAndSkipBadFrames) {
  const std::string dir = test::scratchDir();
  for (int f : {1, 2, 3, 4}) {
    Image in(4, 4);
    in.addChannel("R", std::vector<float>(16, float(f)));
    writeExr(in, dir + "/in." + std::to_string(f) + ".exr");
  }
  const std::string graph = dir + "/g.json";
  test::writeText(graph, json{{"prism_graph", 1},
                              {"nodes",
                               {{"r", {{"op", "read"}, {"file", "in.%d.exr"}}},
                                {"g", {{"op", "grade"}, {"input", "r"}, {"gain", 2}}},
                                {"w", {{"op", "write"}, {"input", "g"}, {"file", "out.####.exr"}}}}}}
                             .dump());
  const std::string run = "run " + graph + " --out-dir " + dir + "/out ";
  auto single = test::runPrism(run + "-q");
  EXPECT_EQ(single.status, 2);
  EXPECT_NE(single.output.find("node 'r': parameter 'file': \"in.%d.exr\" names a frame sequence"), std::string::npos)
      << single.output;

  auto first = test::runPrism(run + "--frames 1-3 -q");
  ASSERT_EQ(first.status, 0) << first.output;
  EXPECT_EQ(test::at(readExr(dir + "/out/out.0003.exr"), "R", 0, 0), 6.0f);
  // Frame 2's input changes: its output is stale, the others are current.
  Image changed(4, 4);
  changed.addChannel("R", std::vector<float>(16, 20.0f));
  writeExr(changed, dir + "/in.2.exr");
  auto again = test::runPrism(run + "--frames 1-4 --skip-existing");
  ASSERT_EQ(again.status, 0) << again.output;
  EXPECT_NE(again.output.find("skipped 2 frames whose outputs are current: 1,3"), std::string::npos) << again.output;
  EXPECT_EQ(test::at(readExr(dir + "/out/out.0002.exr"), "R", 0, 0), 40.0f);
  EXPECT_EQ(test::at(readExr(dir + "/out/out.0004.exr"), "R", 0, 0), 8.0f);

  // Frames 6 and 7 have no input: reported, the others written, exit 2 with the list.
  for (int f : {5, 8}) {
    Image in(4, 4);
    in.addChannel("R", std::vector<float>(16, 1.0f));
    writeExr(in, dir + "/in." + std::to_string(f) + ".exr");
  }
  auto bad = test::runPrism(run + "--frames 5-8 --skip-bad-frames -q");
  EXPECT_EQ(bad.status, 2) << bad.output;
  EXPECT_NE(bad.output.find("2 of 4 frames failed: 6-7"), std::string::npos) << bad.output;
  EXPECT_NE(bad.output.find("prism: error: frame 6: "), std::string::npos) << bad.output;
  EXPECT_TRUE(fs::exists(dir + "/out/out.0008.exr"));
  EXPECT_FALSE(fs::exists(dir + "/out/out.0006.exr"));
  // Without the flag the first bad frame stops the run.
  auto stop = test::runPrism(run + "--frames 6-8 -q");
  EXPECT_EQ(stop.status, 2);
  EXPECT_NE(stop.output.find("in.6.exr"), std::string::npos) << stop.output;
}

// The run's frame reaches an expression's formulas as `frame`.
TEST(RunFrames, ExpressionsReadTheFrame) {
  const std::string dir = test::scratchDir();
  const std::string graph = dir + "/g.json";
  test::writeText(graph, json{{"prism_graph", 1},
                              {"nodes",
                               {{"c", {{"op", "constant"}, {"width", 4}, {"height", 4}, {"value", 0.5}}},
                                {"e", {{"op", "expression"}, {"input", "c"}, {"expressions", {"R = R * frame"}}}},
                                {"w", {{"op", "write"}, {"input", "e"}, {"file", "e.####.exr"}}}}}}
                             .dump());
  auto r = test::runPrism("run " + graph + " --out-dir " + dir + "/out --frames 2,7 -q");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_EQ(test::at(readExr(dir + "/out/e.0002.exr"), "R", 0, 0), 1.0f);
  EXPECT_EQ(test::at(readExr(dir + "/out/e.0007.exr"), "R", 0, 0), 3.5f);
  EXPECT_EQ(test::at(readExr(dir + "/out/e.0007.exr"), "G", 0, 0), 0.5f);
}

// Issue 32, case 7: a frame cut to 60 % of its bytes keeps its header, prism:graphHash included,
// and --skip-existing took it as done. A frame is done when every chunk the table lists is in the
// file (exrReadsToItsEnd); the cut frame runs again and is whole afterwards.
TEST(RunFrames, SkipExistingRunsAFrameCutShortAgain) {
  const std::string dir = test::scratchDir();
  // Values that do not compress away, so that 60 % of the file cuts chunks, not the header.
  for (int f : {1, 2}) {
    Image in(64, 64);
    for (const char* c : {"R", "G", "B"}) {
      std::vector<float> v(64 * 64);
      for (size_t i = 0; i < v.size(); ++i) v[i] = std::sin(float(i * (f + 7)) * 0.37f + float(c[0]));
      in.addChannel(c, std::move(v));
    }
    writeExr(in, dir + "/in." + std::to_string(f) + ".exr");
  }
  const std::string graph = dir + "/g.json";
  test::writeText(graph, json{{"prism_graph", 1},
                              {"nodes",
                               {{"r", {{"op", "read"}, {"file", "in.%d.exr"}}},
                                {"w", {{"op", "write"}, {"input", "r"}, {"file", "out.####.exr"}}}}}}
                             .dump());
  const std::string run = "run " + graph + " --out-dir " + dir + "/out --frames 1-2 ";
  ASSERT_EQ(test::runPrism(run + "-q").status, 0);
  const std::string cut = dir + "/out/out.0002.exr";
  const auto whole = fs::file_size(cut);
  EXPECT_TRUE(exrReadsToItsEnd(cut)) << exrIncompleteReason(cut);
  fs::resize_file(cut, whole * 6 / 10);
  ASSERT_TRUE(readExrStringAttribute(cut, "prism:graphHash")) << "the header survives the cut";
  EXPECT_FALSE(exrReadsToItsEnd(cut));
  EXPECT_EQ(exrIncompleteReason(cut).rfind("part 0, the chunk of line ", 0), 0u) << exrIncompleteReason(cut);

  auto again = test::runPrism(run + "--skip-existing");
  ASSERT_EQ(again.status, 0) << again.output;
  EXPECT_NE(again.output.find("skipped 1 frames whose outputs are current: 1"), std::string::npos) << again.output;
  EXPECT_EQ(fs::file_size(cut), whole);
  EXPECT_TRUE(exrReadsToItsEnd(cut));
  EXPECT_EQ(test::at(readExr(cut), "R", 63, 63), test::at(readExr(dir + "/in.2.exr"), "R", 63, 63));
  // Whole frames are still skipped.
  auto skip = test::runPrism(run + "--skip-existing");
  EXPECT_NE(skip.output.find("skipped 2 frames whose outputs are current: 1-2"), std::string::npos) << skip.output;
}

// exrReadsToItsEnd across layouts: scanline chunks of every compression, tiles, several parts;
// a file cut anywhere past its header is incomplete, byte by byte near the end.
TEST(RunFrames, ChunkTableCheckFindsEveryCut) {
  const std::string dir = test::scratchDir();
  Image image(40, 37);
  for (const char* c : {"R", "G", "B", "diffuse.R", "diffuse.G", "diffuse.B"}) {
    std::vector<float> v(40 * 37);
    for (size_t i = 0; i < v.size(); ++i) v[i] = float(i % 7) * 0.25f + (c[0] == 'd' ? 1.0f : 0.0f);
    image.addChannel(c, std::move(v));
  }
  for (const char* compression : {"none", "zip", "zips", "piz", "rle", "dwaa", "b44"})
    for (ExrParts parts : {ExrParts::Single, ExrParts::PerLayer}) {
      const std::string file = dir + "/" + compression + (parts == ExrParts::Single ? "_single" : "_parts") + ".exr";
      ExrWriteOptions o;
      o.compression = compression;
      o.parts = parts;
      writeExr(image, file, o);
      EXPECT_EQ(exrIncompleteReason(file), "") << file;
      const auto size = fs::file_size(file);
      const std::string bytes = test::readText(file);
      for (uintmax_t keep : {size - 1, size - 7, size * 9 / 10, size * 6 / 10}) {
        const std::string cut = dir + "/cut.exr";
        test::writeText(cut, bytes.substr(0, keep));
        EXPECT_FALSE(exrReadsToItsEnd(cut)) << file << " cut to " << keep << " of " << size;
      }
    }
  // Tiled, with mipmaps: every level's tiles are in the table.
  const std::string tiled = dir + "/tiled.exr";
  {
    Imf::Header header(40, 37);
    header.channels().insert("R", Imf::Channel(Imf::FLOAT));
    header.setTileDescription(Imf::TileDescription(16, 16, Imf::MIPMAP_LEVELS));
    Imf::TiledOutputFile out(tiled.c_str(), header);
    std::vector<float> pixels(40 * 37, 0.5f);
    Imf::FrameBuffer fb;
    fb.insert("R", Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(pixels.data()), sizeof(float), 40 * sizeof(float)));
    out.setFrameBuffer(fb);
    for (int level = 0; level < out.numLevels(); ++level)
      out.writeTiles(0, out.numXTiles(level) - 1, 0, out.numYTiles(level) - 1, level);
  }
  EXPECT_EQ(exrIncompleteReason(tiled), "");
  const std::string tiledBytes = test::readText(tiled);
  test::writeText(dir + "/cut.exr", tiledBytes.substr(0, tiledBytes.size() - 3));
  EXPECT_NE(exrIncompleteReason(dir + "/cut.exr").find("tile ("), std::string::npos) << exrIncompleteReason(dir + "/cut.exr");
  EXPECT_FALSE(exrReadsToItsEnd(dir + "/missing.exr"));
  EXPECT_FALSE(exrReadsToItsEnd(dir));
}

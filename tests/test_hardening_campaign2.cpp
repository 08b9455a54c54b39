// The second hostile-input campaign (issue 32): display windows and the memory they cost, frames
// that only look done, diff tolerances that pass anything, input echoed whole, and messages that
// name the wrong fault. Each test failed on the code before its fix.
#include "core/error.h"
#include "core/image_io.h"
#include "tests/support.h"

#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfFrameBuffer.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfOutputFile.h>
#include <OpenImageIO/imageio.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstddef>
#include <cstdlib>
#include <filesystem>
#include <limits>

#include <sys/resource.h>

namespace fs = std::filesystem;
using namespace prism;
using namespace prism::test;
using nlohmann::json;

namespace {

constexpr int kTimeout = 120;

// A w x h image of the given channels, each filled with `value`.
Image filled(int w, int h, const std::vector<std::string>& channels, float value) {
  Image image(w, h);
  for (const auto& c : channels) image.addChannel(c, std::vector<float>(size_t(w) * size_t(h), value));
  return image;
}

bool has(const CommandResult& r, const std::string& text) { return r.output.find(text) != std::string::npos; }

}  // namespace

// Case 9: --max-abs nan, -1 or 1e999 passed anything, an Inf where the other has a number too;
// they are refused (exit 2) before any file is read.
TEST(HardeningDiff, ToleranceMustBeAFiniteNumberNotBelowZero) {
  const std::string dir = scratchDir();
  writeExr(filled(4, 4, {"R", "G", "B"}, 0.5f), dir + "/a.exr");
  Image inf = filled(4, 4, {"R", "B"}, 0.5f);
  std::vector<float> g(16, 0.5f);
  g[5] = std::numeric_limits<float>::infinity();
  inf.addChannel("G", std::move(g));
  writeExr(inf, dir + "/b.exr");
  for (const std::string bad : {"nan", "-1", "1e999", "-0.5", "inf", "0.1x", ""}) {
    const auto r = runPrism("diff " + dir + "/a.exr " + dir + "/b.exr --max-abs '" + bad + "'", kTimeout);
    EXPECT_EQ(r.status, 2) << bad << ": " << r.output;
    EXPECT_TRUE(has(r, "--max-abs")) << bad << ": " << r.output;
    EXPECT_FALSE(has(r, "max abs")) << bad << ": nothing is compared under a bad tolerance: " << r.output;
  }
  EXPECT_TRUE(has(runPrism("diff " + dir + "/a.exr " + dir + "/b.exr --max-abs 1e999"), "beyond the range"));
  // A real tolerance: the Inf against 0.5 fails it, however large it is.
  for (const std::string ok : {"0", "1e300", "0.25"}) {
    const auto r = runPrism("diff " + dir + "/a.exr " + dir + "/b.exr --max-abs " + ok, kTimeout);
    EXPECT_EQ(r.status, 1) << ok << ": " << r.output;
    EXPECT_TRUE(has(r, "over tolerance")) << r.output;
  }
  EXPECT_EQ(runPrism("diff " + dir + "/a.exr " + dir + "/a.exr --max-abs 0", kTimeout).status, 0);
}

// Case 9: images with no channel in common printed max abs 0 and a PSNR of inf, exit 0.
TEST(HardeningDiff, NothingComparedIsNoPass) {
  const std::string dir = scratchDir();
  writeExr(filled(4, 4, {"R", "G", "B"}, 0.5f), dir + "/rgb.exr");
  writeExr(filled(4, 4, {"X", "Y", "Z"}, 0.5f), dir + "/xyz.exr");
  for (const std::string flags : {"", " --max-abs 1"}) {
    const auto r = runPrism("diff " + dir + "/rgb.exr " + dir + "/xyz.exr" + flags, kTimeout);
    EXPECT_EQ(r.status, 1) << flags << ": " << r.output;
    EXPECT_TRUE(has(r, "nothing compared")) << r.output;
    EXPECT_FALSE(has(r, " inf")) << "no PSNR for what was not compared: " << r.output;
  }
  // --channels that match none of A's: the same.
  const auto none = runPrism("diff " + dir + "/rgb.exr " + dir + "/rgb.exr --channels Q", kTimeout);
  EXPECT_EQ(none.status, 1) << none.output;
  EXPECT_TRUE(has(none, "nothing compared")) << none.output;
  const auto same = runPrism("diff " + dir + "/rgb.exr " + dir + "/rgb.exr --channels G", kTimeout);
  EXPECT_EQ(same.status, 0) << same.output;
  EXPECT_TRUE(has(same, "inf")) << same.output;
}

namespace {

// 4x4 pixels of R G B = 0.5 at (`x0`, `y0`) in a `side` x `side` display window, written by OpenEXR
// itself (prism's reader would refuse to make the large ones): 641 bytes for any side.
void writeSmallInLargeFrame(const std::string& file, int side, int x0 = 0, int y0 = 0) {
  Imf::Header header(Imath::Box2i({0, 0}, {side - 1, side - 1}), Imath::Box2i({x0, y0}, {x0 + 3, y0 + 3}));
  for (const char* c : {"R", "G", "B"}) header.channels().insert(c, Imf::Channel(Imf::FLOAT));
  Imf::OutputFile out(file.c_str(), header);
  std::vector<float> pixels(16, 0.5f);
  Imf::FrameBuffer fb;
  char* base = reinterpret_cast<char*>(pixels.data()) - (ptrdiff_t(x0) + ptrdiff_t(y0) * 4) * ptrdiff_t(sizeof(float));
  for (const char* c : {"R", "G", "B"}) fb.insert(c, Imf::Slice(Imf::FLOAT, base, sizeof(float), 4 * sizeof(float)));
  out.setFrameBuffer(fb);
  out.writePixels(4);
}

// A graph reading `input` and writing it as out/`output`.
CommandResult readAndWrite(const std::string& dir, const std::string& input, const std::string& output) {
  writeText(dir + "/g.json", json{{"prism_graph", 1},
                                  {"nodes",
                                   {{"r", {{"op", "read"}, {"file", input}}},
                                    {"w", {{"op", "write"}, {"input", "r"}, {"file", output}}}}}}
                                 .dump());
  return runPrism("run " + dir + "/g.json --out-dir " + dir + "/out -q", kTimeout);
}

class MemoryLimit {
 public:
  explicit MemoryLimit(const char* bytes) { setenv("PRISM_MEMORY_LIMIT", bytes, 1); }
  ~MemoryLimit() { unsetenv("PRISM_MEMORY_LIMIT"); }
};

}  // namespace

// Case 6: a 100000 x 100000 display window was accepted, though sizes are at most 32768 a side.
TEST(HardeningFrames, DisplayWindowsBeyondTheLargestFrameAreRefused) {
  const std::string dir = scratchDir();
  writeSmallInLargeFrame(dir + "/huge.exr", 100000);
  ASSERT_LT(fs::file_size(dir + "/huge.exr"), 1000u);
  for (const std::string& command : std::vector<std::string>{"info ", "diff " + dir + "/huge.exr "}) {
    const auto r = runPrism(command + dir + "/huge.exr", kTimeout);
    EXPECT_EQ(r.status, 2) << command << r.output;
    EXPECT_TRUE(has(r, dir + "/huge.exr: the EXR's display window 100000x100000 at (0, 0) is larger than 32768 a side"))
        << r.output;
  }
  const auto g = readAndWrite(dir, dir + "/huge.exr", "out.exr");
  EXPECT_EQ(g.status, 2) << g.output;
  EXPECT_TRUE(has(g, "node 'r': parameter 'file': ")) << g.output;
  EXPECT_TRUE(has(g, "larger than 32768 a side")) << g.output;
  // The largest frame itself is read.
  writeSmallInLargeFrame(dir + "/largest.exr", 32768);
  EXPECT_EQ(runPrism("info " + dir + "/largest.exr", kTimeout).status, 0);
}

// Case 6: 4x4 pixels in a large frame, written as PNG, filled the frame at full size in three
// copies the memory estimate did not count (30000 x 30000 reached 22 GB). The frame's buffers are
// counted before the graph runs: refused with both figures, naming the write.
TEST(HardeningFrames, DisplayImageOfALargeFrameIsCountedBeforeTheRun) {
  const std::string dir = scratchDir();
  writeSmallInLargeFrame(dir + "/8k.exr", 8000);
  {
    // 8000^2 pixels of float and 8-bit R G B: 0.9 GiB, over the limit (and small enough that the
    // code before the fix wrote it, rather than took the machine).
    MemoryLimit limit("256M");
    const auto r = readAndWrite(dir, dir + "/8k.exr", "out.png");
    ASSERT_EQ(r.status, 2) << r.output;
    EXPECT_TRUE(has(r, "needs 915.5 MiB of memory, but only 256.0 MiB is available (PRISM_MEMORY_LIMIT)")) << r.output;
    EXPECT_TRUE(has(r, "while node 'w' computes")) << r.output;
    EXPECT_FALSE(has(r, "bad_alloc")) << r.output;
    EXPECT_FALSE(fs::exists(dir + "/out/out.png"));
  }
  {
    MemoryLimit limit("4G");
    writeSmallInLargeFrame(dir + "/30k.exr", 30000);
    const auto r = readAndWrite(dir, dir + "/30k.exr", "out.png");
    EXPECT_EQ(r.status, 2) << r.output;
    EXPECT_TRUE(has(r, "needs 12.6 GiB of memory, but only 4.0 GiB is available")) << r.output;
    // An EXR of the same keeps its data window: 4x4 pixels to write.
    const auto exr = readAndWrite(dir, dir + "/30k.exr", "out.exr");
    EXPECT_EQ(exr.status, 0) << exr.output;
  }
}

// The PNG of a data window inside a larger frame is the frame, 0 (black) outside the data window.
TEST(HardeningFrames, DisplayImageShowsTheDataWindowInItsFrame) {
  const std::string dir = scratchDir();
  writeSmallInLargeFrame(dir + "/small.exr", 16, 5, 9);
  ASSERT_EQ(readAndWrite(dir, dir + "/small.exr", "out.png").status, 0);
  auto in = OIIO::ImageInput::open(dir + "/out/out.png");
  ASSERT_TRUE(in);
  ASSERT_EQ(in->spec().width, 16);
  ASSERT_EQ(in->spec().height, 16);
  std::vector<uint8_t> rgb(16 * 16 * 3);
  ASSERT_TRUE(in->read_image(0, 0, 0, 3, OIIO::TypeDesc::UINT8, rgb.data()));
  for (int y = 0; y < 16; ++y)
    for (int x = 0; x < 16; ++x) {
      const bool inside = x >= 5 && x < 9 && y >= 9 && y < 13;
      // 0.5 linear through sRGB's display transform is 188 of 255.
      EXPECT_EQ(int(rgb[(size_t(y) * 16 + size_t(x)) * 3 + 1]), inside ? 188 : 0) << x << ", " << y;
    }
}

// Case 15: info and diff on a file of channels R and .R said "channel 'R' exists already", naming
// no file; ".R" is the beauty's R (no layer before the dot).
TEST(HardeningMessages, ChannelGivenTwiceByAnEmptyLayerNamesTheFile) {
  const std::string dir = scratchDir();
  const std::string file = dir + "/twice.exr";
  {
    Imf::Header header(4, 4);
    for (const char* c : {"R", ".R", "G"}) header.channels().insert(c, Imf::Channel(Imf::FLOAT));
    Imf::OutputFile out(file.c_str(), header);
    std::vector<float> pixels(16, 0.5f);
    Imf::FrameBuffer fb;
    for (const char* c : {"R", ".R", "G"})
      fb.insert(c, Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(pixels.data()), sizeof(float), 4 * sizeof(float)));
    out.setFrameBuffer(fb);
    out.writePixels(4);
  }
  for (const std::string& command : std::vector<std::string>{"info " + file, "diff " + file + " " + file}) {
    const auto r = runPrism(command, kTimeout);
    EXPECT_EQ(r.status, 2) << command << ": " << r.output;
    EXPECT_TRUE(has(r, "prism: error: " + file + ": part 0 has channels '.R' and 'R', which are both channel 'R' of "
                       "the beauty"))
        << r.output;
  }
}

namespace {

// Runs an expression node over a 4x4 constant; the run.
CommandResult runExpression(const std::string& dir, const std::string& assignment) {
  writeText(dir + "/e.json",
            json{{"prism_graph", 1},
                 {"nodes",
                  {{"c", {{"op", "constant"}, {"width", 4}, {"height", 4}, {"value", 0.5}}},
                   {"e", {{"op", "expression"}, {"input", "c"}, {"expressions", {assignment}}}},
                   {"w", {{"op", "write"}, {"input", "e"}, {"file", "e.exr"}}}}}}
                .dump());
  return runPrism("run " + dir + "/e.json --out-dir " + dir + "/out -q", kTimeout);
}

}  // namespace

// Case 15: "R = 1e400" said "no channel '1e400'"; "R = 1\x01" was accepted (muparser skips the
// character).
TEST(HardeningMessages, ExpressionNumbersOutOfRangeAndControlCharactersAreNamed) {
  const std::string dir = scratchDir();
  // (1e-400 is 0 to muparser, as to strtod: no error to name.)
  for (const std::string number : {"1e400", "2.5e+999"}) {
    const auto r = runExpression(dir, "R = " + number + " * 2");
    EXPECT_EQ(r.status, 2) << r.output;
    EXPECT_TRUE(has(r, "node 'e': parameter 'expressions'[0]: column 5: the number " + number + " is out of range"))
        << r.output;
    EXPECT_FALSE(has(r, "no channel")) << r.output;
  }
  for (const std::string& bad : std::vector<std::string>{"R = 1\x01", "R = \x7f" "1", "R =\t1"}) {
    const auto r = runExpression(dir, bad);
    EXPECT_EQ(r.status, 2) << r.output;
    EXPECT_TRUE(has(r, "control character U+00")) << r.output;
    EXPECT_FALSE(fs::exists(dir + "/out/e.exr"));
  }
  EXPECT_TRUE(has(runExpression(dir, "R = 1\x01"), "column 6: control character U+0001"));
  EXPECT_EQ(runExpression(dir, "R = 1e300 * 0 + 1e-300").status, 0);
}

namespace {

json animatedScene() {
  return {{"prism_scene", 1},
          {"camera", {{"from", {0, 1, 5}}, {"to", {0, 0.5, 0}}, {"resolution", {32, 24}}}},
          {"settings", {{"frames", {1, 2}}}},
          {"materials", {{"m", {{"model", "lambert"}}}}},
          {"lights", {{{"type", "point"}, {"name", "key"}, {"from", {2, 3, 3}}, {"intensity", 10}}}},
          {"objects", {{{"type", "sphere"}, {"center", {0, 0.5, 0}}, {"radius", 0.5}, {"material", "m"}}}}};
}

CommandResult renderScene(const std::string& dir, const json& scene) {
  writeText(dir + "/scene.json", scene.dump());
  return runPrism("render " + dir + "/scene.json -o " + dir + "/out.exr -q --frame 2", kTimeout);
}

}  // namespace

// Case 15: a curve with an extra key said "expected a number" of the field; a resolution curve
// said "got [32.0,24.0]".
TEST(HardeningMessages, CurveFaultsAreNamedAsCurveFaults) {
  const std::string dir = scratchDir();
  json extra = animatedScene();
  extra["camera"]["from"] = {{"keys", {{1, {0, 1, 5}}, {2, {0, 1, 6}}}}, {"interp", "linear"}, {"ease", 1}};
  auto r = renderScene(dir, extra);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_TRUE(has(r, dir + "/scene.json: $.camera.from.ease: unknown field of a curve")) << r.output;
  EXPECT_FALSE(has(r, "expected a number")) << r.output;

  json resolution = animatedScene();
  resolution["camera"]["resolution"] = {{"keys", {{1, {32, 24}}, {2, {64, 48}}}}};
  r = renderScene(dir, resolution);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_TRUE(has(r, "$.camera.resolution: a curve cannot animate this field: the resolution is the frame's size, "
                     "which every frame of a sequence shares"))
      << r.output;
  EXPECT_FALSE(fs::exists(dir + "/out.exr"));

  // An integer field held by a step curve of integers reads as integers.
  json samples = animatedScene();
  samples["lights"][0]["radius"] = 0.1;
  samples["lights"][0]["samples"] = {{"keys", {{1, 4}, {2, 9}}}, {"interp", "step"}};
  r = renderScene(dir, samples);
  EXPECT_EQ(r.status, 0) << r.output;
}

// Case 14: input echoed in full. Each message stays near its own length, however long the input.
TEST(HardeningMessages, NodesEchoAtMostAHundredCharactersOfInput) {
  const std::string dir = scratchDir();
  const std::string huge(1 << 20, 'k');
  writeExr(filled(4, 4, {"R", "G", "B"}, 0.5f), dir + "/in.exr");
  const std::vector<std::pair<std::string, json>> cases = {
      {"write-file", {{"r", {{"op", "read"}, {"file", dir + "/in.exr"}}},
                      {"w", {{"op", "write"}, {"input", "r"}, {"file", huge}}}}},
      {"read-layers", {{"r", {{"op", "read"}, {"file", dir + "/in.exr"}, {"layers", {huge}}}},
                       {"w", {{"op", "write"}, {"input", "r"}, {"file", "o.exr"}}}}},
      {"read-alias", {{"r", {{"op", "read"}, {"file", dir + "/in.exr"}, {"aliases", {{huge, huge}}}}},
                      {"w", {{"op", "write"}, {"input", "r"}, {"file", "o.exr"}}}}},
      {"expression-token", {{"r", {{"op", "read"}, {"file", dir + "/in.exr"}}},
                            {"e", {{"op", "expression"}, {"input", "r"}, {"expressions", {"R = " + huge}}}},
                            {"w", {{"op", "write"}, {"input", "e"}, {"file", "o.exr"}}}}},
      {"expression-target", {{"r", {{"op", "read"}, {"file", dir + "/in.exr"}}},
                             {"e", {{"op", "expression"}, {"input", "r"}, {"expressions", {huge + " = 1", huge + " = 2"}}}},
                             {"w", {{"op", "write"}, {"input", "e"}, {"file", "o.exr"}}}}},
  };
  for (const auto& [name, nodes] : cases) {
    writeText(dir + "/g.json", json{{"prism_graph", 1}, {"nodes", nodes}}.dump());
    const auto r = runPrism("run " + dir + "/g.json --out-dir " + dir + "/out -q", kTimeout);
    EXPECT_EQ(r.status, 2) << name << ": " << r.output.substr(0, 300);
    EXPECT_LT(r.output.size(), 1200u) << name << ": " << r.output.substr(0, 300);
  }
}

// Case 14, the graph loader's own echoes: an unknown op, parameter or top-level field of 10 MB, and
// a --set naming one, each came back on stderr in full.
TEST(HardeningMessages, TheGraphLoaderEchoesAtMostAHundredCharactersOfInput) {
  const std::string dir = scratchDir();
  const std::string huge(10 << 20, 'q');
  const std::vector<std::pair<std::string, json>> cases = {
      {"op", {{"prism_graph", 1}, {"nodes", {{"a", {{"op", huge}}}}}}},
      {"parameter", {{"prism_graph", 1}, {"nodes", {{"a", {{"op", "constant"}, {"width", 2}, {"height", 2}, {huge, 1}}}}}}},
      {"top-level", {{"prism_graph", 1}, {"nodes", {{"a", {{"op", "constant"}, {"width", 2}, {"height", 2}}}}}, {huge, 1}}},
  };
  for (const auto& [name, graph] : cases) {
    writeText(dir + "/g.json", graph.dump());
    const auto r = runPrism("run " + dir + "/g.json --out-dir " + dir + "/out -q", kTimeout);
    EXPECT_EQ(r.status, 2) << name << ": " << r.output.substr(0, 300);
    EXPECT_LT(r.output.size(), 1200u) << name << ": " << r.output.substr(0, 300);
    EXPECT_NE(r.output.find("qqqq..."), std::string::npos) << name << ": " << r.output.substr(0, 300);
  }
  writeText(dir + "/g.json", json{{"prism_graph", 1}, {"nodes", {{"a", {{"op", "constant"}, {"width", 2}, {"height", 2}}}}}}.dump());
  writeText(dir + "/set.txt", "a." + std::string(100000, 'q') + "=1");  // under Linux's 128 KiB per argument
  const auto r = runPrism("run " + dir + "/g.json --out-dir " + dir + "/out -q --set \"$(cat " + dir + "/set.txt)\"", kTimeout);
  EXPECT_EQ(r.status, 2) << r.output.substr(0, 300);
  EXPECT_LT(r.output.size(), 1200u) << r.output.substr(0, 300);
}

// Case 15: a read of /dev/zero or of a folder said "no such file", sending the user looking for a
// file that is there.
TEST(HardeningMessages, ReadOfAFolderOrADeviceSaysWhatItIs) {
  const std::string dir = scratchDir();
  fs::create_directories(dir + "/folder.exr");
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"/dev/zero", "/dev/zero: not a regular file (a character device)"},
      {dir + "/folder.exr", dir + "/folder.exr: not a regular file (a directory)"}};
  for (const auto& [input, expected] : cases) {
    const auto r = readAndWrite(dir, input, "out.exr");
    EXPECT_EQ(r.status, 2) << r.output;
    EXPECT_TRUE(has(r, "node 'r': parameter 'file': " + expected)) << r.output;
    EXPECT_FALSE(has(r, "no such file")) << r.output;
  }
  const auto missing = readAndWrite(dir, dir + "/missing.exr", "out.exr");
  EXPECT_TRUE(has(missing, "node 'r': parameter 'file': no such file: " + dir + "/missing.exr")) << missing.output;
}

// Case 6: under `ulimit -v` the same frame died of "unexpected error: std::bad_alloc", no figures:
// the address-space limit is one of the limits the estimate compares with.
TEST(HardeningFrames, AddressSpaceLimitIsCountedLikeTheMachinesMemory) {
#if defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "ASan reserves terabytes of address space: no process of this build runs under ulimit -v";
#else
  const std::string dir = scratchDir();
  writeSmallInLargeFrame(dir + "/30k.exr", 30000);
  writeText(dir + "/g.json", json{{"prism_graph", 1},
                                  {"nodes",
                                   {{"r", {{"op", "read"}, {"file", dir + "/30k.exr"}}},
                                    {"w", {{"op", "write"}, {"input", "r"}, {"file", "out.png"}}}}}}
                                 .dump());
  // The prism process inherits the limit; this one only waits for it.
  rlimit before{};
  ASSERT_EQ(getrlimit(RLIMIT_AS, &before), 0);
  rlimit limited = before;
  limited.rlim_cur = rlim_t(4) << 30;
  ASSERT_EQ(setrlimit(RLIMIT_AS, &limited), 0);
  const auto r = runPrism("run " + dir + "/g.json --out-dir " + dir + "/out -q", kTimeout);
  ASSERT_EQ(setrlimit(RLIMIT_AS, &before), 0);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_TRUE(has(r, "needs 12.6 GiB of memory, but only ")) << r.output;
  EXPECT_TRUE(has(r, "(this process's address-space limit (ulimit -v or -d), less what it has mapped)")) << r.output;
  EXPECT_FALSE(has(r, "bad_alloc")) << r.output;
#endif
}

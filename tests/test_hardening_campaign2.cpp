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


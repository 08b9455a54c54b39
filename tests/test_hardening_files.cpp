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

Image smallImage(float value) {
  Image img(4, 2);
  img.addChannel("R", std::vector<float>(8, value));
  return img;
}

bool contains(const CommandResult& r, const std::string& s) { return r.output.find(s) != std::string::npos; }

}  // namespace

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

// Every EXR a pipeline sends (issue 12): every compression in half and float through a write and
// a read.
#include "core/image_io.h"
#include "tests/support.h"

#include <Imath/half.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>

using namespace prism;
using namespace prism::test;

namespace {

constexpr int kW = 64, kH = 48;

bool sameBits(const std::vector<float>& a, const std::vector<float>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}

}  // namespace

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


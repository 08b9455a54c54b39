// Depth of field: the renderer's thin lens against its own formula, and the zdefocus node
// against synthetic images with known answers and against the ray-traced thin lens.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>

#include "core/error.h"
#include "core/image_io.h"
#include "nodes/dof/dof.h"
#include "renderer/render.h"
#include "renderer/scene.h"
#include "tests/dof_support.h"
#include "tests/support.h"

namespace fs = std::filesystem;
using namespace prism;
using namespace prism::test;
using nodes::DefocusLens;
using nodes::DefocusMethod;
using nodes::DefocusSettings;

namespace {

nlohmann::json loadJson(const std::string& file) {
  std::ifstream in(file);
  return nlohmann::json::parse(in);
}

Image renderJson(const nlohmann::json& scene, int spp, std::vector<std::string> passes) {
  RenderOptions o;
  o.spp = spp;
  o.passes = std::move(passes);
  return render(parseScene(scene, "test scene"), o).image;
}

std::vector<float> plane(const Image& image, const std::string& name) {
  return *image.channel(name).data;
}

// Second-moment radius of a channel's energy around its centroid: a uniform disc of radius R
// has E[rho^2] = R^2 / 2.
struct Spot {
  double cx = 0, cy = 0, energy = 0, secondMoment = 0;
};
Spot measureSpot(const std::vector<float>& v, int W, int H) {
  Spot s;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const double e = v[size_t(y) * W + x];
      s.energy += e;
      s.cx += e * (x + 0.5);
      s.cy += e * (y + 0.5);
    }
  s.cx /= s.energy;
  s.cy /= s.energy;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const double dx = x + 0.5 - s.cx, dy = y + 0.5 - s.cy;
      s.secondMoment += v[size_t(y) * W + x] * (dx * dx + dy * dy);
    }
  s.secondMoment /= s.energy;
  return s;
}

// ---------------------------------------------------------------------------------------------
// The ray-traced thin lens

// A small emitting sphere on black (2 px across its radius at any depth) seen through the lens:
// the image is the sphere's disc convolved with the circle of confusion and the pixel's box,
// and second moments add (a disc of radius R has E[rho^2] = R^2 / 2, a 1 px box 1/12 per axis).
// Returns the circle's radius so measured.
double lensSpotRadius(float depth, Camera& cam, double aperture = 0.15) {
  constexpr double kSpherePx = 2.0;
  const double pixelsPerTan = 0.5 * 120 / std::tan(20.0 * M_PI / 180.0);
  const double radius = kSpherePx * depth / pixelsPerTan;
  nlohmann::json scene = {{"prism_scene", 1},
                          {"camera",
                           {{"from", {0, 0, 0}},
                            {"to", {0, 0, -1}},
                            {"fov", 40},
                            {"resolution", {160, 120}},
                            {"aperture", aperture},
                            {"focus_distance", 4.0}}},
                          {"materials", {{"glow", {{"model", "constant"}, {"Cs", {1, 1, 1}}}}}},
                          {"objects",
                           {{{"type", "sphere"},
                             {"center", {0.02 * depth, -0.01 * depth, -depth}},
                             {"radius", radius},
                             {"material", "glow"}}}}};
  const Image img = renderJson(scene, 256, {"beauty"});
  cam = *img.camera;
  const Spot s = measureSpot(plane(img, "R"), img.width(), img.height());
  const double var = 2 * s.secondMoment - kSpherePx * kSpherePx - 1.0 / 3.0;
  return std::sqrt(std::max(0.0, var));
}

TEST(DofThinLens, OffFocusPointRendersAsDiscOfPredictedRadius) {
  for (float depth : {2.0f, 2.8f, 8.0f, 20.0f}) {
    Camera cam;
    const double measured = lensSpotRadius(depth, cam);
    const double predicted = cam.circleOfConfusionPixels(depth);
    std::printf("[ figure ] thin lens: sphere at depth %.1f: circle of confusion %.3f px, predicted %.3f px\n", depth,
                measured, predicted);
    EXPECT_GT(predicted, 2.0);
    EXPECT_NEAR(measured, predicted, 0.03 * predicted + 0.1) << "depth " << depth;
  }
}

TEST(DofThinLens, FocusPlaneStaysSharp) {
  Camera lens, pinhole;
  const double sharp = lensSpotRadius(4.0f, lens), reference = lensSpotRadius(4.0f, pinhole, 0.0);
  std::printf("[ figure ] thin lens: sphere on the focus plane: extra blur %.3f px (pinhole %.3f px)\n", sharp,
              reference);
  // What is left is the measurement's own error (a sphere is not a flat disc), equal for both.
  EXPECT_LT(reference, 0.4);
  EXPECT_NEAR(sharp, reference, 0.05);
  EXPECT_LT(lens.circleOfConfusionPixels(4.0f), 1e-5f);
}

// ---------------------------------------------------------------------------------------------
// zdefocus on synthetic images

DefocusLens syntheticLens() {
  DefocusLens lens;
  lens.apertureRadius = 0.1f;
  lens.focusDistance = 5.0f;
  lens.pixelsPerTan = 200.0f;  // CoC = 20 |1/5 - 1/d| px
  return lens;
}

Image noiseImage(int W, int H, uint32_t seed, bool smooth) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  Image img(W, H);
  for (const char* c : {"R", "G", "B"}) {
    std::vector<float> v(size_t(W) * H);
    const float phase = u(rng) * 6.0f;
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x)
        v[size_t(y) * W + x] =
            smooth ? 0.5f + 0.3f * std::sin(0.11f * x + phase) * std::cos(0.07f * y) + 0.1f * u(rng) : u(rng);
    img.addChannel(c, std::move(v));
  }
  return img;
}

DefocusSettings method(DefocusMethod m) {
  DefocusSettings s;
  s.method = m;
  return s;
}

class DofZDefocus : public ::testing::TestWithParam<DefocusMethod> {};

TEST_P(DofZDefocus, InFocusPixelsAreBitExact) {
  const int W = 160, H = 120;
  const Image img = noiseImage(W, H, 7, false);
  const DefocusLens lens = syntheticLens();
  // Left: on the focus plane; right: behind it (CoC 20 |1/5 - 1/12| = 2.3 px); bottom band: a
  // little off the plane but under half a pixel (0.1 px).
  std::vector<float> depth(size_t(W) * H);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) depth[size_t(y) * W + x] = x >= W / 2 ? 12.0f : y > 100 ? 5.13f : 5.0f;
  const Image out = nodes::defocus(img, depth, lens, method(GetParam()));
  size_t inFocus = 0, changed = 0;
  for (const char* c : {"R", "G", "B"}) {
    const auto& a = plane(img, c);
    const auto& b = plane(out, c);
    for (size_t p = 0; p < a.size(); ++p) {
      if (std::fabs(lens.signedCoc(depth[p])) < 0.5f) {
        ++inFocus;
        ASSERT_EQ(std::memcmp(&a[p], &b[p], sizeof(float)), 0) << c << " pixel " << p;
      } else if (a[p] != b[p]) {
        ++changed;
      }
    }
  }
  EXPECT_EQ(inFocus, 3u * (W / 2) * H);
  EXPECT_GT(changed, 3u * (W / 2) * H * 9 / 10) << "the out-of-focus half must be blurred";
}

TEST_P(DofZDefocus, EnergyIsConservedWithoutOcclusionEdges) {
  const int W = 160, H = 120;
  const DefocusLens lens = syntheticLens();
  // A tilted plane: depth changes smoothly from in front of the focus to far behind it (CoC
  // from -6.7 px through 0 to +3.3 px), so there are no occlusion edges.
  std::vector<float> depth(size_t(W) * H);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) depth[size_t(y) * W + x] = 3.0f + 12.0f * float(x) / float(W - 1);
  for (bool smooth : {true, false}) {
    const Image img = noiseImage(W, H, 11, smooth);
    const Image out = nodes::defocus(img, depth, lens, method(GetParam()));
    for (const char* c : {"R", "G", "B"}) {
      const ChannelStats a = channelStats(plane(img, c)), b = channelStats(plane(out, c));
      const double rel = std::fabs(b.mean - a.mean) / a.mean;
      std::printf("[ figure ] zdefocus %s, %s texture, %s: mean %.6f -> %.6f, relative change %.2e\n",
                  GetParam() == DefocusMethod::Gather ? "gather" : "layered", smooth ? "smooth" : "noise", c, a.mean,
                  b.mean, rel);
      EXPECT_LE(rel, 1e-3) << c;
    }
  }
}

TEST_P(DofZDefocus, BrightPixelBecomesDiscOfPredictedRadius) {
  const int W = 160, H = 120;
  const DefocusLens lens = syntheticLens();
  for (float d : {1.2f, 2.8f, 4.0f, 11.0f, 40.0f}) {
    const float predicted = std::fabs(lens.signedCoc(d));
    Image img(W, H);
    std::vector<float> v(size_t(W) * H, 0.0f);
    const int px = 77, py = 58;
    v[size_t(py) * W + px] = 1000.0f;
    img.addChannel("Y", v);
    const std::vector<float> depth(size_t(W) * H, d);
    const Image out = nodes::defocus(img, depth, lens, method(GetParam()));
    const auto& o = plane(out, "Y");
    const Spot s = measureSpot(o, W, H);
    // The discrete disc has the pixel's own box in it (1/12 per axis).
    const double radius = std::sqrt(std::max(0.0, 2 * s.secondMoment - 1.0 / 3.0));
    // Support: how far from the centre any energy lies.
    double reach = 0, inner = HUGE_VAL, innerMax = 0;
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        const double r = std::hypot(x - px, y - py);
        const float e = o[size_t(y) * W + x];
        if (e > 1e-4f) reach = std::max(reach, r);
        if (r <= 0.7 * predicted) {
          inner = std::min(inner, double(e));
          innerMax = std::max(innerMax, double(e));
        }
      }
    std::printf(
        "[ figure ] zdefocus %s: bright pixel at depth %.1f: radius %.3f px (predicted %.3f), reach %.2f px, "
        "energy %.3f, inner flatness %.3f\n",
        GetParam() == DefocusMethod::Gather ? "gather" : "layered", d, radius, predicted, reach, s.energy,
        inner / innerMax);
    // gather uses each pixel's own circle; layered the nearest of its layers (1 px apart up to
    // 8 px, then 12.5%), so it is right to half a layer's step.
    const double tolerance =
        GetParam() == DefocusMethod::Gather ? 0.02 * predicted + 0.15 : 0.5 * std::max(1.0, 0.125 * predicted) + 0.1;
    EXPECT_NEAR(radius, predicted, tolerance) << "depth " << d;
    // Layers above 8 px are blurred at half resolution or less: their rim softens by a pixel or two.
    const double soft = GetParam() == DefocusMethod::Layered && predicted > 8 ? predicted / 4 : 0.0;
    EXPECT_LE(reach, 1.15 * predicted + 1.5 + soft) << "depth " << d;
    EXPECT_NEAR(s.cx, px + 0.5, 0.2);
    EXPECT_NEAR(s.energy, 1000.0, 1.0);
    EXPECT_GT(inner / innerMax, 0.9) << "a disc, flat inside";
  }
}

// The per-pixel sums have room for kMaxDefocusChannels channels: at the cap every channel is
// blurred as the first is (the planes are equal), and one more is an error, not an overrun.
TEST_P(DofZDefocus, ChannelCapHoldsAndOneMoreIsAnError) {
  const int W = 64, H = 48;
  const DefocusLens lens = syntheticLens();
  // A near half (20 |1/5 - 1/1.2| = 12.7 px: layered blurs it at half resolution) over a far one.
  std::vector<float> depth(size_t(W) * H);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) depth[size_t(y) * W + x] = x < W / 2 ? 1.2f : 12.0f;
  const std::vector<float> texture = plane(noiseImage(W, H, 5, true), "R");
  Image img(W, H);
  for (size_t c = 0; c < nodes::kMaxDefocusChannels; ++c) img.addChannel("c" + std::to_string(c), texture);
  const Image out = nodes::defocus(img, depth, lens, method(GetParam()));
  const auto& first = plane(out, "c0");
  EXPECT_NE(first, texture);
  for (size_t c = 1; c < nodes::kMaxDefocusChannels; ++c)
    EXPECT_EQ(plane(out, "c" + std::to_string(c)), first) << "channel " << c;
  img.addChannel("one_more", texture);
  try {
    nodes::defocus(img, depth, lens, method(GetParam()));
    ADD_FAILURE() << "expected an error for " << img.channels().size() << " channels";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("at most " + std::to_string(nodes::kMaxDefocusChannels) + " channels"),
              std::string::npos)
        << e.what();
  }
}

// Issue 11, item 7: a far ground below a sky at Cycles' 1e10, with circles (14.8 and 19.3 px)
// close enough that circles alone took them for one surface. The ground is nearer and opaque:
// a thin lens shows none of the sky at a ground pixel farther below the horizon than the
// ground's own circle, but the sky's wider blur, added to the ground's as if one surface, did
// reach there.
// Past the frame's edge gather takes the edge pixels to go on: a blurred frame equals the same
// frame blurred with a border of copies of its edge pixels around it, cropped back. (Weighting
// only what lies inside, as before, tinted the edge toward the inside: 0.502 against 0.498
// clamped on the Cycles set.)
TEST(DofGather, PastTheFrameItsEdgePixelsGoOn) {
  const int W = 48, H = 36, B = 6;
  DefocusLens lens;
  lens.apertureRadius = 0.06f;
  lens.focusDistance = 1.0f;
  lens.pixelsPerTan = 100.0f;  // depth 2: a 3 px circle
  const Image frame = noiseImage(W, H, 7, false);
  Image padded(W + 2 * B, H + 2 * B);
  for (const auto& c : frame.channels()) {
    std::vector<float> v(size_t(W + 2 * B) * size_t(H + 2 * B));
    for (int y = 0; y < H + 2 * B; ++y)
      for (int x = 0; x < W + 2 * B; ++x)
        v[size_t(y) * (W + 2 * B) + x] =
            (*c.data)[size_t(std::clamp(y - B, 0, H - 1)) * W + size_t(std::clamp(x - B, 0, W - 1))];
    padded.addChannel(c.name, std::move(v));
  }
  const Image a = nodes::defocus(frame, std::vector<float>(size_t(W) * H, 2.0f), lens, method(DefocusMethod::Gather));
  const Image b = nodes::defocus(padded, std::vector<float>(size_t(W + 2 * B) * size_t(H + 2 * B), 2.0f), lens,
                                 method(DefocusMethod::Gather));
  double worst = 0;
  for (const auto& c : a.channels())
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x)
        worst = std::max(worst, double(std::fabs((*c.data)[size_t(y) * W + x] -
                                                 (*b.channel(c.name).data)[size_t(y + B) * (W + 2 * B) + x + B])));
  EXPECT_LT(worst, 1e-5);
}

TEST(DofLayered, SkyDoesNotShowThroughAFarGroundWithACloseCircle) {
  const int W = 160, H = 120, horizon = 40;
  DefocusLens lens;
  lens.apertureRadius = 0.5625f;  // the Cycles set's f/0.04 on a 45 mm lens
  lens.focusDistance = 7.0f;
  lens.pixelsPerTan = 240.0f;
  const float skyDepth = 1e10f, groundDepth = 30.0f;
  const float rSky = lens.signedCoc(skyDepth), rGround = lens.signedCoc(groundDepth);
  ASSERT_LT(rSky - rGround, 0.3f * rSky) << "the circles must be close enough for the circle rule to merge them";
  Image img(W, H);
  std::vector<float> v(size_t(W) * H), depth(size_t(W) * H);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      v[size_t(y) * W + x] = y < horizon ? 1.0f : 0.0f;
      depth[size_t(y) * W + x] = y < horizon ? skyDepth : groundDepth;
    }
  img.addChannel("Y", v);
  const Image out = nodes::defocus(img, depth, lens, method(DefocusMethod::Layered));
  const auto& o = plane(out, "Y");
  auto rowMax = [&](int y) {
    float m = 0;
    for (int x = 0; x < W; ++x) m = std::max(m, o[size_t(y) * W + x]);
    return m;
  };
  // Just below the horizon the ground's own blur is partial and the sky shows, as through a lens.
  const float near = rowMax(horizon + 1);
  float beyond = 0;
  for (int y = horizon + int(std::ceil(rGround)) + 1; y < horizon + int(rSky); ++y)
    beyond = std::max(beyond, rowMax(y));
  std::printf(
      "[ figure ] sky (circle %.1f px) over a far ground (%.1f px): %.3f one row below the horizon, at most "
      "%.2e beyond the ground's circle\n",
      rSky, rGround, near, beyond);
  EXPECT_GT(near, 0.1f);
  EXPECT_LE(beyond, 1e-3f);
}

INSTANTIATE_TEST_SUITE_P(Both, DofZDefocus, ::testing::Values(DefocusMethod::Gather, DefocusMethod::Layered),
                         [](const auto& info) { return info.param == DefocusMethod::Gather ? "gather" : "layered"; });

}  // namespace

namespace {

TEST_P(DofZDefocus, PolygonBokehHasItsShape) {
  const int W = 96, H = 96;
  DefocusLens lens = syntheticLens();
  const float d = 1.0f / 0.65f;  // CoC 20 (0.65 - 1/5) = 9 px, one of layered's radii
  Image img(W, H);
  std::vector<float> v(size_t(W) * H, 0.0f);
  v[size_t(48) * W + 48] = 1.0f;
  img.addChannel("Y", v);
  DefocusSettings s = method(GetParam());
  s.blades = 6;  // a vertex at the top: the hexagon is taller than wide by 1 / cos(30 deg)
  const Image out = nodes::defocus(img, std::vector<float>(size_t(W) * H, d), lens, s);
  const auto& o = plane(out, "Y");
  auto extent = [&](int dx, int dy) {
    int n = 0;
    while (o[size_t(48 + dy * (n + 1)) * W + 48 + dx * (n + 1)] > 0.5f * o[size_t(48) * W + 48]) ++n;
    return n;
  };
  const int up = extent(0, -1), right = extent(1, 0);
  std::printf("[ figure ] zdefocus %s: hexagon of circumradius 9 px: %d px up, %d px right\n",
              GetParam() == DefocusMethod::Gather ? "gather" : "layered", up, right);
  EXPECT_NEAR(up, 9, 1.0);
  EXPECT_NEAR(right, 9 * std::cos(M_PI / 6), 1.0);
  EXPECT_GT(up, right);
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Against the ray-traced thin lens

namespace {

struct Comparison {
  double frame, band;
};

// RMSE over R G B, over the frame and over the pixels where `band` is set.
Comparison rmse(const Image& a, const Image& b, const std::vector<uint8_t>& band) {
  double sf = 0, sb = 0;
  size_t nf = 0, nb = 0;
  for (const char* c : {"R", "G", "B"}) {
    const auto &x = plane(a, c), &y = plane(b, c);
    for (size_t p = 0; p < x.size(); ++p) {
      const double e = double(x[p]) - y[p];
      sf += e * e;
      ++nf;
      if (band[p]) {
        sb += e * e;
        ++nb;
      }
    }
  }
  return {std::sqrt(sf / double(nf)), std::sqrt(sb / double(std::max<size_t>(nb, 1)))};
}

TEST(DofVsRayTraced, BothMethodsApproachTheThinLensAndLayeredWinsAtEdges) {
  nlohmann::json scene = loadJson(sourcePath("graphs/scenes/dof.json"));
  scene["camera"]["resolution"] = {160, 120};
  scene["camera"]["aperture"] = 0.6;
  const Image truth = renderJson(scene, 256, {"beauty"});
  scene["camera"].erase("aperture");
  const Image sharp = renderJson(scene, 16, {"beauty", "depth"});
  const DefocusLens lens = DefocusLens::fromCamera(*truth.camera, truth.height());
  ASSERT_NEAR(lens.apertureRadius, 0.6f, 1e-6f);
  const int W = sharp.width(), H = sharp.height();
  const std::vector<float> depth = plane(sharp, "depth.Z");
  const Image beauty = sharp.layer("");
  const std::vector<uint8_t> band = depthEdgeBand(depth, W, H, lens, 32.0f);
  size_t inBand = 0;
  for (auto b : band) inBand += b;
  const Comparison none = rmse(beauty, truth, band);
  const Image gi = nodes::defocus(beauty, depth, lens, method(DefocusMethod::Gather));
  const Image li = nodes::defocus(beauty, depth, lens, method(DefocusMethod::Layered));
  const Comparison g = rmse(gi, truth, band), l = rmse(li, truth, band);
  if (const char* dump = std::getenv("PRISM_DOF_DUMP")) {
    writeExr(truth.layer(""), std::string(dump) + "/truth.exr");
    writeExr(beauty, std::string(dump) + "/sharp.exr");
    writeExr(gi, std::string(dump) + "/gather.exr");
    writeExr(li, std::string(dump) + "/layered.exr");
  }
  std::printf(
      "[ figure ] vs ray-traced thin lens (160x120, 256 spp; edge band %.1f%% of the frame): RMSE frame / band: "
      "sharp %.4f / %.4f, gather %.4f / %.4f, layered %.4f / %.4f\n",
      100.0 * double(inBand) / double(W * H), none.frame, none.band, g.frame, g.band, l.frame, l.band);
  EXPECT_GT(inBand, size_t(W * H / 20)) << "the scene must have depth edges to test";
  // Measured when written: sharp 0.0320 / 0.0533, gather 0.0188 / 0.0315, layered 0.0130 / 0.0217
  // (0.0133 / 0.0221 before layers of one surface added instead of compositing "over").
  EXPECT_LT(g.frame, 0.7 * none.frame);
  EXPECT_LT(l.frame, 0.45 * none.frame);
  EXPECT_LT(g.band, 0.7 * none.band);
  EXPECT_LT(l.band, 0.5 * none.band);
  EXPECT_LT(l.band, 0.85 * g.band) << "layered must beat gather where the foreground's blur meets the background";
  EXPECT_LT(l.frame, 0.016);
  EXPECT_LT(l.band, 0.026);
  EXPECT_LT(g.frame, 0.022);
  EXPECT_LT(g.band, 0.036);
}

// A sphere in front of the focus plane, over black: the lens spreads its coverage but keeps its
// total, whatever the sphere's circles of confusion (12 to 15 px from its silhouette to its
// front). Layered once composited the sphere's own layers "over" each other with each filled
// behind the next, which counted the sphere twice where its blur spreads out (+6.4% light).
TEST(DofVsRayTraced, BlurredForegroundKeepsItsLightAndShape) {
  nlohmann::json scene = {
      {"prism_scene", 1},
      {"camera",
       {{"from", {0, 3.4, 11.5}}, {"to", {0, 0.7, 0}}, {"fov", 40}, {"resolution", {160, 120}}, {"aperture", 0.6}}},
      {"background", {0, 0, 0}},
      {"materials", {{"white", {{"model", "constant"}, {"Cs", {1, 1, 1}}}}}},
      {"objects", {{{"type", "sphere"}, {"center", {1.2, 1.9, 7.0}}, {"radius", 0.5}, {"material", "white"}}}}};
  const Image truth = renderJson(scene, 256, {"beauty"});
  scene["camera"].erase("aperture");
  const Image sharp = renderJson(scene, 16, {"beauty", "depth"});
  const DefocusLens lens = DefocusLens::fromCamera(*truth.camera, truth.height());
  const std::vector<float> depth = plane(sharp, "depth.Z");
  const Image beauty = sharp.layer("");
  const std::vector<uint8_t> everywhere(depth.size(), 1);
  auto mean = [](const Image& im) {
    double s = 0;
    for (float v : plane(im, "R")) s += v;
    return s / double(im.pixelCount());
  };
  const Image li = nodes::defocus(beauty, depth, lens, method(DefocusMethod::Layered));
  const Image gi = nodes::defocus(beauty, depth, lens, method(DefocusMethod::Gather));
  const double m0 = mean(beauty), mt = mean(truth), ml = mean(li), mg = mean(gi);
  const double e0 = rmse(beauty, truth, everywhere).frame, el = rmse(li, truth, everywhere).frame;
  std::printf(
      "[ figure ] blurred sphere over black: mean sharp %.5f, thin lens %.5f, layered %.5f (%+.2e), gather %.5f "
      "(%+.2e); RMSE vs thin lens: sharp %.4f, layered %.4f\n",
      m0, mt, ml, ml / m0 - 1, mg, mg / m0 - 1, e0, el);
  // The lens sees 0.4% more of a sphere than the pinhole does (parallax round its silhouette).
  // Measured: layered +1.0e-3 (+6.4e-2 before the fix), gather +9.6e-2: gather's normalised
  // gather cannot keep light where a near blur overlaps a sharper background.
  EXPECT_NEAR(mt / m0, 1.0, 0.01) << "the lens itself keeps the sphere's light";
  EXPECT_NEAR(ml / m0, 1.0, 3e-3);
  EXPECT_LT(el, 0.2 * e0);  // measured 0.14
}

// The demo scene (graphs/scenes/dof.json) at 160x120 through a 0.6 lens: the near sphere, 8 to
// 12 px out of focus, covers the in-focus row and the ground behind it; the row's highlights
// (phong, blinn, plastic) sit on their spheres, on the focus plane, far from any such edge.
struct DemoPasses {
  Image beauty;
  std::vector<float> depth, specular;
  std::vector<uint8_t> nearSphere;  // its pixels, from the position pass
  DefocusLens lens;
  int W = 0, H = 0;
};
DemoPasses demoPasses(int spp) {
  nlohmann::json scene = loadJson(sourcePath("graphs/scenes/dof.json"));
  scene["camera"]["resolution"] = {160, 120};
  scene["camera"]["aperture"] = 0.6;
  const Image lensImage = renderJson(scene, 1, {"beauty"});
  scene["camera"].erase("aperture");
  const Image sharp = renderJson(scene, spp, {"beauty", "depth", "P", "specular"});
  DemoPasses d;
  const nlohmann::json& n = scene["objects"].back();
  EXPECT_EQ(n["name"], "near");
  const glm::vec3 centre(n["center"][0], n["center"][1], n["center"][2]);
  const std::vector<float>&px = plane(sharp, "P.X"), &py = plane(sharp, "P.Y"), &pz = plane(sharp, "P.Z");
  for (size_t p = 0; p < px.size(); ++p)
    d.nearSphere.push_back(glm::length(glm::vec3(px[p], py[p], pz[p]) - centre) < 1.01f * float(n["radius"]));
  d.specular = plane(sharp, "specular.G");
  d.lens = DefocusLens::fromCamera(*lensImage.camera, lensImage.height());
  d.depth = plane(sharp, "depth.Z");
  d.beauty = sharp.layer("");
  d.W = sharp.width();
  d.H = sharp.height();
  return d;
}

// auto takes layered's result, bit for bit, wherever the defocused near sphere's blur reaches
// over another surface, and gather's, bit for bit, wherever nothing nearer and more blurred is
// within reach: the highlights on the phong sphere and the block, the far ground. Between the
// two it mixes them.
TEST(DofAuto, TakesLayeredWhereAForegroundCoversAnotherSurfaceAndGatherElsewhere) {
  const DemoPasses d = demoPasses(16);
  const int W = d.W, H = d.H;
  DefocusSettings s = method(DefocusMethod::Auto);
  const std::vector<float> weight = nodes::autoLayeredWeight(d.depth, W, H, d.lens, s);
  const Image ai = nodes::defocus(d.beauty, d.depth, d.lens, s);
  const Image gi = nodes::defocus(d.beauty, d.depth, d.lens, method(DefocusMethod::Gather));
  const Image li = nodes::defocus(d.beauty, d.depth, d.lens, method(DefocusMethod::Layered));
  // The near sphere's pixels, and its circles at its silhouette: the smallest, and the largest
  // within 2 px of another surface (the silhouette's depth may be snapped to a neighbour's).
  std::vector<int> nearX, nearY;
  float nearMin = HUGE_VALF, rimMax = 0;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x)
      if (d.nearSphere[size_t(y) * W + x]) {
        const float r = std::fabs(d.lens.signedCoc(d.depth[size_t(y) * W + x]));
        nearX.push_back(x), nearY.push_back(y);
        nearMin = std::min(nearMin, r);
        bool rim = false;
        for (int qy = std::max(0, y - 2); qy <= std::min(H - 1, y + 2); ++qy)
          for (int qx = std::max(0, x - 2); qx <= std::min(W - 1, x + 2); ++qx) rim = rim || !d.nearSphere[size_t(qy) * W + qx];
        if (rim) rimMax = std::max(rimMax, r);
      }
  ASSERT_GT(nearX.size(), 100u);
  ASSERT_GT(nearMin, 5.0f) << "the near sphere must be well out of focus";
  auto distanceToNear = [&](int x, int y) {
    float best = HUGE_VALF;
    for (size_t i = 0; i < nearX.size(); ++i) best = std::min(best, std::hypot(float(x - nearX[i]), float(y - nearY[i])));
    return best;
  };
  size_t covered = 0, uncovered = 0, highlights = 0, mixed = 0;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const size_t p = size_t(y) * W + x;
      const float w = weight[p];
      for (const char* c : {"R", "G", "B"}) {
        const float a = plane(ai, c)[p], g = plane(gi, c)[p], l = plane(li, c)[p];
        if (w <= 0.0f)
          ASSERT_EQ(std::memcmp(&a, &g, sizeof a), 0) << c << " at " << x << "," << y << ": not gather's";
        else if (w >= 1.0f)
          ASSERT_EQ(std::memcmp(&a, &l, sizeof a), 0) << c << " at " << x << "," << y << ": not layered's";
        else
          ASSERT_LE(std::fabs(a - (g + w * (l - g))), 1e-6f * (1 + std::fabs(g) + std::fabs(l)));
      }
      mixed += w > 0.0f && w < 1.0f;
      if (d.nearSphere[p]) continue;
      const float dist = distanceToNear(x, y);
      // Behind the near sphere, within its smallest circle of its silhouette: it covers them.
      if (dist <= nearMin) {
        ++covered;
        EXPECT_EQ(w, 1.0f) << "covered by the near sphere's blur at " << x << "," << y;
      }
      // Beyond its silhouette's circles, their 1 px margin and the 2 px feather (from either
      // pixel of the step, the sphere's or the one beside it), nothing nearer and more blurred
      // reaches.
      if (dist > rimMax + 4) {
        ++uncovered;
        EXPECT_EQ(w, 0.0f) << "nothing covers " << x << "," << y << " (depth " << d.depth[p] << ", " << dist << " px from the sphere)";
        // Highlights: the phong sphere's and the block's (the plastic sphere's lies within the
        // near sphere's reach).
        if (d.specular[p] > 0.1f) ++highlights;
      }
    }
  std::printf("[ figure ] auto on the demo scene: %zu covered pixels, %zu uncovered (%zu highlight pixels), %zu mixed; "
              "near sphere's silhouette's circles %.1f to %.1f px\n",
              covered, uncovered, highlights, mixed, nearMin, rimMax);
  EXPECT_GT(covered, 300u);
  EXPECT_GT(uncovered, size_t(W * H / 2));
  EXPECT_GT(highlights, 30u) << "highlights on one surface must be among the pixels auto leaves to gather";
  EXPECT_GT(mixed, 0u);
}

// Against the ray-traced thin lens, auto is within 10 % of the better of the two methods (issue
// 27's bound), over the frame and in the band round the depth edges, where layered is the
// better; off the band, where gather keeps each circle as it is, it is gather's.
TEST(DofAuto, WithinATenthOfTheBetterMethodAgainstTheThinLens) {
  nlohmann::json scene = loadJson(sourcePath("graphs/scenes/dof.json"));
  scene["camera"]["resolution"] = {160, 120};
  scene["camera"]["aperture"] = 0.6;
  const Image truth = renderJson(scene, 256, {"beauty"});
  const DemoPasses d = demoPasses(16);
  const std::vector<uint8_t> band = depthEdgeBand(d.depth, d.W, d.H, d.lens, 32.0f);
  std::vector<uint8_t> offBand(band.size());
  for (size_t p = 0; p < band.size(); ++p) offBand[p] = !band[p];
  const Comparison none = rmse(d.beauty, truth, band);
  Comparison c[3], off[3];
  const DefocusMethod methods[3] = {DefocusMethod::Gather, DefocusMethod::Layered, DefocusMethod::Auto};
  for (int i = 0; i < 3; ++i) {
    const Image out = nodes::defocus(d.beauty, d.depth, d.lens, method(methods[i]));
    c[i] = rmse(out, truth, band);
    off[i] = rmse(out, truth, offBand);
  }
  std::printf("[ figure ] auto vs ray-traced thin lens (160x120, 256 spp): RMSE frame / band / off the band: sharp "
              "%.4f / %.4f, gather %.4f / %.4f / %.5f, layered %.4f / %.4f / %.5f, auto %.4f / %.4f / %.5f\n",
              none.frame, none.band, c[0].frame, c[0].band, off[0].band, c[1].frame, c[1].band, off[1].band,
              c[2].frame, c[2].band, off[2].band);
  EXPECT_LE(c[2].frame, 1.1 * std::min(c[0].frame, c[1].frame));
  EXPECT_LE(c[2].band, 1.1 * std::min(c[0].band, c[1].band));
  EXPECT_LE(off[2].band, 1.1 * std::min(off[0].band, off[1].band));
}

}  // namespace

// A convex mirror images what lies far beside its radius R halfway to its centre: the highlights
// on a sphere come to focus R/2 behind its surface, along each pixel's ray. Passes of a sphere
// (radius 0.7, 7 units off) in front of a wall, traced here: on the sphere the reflection's depth
// is the surface's plus R/2 times the ray's cosine to the axis; on the flat wall, and on the
// sphere seen from inside (a concave mirror), it stays the surface's.
namespace {

// A W x H camera at `from` looking at the origin.
CameraFrame lookingAtOrigin(const glm::vec3& from, float fovY, int W, int H) {
  Camera cam;
  cam.position = from;
  cam.target = {0, 0, 0};
  cam.fovY = fovY;
  cam.width = W;
  cam.height = H;
  return cam.frame();
}

// Where ray r first meets the sphere of radius R round the origin, as a distance along it; < 0
// where it misses.
float sphereHit(const Ray& r, float R) {
  const float b = glm::dot(r.origin, r.direction), disc = b * b - (glm::dot(r.origin, r.origin) - R * R);
  return disc > 0.0f ? -b - std::sqrt(disc) : -1.0f;
}

// A W x H frame traced through `f`: per pixel the surface `hit` finds (0: none), its depth along
// the axis, normal and position; `hit` sets the point and normal of the ray's surface.
struct Traced {
  std::vector<float> depth, N[3], P[3];
  std::vector<int> surface;
};
template <class Hit>
Traced trace(const CameraFrame& f, int W, int H, const Hit& hit) {
  Traced t;
  t.depth.assign(size_t(W) * H, 0.0f);
  t.surface.assign(size_t(W) * H, 0);
  for (auto* v : {t.N, t.P})
    for (int c = 0; c < 3; ++c) v[c].assign(size_t(W) * H, 0.0f);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const size_t i = size_t(y) * W + x;
      glm::vec3 point, normal;
      t.surface[i] = hit(f.ray(float(x) + 0.5f, float(y) + 0.5f), point, normal);
      if (!t.surface[i]) continue;
      t.depth[i] = glm::dot(point - f.position, f.forward);
      for (int c = 0; c < 3; ++c) t.N[c][i] = normal[c], t.P[c][i] = point[c];
    }
  return t;
}

}  // namespace

TEST(DofReflection, ASpheresReflectionFocusesHalfItsRadiusBehindIt) {
  constexpr int W = 96, H = 72;
  constexpr float R = 0.7f;
  const CameraFrame f = lookingAtOrigin({0, 0, 7}, 20, W, H);
  for (const bool inside : {false, true}) {
    // 1: the sphere, 2: the wall z = -3 behind it.
    const Traced traced = trace(f, W, H, [&](const Ray& r, glm::vec3& hit, glm::vec3& normal) {
      if (const float t = sphereHit(r, R); t > 0.0f) {
        hit = r.origin + t * r.direction;
        normal = (inside ? -1.0f : 1.0f) * hit / R;
        return 1;
      }
      hit = r.origin + (-(r.origin.z + 3.0f) / r.direction.z) * r.direction;
      normal = {0, 0, 1};
      return 2;
    });
    const auto& depth = traced.depth;
    const auto& N = traced.N;
    const auto& P = traced.P;
    std::vector<bool> onSphere(W * H);
    for (size_t i = 0; i < onSphere.size(); ++i) onSphere[i] = traced.surface[i] == 1;
    std::vector<float> curvature;
    const std::vector<float> virtualDepth = nodes::reflectionDepth(
        depth, {N[0].data(), N[1].data(), N[2].data()}, {P[0].data(), P[1].data(), P[2].data()}, W, H, f.position,
        f.forward, &curvature);
    size_t checked = 0;
    double worst = 0, worstCurvature = 0;
    for (int y = 1; y < H - 1; ++y)
      for (int x = 1; x < W - 1; ++x) {
        const size_t i = size_t(y) * W + x;
        bool interior = true;  // all four neighbours on the same surface
        for (size_t j : {i - 1, i + 1, i - W, i + W}) interior = interior && onSphere[j] == onSphere[i];
        if (!interior) continue;
        if (!onSphere[i] || inside) {
          EXPECT_EQ(virtualDepth[i], depth[i]) << (onSphere[i] ? "the concave sphere" : "the wall") << " at " << x
                                               << "," << y;
          continue;
        }
        const glm::vec3 p(P[0][i], P[1][i], P[2][i]);
        const float axial = glm::dot(glm::normalize(p - f.position), f.forward);
        const double want = depth[i] + 0.5 * R * axial;
        worst = std::max(worst, std::fabs(virtualDepth[i] - want) / (0.5 * R));
        worstCurvature = std::max(worstCurvature, std::fabs(curvature[i] * R - 1.0));
        ++checked;
      }
    if (inside) continue;
    std::printf("[ figure ] sphere of radius %.1f: %zu pixels, reflection depth within %.2g of R/2, curvature within "
                "%.2g of 1/R\n", R, checked, worst, worstCurvature);
    EXPECT_GT(checked, 200u);
    EXPECT_LT(worst, 1e-4);  // measured 9.3e-7
    EXPECT_LT(worstCurvature, 1e-4);  // measured 3.6e-7
  }
}

// With the lights given, a reflection images the light its mirror direction points at by the
// mirror equation with the light's own distance d_o: on a flat floor d_o behind the surface (the
// light's mirror image below the floor), on the sphere 1/(2/R + 1/d_o); pixels whose mirror
// direction points at no light keep what they had without lights.
TEST(DofReflection, WithTheLightsAFlatMirrorImagesALightAsFarBehindAsItStandsInFront) {
  constexpr int W = 96, H = 72;
  constexpr float R = 0.7f;
  const CameraFrame f = lookingAtOrigin({0, 1.5f, 7}, 40, W, H);
  // One light behind the sphere, which the floor mirrors; one in front, which the sphere does.
  Light light, front;
  light.type = front.type = LightType::Point;
  light.from = {0.3f, 2.0f, -2.0f};
  front.from = {1.5f, 3.0f, 4.0f};
  const std::vector<Light> lights = {light, front};
  // 1: the sphere at the origin, 2: the floor y = -R, 0: the sky.
  const Traced traced = trace(f, W, H, [&](const Ray& r, glm::vec3& hit, glm::vec3& normal) {
    if (const float t = sphereHit(r, R); t > 0.0f) {
      hit = r.origin + t * r.direction;
      normal = hit / R;
      return 1;
    }
    if (!(r.direction.y < 0.0f)) return 0;
    hit = r.origin + ((-R - r.origin.y) / r.direction.y) * r.direction;
    normal = {0, 1, 0};
    return 2;
  });
  const auto& depth = traced.depth;
  const auto& N = traced.N;
  const auto& P = traced.P;
  const auto& surface = traced.surface;
  const std::array<const float*, 3> n{N[0].data(), N[1].data(), N[2].data()}, p{P[0].data(), P[1].data(), P[2].data()};
  std::vector<float> curvature;
  const std::vector<float> without = nodes::reflectionDepth(depth, n, p, W, H, f.position, f.forward);
  const std::vector<float> with = nodes::reflectionDepth(depth, n, p, W, H, f.position, f.forward, &curvature, &lights);
  size_t imaged[3] = {0, 0, 0}, kept = 0;
  double worst[3] = {0, 0, 0};
  for (int y = 1; y < H - 1; ++y)
    for (int x = 1; x < W - 1; ++x) {
      const size_t i = size_t(y) * W + x;
      if (!surface[i]) continue;
      bool interior = true;
      for (size_t j : {i - 1, i + 1, i - W, i + W}) interior = interior && surface[j] == surface[i];
      if (!interior) continue;
      const glm::vec3 hit(P[0][i], P[1][i], P[2][i]), normal(N[0][i], N[1][i], N[2][i]);
      const glm::vec3 view = glm::normalize(hit - f.position);
      const glm::vec3 mirror = view - 2.0f * glm::dot(view, normal) * normal;
      const Light* nearest = nullptr;
      float away = 4.0f;
      for (const Light& l : lights)
        if (const float a = std::acos(std::min(1.0f, glm::dot(mirror, glm::normalize(l.from - hit)))); a < away) {
          away = a;
          nearest = &l;
        }
      if (away > nodes::kLightAligned) {
        EXPECT_EQ(with[i], without[i]) << x << "," << y;
        ++kept;
        continue;
      }
      const double distance = glm::length(nearest->from - hit);
      const double behind = surface[i] == 2 ? distance : 1.0 / (2.0 / R + 1.0 / distance);
      const double want = depth[i] + behind * glm::dot(view, f.forward);
      worst[surface[i]] = std::max(worst[surface[i]], std::fabs(with[i] - want) / behind);
      ++imaged[surface[i]];
    }
  std::printf("[ figure ] with the light: %zu sphere and %zu floor pixels imaged, within %.2g and %.2g; %zu kept\n",
              imaged[1], imaged[2], worst[1], worst[2], kept);
  EXPECT_GE(imaged[1], 5u);  // the highlight on a 30-pixel sphere: 5 pixels within 0.25 rad
  EXPECT_GT(imaged[2], 50u);
  EXPECT_GT(kept, 1000u);
  EXPECT_LT(worst[1], 1e-3);  // the sphere's curvature from the passes: 1/R to 4e-7
  EXPECT_LT(worst[2], 1e-5);
  // At the floor's exact mirror pixel the image is the light's mirror image below the floor.
  const glm::vec3 image(light.from.x, -2.0f * R - light.from.y, light.from.z);
  const glm::vec3 at = f.project(image);
  const size_t mirrorPixel = size_t(at.y) * W + size_t(at.x);
  ASSERT_EQ(surface[mirrorPixel], 2);
  EXPECT_NEAR(with[mirrorPixel], glm::dot(image - f.position, f.forward), 0.02);
}

// ---------------------------------------------------------------------------------------------
// The node in a graph

namespace {

std::string writeGraph(const std::string& dir, const nlohmann::json& nodes) {
  const std::string file = dir + "/graph.json";
  writeText(file, nlohmann::json{{"prism_graph", 1}, {"nodes", nodes}}.dump(2));
  return file;
}

size_t filesIn(const std::string& dir) {
  if (!fs::exists(dir)) return 0;
  size_t n = 0;
  for (const auto& e : fs::directory_iterator(dir)) n += e.is_regular_file() ? 1 : 0;
  return n;
}

struct BadInput {
  const char* name;
  nlohmann::json zdefocus;  // the node's parameters beyond image and depth
  const char* depth;        // the depth reference
  const char* expected;     // in the message, after the node's name
};
// What ctest lists beside the test's name (gtest would otherwise dump the struct's bytes).
void PrintTo(const BadInput& bad, std::ostream* os) { *os << bad.name; }

class DofBadInput : public ::testing::TestWithParam<BadInput> {};

TEST_P(DofBadInput, FailsNamingNodeAndParameterAndWritesNothing) {
  const std::string dir = scratchDir(), out = dir + "/out";
  // A pass file without a depth layer, made here so the test needs nothing else.
  Image rgb(80, 60);  // the size of light_point.json's render
  for (const char* c : {"R", "G", "B"}) rgb.addChannel(c, std::vector<float>(80 * 60, 0.5f));
  rgb.camera = Camera{};
  writeExr(rgb, dir + "/rgb.exr");
  nlohmann::json z = GetParam().zdefocus;
  z["op"] = "zdefocus";
  z["image"] = "passes.beauty";
  z["depth"] = GetParam().depth;
  const std::string graph =
      writeGraph(dir, {{"passes", {{"op", "render"}, {"scene", sourcePath("tests/data/light_point.json")}}},
                       {"rgb", {{"op", "read"}, {"file", dir + "/rgb.exr"}}},
                       {"dof", z},
                       {"out", {{"op", "write"}, {"input", "dof"}, {"file", "dof.exr"}}}});
  const auto r = runPrism("run " + graph + " --out-dir " + out + " -q");
  std::printf("[ message ] %s\n", r.output.c_str());
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.output.find("node 'dof'"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find(GetParam().expected), std::string::npos) << r.output;
  EXPECT_EQ(filesIn(out), 0u);
}

INSTANTIATE_TEST_SUITE_P(
    Errors, DofBadInput,
    ::testing::Values(
        BadInput{"MissingDepthLayer", nlohmann::json::object(), "rgb", "parameter 'depth' ('rgb')"},
        BadInput{"NegativeFstop", {{"fstop", -2.0}}, "passes.depth", "parameter 'fstop'"},
        BadInput{"UnknownMethod", {{"method", "bokeh"}}, "passes.depth",
                 "parameter 'method': expected one of layered, gather, auto"},
        BadInput{"FocusDistanceZero", {{"focus_distance", 0.0}}, "passes.depth", "parameter 'focus_distance'"},
        BadInput{"ApertureAndFstop", {{"fstop", 2.0}, {"aperture", 0.1}}, "passes.depth", "parameter 'fstop'"},
        BadInput{"ReflectionWithoutN", {{"reflection", "passes.specular"}, {"P", "passes.P"}}, "passes.depth",
                 "needs the surface's curvature: give the 'N' input"},
        BadInput{"NWithoutReflection", {{"N", "passes.N"}}, "passes.depth",
                 "is read only with a 'reflection' input"},
        BadInput{"ReflectionNotOfTheImage", {{"reflection", "passes.N"}, {"N", "passes.N"}, {"P", "passes.P"}},
                 "passes.depth", "which the image"},
        // A beauty with its matte in A: the reflection input is colour only (issue 27).
        BadInput{"ReflectionOfFourChannels", {{"reflection", "passes.beauty"}, {"N", "passes.N"}, {"P", "passes.P"}},
                 "passes.depth", "parameter 'reflection' ('passes.beauty'): has channels R G B A: expected 3"}),
    [](const auto& info) { return std::string(info.param.name); });

namespace {

// graphs/scenes/dof_pinhole.json at 80 x 60, written into `dir`; its path.
std::string smallPinholeScene(const std::string& dir) {
  nlohmann::json scene = loadJson(sourcePath("graphs/scenes/dof_pinhole.json"));
  scene["camera"]["resolution"] = {80, 60};
  writeText(dir + "/scene.json", scene.dump());
  return dir + "/scene.json";
}

}  // namespace

TEST(DofNode, ZdepthWithNearAndFarEqualsDepth) {
  const std::string dir = scratchDir();
  const std::string graph = writeGraph(
      dir, {{"passes", {{"op", "render"}, {"scene", smallPinholeScene(dir)}, {"spp", 4}}},
            {"a", {{"op", "zdefocus"}, {"image", "passes.beauty"}, {"depth", "passes.depth"}, {"aperture", 0.6}}},
            {"b", {{"op", "zdefocus"}, {"image", "passes.beauty"}, {"depth", "passes.zdepth"}, {"aperture", 0.6}}},
            {"wa", {{"op", "write"}, {"input", "a"}, {"file", "a.exr"}}},
            {"wb", {{"op", "write"}, {"input", "b"}, {"file", "b.exr"}}}});
  const auto r = runPrism("run " + graph + " --out-dir " + dir + "/out -q");
  ASSERT_EQ(r.status, 0) << r.output;
  const Image a = readExr(dir + "/out/a.exr"), b = readExr(dir + "/out/b.exr");
  const LayerError e = compareLayers(a, "", b, "");
  std::printf("[ figure ] zdefocus from zdepth vs from depth: max abs %.3g, peak %.3g\n", e.maxAbs, e.peak);
  EXPECT_GT(e.peak, 0.1);
  // zdepth is clamped to [0, 1] and loses precision far away: near, not equal.
  EXPECT_LE(e.maxAbs, 0.02);
}

// method: auto through the node: --stats counts the pixels it takes from each method and those it
// mixes, which together are the frame, and the result is auto's (the same as defocus() gives).
TEST(DofNode, AutoCountsThePixelsItTakesFromEachMethod) {
  const std::string dir = scratchDir();
  const std::string graph = writeGraph(
      dir, {{"passes", {{"op", "render"}, {"scene", smallPinholeScene(dir)}, {"spp", 4}}},
            {"dof", {{"op", "zdefocus"}, {"image", "passes.beauty"}, {"depth", "passes.depth"}, {"aperture", 0.6},
                     {"method", "auto"}}},
            {"w", {{"op", "write"}, {"input", "dof"}, {"file", "auto.exr"}}},
            {"wp", {{"op", "write"}, {"input", "passes"}, {"file", "passes.exr"}}}});
  const auto r = runPrism("run " + graph + " --out-dir " + dir + "/out --stats");
  ASSERT_EQ(r.status, 0) << r.output;
  auto counter = [&](const std::string& name) {
    const size_t at = r.output.find(name + "=");
    EXPECT_NE(at, std::string::npos) << name << " in " << r.output;
    return at == std::string::npos ? -1L : std::stol(r.output.substr(at + name.size() + 1));
  };
  const long layered = counter("auto_layered_pixels"), gather = counter("auto_gather_pixels"),
             mixed = counter("auto_mixed_pixels");
  std::printf("[ figure ] auto at 80x60: %ld pixels from layered, %ld from gather, %ld mixed\n", layered, gather, mixed);
  EXPECT_EQ(layered + gather + mixed, 80 * 60);
  EXPECT_GT(layered, 100);
  EXPECT_GT(gather, 100);
  const Image passes = readExr(dir + "/out/passes.exr"), out = readExr(dir + "/out/auto.exr");
  DefocusLens lens = DefocusLens::fromCamera(*passes.camera, passes.height());
  lens.apertureRadius = 0.6f;
  const Image direct = nodes::defocus(passes.layer(""), plane(passes, "depth.Z"), lens, method(DefocusMethod::Auto));
  EXPECT_EQ(compareLayers(out, "", direct, "").maxAbs, 0.0);
}

TEST(DofNode, DofGraphRuns) {
  const std::string out = scratchDir();
  // The demo graph, made small: the outputs exist and the defocused images are nearer the
  // ray-traced one than the sharp image is.
  const auto r = runPrism("run " + sourcePath("graphs/dof.json") + " --out-dir " + out +
                          " -q --set sharp.width=160 --set sharp.height=120 --set truth.width=160"
                          " --set truth.height=120 --set truth.spp=64 --set sharp.spp=4");
  ASSERT_EQ(r.status, 0) << r.output;
  for (const char* f : {"dof_sharp", "dof_layered", "dof_gather", "dof_raytraced"}) {
    EXPECT_TRUE(fs::is_regular_file(out + "/" + f + ".exr")) << f;
    EXPECT_TRUE(fs::is_regular_file(out + "/" + f + ".png")) << f;
  }
  const Image truth = readExr(out + "/dof_raytraced.exr");
  const double sharp = compareLayers(readExr(out + "/dof_sharp.exr"), "", truth, "").maxAbs;
  const double layered = compareLayers(readExr(out + "/dof_layered.exr"), "", truth, "").maxAbs;
  std::printf("[ figure ] dof graph at 160x120: max abs vs ray-traced: sharp %.3f, layered %.3f\n", sharp, layered);
  EXPECT_LT(layered, sharp);
}

TEST(DofNode, DemoScenesDifferOnlyInTheLens) {
  nlohmann::json lens = loadJson(sourcePath("graphs/scenes/dof.json"));
  const nlohmann::json pinhole = loadJson(sourcePath("graphs/scenes/dof_pinhole.json"));
  const nlohmann::json graph = loadJson(sourcePath("graphs/dof.json"));
  EXPECT_EQ(lens["camera"]["aperture"], graph["nodes"]["layered"]["aperture"]);
  EXPECT_EQ(lens["camera"]["aperture"], graph["nodes"]["gather"]["aperture"]);
  lens["camera"].erase("aperture");
  EXPECT_EQ(lens, pinhole);
}

}  // namespace

// Issue 32, case 16: a circle of confusion 1 % too large passed, the disc test allowing
// 0.02 r + 0.15 px. Here the circle is the thin lens's closed form, A |1/s - 1/d| (H/2) / tan(fov/2),
// computed from the camera's own fields, at four depths on both sides of the focus plane, with
// circles of 21 to 38 px, and the disc a single bright pixel becomes (gather: each pixel's own
// circle) is measured two ways over its thousands of pixels: from its plateau (E / (pi r^2), the
// kernel being normalised by its exact area) and from its second moment (r^2 / 2 plus the pixel's
// box, 1/6). Measured within 0.02 % both ways. Layered quantises radii to its layers, 12.5 % apart,
// so only gather can be held to this.
TEST(DofZDefocusCircle, DiscRadiusIsTheThinLensCircleWithinATenthOfAPercent) {
  const int W = 112, H = 112;
  Camera camera;
  camera.fovY = 30;
  camera.width = W;
  camera.height = H;
  camera.apertureRadius = 0.6f;
  camera.focusDistance = 5;
  const DefocusLens lens = DefocusLens::fromCamera(camera, H);
  DefocusSettings settings = method(DefocusMethod::Gather);
  settings.maxRadius = 48;
  const double pixelsPerTan = 0.5 * H / std::tan(0.5 * 30.0 * M_PI / 180.0);
  for (double d : {2.0, 2.4, 30.0, 1000.0}) {
    const double closedForm = 0.6 * std::fabs(1.0 / 5.0 - 1.0 / d) * pixelsPerTan;
    ASSERT_GT(closedForm, 19.0);
    std::vector<float> v(size_t(W) * H, 0.0f);
    const int px = 55, py = 56;
    v[size_t(py) * W + px] = 1000.0f;
    Image img(W, H);
    img.addChannel("Y", v);
    const Image out = nodes::defocus(img, std::vector<float>(size_t(W) * H, float(d)), lens, settings);
    const std::vector<float>& o = *out.channel("Y").data;
    const Spot s = measureSpot(o, W, H);
    double plateau = 0;
    size_t inside = 0;
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x)
        if (std::hypot(x - px, y - py) < 0.6 * closedForm) {
          plateau += o[size_t(y) * W + x];
          ++inside;
        }
    plateau /= double(inside);
    const double fromPlateau = std::sqrt(s.energy / (M_PI * plateau));
    const double fromMoment = std::sqrt(2 * s.secondMoment - 1.0 / 3.0);
    std::printf("[ figure ] zdefocus gather at depth %g: circle %.4f px (thin lens %.4f): plateau %+.3f %%, "
                "second moment %+.3f %% over %zu plateau pixels\n",
                d, fromPlateau, closedForm, 100 * (fromPlateau / closedForm - 1), 100 * (fromMoment / closedForm - 1),
                inside);
    EXPECT_NEAR(fromPlateau / closedForm, 1.0, 1e-3) << "depth " << d;
    EXPECT_NEAR(fromMoment / closedForm, 1.0, 1e-3) << "depth " << d;
    EXPECT_NEAR(s.energy, 1000.0, 0.01);
  }
}

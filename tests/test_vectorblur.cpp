// vectorblur (issue 31, docs/motion-blur.md): closed forms on images made here, each renderer's
// vector convention, a Cycles shot against Cycles' own motion blur, and bad input refused.
#include "core/image_io.h"
#include "nodes/motion/vectorblur.h"
#include "tests/support.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <random>

namespace fs = std::filesystem;
using namespace prism;
using namespace prism::test;
using prism::nodes::motion::MotionPlanes;
using prism::nodes::motion::vectorBlur;
using prism::nodes::motion::VectorBlurSettings;

namespace {

struct Scene {
  int w, h;
  std::vector<float> value, depth;
  MotionPlanes motion;
  Scene(int w_, int h_) : w(w_), h(h_), value(size_t(w_) * h_, 0.0f), depth(size_t(w_) * h_, 10.0f) {
    for (auto* p : {&motion.prevX, &motion.prevY, &motion.nextX, &motion.nextY}) p->assign(size_t(w) * h, 0.0f);
  }
  size_t at(int x, int y) const { return size_t(y) * w + x; }
  // A steady motion of (vx, vy) pixels a frame, y down.
  void moves(size_t i, float vx, float vy) {
    motion.nextX[i] = vx, motion.nextY[i] = vy, motion.prevX[i] = -vx, motion.prevY[i] = -vy;
  }
  Image image() const {
    Image im(w, h);
    im.addChannel("Y", value);
    return im;
  }
};

VectorBlurSettings settings(float open, float close, int samples = 32) {
  VectorBlurSettings s;
  s.shutterOpen = open, s.shutterClose = close, s.samples = samples;
  return s;
}

// |[a, b] ∩ [c, d]| / (b - a): the share of a pixel's window of positions inside an interval.
double overlap(double a, double b, double c, double d) { return std::max(0.0, std::min(b, d) - std::max(a, c)) / (b - a); }

}  // namespace

// A box moving at 16 px a frame through a one-frame shutter is the box convolved with a 16 px
// box: ramps 16 px wide centred on its edges, (x - 31.5)/16 on the leading one. The time strata
// are 0.5 px apart on the pixel grid, so with the jitter strictly inside (0, 1) every pixel's
// count of strata is the ramp's exactly.
TEST(Vectorblur, ConstantVelocityBoxBlursToALinearRampOfKnownWidth) {
  Scene sc(128, 8);
  for (int y = 0; y < sc.h; ++y)
    for (int x = 40; x < 80; ++x) {
      sc.value[sc.at(x, y)] = 1.0f;
      sc.depth[sc.at(x, y)] = 5.0f;
      sc.moves(sc.at(x, y), 16.0f, 0.0f);
    }
  const Image out = vectorBlur(sc.image(), sc.motion, sc.depth, settings(-0.5f, 0.5f));
  double worst = 0;
  for (int y = 0; y < sc.h; ++y)
    for (int x = 0; x < sc.w; ++x) {
      // Pixel x shows the box while x - 16t rounds into [40, 79], t in [-0.5, 0.5].
      const double expected = overlap(x - 8.0, x + 8.0, 39.5, 79.5);
      worst = std::max(worst, std::fabs(at(out, "Y", x, y) - expected));
    }
  EXPECT_LE(worst, 1e-6);  // measured 0 (counts of 32 strata divided by 32)
  // The ramps are 16 px wide: 0 at 31, 1 from 48 to 71, 0 from 88.
  EXPECT_EQ(at(out, "Y", 31, 3), 0.0f);
  EXPECT_FLOAT_EQ(at(out, "Y", 32, 3), 0.5f / 16.0f);
  EXPECT_EQ(at(out, "Y", 48, 3), 1.0f);
  EXPECT_EQ(at(out, "Y", 71, 3), 1.0f);
  EXPECT_FLOAT_EQ(at(out, "Y", 87, 3), 0.5f / 16.0f);
  EXPECT_EQ(at(out, "Y", 88, 3), 0.0f);
}

TEST(Vectorblur, ZeroMotionIsTheIdentityBitForBit) {
  Scene sc(67, 41);
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(-3.0f, 3.0f);
  Image im(sc.w, sc.h);
  std::vector<float> r(size_t(sc.w) * sc.h), a(r.size());
  for (size_t i = 0; i < r.size(); ++i) r[i] = u(rng), a[i] = u(rng), sc.depth[i] = 1.0f + u(rng) * u(rng);
  im.addChannel("R", r);
  im.addChannel("A", a);
  const Image out = vectorBlur(im, sc.motion, sc.depth, settings(-0.25f, 0.25f, 7));
  EXPECT_EQ(std::memcmp(out.channel("R").data->data(), r.data(), r.size() * sizeof(float)), 0);
  EXPECT_EQ(std::memcmp(out.channel("A").data->data(), a.data(), a.size() * sizeof(float)), 0);
  // Still pixels beside a moving one are copied too (they land on themselves at every time).
  sc.moves(sc.at(5, 5), 6.0f, 0.0f);
  const Image near = vectorBlur(im, sc.motion, sc.depth, settings(-0.25f, 0.25f, 7));
  EXPECT_EQ(at(near, "R", 40, 30), r[sc.at(40, 30)]);
}

// A still bar in front of a box that moves behind it: every pixel of the bar keeps its value bit
// for bit, while the box still blurs where nothing is in front of it.
TEST(Vectorblur, StillSurfaceInFrontOfAMovingOneStaysSharp) {
  Scene sc(128, 8);
  for (int y = 0; y < sc.h; ++y) {
    for (int x = 30; x < 90; ++x) {
      sc.value[sc.at(x, y)] = 1.0f;
      sc.depth[sc.at(x, y)] = 8.0f;
      sc.moves(sc.at(x, y), 16.0f, 0.0f);
    }
    for (int x = 56; x < 72; ++x) {
      sc.value[sc.at(x, y)] = 0.25f + 0.01f * float(x);
      sc.depth[sc.at(x, y)] = 2.0f;
      sc.moves(sc.at(x, y), 0.0f, 0.0f);
    }
  }
  const Image out = vectorBlur(sc.image(), sc.motion, sc.depth, settings(-0.5f, 0.5f));
  for (int y = 0; y < sc.h; ++y)
    for (int x = 56; x < 72; ++x) EXPECT_EQ(at(out, "Y", x, y), sc.value[sc.at(x, y)]) << x << ", " << y;
  // The box's outer edges still ramp over 16 px, as with nothing in front.
  for (int x = 20; x < 40; ++x) EXPECT_NEAR(at(out, "Y", x, 4), overlap(x - 8.0, x + 8.0, 29.5, 89.5), 1e-6) << x;
}

// A ball (radius 9, 16 px a frame) over a still background of horizontal stripes: on each row the
// ball's blur covers the background for the share of the shutter it spends over the pixel, and
// the background shows the rest of the time, uncovered behind the ball too (the stripes run along
// the motion, so the background the ball uncovers is the row's own).
TEST(Vectorblur, MovingForegroundBallCoversTheBackgroundAndUncoversIt) {
  Scene sc(96, 40);
  const int cx = 48, cy = 20, r = 9;
  auto stripe = [](int y) { return 0.1f + 0.05f * float(y % 4); };
  for (int y = 0; y < sc.h; ++y)
    for (int x = 0; x < sc.w; ++x) {
      const size_t i = sc.at(x, y);
      sc.value[i] = stripe(y);
      if ((x - cx) * (x - cx) + (y - cy) * (y - cy) <= r * r) {
        sc.value[i] = 1.0f;
        sc.depth[i] = 3.0f;
        sc.moves(i, 16.0f, 0.0f);
      }
    }
  const Image out = vectorBlur(sc.image(), sc.motion, sc.depth, settings(-0.5f, 0.5f));
  double worst = 0, coveredBehind = 0, uncoveredInside = 0;
  for (int y = 0; y < sc.h; ++y) {
    const int dy = y - cy;
    const int half = dy * dy <= r * r ? int(std::floor(std::sqrt(double(r * r - dy * dy)))) : -1;
    for (int x = 0; x < sc.w; ++x) {
      const double f = half < 0 ? 0.0 : overlap(x - 8.0, x + 8.0, cx - half - 0.5, cx + half + 0.5);
      const double expected = f + (1 - f) * stripe(y);
      worst = std::max(worst, std::fabs(at(out, "Y", x, y) - expected));
      const bool inside = half >= 0 && std::abs(x - cx) <= half;
      if (!inside && f > 0) coveredBehind = std::max(coveredBehind, f);
      if (inside && f < 1) uncoveredInside = std::max(uncoveredInside, 1 - f);
    }
  }
  EXPECT_LE(worst, 1e-6);  // measured 0
  // The closed form is not vacuous: the ball covers background pixels for up to half the
  // shutter beside it, and uncovers ball pixels' background for as long.
  EXPECT_GE(coveredBehind, 0.46);
  EXPECT_GE(uncoveredInside, 0.46);
}

// Curved motion: a point's path through the shutter is the parabola through its previous,
// current and next positions, or with path linear the two straight halves.
TEST(Vectorblur, CurvedPathUsesBothVectors) {
  // One bright pixel whose previous position is 12 px left and next 12 px up (y down): its copies
  // lie on the parabola through (-12, 0), (0, 0), (0, -12), or on the two straight lines.
  Scene sc(64, 64);
  const size_t p = sc.at(32, 32);
  sc.value[p] = 1.0f;
  sc.depth[p] = 1.0f;
  sc.motion.prevX[p] = -12.0f, sc.motion.prevY[p] = 0.0f, sc.motion.nextX[p] = 0.0f, sc.motion.nextY[p] = -12.0f;
  auto centroid = [&](nodes::motion::MotionPath path, double& mx, double& my) {
    VectorBlurSettings s = settings(-1.0f, 1.0f, 64);
    s.path = path;
    const Image out = vectorBlur(sc.image(), sc.motion, sc.depth, s);
    double sum = 0;
    mx = my = 0;
    for (int y = 0; y < sc.h; ++y)
      for (int x = 0; x < sc.w; ++x) {
        const double v = at(out, "Y", x, y);
        sum += v, mx += v * (x - 32), my += v * (y - 32);
      }
    mx /= sum, my /= sum;
  };
  // A gather only sees the point where the point lands within its own pixel, and every candidate
  // here is the dominant (the only) path, so the copies are the path's samples. Their mean over
  // t in [-1, 1] of D(t) = t (n - p)/2 + t^2 (n + p)/2 is (n + p)/6 = (-2, -2) on the parabola;
  // on the two straight halves it is (n + p)/4 = (-3, -3).
  double cx, cy, lx, ly;
  centroid(nodes::motion::MotionPath::Curved, cx, cy);
  centroid(nodes::motion::MotionPath::Linear, lx, ly);
  EXPECT_NEAR(cx, -2.0, 0.3);
  EXPECT_NEAR(cy, -2.0, 0.3);
  EXPECT_NEAR(lx, -3.0, 0.3);
  EXPECT_NEAR(ly, -3.0, 0.3);
}

namespace {

// Runs a graph of `nodes`, a valid write first so that "nothing written" is a real check.
CommandResult runGraph(const std::string& dir, nlohmann::json nodes) {
  const std::string file = dir + "/bad.json";
  writeText(file, nlohmann::json{{"prism_graph", 1}, {"nodes", nodes}}.dump(2));
  return runPrism("run " + file + " --out-dir " + dir + "/out -q");
}

// An image of a 4 px box at rows [10, 14), columns [10, 14), moving, with a motion layer in one
// of the conventions, and depth.
std::string writeMovingBox(const std::string& dir, const std::string& layer,
                           const std::vector<std::pair<std::string, float>>& vector) {
  Image im(24, 24);
  std::vector<float> y(24 * 24, 0.0f), z(24 * 24, 10.0f);
  std::vector<std::vector<float>> v(vector.size(), std::vector<float>(24 * 24, 0.0f));
  for (int r = 10; r < 14; ++r)
    for (int c = 10; c < 14; ++c) {
      y[size_t(r) * 24 + c] = 1.0f, z[size_t(r) * 24 + c] = 5.0f;
      for (size_t k = 0; k < vector.size(); ++k) v[k][size_t(r) * 24 + c] = vector[k].second;
    }
  im.addChannel("Y", y);
  im.addChannel("depth.Z", z);
  for (size_t k = 0; k < vector.size(); ++k) im.addChannel(layer + "." + vector[k].first, v[k]);
  const std::string file = dir + "/box.exr";
  writeExr(im, file);
  return file;
}

nlohmann::json blurGraph(const std::string& file, const std::string& motion, nlohmann::json extra = {}) {
  nlohmann::json vb = {{"op", "vectorblur"}, {"image", "in.beauty"}, {"motion", "in." + motion}, {"depth", "in.depth"}};
  for (auto& [k, v] : extra.items()) vb[k] = v;
  return {{"in", {{"op", "read"}, {"file", file}}}, {"vb", vb}, {"w", {{"op", "write"}, {"input", "vb"}, {"file", "vb.exr"}}}};
}

// The blurred box's coverage above its top row and below its bottom row (rows 6-9 and 14-17).
std::pair<double, double> aboveBelow(const std::string& file) {
  const Image out = readImage(file);
  double above = 0, below = 0;
  for (int c = 10; c < 14; ++c)
    for (int k = 1; k <= 4; ++k) above += at(out, "Y", c, 10 - k), below += at(out, "Y", c, 13 + k);
  return {above, below};
}

}  // namespace

// prism's motion pass: u v toward the next frame, +v up. Over the shutter [0, 0.5] a box with
// v = 8 smears 4 px up (to smaller rows) and not down.
TEST(Vectorblur, PrismConventionIsTowardTheNextFrameWithVUp) {
  const auto dir = scratchDir();
  const auto file = writeMovingBox(dir, "motion", {{"u", 0.0f}, {"v", 8.0f}});
  const auto r = runGraph(dir, blurGraph(file, "motion", {{"shutter", {0.0, 0.5}}}));
  ASSERT_EQ(r.status, 0) << r.output;
  const auto [above, below] = aboveBelow(dir + "/out/vb.exr");
  EXPECT_GT(above, 4 * 4 * 0.3) << "the box should smear up";  // 4 columns x 4 rows, a falling ramp
  EXPECT_EQ(below, 0.0);
}

// Cycles' Vector: X Y = previous - current, Z W = current - next, +y up. A box going up the
// screen 8 px a frame has Y = -8 and W = -8; over [0, 0.5] it smears up, and the 2-channel
// reading of X Y alone (steady motion) agrees.
TEST(Vectorblur, CyclesConventionBothPairsPointBackInTimeWithYUp) {
  const auto dir = scratchDir();
  const auto file = writeMovingBox(dir, "Vector", {{"X", 0.0f}, {"Y", -8.0f}, {"Z", 0.0f}, {"W", -8.0f}});
  const auto r = runGraph(dir, blurGraph(file, "Vector", {{"shutter", {0.0, 0.5}}}));
  ASSERT_EQ(r.status, 0) << r.output;
  const auto [above, below] = aboveBelow(dir + "/out/vb.exr");
  EXPECT_GT(above, 4 * 4 * 0.3);
  EXPECT_EQ(below, 0.0);
}

// The shipped Cycles render (tests/data/cycles-motion, make_motion.py at 96x72): on the ball,
// which moves 2 m along the camera's x axis per frame, X = Z = -2 f / depth (f = 35/36 * 96 px),
// Y = W = 0: both pairs point back in time, in pixels. The cylinder comes toward the camera below
// its axis, so it moves down the image: Y > 0 means its previous position is higher, y up.
TEST(Vectorblur, CyclesVectorPassOfTheShippedShot) {
  const Image im = readImage(sourcePath("tests/data/cycles-motion/passes.exr"));
  const auto& id = plane(im, "ViewLayer.IndexOB.X");
  const auto& depth = plane(im, "ViewLayer.Depth.Z");
  const auto &X = plane(im, "ViewLayer.Vector.X"), &Y = plane(im, "ViewLayer.Vector.Y");
  const auto &Z = plane(im, "ViewLayer.Vector.Z"), &Wv = plane(im, "ViewLayer.Vector.W");
  const int w = im.width(), h = im.height();
  const double f = 35.0 / 36.0 * w;
  int ball = 0, cylinder = 0;
  double worstX = 0, worstY = 0, worstXZ = 0, cylinderY = 0;
  for (int y = 1; y < h - 1; ++y)
    for (int x = 1; x < w - 1; ++x) {
      bool interior = true;
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) interior = interior && id[size_t(y + dy) * w + x + dx] == id[size_t(y) * w + x];
      const size_t i = size_t(y) * w + x;
      if (!interior) continue;
      if (id[i] == 3) {
        ++ball;
        worstX = std::max(worstX, std::fabs(X[i] + 2.0 * f / depth[i]));
        worstY = std::max(worstY, std::fabs(double(Y[i])) + std::fabs(double(Wv[i])));
        worstXZ = std::max(worstXZ, std::fabs(double(X[i] - Z[i])));
      } else if (id[i] == 5) {
        ++cylinder;
        cylinderY += Y[i];
      }
    }
  ASSERT_GT(ball, 20);
  ASSERT_GT(cylinder, 20);
  EXPECT_LT(worstX, 0.1) << "X is not -2f/depth on the ball";  // measured 0.083 px of 31
  EXPECT_LT(worstY, 0.05);
  EXPECT_LT(worstXZ, 1e-3);
  EXPECT_GT(cylinderY / cylinder, 0.5);
}

// The node on the shipped shot against Cycles' motion blur (512 spp; the passes are 64 spp):
// RGB RMSE as a fraction of the unblurred image's. Reading Z W as toward the next frame (as
// make_motion.py's note has it) blurs each pixel to one side only, and is worse.
TEST(Vectorblur, CyclesShotApproachesCyclesMotionBlur) {
  const auto dir = scratchDir();
  const std::string data = sourcePath("tests/data/cycles-motion");
  auto run = [&](const std::string& file) {
    return runGraph(dir, {{"p", {{"op", "read"}, {"file", data + "/passes.exr"}}},
                          {"vb",
                           {{"op", "vectorblur"},
                            {"image", "p.ViewLayer.Combined"},
                            {"motion", "p.ViewLayer.Vector"},
                            {"depth", "p.ViewLayer.Depth"}}},
                          {"w", {{"op", "write"}, {"input", "vb"}, {"file", file}}}});
  };
  ASSERT_EQ(run("vb.exr").status, 0);
  const Image truth = readImage(data + "/motion_blur_clean.exr");
  const Image sharp = readImage(data + "/passes.exr");
  const Image out = readImage(dir + "/out/vb.exr");
  auto rmse = [&](const Image& a, const std::string& la) {
    double s = 0;
    size_t n = 0;
    for (const char* c : {"R", "G", "B"}) {
      const auto& pa = plane(a, la + c);
      const auto& pt = plane(truth, std::string("ViewLayer.Combined.") + c);
      for (size_t i = 0; i < pa.size(); ++i) s += (pa[i] - pt[i]) * (pa[i] - pt[i]), ++n;
    }
    return std::sqrt(s / double(n));
  };
  // Z W read as toward the next frame: the path goes out to the previous position and back.
  MotionPlanes wrong;
  const auto &X = plane(sharp, "ViewLayer.Vector.X"), &Y = plane(sharp, "ViewLayer.Vector.Y");
  const auto &Z = plane(sharp, "ViewLayer.Vector.Z"), &Wv = plane(sharp, "ViewLayer.Vector.W");
  for (size_t i = 0; i < X.size(); ++i) {
    wrong.prevX.push_back(X[i]), wrong.prevY.push_back(-Y[i]);
    wrong.nextX.push_back(Z[i]), wrong.nextY.push_back(-Wv[i]);
  }
  const Image combined = sharp.layer("ViewLayer.Combined");
  const Image wrongOut = vectorBlur(combined, wrong, plane(sharp, "ViewLayer.Depth.Z"), settings(-0.25f, 0.25f));
  const double base = rmse(sharp, "ViewLayer.Combined."), ours = rmse(out, ""), misread = rmse(wrongOut, "");
  std::printf("unblurred %.5f, vectorblur %.5f (%.3f of the unblurred), Z W misread %.5f (%.3f)\n", base, ours,
              ours / base, misread, misread / base);
  EXPECT_LT(ours, 0.42 * base);     // measured 0.397 (Cycles' own blur at the passes' 64 spp: 0.331)
  EXPECT_GT(misread, 2.0 * ours);   // measured 0.953 of the unblurred
}

// Bad input stops the graph before anything runs: exit 2, the node and the parameter named.
TEST(VectorblurErrors, BadInputIsRefusedNamingNodeAndParameter) {
  const auto dir = scratchDir();
  const auto file = writeMovingBox(dir, "Vector", {{"X", 0.0f}, {"Y", 1.0f}, {"Z", 0.0f}});
  auto expectRefused = [&](nlohmann::json graph, const std::string& param, const std::string& detail) {
    fs::remove_all(dir + "/out");
    const auto r = runGraph(dir, graph);
    EXPECT_EQ(r.status, 2) << r.output;
    EXPECT_NE(r.output.find("bad.json: node 'vb': parameter '" + param + "'"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find(detail), std::string::npos) << r.output;
    EXPECT_FALSE(fs::exists(dir + "/out")) << "something was written: " << r.output;
  };
  expectRefused(blurGraph(file, "Vector"), "motion", "has 3 channels X Y Z: expected 2 (prism's motion.u v) or 4");
  fs::create_directories(dir + "/good");
  fs::create_directories(dir + "/unnamed");
  const auto good = writeMovingBox(dir + "/good", "motion", {{"u", 1.0f}, {"v", 0.0f}});
  expectRefused(blurGraph(good, "motion", {{"shutter", {0.25, -0.25}}}), "shutter",
                "expected close after open, got [0.25, -0.25]");
  expectRefused(blurGraph(good, "motion", {{"shutter", {0.25, 0.25}}}), "shutter", "expected close after open");
  expectRefused(blurGraph(good, "motion", {{"max_length", -1}}), "max_length",
                "expected a length >= 0 in pixels, got -1");
  expectRefused(blurGraph(good, "motion", {{"shutter", {-2, 0}}}), "shutter", "within [-1, 1] frames");
  // Names that tell no convention need one given; given, they are read in the layer's order.
  const auto unnamed = writeMovingBox(dir + "/unnamed", "mv", {{"a", 1.0f}, {"b", 0.0f}});
  expectRefused(blurGraph(unnamed, "mv"), "motion", "their names do not tell the convention");
  fs::remove_all(dir + "/out");
  EXPECT_EQ(runGraph(dir, blurGraph(unnamed, "mv", {{"convention", "prism"}})).status, 0);
}

// A path longer than max_length is shortened to it, whole: a box moving 40 px a frame through a
// one-frame shutter (20 px each way) with max_length 8 blurs as one moving 16 px a frame.
TEST(Vectorblur, MotionLongerThanMaxLengthIsShortenedToIt) {
  Scene sc(128, 4);
  for (int y = 0; y < sc.h; ++y)
    for (int x = 40; x < 80; ++x) {
      sc.value[sc.at(x, y)] = 1.0f;
      sc.depth[sc.at(x, y)] = 5.0f;
      sc.moves(sc.at(x, y), 40.0f, 0.0f);
    }
  VectorBlurSettings s = settings(-0.5f, 0.5f);
  s.maxLength = 8.0f;
  nodes::motion::VectorBlurStats stats;
  const Image out = vectorBlur(sc.image(), sc.motion, sc.depth, s, &stats);
  EXPECT_EQ(stats.clampedPixels, size_t(40 * sc.h));
  double worst = 0;
  for (int x = 0; x < sc.w; ++x) worst = std::max(worst, std::fabs(at(out, "Y", x, 2) - overlap(x - 8.0, x + 8.0, 39.5, 79.5)));
  EXPECT_LE(worst, 1e-6);  // measured 0
}

// A max_length past any frame ("no limit", 4e10 px) searches the frame's tiles, not a count that
// overflows to none; and vectors too long for a float's squares (1e20 px) are shortened to
// max_length, not to nothing: both blur as max_length's own ramp does.
TEST(Vectorblur, HugeMaxLengthsAndVectorsBlurAsTheirShortenedPathsDo) {
  auto ramp = [&](float speed, float maxLength) {
    Scene sc(128, 4);
    for (int y = 0; y < sc.h; ++y)
      for (int x = 40; x < 80; ++x) {
        sc.value[sc.at(x, y)] = 1.0f;
        sc.depth[sc.at(x, y)] = 5.0f;
        sc.moves(sc.at(x, y), speed, 0.0f);
      }
    VectorBlurSettings s = settings(-0.5f, 0.5f);
    s.maxLength = maxLength;
    return vectorBlur(sc.image(), sc.motion, sc.depth, s);
  };
  const Image unlimited = ramp(16.0f, 4e10f), sixteen = ramp(16.0f, 64.0f);
  // Shortened to max_length 8 over the shutter [-0.5, 0.5], a path is that of 16 px a frame.
  const Image huge = ramp(1e20f, 8.0f);
  double worstUnlimited = 0, worstHuge = 0, blurred = 0;
  for (int x = 0; x < 128; ++x) {
    worstUnlimited = std::max(worstUnlimited, double(std::fabs(at(unlimited, "Y", x, 2) - at(sixteen, "Y", x, 2))));
    worstHuge = std::max(worstHuge, double(std::fabs(at(huge, "Y", x, 2) - at(sixteen, "Y", x, 2))));
    blurred += at(huge, "Y", x, 2) > 0.01f && at(huge, "Y", x, 2) < 0.99f;
  }
  EXPECT_LE(worstUnlimited, 1e-6);
  EXPECT_GE(blurred, 8);  // two ramps of (a little over) 8 px
  EXPECT_LE(worstHuge, 1e-6);
}

// prism's own motion pass, from a render: a sphere rising 0.6 a frame (its curve keys frames 1
// and 2; a single run renders frame 1), blurred over [0, 0.5], smears up and not down.
TEST(Vectorblur, PrismRenderedMotionPassSmearsTheWayThingsMove) {
  const auto dir = scratchDir();
  const nlohmann::json scene = {
      {"prism_scene", 1},
      {"camera", {{"from", {0, 0, 5}}, {"to", {0, 0, 0}}, {"fov", 40}, {"resolution", {48, 36}}}},
      {"materials", {{"m", {{"model", "lambert"}}}}},
      {"lights", nlohmann::json::array({{{"type", "point"}, {"name", "key"}, {"from", {2, 4, 6}}, {"intensity", 20}}})},
      {"objects",
       {{{"type", "sphere"},
         {"material", "m"},
         {"radius", 0.5},
         {"center", {{"keys", {{1, {0, -0.3, 0}}, {2, {0, 0.3, 0}}}}, {"interp", "linear"}}}}}}};
  writeText(dir + "/scene.json", scene.dump(2));
  const auto r = runGraph(dir, {{"r", {{"op", "render"}, {"scene", dir + "/scene.json"}, {"spp", 4}}},
                                {"vb",
                                 {{"op", "vectorblur"},
                                  {"image", "r.beauty"},
                                  {"motion", "r.motion"},
                                  {"depth", "r.depth"},
                                  {"shutter", {0.0, 0.5}}}},
                                {"w", {{"op", "write"}, {"input", "vb"}, {"file", "vb.exr"}}},
                                {"s", {{"op", "write"}, {"input", "r"}, {"file", "sharp.exr"}}}});
  ASSERT_EQ(r.status, 0) << r.output;
  const Image sharp = readImage(dir + "/out/sharp.exr"), out = readImage(dir + "/out/vb.exr");
  const auto& id = plane(sharp, "material.id");
  int top = sharp.height(), bottom = -1;
  for (int y = 0; y < sharp.height(); ++y)
    for (int x = 0; x < sharp.width(); ++x)
      if (id[size_t(y) * sharp.width() + x] >= 0) top = std::min(top, y), bottom = std::max(bottom, y);
  ASSERT_LT(top, bottom);
  // The motion pass says up: v > 0 on the sphere.
  EXPECT_GT(at(sharp, "motion.v", 24, (top + bottom) / 2), 1.0f);
  double above = 0;
  for (int y = 0; y < top; ++y)
    for (int x = 0; x < out.width(); ++x) above += at(out, "G", x, y) - at(sharp, "G", x, y);
  EXPECT_GT(above, 0.5);
  for (int y = bottom + 1; y < out.height(); ++y)
    for (int x = 0; x < out.width(); ++x) EXPECT_EQ(at(out, "G", x, y), at(sharp, "G", x, y)) << x << ", " << y;
}

// The same box moving diagonally, (16, 16) px a frame: pixel (x, y) shows it while both x - 16t
// and y - 16t round into [40, 79], the intersection of the two axes' windows of time.
TEST(Vectorblur, DiagonalMotionBlursAlongBothAxesAtOnce) {
  Scene sc(128, 128);
  for (int y = 40; y < 80; ++y)
    for (int x = 40; x < 80; ++x) {
      sc.value[sc.at(x, y)] = 1.0f;
      sc.depth[sc.at(x, y)] = 5.0f;
      sc.moves(sc.at(x, y), 16.0f, 16.0f);
    }
  const Image out = vectorBlur(sc.image(), sc.motion, sc.depth, settings(-0.5f, 0.5f));
  double worst = 0;
  for (int y = 0; y < sc.h; ++y)
    for (int x = 0; x < sc.w; ++x) {
      // t in (max(x, y) - 79.5)/16 .. (min(x, y) - 39.5)/16, within [-0.5, 0.5].
      const double lo = std::max({(x - 79.5) / 16, (y - 79.5) / 16, -0.5});
      const double hi = std::min({(x - 39.5) / 16, (y - 39.5) / 16, 0.5});
      worst = std::max(worst, std::fabs(at(out, "Y", x, y) - std::max(0.0, hi - lo)));
    }
  EXPECT_LE(worst, 1e-6);  // measured 0
  // The corner across the motion, (79, 40), keeps the box only while neither axis has left it:
  // within 1/32 of a frame of t = 0, a sixteenth of the shutter (a corner moving along the
  // motion, (79, 79), keeps it from t = -1/32 to the close).
  EXPECT_FLOAT_EQ(at(out, "Y", 79, 40), 1.0f / 16.0f);
  EXPECT_FLOAT_EQ(at(out, "Y", 79, 79), 0.5f + 1.0f / 32.0f);
}

// The demo graph, made small: vectorblur of the sharp render's own motion pass (u v bu bv) and
// depth is nearer the renderer's ray-traced motion blur of the same frame and shutter (the render
// node's `shutter`) than the sharp render is, over the frame.
TEST(Vectorblur, MotionBlurGraphComesNearerTheRayTracedBlurThanTheSharpRender) {
  const std::string out = scratchDir();
  const auto r = runPrism("run " + sourcePath("graphs/motion_blur.json") + " --out-dir " + out +
                          " -q --set sharp.width=160 --set sharp.height=120 --set truth.width=160"
                          " --set truth.height=120 --set truth.spp=256 --set sharp.spp=16");
  ASSERT_EQ(r.status, 0) << r.output;
  const Image truth = readExr(out + "/motion_raytraced.exr");
  const Image blurred = readExr(out + "/motion_vectorblur.exr");
  ASSERT_TRUE(fs::is_regular_file(out + "/motion_sharp.png"));
  // The sharp picture from the same render node, read back through a graph of its own.
  const std::string sharpGraph = out + "/sharp.json";
  writeText(sharpGraph, nlohmann::json{{"prism_graph", 1},
                                       {"nodes",
                                        {{"sharp",
                                          {{"op", "render"},
                                           {"scene", sourcePath("graphs/scenes/motion.json")},
                                           {"spp", 16},
                                           {"width", 160},
                                           {"height", 120}}},
                                         {"w", {{"op", "write"}, {"input", "sharp.beauty"}, {"file", "sharp.exr"}}}}}}
                            .dump());
  ASSERT_EQ(runPrism("run " + sharpGraph + " --out-dir " + out + " -q").status, 0);
  const Image sharp = readExr(out + "/sharp.exr");
  auto rmse = [&](const Image& a) {
    double s = 0;
    for (const char* c : {"R", "G", "B"}) {
      const auto &pa = plane(a, c), &pt = plane(truth, c);
      for (size_t i = 0; i < pa.size(); ++i) s += (double(pa[i]) - pt[i]) * (double(pa[i]) - pt[i]);
    }
    return std::sqrt(s / (3.0 * double(truth.pixelCount())));
  };
  const double unblurred = rmse(sharp), ours = rmse(blurred);
  std::printf("[ figure ] motion_blur.json at 160x120: RMSE against the ray-traced blur: sharp %.4f, vectorblur %.4f (%.3f)\n",
              unblurred, ours, ours / unblurred);
  // At 320x240 the bench measures 0.53 (bench/motion_blur_prism.sh); the moving shadows stay sharp.
  EXPECT_LT(ours, 0.56 * unblurred);  // measured 0.512
}

// The standard compositing ops against oiiotool: each node equals the oiiotool command for the
// same operation on the same small EXR (run from here through popen) to 1e-6, the expression op
// equals a hand computation, its errors name the node, the parameter and the column before
// anything is written, and each op computes only the channels asked of it.
#include "core/graph/engine.h"
#include "core/image_io.h"
#include "core/oiio.h"
#include "nodes/algorithm.h"
#include "nodes/nodes.h"
#include "tests/support.h"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <random>

namespace fs = std::filesystem;
using namespace prism;
using namespace prism::test;
using prism::nodes::boxOf;

namespace {

constexpr int kW = 64, kH = 48;
constexpr double kTolerance = 1e-6;

// `full`'s pixels inside `data`, in `full`'s frame: what a renderer writes for a region.
Image croppedTo(const Image& full, const Box& data) {
  Image out(data, full.displayWindow());
  for (const auto& c : full.channels()) {
    std::vector<float> v;
    for (int y = data.y0; y < data.y1; ++y)
      for (int x = data.x0; x < data.x1; ++x) v.push_back(at(full, c.name, x, y));
    out.addChannel(c.name, std::move(v));
  }
  return out;
}

// R G B A with an alpha that is 0 in places, smooth structure plus noise (so filters have
// something to do), and `nonFinite` NaN/Inf values scattered for fixnan.
Image testImage(int nonFinite = 0, const std::vector<std::string>& layers = {""}) {
  Image image(kW, kH);
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  for (const auto& layer : layers)
    for (const char* c : {"R", "G", "B", "A"}) {
      std::vector<float> v(image.pixelCount());
      for (int y = 0; y < kH; ++y)
        for (int x = 0; x < kW; ++x) {
          const float smooth = 0.5f + 0.4f * std::sin(0.2f * float(x) + float(c[0])) * std::cos(0.15f * float(y));
          float value = std::string(c) == "A" ? (x < 6 ? 0.0f : std::min(1.0f, smooth + 0.3f)) : smooth + 0.3f * u(rng);
          v[size_t(y) * kW + size_t(x)] = value;
        }
      image.addChannel(joinChannelName(layer, c), std::move(v));
    }
  if (nonFinite) {
    std::vector<float> r = *image.channel("R").data;
    std::uniform_int_distribution<size_t> at(0, r.size() - 1);
    for (int k = 0; k < nonFinite; ++k)
      r[at(rng)] = k % 3 == 0 ? std::numeric_limits<float>::infinity() : std::numeric_limits<float>::quiet_NaN();
    Image with(kW, kH);
    with.addChannel("R", std::move(r));
    for (const auto& c : image.channels())
      if (c.name != "R") with.addChannel(c.name, c.data);
    image = with;
  }
  return image;
}

// Runs oiiotool on `in` with `args`, its result written as float to `out`; fails the test if it fails.
void oiiotool(const std::string& in, const std::string& args, const std::string& out) {
  const std::string cmd = "oiiotool " + in + " " + args + " -d float -o " + out + " 2>&1";
  FILE* pipe = popen(cmd.c_str(), "r");
  ASSERT_NE(pipe, nullptr);
  std::string text;
  std::array<char, 4096> buf;
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), pipe)) > 0) text.append(buf.data(), n);
  ASSERT_EQ(pclose(pipe), 0) << cmd << "\n" << text;
}

struct Run {
  graph::Graph graph;
  graph::RunResult result;
};

// `node` reads dir/in.exr as "in" and is written to dir/out/result.exr.
Run runNode(const std::string& dir, const nlohmann::json& node, const std::vector<std::string>& layers = {}) {
  nlohmann::json nodes = {{"in", {{"op", "read"}, {"file", dir + "/in.exr"}}},
                          {"op", node},
                          {"out", {{"op", "write"}, {"input", "op"}, {"file", "result.exr"}, {"layers", layers}}}};
  const std::string file = dir + "/graph.json";
  writeText(file, nlohmann::json{{"prism_graph", 1}, {"nodes", nodes}}.dump(2));
  graph::LoadOptions lo;
  lo.outDir = dir + "/out";
  Run r{graph::loadGraph(file, nodes::builtinOps(), lo), {}};
  r.result = graph::run(r.graph);
  return r;
}

// Largest |a - b| over every channel of `a` (which `b` must have, with the same data and display
// windows); a NaN where the other has none counts as infinite.
double maxDifference(const Image& a, const Image& b) {
  EXPECT_EQ(a.dataWindow(), b.dataWindow()) << describeBox(a.dataWindow()) << " vs " << describeBox(b.dataWindow());
  EXPECT_EQ(a.displayWindow(), b.displayWindow())
      << describeBox(a.displayWindow()) << " vs " << describeBox(b.displayWindow());
  if (a.dataWindow() != b.dataWindow() || a.displayWindow() != b.displayWindow()) return HUGE_VAL;
  double worst = 0;
  for (const auto& ca : a.channels()) {
    const Channel* cb = b.find(ca.name);
    EXPECT_NE(cb, nullptr) << ca.name;
    if (!cb) return HUGE_VAL;
    for (size_t i = 0; i < ca.data->size(); ++i) {
      const float x = (*ca.data)[i], y = (*cb->data)[i];
      if (std::isnan(x) || std::isnan(y)) {
        if (std::isnan(x) != std::isnan(y)) worst = HUGE_VAL;
        continue;
      }
      if (x == y) continue;  // equal infinities
      worst = std::max(worst, std::fabs(double(x) - double(y)));
    }
  }
  return worst;
}

// prism's node against oiiotool's command on the same file; returns the largest difference.
double versusOiiotool(const nlohmann::json& node, const std::string& args, const Image& input = testImage()) {
  const std::string dir = scratchDir();
  writeExr(input, dir + "/in.exr");
  runNode(dir, node);
  oiiotool(dir + "/in.exr", args, dir + "/reference.exr");
  const Image ours = readExr(dir + "/out/result.exr"), theirs = readExr(dir + "/reference.exr");
  const double d = maxDifference(ours, theirs);
  std::printf("max |prism - oiiotool %s| = %.3g\n", args.c_str(), d);
  return d;
}

double counter(const graph::NodeStats& s, const std::string& name) {
  auto it = s.counters.find(name);
  return it == s.counters.end() ? -1 : it->second;
}

}  // namespace

TEST(StdOps, BlurEqualsOiiotool) {
  EXPECT_LE(versusOiiotool({{"op", "blur"}, {"input", "in"}, {"size", {5, 3}}}, "--blur 5x3"), kTolerance);
  EXPECT_LE(versusOiiotool({{"op", "blur"}, {"input", "in"}, {"size", 7}}, "--blur 7x7"), kTolerance);
}

TEST(StdOps, BlurChangesThePixels) {
  // Equal to oiiotool would also hold for two ops that do nothing: the blur must move values.
  const std::string dir = scratchDir();
  writeExr(testImage(), dir + "/in.exr");
  runNode(dir, {{"op", "blur"}, {"input", "in"}, {"size", 5}});
  EXPECT_GT(maxDifference(readExr(dir + "/out/result.exr"), testImage()), 0.01);
}

TEST(StdOps, MedianEqualsOiiotool) {
  EXPECT_LE(versusOiiotool({{"op", "median"}, {"input", "in"}, {"size", {3, 5}}}, "--median 3x5"), kTolerance);
}

TEST(StdOps, FixnanEqualsOiiotoolAndCountsRepairs) {
  const Image input = testImage(40);
  size_t bad = 0;
  for (float v : *input.channel("R").data) bad += !std::isfinite(v);
  ASSERT_GT(bad, 20u);
  for (const std::string mode : {"box3", "black"}) {
    EXPECT_LE(versusOiiotool({{"op", "fixnan"}, {"input", "in"}, {"mode", mode}}, "--fixnan " + mode, input), kTolerance)
        << mode;
    const std::string dir = scratchDir();
    writeExr(input, dir + "/in.exr");
    const auto r = runNode(dir, {{"op", "fixnan"}, {"input", "in"}, {"mode", mode}});
    EXPECT_EQ(counter(r.result.node("op"), "pixels_fixed"), double(bad)) << mode;
    // Held: a range-for over the temporary's plane would read it after the Image is gone.
    const Image fixed = readExr(dir + "/out/result.exr");
    for (float v : *fixed.channel("R").data) ASSERT_TRUE(std::isfinite(v)) << mode;
  }
}

TEST(StdOps, PremultiplyAndUnpremultiplyEqualOiiotool) {
  EXPECT_LE(versusOiiotool({{"op", "premultiply"}, {"input", "in"}}, "--premult"), kTolerance);
  EXPECT_LE(versusOiiotool({{"op", "unpremultiply"}, {"input", "in"}}, "--unpremult"), kTolerance);
}

TEST(StdOps, PremultiplyUsesEachLayersOwnAlpha) {
  const std::string dir = scratchDir();
  writeExr(testImage(0, {"", "fg"}), dir + "/in.exr");
  runNode(dir, {{"op", "premultiply"}, {"input", "in"}});
  const Image in = readExr(dir + "/in.exr"), out = readExr(dir + "/out/result.exr");
  for (int y = 0; y < kH; y += 7)
    for (int x = 0; x < kW; x += 5) {
      EXPECT_EQ(at(out, "fg.G", x, y), at(in, "fg.G", x, y) * at(in, "fg.A", x, y));
      EXPECT_EQ(at(out, "fg.A", x, y), at(in, "fg.A", x, y));
      EXPECT_EQ(at(out, "B", x, y), at(in, "B", x, y) * at(in, "A", x, y));
    }
}

TEST(StdOps, CropEqualsOiiotool) {
  EXPECT_LE(versusOiiotool({{"op", "crop"}, {"input", "in"}, {"x", 10}, {"y", 5}, {"width", 20}, {"height", 30}},
                           "--crop 20x30+10+5"),
            kTolerance);
  EXPECT_LE(versusOiiotool({{"op", "crop"}, {"input", "in"}, {"x", 10}, {"y", 5}, {"width", 20}, {"height", 30},
                            {"cut", true}},
                           "--cut 20x30+10+5"),
            kTolerance);
}

TEST(StdOps, CropPastTheDataWindowKeepsTheIntersection) {
  // oiiotool pads the box with black; prism keeps the pixels there are, which must be oiiotool's.
  const std::string dir = scratchDir();
  writeExr(testImage(), dir + "/in.exr");
  runNode(dir, {{"op", "crop"}, {"input", "in"}, {"x", 50}, {"y", 40}, {"width", 30}, {"height", 20}});
  oiiotool(dir + "/in.exr", "--crop 30x20+50+40", dir + "/reference.exr");
  const Image ours = readExr(dir + "/out/result.exr"), theirs = readExr(dir + "/reference.exr");
  ASSERT_EQ(ours.width(), kW - 50);
  ASSERT_EQ(ours.height(), kH - 40);
  ASSERT_EQ(theirs.width(), 30);
  for (const char* c : {"R", "A"})
    for (int y = 0; y < ours.height(); ++y)
      for (int x = 0; x < ours.width(); ++x) ASSERT_EQ(at(ours, c, x, y), at(theirs, c, x, y)) << x << "," << y;
}

TEST(StdOps, ModuleKeepsWindows) {
  // The windows the ops rely on, through the module table: a crop keeps the display window and
  // moves the data window; a fit into a wider format letterboxes inside it.
  const Image in = testImage();
  oiio::PixelsView view;
  view.data = {0, 0, kW, kH};
  view.display = {0, 0, kW, kH};
  view.channels = {"R"};
  view.planes = {in.channel("R").data->data()};
  oiio::Algorithm crop;
  crop.name = "crop";
  crop.box = {10, 5, 20, 30};
  oiio::WindowedPixels out;
  std::map<std::string, double> counters;
  std::string error;
  ASSERT_TRUE(oiio::api().runAlgorithm(crop, view, out, counters, error)) << error;
  EXPECT_EQ(boxOf(out.data), (Box{10, 5, 30, 35}));
  EXPECT_EQ(boxOf(out.display), (Box{0, 0, kW, kH}));
  EXPECT_EQ(out.planes[0][0], at(in, "R", 10, 5));
  oiio::Algorithm fit;
  fit.name = "fit";
  fit.display = {0, 0, 128, 48};
  ASSERT_TRUE(oiio::api().runAlgorithm(fit, view, out, counters, error)) << error;
  EXPECT_EQ(boxOf(out.display), (Box{0, 0, 128, 48}));
  EXPECT_EQ(boxOf(out.data), (Box{32, 0, 96, 48}));
  oiio::Algorithm bad;
  bad.name = "resize";
  bad.box = bad.display = {0, 0, 8, 8};
  bad.strings["filter"] = "no-such-filter";
  EXPECT_FALSE(oiio::api().runAlgorithm(bad, view, out, counters, error));
  EXPECT_NE(error.find("no-such-filter"), std::string::npos) << error;
}

TEST(StdOps, ReformatEqualsOiiotool) {
  const auto reformat = [](nlohmann::json extra) {
    nlohmann::json n = {{"op", "reformat"}, {"input", "in"}};
    n.update(extra);
    return n;
  };
  EXPECT_LE(versusOiiotool(reformat({{"width", 32}, {"height", 24}}), "--resize 32x24"), kTolerance);
  EXPECT_LE(versusOiiotool(reformat({{"width", 100}, {"height", 70}}), "--resize 100x70"), kTolerance);
  EXPECT_LE(versusOiiotool(reformat({{"width", 50}, {"height", 30}, {"filter", "gaussian"}}),
                           "--resize:filter=gaussian 50x30"),
            kTolerance);
  EXPECT_LE(versusOiiotool(reformat({{"width", 40}, {"height", 40}, {"fit", "letterbox"}}), "--fit 40x40"), kTolerance);
  EXPECT_LE(versusOiiotool(reformat({{"width", 40}, {"height", 40}, {"fit", "height"}}),
                           "--fit:fillmode=height 40x40"),
            kTolerance);
  EXPECT_LE(versusOiiotool(reformat({{"width", 40}, {"height", 40}, {"fit", "fill"}}), "--fit:fillmode=height 40x40"),
            kTolerance);
  EXPECT_LE(versusOiiotool(reformat({{"width", 90}, {"height", 40}, {"fit", "letterbox"}, {"exact", true}}),
                           "--fit:exact=1 90x40"),
            kTolerance);
}

TEST(StdOps, TransformEqualsOiiotool) {
  const auto transform = [](nlohmann::json extra) {
    nlohmann::json n = {{"op", "transform"}, {"input", "in"}};
    n.update(extra);
    return n;
  };
  EXPECT_LE(versusOiiotool(transform({{"rotate", 30}}), "--rotate 30"), kTolerance);
  EXPECT_LE(versusOiiotool(transform({{"rotate", -75}, {"filter", "cubic"}}), "--rotate:filter=cubic -75"), kTolerance);
  // p' = (p - pivot)·scale + pivot + translate, as a row-vector matrix: [2 0 0; 0 0.5 0; -7 6 1].
  EXPECT_LE(versusOiiotool(transform({{"scale", {2, 0.5}}, {"pivot_x", 10}, {"pivot_y", 20}, {"translate", {3, -4}}}),
                           "--warp 2,0,0,0,0.5,0,-7,6,1"),
            kTolerance);
}

TEST(StdOps, TranslateMovesPixelsRightAndDown) {
  const std::string dir = scratchDir();
  writeExr(testImage(), dir + "/in.exr");
  runNode(dir, {{"op", "transform"}, {"input", "in"}, {"translate", {3, 2}}});
  const Image in = readExr(dir + "/in.exr"), out = readExr(dir + "/out/result.exr");
  for (int y = 2; y < kH; y += 3)
    for (int x = 3; x < kW; x += 4) EXPECT_NEAR(at(out, "G", x, y), at(in, "G", x - 3, y - 2), 1e-5) << x << "," << y;
  EXPECT_NEAR(at(out, "G", 1, 1), 0.0f, 1e-6);  // uncovered: black (lanczos3 leaves ~1e-23)
}

TEST(StdOps, FilterChoicesAreOpenImageIOsFilters) {
  std::vector<std::string> expected = {"default"};
  for (const auto& f : oiio::api().filterNames()) expected.push_back(f);
  EXPECT_EQ(nodes::filterChoices(), expected);
}

TEST(StdOps, ExpressionEqualsTheHandComputation) {
  const std::string dir = scratchDir();
  Image in = testImage(0, {"", "diffuse"});
  std::vector<float> z(in.pixelCount());
  for (size_t i = 0; i < z.size(); ++i) z[i] = float(i % 23);
  in.addChannel("depth.Z", z);
  writeExr(in, dir + "/in.exr");
  const auto r = runNode(dir, {{"op", "expression"},
                               {"input", "in"},
                               {"expressions", {"R = diffuse.R * 2 + (depth.Z > 10)", "mask.Y = depth.Z / 4 - B"}}});
  const Image out = readExr(dir + "/out/result.exr");
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) {
      const double d = at(in, "diffuse.R", x, y), depth = at(in, "depth.Z", x, y), b = at(in, "B", x, y);
      ASSERT_EQ(at(out, "R", x, y), float(d * 2 + (depth > 10 ? 1 : 0))) << x << "," << y;
      ASSERT_EQ(at(out, "mask.Y", x, y), float(depth / 4 - b)) << x << "," << y;
      ASSERT_EQ(at(out, "G", x, y), at(in, "G", x, y));  // passes through
    }
  EXPECT_NE(at(out, "R", 10, 0), at(in, "R", 10, 0));
  // Reading R needs diffuse.R and depth.Z, not R: the read decodes only what the write's channels use.
  EXPECT_EQ(r.graph.nodes[size_t(r.graph.find("op"))].layout.channels.size(), in.channels().size() + 1);
}

TEST(StdOps, ExpressionDotsAndOtherCharactersInNames) {
  const std::string dir = scratchDir();
  Image in(kW, kH);
  in.addChannel("my-pass.R", std::vector<float>(in.pixelCount(), 2.0f));
  in.addChannel("R", std::vector<float>(in.pixelCount(), 3.0f));
  writeExr(in, dir + "/in.exr");
  runNode(dir, {{"op", "expression"}, {"input", "in"}, {"expressions", {"R = my_pass.R * R"}}});
  EXPECT_EQ(at(readExr(dir + "/out/result.exr"), "R", 5, 5), 6.0f);
}

namespace {

// A graph whose expression is bad: refused with exit 2, nothing written, and the message naming
// the graph file, the node, the parameter and `detail`.
void expectRefused(const std::string& expression, const std::string& detail) {
  const std::string dir = scratchDir();
  Image in = testImage(0, {"", "diffuse"});
  in.addChannel("depth.Z", std::vector<float>(in.pixelCount(), 1.0f));
  writeExr(in, dir + "/in.exr");
  const nlohmann::json nodes = {
      {"in", {{"op", "read"}, {"file", "in.exr"}}},
      {"early", {{"op", "write"}, {"input", "in"}, {"file", "early.exr"}}},
      {"e", {{"op", "expression"}, {"input", "in"}, {"expressions", {"G = G", expression}}}},
      {"w", {{"op", "write"}, {"input", "e"}, {"file", "e.exr"}}}};
  writeText(dir + "/bad.json", nlohmann::json{{"prism_graph", 1}, {"nodes", nodes}}.dump(2));
  const auto r = runPrism("run " + dir + "/bad.json --out-dir " + dir + "/out -q");
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("bad.json: node 'e': parameter 'expressions'[1]: " + detail), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(dir + "/out")) << "something was written: " << r.output;
}

}  // namespace

TEST(StdOps, ExpressionThatDoesNotParseIsRefusedWithItsColumn) {
  // '*' is the 16th character of the assignment.
  expectRefused("R = diffuse.R +* 2", "column 16: Unexpected operator \"*\"");
  expectRefused("R = (diffuse.R + 2", "column 19: Missing parenthesis");  // the end
  expectRefused("R diffuse.R", "column 1: expected 'channel = formula'");
}

TEST(StdOps, ExpressionNamingAMissingChannelIsRefused) {
  expectRefused("R = diffuse.R + depth.Zz", "column 17: no channel 'depth.Zz' in parameter 'input' ('in')");
}

TEST(StdOps, OpsComputeOnlyTheDemandedChannels) {
  // Six layers of R G B A; the write takes one layer of each op's result.
  const std::vector<std::string> layers = {"", "diffuse", "specular", "emission", "indirect", "albedo"};
  const std::string dir = scratchDir();
  writeExr(testImage(0, layers), dir + "/in.exr");
  const std::vector<nlohmann::json> ops = {
      {{"op", "blur"}, {"input", "in"}, {"size", 3}},
      {{"op", "median"}, {"input", "in"}},
      {{"op", "fixnan"}, {"input", "in"}},
      {{"op", "premultiply"}, {"input", "in"}},
      {{"op", "crop"}, {"input", "in"}, {"width", 10}, {"height", 10}},
      {{"op", "reformat"}, {"input", "in"}, {"width", 10}, {"height", 10}},
      {{"op", "transform"}, {"input", "in"}, {"rotate", 10}},
      {{"op", "expression"}, {"input", "in"}, {"expressions", {"specular.R = specular.G + albedo.B"}}},
  };
  for (const auto& op : ops) {
    const auto r = runNode(dir, op, {"specular"});
    const auto& s = r.result.node("op");
    EXPECT_EQ(s.computes, 1) << op;
    EXPECT_EQ(s.demanded.size(), 4u) << op;
    // The read decodes the layer asked for; for the expression, what its formula reads instead of
    // the channel it assigns.
    EXPECT_EQ(counter(r.result.node("in"), "channels_read"), 4) << op;
    if (op["op"] == "expression") {
      EXPECT_EQ(r.result.node("in").demanded,
                (std::vector<std::string>{"albedo.B", "specular.G", "specular.B", "specular.A"}));
    }
    if (op["op"] == "blur") {
      EXPECT_EQ(counter(s, "channels_filtered"), 4) << op;
    }
    if (op["op"] == "premultiply") {
      EXPECT_EQ(counter(s, "channels_scaled"), 3) << op;
    }
  }
}

TEST(StdOps, FixnanWarnsOfWhatItRepaired) {
  const std::string dir = scratchDir();
  writeExr(testImage(5), dir + "/in.exr");
  const nlohmann::json nodes = {{"in", {{"op", "read"}, {"file", "in.exr"}}},
                                {"fix", {{"op", "fixnan"}, {"input", "in"}}},
                                {"w", {{"op", "write"}, {"input", "fix"}, {"file", "fixed.exr"}}}};
  writeText(dir + "/g.json", nlohmann::json{{"prism_graph", 1}, {"nodes", nodes}}.dump(2));
  const auto r = runPrism("run " + dir + "/g.json --out-dir " + dir + "/out -q");
  EXPECT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("prism: warning: node 'fix': repaired 5 pixels with NaN/Inf values (mode box3)"),
            std::string::npos)
      << r.output;
}

TEST(StdOps, ACropOfACropIsOneCropOfTheIntersection) {
  // The second box, (0, 0) 15x15, meets the first crop's data window, 20x30 at (10, 5), in 5x10 at
  // (10, 5): the chain must equal that one crop, in pixels and windows, and validation must have
  // known those windows before anything ran.
  const std::string dir = scratchDir();
  writeExr(testImage(), dir + "/in.exr");
  const nlohmann::json nodes = {
      {"in", {{"op", "read"}, {"file", "in.exr"}}},
      {"c1", {{"op", "crop"}, {"input", "in"}, {"x", 10}, {"y", 5}, {"width", 20}, {"height", 30}}},
      {"c2", {{"op", "crop"}, {"input", "c1"}, {"width", 15}, {"height", 15}}},
      {"one", {{"op", "crop"}, {"input", "in"}, {"x", 10}, {"y", 5}, {"width", 5}, {"height", 10}}},
      {"cut", {{"op", "crop"}, {"input", "c1"}, {"x", 25}, {"y", 30}, {"width", 10}, {"height", 10}, {"cut", true}}},
      {"w", {{"op", "write"}, {"input", "c2"}, {"file", "c.exr"}}},
      {"w1", {{"op", "write"}, {"input", "one"}, {"file", "one.exr"}}},
      {"wc", {{"op", "write"}, {"input", "cut"}, {"file", "cut.exr"}}}};
  const std::string file = dir + "/g.json";
  writeText(file, nlohmann::json{{"prism_graph", 1}, {"nodes", nodes}}.dump(2));
  graph::LoadOptions lo;
  lo.outDir = dir + "/out";
  graph::Graph g = graph::loadGraph(file, nodes::builtinOps(), lo);
  const graph::Layout& validated = g.nodes[size_t(g.find("c2"))].layout;
  EXPECT_EQ(validated.data, (Box{10, 5, 15, 15})) << describeBox(validated.data);
  EXPECT_EQ(validated.display, (Box{0, 0, kW, kH}));
  graph::run(g);
  const Image chain = readExr(dir + "/out/c.exr"), one = readExr(dir + "/out/one.exr");
  EXPECT_EQ(chain.dataWindow(), (Box{10, 5, 15, 15})) << describeBox(chain.dataWindow());
  EXPECT_EQ(maxDifference(chain, one), 0.0);
  // The cut box (25, 30) 10x10 meets c1's pixels in 5x5 at (25, 30); as the frame's origin, that is
  // 5x5 at (0, 0) in a 10x10 frame, holding the input's pixel (25, 30) first.
  const Image cut = readExr(dir + "/out/cut.exr"), in = readExr(dir + "/in.exr");
  EXPECT_EQ(cut.dataWindow(), (Box{0, 0, 5, 5})) << describeBox(cut.dataWindow());
  EXPECT_EQ(cut.displayWindow(), (Box{0, 0, 10, 10})) << describeBox(cut.displayWindow());
  EXPECT_EQ(at(cut, "G", 0, 0), at(in, "G", 25, 30));
  EXPECT_EQ(at(cut, "G", 4, 4), at(in, "G", 29, 34));
}

TEST(StdOps, OpsOnACroppedInputEqualOiiotool) {
  // A 32x24 region at (10, 8) of the 64x48 frame, as a region render writes it: oiiotool keeps the
  // data window through these commands, and so must prism, with the same pixels in it.
  const Image input = croppedTo(testImage(), Box{10, 8, 42, 32});
  const auto op = [](nlohmann::json extra) {
    nlohmann::json n = {{"input", "in"}};
    n.update(extra);
    return n;
  };
  const std::vector<std::pair<nlohmann::json, std::string>> cases = {
      {op({{"op", "blur"}, {"size", {5, 3}}}), "--blur 5x3"},
      {op({{"op", "median"}, {"size", 3}}), "--median 3x3"},
      {op({{"op", "fixnan"}}), "--fixnan box3"},
      {op({{"op", "premultiply"}}), "--premult"},
      {op({{"op", "unpremultiply"}}), "--unpremult"},
      {op({{"op", "crop"}, {"x", 20}, {"y", 0}, {"width", 30}, {"height", 20}}), "--crop 22x12+20+8"},
      {op({{"op", "reformat"}, {"width", 32}, {"height", 24}}), "--resize 32x24"},
      {op({{"op", "reformat"}, {"width", 100}, {"height", 70}}), "--resize 100x70"},
      {op({{"op", "reformat"}, {"width", 40}, {"height", 40}, {"fit", "letterbox"}}), "--fit 40x40"},
      {op({{"op", "reformat"}, {"width", 90}, {"height", 40}, {"fit", "letterbox"}, {"exact", true}}),
       "--fit:exact=1 90x40"},
      // The frame's size already fills the width: fit copies instead of resizing.
      {op({{"op", "reformat"}, {"width", 64}, {"height", 60}, {"fit", "width"}}), "--fit:fillmode=width 64x60"},
      {op({{"op", "transform"}, {"rotate", 30}}), "--rotate 30"},
  };
  for (const auto& [node, args] : cases) {
    const double d = versusOiiotool(node, args, input);
    EXPECT_LE(d, kTolerance) << args;
  }
  // The windows themselves, as the file says (not as prism's reader might rebuild them).
  const std::string dir = scratchDir();
  writeExr(input, dir + "/in.exr");
  runNode(dir, op({{"op", "blur"}, {"size", 3}}));
  const ImageHeader h = readImageHeader(dir + "/out/result.exr");
  EXPECT_EQ(h.dataWindow, (Box{10, 8, 42, 32})) << describeBox(h.dataWindow);
  EXPECT_EQ(h.displayWindow, (Box{0, 0, kW, kH})) << describeBox(h.displayWindow);
}

TEST(StdOps, ACropMissingTheDataWindowIsRefusedByName) {
  // The box lies inside the frame but outside the crop's pixels: refused at validation (exit 2,
  // nothing written), naming the graph file, the node, the parameter and the data window.
  const std::string dir = scratchDir();
  writeExr(croppedTo(testImage(), Box{10, 8, 42, 32}), dir + "/in.exr");
  const nlohmann::json nodes = {
      {"in", {{"op", "read"}, {"file", "in.exr"}}},
      {"c", {{"op", "crop"}, {"input", "in"}, {"x", 0}, {"y", 0}, {"width", 10}, {"height", 48}}},
      {"w", {{"op", "write"}, {"input", "c"}, {"file", "c.exr"}}}};
  writeText(dir + "/g.json", nlohmann::json{{"prism_graph", 1}, {"nodes", nodes}}.dump(2));
  const auto r = runPrism("run " + dir + "/g.json --out-dir " + dir + "/out -q");
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("g.json: node 'c': parameter 'x': the box 10x48 at (0, 0) does not overlap parameter "
                          "'input' ('in')'s pixels (data window 32x24 at (10, 8))"),
            std::string::npos)
      << r.output;
  EXPECT_FALSE(fs::exists(dir + "/out"));
}

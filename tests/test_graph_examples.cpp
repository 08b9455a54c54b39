// The example graphs in graphs/, run through `prism run` as a user would, against references the
// graphs did not compute: the renderer's own beauty and Cycles' own Combined.
#include "core/image_io.h"
#include "tests/support.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>

namespace fs = std::filesystem;
using namespace prism;
using namespace prism::test;

namespace {

// Small and quick: the test scenes are 80x60; the lecture scene is cut down to 160x120, 1 spp.
std::string runBeauty(const std::string& out, const std::string& extra) {
  const auto r = runPrism("run " + sourcePath("graphs/beauty.json") + " --out-dir " + out + " -q " + extra);
  EXPECT_EQ(r.status, 0) << r.output;
  return r.output;
}

void expectRebuildMatchesDirect(const std::string& out) {
  const Image rebuilt = readExr(out + "/beauty_rebuilt.exr");
  const Image direct = readExr(out + "/beauty_direct.exr");
  EXPECT_EQ(rebuilt.channelNames(), (std::vector<std::string>{"R", "G", "B"}));
  const LayerError e = compareLayers(rebuilt, "", direct, "");
  EXPECT_GT(e.peak, 0.01) << "an all-black frame would match trivially";
  EXPECT_LE(e.relative(), 1e-5) << "max abs " << e.maxAbs << ", peak " << e.peak;
  std::printf("[ figure ] %s: rebuilt vs direct beauty: max abs %.3g, peak %.3g, relative %.3g\n", out.c_str(),
              e.maxAbs, e.peak, e.relative());
  EXPECT_TRUE(fs::is_regular_file(out + "/beauty_rebuilt.png"));
}

}  // namespace

TEST(GraphExamples, BeautyGraphRebuildsTheRenderersBeauty) {
  const std::string out = scratchDir();
  runBeauty(out, "--set passes.width=160 --set passes.height=120 --set passes.spp=1");
  expectRebuildMatchesDirect(out);
  // Independently of the graph's own render: `prism render` of the same scene and settings.
  const std::string ref = out + "/reference.exr";
  const auto r = runPrism("render " + sourcePath("graphs/scenes/lecture.json") + " -o " + ref +
                          " --size 160x120 --spp 1 --passes beauty -q");
  ASSERT_EQ(r.status, 0) << r.output;
  const LayerError e = compareLayers(readExr(out + "/beauty_rebuilt.exr"), "", readExr(ref), "");
  EXPECT_LE(e.relative(), 1e-5) << "max abs " << e.maxAbs;
}

class GraphLightTypes : public ::testing::TestWithParam<std::string> {};

TEST_P(GraphLightTypes, RebuildMatchesDirectBeauty) {
  const std::string out = scratchDir();
  runBeauty(out, "--set passes.scene=../tests/data/light_" + GetParam() + ".json");
  expectRebuildMatchesDirect(out);
}

INSTANTIATE_TEST_SUITE_P(EachLight, GraphLightTypes, ::testing::Values("point", "spot", "distant", "ambient"));

TEST(GraphExamples, CyclesRebuildMatchesCombined) {
  const std::string out = scratchDir();
  const auto r = runPrism("run " + sourcePath("graphs/cycles_rebuild.json") + " --out-dir " + out + " -q");
  ASSERT_EQ(r.status, 0) << r.output;
  const Image cycles = readExr(sourcePath("tests/data/cycles-3.4-passes.exr"));
  const Image rebuilt = readExr(out + "/cycles_combined.exr");
  const LayerError e = compareLayers(rebuilt, "", cycles, "ViewLayer.Combined");
  std::printf("[ figure ] Cycles Combined rebuilt: max abs %.3g, peak %.3g, relative %.3g\n", e.maxAbs, e.peak,
              e.relative());
  EXPECT_GT(e.peak, 0.5);
  EXPECT_LE(e.relative(), 1e-5) << "max abs " << e.maxAbs << ", peak " << e.peak;
  EXPECT_TRUE(fs::is_regular_file(out + "/cycles_combined.png"));
}

TEST(GraphExamples, ResultsDoNotDependOnTheThreadCount) {
  const std::string base = scratchDir();
  const std::string one = base + "/one", two = base + "/two";
  const std::string small = "--set passes.scene=../tests/data/light_spot.json ";
  runBeauty(one, small + "--threads 1");
  runBeauty(two, small + "--threads 2");
  for (const char* f : {"beauty_rebuilt.exr", "beauty_direct.exr"}) {
    const LayerError e = compareLayers(readExr(one + "/" + f), "", readExr(two + "/" + f), "");
    EXPECT_EQ(e.maxAbs, 0.0) << f;
  }
}

TEST(GraphExamples, DotAndNodeListing) {
  const auto dot = runPrism("graph " + sourcePath("graphs/beauty.json") + " --dot");
  ASSERT_EQ(dot.status, 0) << dot.output;
  EXPECT_NE(dot.output.find("digraph"), std::string::npos);
  EXPECT_NE(dot.output.find("\"passes\" -> \"rebuilt\" [label=\"inputs: diffuse\"]"), std::string::npos) << dot.output;
  const auto nodes = runPrism("nodes");
  ASSERT_EQ(nodes.status, 0);
  for (const char* op : {"read", "write", "render", "constant", "shuffle", "add", "subtract", "multiply", "divide",
                         "mix", "over", "grade", "clamp", "colorspace"})
    EXPECT_NE(nodes.output.find(std::string(op) + ": "), std::string::npos) << op;
  EXPECT_NE(nodes.output.find("param compression"), std::string::npos);
}

TEST(GraphExamples, EveryOpAndParameterIsDocumented) {
  const std::string doc = readText(sourcePath("docs/graph-format.md"));
  const auto listing = runPrism("nodes --markdown");
  ASSERT_EQ(listing.status, 0);
  // The op reference in the document is the generated listing, so it cannot fall behind the code.
  EXPECT_NE(doc.find(listing.output), std::string::npos)
      << "docs/graph-format.md's op reference differs from `prism nodes --markdown`";
}

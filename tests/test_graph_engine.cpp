// The engine's promises, checked through its statistics and results: demand (unreached nodes
// never run, a render computes only what is read), compute-once for shared nodes and equal
// hashes, fused per-pixel chains equal to the arithmetic, and the per-op maths.
#include "core/error.h"
#include "core/graph/engine.h"
#include "core/image_io.h"
#include "nodes/nodes.h"
#include "renderer/render.h"
#include "tests/support.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

namespace fs = std::filesystem;
using namespace prism;
using namespace prism::test;

namespace {

struct Run {
  graph::Graph graph;
  graph::RunResult result;
};

// Writes `nodes` as a graph in a scratch folder beside copies of nothing: scenes are referenced
// by absolute path, outputs land in dir/out.
Run runGraph(const std::string& dir, const nlohmann::json& nodes, int threads = 0) {
  const std::string file = dir + "/graph.json";
  writeText(file, nlohmann::json{{"prism_graph", 1}, {"nodes", nodes}}.dump(2));
  graph::LoadOptions lo;
  lo.outDir = dir + "/out";
  Run r{graph::loadGraph(file, nodes::builtinOps(), lo), {}};
  graph::RunOptions ro;
  ro.threads = threads;
  r.result = graph::run(r.graph, ro);
  return r;
}

std::string lightScene(const std::string& type) { return sourcePath("tests/data/light_" + type + ".json"); }

double counter(const graph::NodeStats& s, const std::string& name) {
  auto it = s.counters.find(name);
  return it == s.counters.end() ? -1 : it->second;
}

}  // namespace

TEST(GraphDemand, ReadingOnlyNAndPCastsNoShadowRaysAndCallsNoShaders) {
  const std::string dir = scratchDir();
  const auto r = runGraph(dir, {
      {"passes", {{"op", "render"}, {"scene", lightScene("point")}}},
      {"geometry", {{"op", "shuffle"}, {"inputs", {"passes.N", "passes.P"}}, {"names", {"N", "P"}}}},
      {"out", {{"op", "write"}, {"input", "geometry"}, {"file", "np.exr"}}}});
  const auto& s = r.result.node("passes");
  EXPECT_EQ(s.computes, 1);
  EXPECT_GT(counter(s, "primary_rays"), 0);
  EXPECT_EQ(counter(s, "shadow_rays"), 0);
  EXPECT_EQ(counter(s, "shader_calls"), 0);
  EXPECT_EQ(s.demanded, (std::vector<std::string>{"N.X", "N.Y", "N.Z", "P.X", "P.Y", "P.Z"}));
  const Image written = readExr(dir + "/out/np.exr");
  EXPECT_EQ(written.layerNames(), (std::vector<std::string>{"N", "P"}));
}

TEST(GraphDemand, ReadingDiffuseDoesCastShadowRays) {
  // The contrast to the test above: the counters do move when shading is asked for.
  const std::string dir = scratchDir();
  const auto r = runGraph(dir, {{"passes", {{"op", "render"}, {"scene", lightScene("point")}}},
                                {"out", {{"op", "write"}, {"input", "passes.diffuse"}, {"file", "d.exr"}}}});
  const auto& s = r.result.node("passes");
  EXPECT_GT(counter(s, "shadow_rays"), 0);
  EXPECT_GT(counter(s, "shader_calls"), 0);
  EXPECT_EQ(s.demanded, (std::vector<std::string>{"diffuse.R", "diffuse.G", "diffuse.B"}));
}

TEST(GraphDemand, NodesNoOutputReachesNeverRun) {
  const std::string dir = scratchDir();
  const auto r = runGraph(dir, {
      {"passes", {{"op", "render"}, {"scene", lightScene("point")}}},
      {"unused_render", {{"op", "render"}, {"scene", lightScene("spot")}}},
      {"unused_sum", {{"op", "add"}, {"inputs", {"passes.diffuse", "unused_render.diffuse"}}}},
      {"out", {{"op", "write"}, {"input", "passes.ambient"}, {"file", "a.exr"}}}});
  EXPECT_FALSE(r.result.node("unused_render").reached);
  EXPECT_EQ(r.result.node("unused_render").computes, 0);
  EXPECT_EQ(r.result.node("unused_sum").computes, 0);
  // The reached render was asked for the ambient layer only, not the diffuse the unused sum reads.
  EXPECT_EQ(r.result.node("passes").demanded, (std::vector<std::string>{"ambient.R", "ambient.G", "ambient.B"}));
}

TEST(GraphCache, ANodeReachedByTwoOutputsComputesOnce) {
  const std::string dir = scratchDir();
  const auto r = runGraph(dir, {
      {"passes", {{"op", "render"}, {"scene", lightScene("distant")}}},
      {"sum", {{"op", "add"}, {"inputs", {"passes.ambient", "passes.diffuse"}}}},
      {"graded", {{"op", "grade"}, {"input", "sum"}, {"gain", 2.0}}},
      {"exr", {{"op", "write"}, {"input", "sum"}, {"file", "sum.exr"}}},
      {"png", {{"op", "write"}, {"input", "sum"}, {"file", "sum.png"}}},
      {"graded_exr", {{"op", "write"}, {"input", "graded"}, {"file", "graded.exr"}}}});
  EXPECT_EQ(r.result.node("passes").computes, 1);
  EXPECT_EQ(r.result.node("sum").computes, 1);
  EXPECT_EQ(r.result.node("sum").fusedInto, "") << "a node with several readers is materialised once";
  EXPECT_EQ(r.result.node("graded").computes, 1);
  EXPECT_EQ(r.result.node("exr").computes, 1);
  EXPECT_EQ(r.result.node("png").computes, 1);
  // What the three files must hold, computed without the graph: the scene rendered directly
  // (it traces no reflection or indirect ray, so its ambient and diffuse are the demanded ones'
  // bit for bit) and summed here. A cache that handed one reader a stale or wrong result differs.
  const Image passes = render(loadScene(lightScene("distant")), {}).image;
  Image expected(passes.width(), passes.height());
  for (const char* c : {"R", "G", "B"}) {
    std::vector<float> v = *passes.channel(std::string("ambient.") + c).data;
    const auto& d = *passes.channel(std::string("diffuse.") + c).data;
    for (size_t i = 0; i < v.size(); ++i) v[i] += d[i];
    expected.addChannel(c, std::move(v));
  }
  const Image sum = readExr(dir + "/out/sum.exr"), graded = readExr(dir + "/out/graded.exr");
  ASSERT_EQ(sum.channelNames(), expected.channelNames());
  const LayerError e = compareLayers(sum, "", expected, "");
  EXPECT_GT(e.peak, 0.1) << "a black frame would match trivially";
  EXPECT_EQ(e.maxAbs, 0);
  for (const char* c : {"R", "G", "B"})
    for (size_t i = 0; i < sum.pixelCount(); ++i)
      ASSERT_EQ((*graded.channel(c).data)[i], 2 * (*expected.channel(c).data)[i]) << c << " " << i;
  // The PNG reader of the same node: the display transform of the same sum, byte for byte.
  writeDisplayImage(expected, dir + "/expected.png");
  const Image png = readImage(dir + "/out/sum.png"), want = readImage(dir + "/expected.png");
  ASSERT_EQ(png.channelNames(), want.channelNames());
  EXPECT_EQ(compareLayers(png, "", want, "").maxAbs, 0);
}

TEST(GraphCache, NodesWithEqualHashesShareOneResult) {
  const std::string dir = scratchDir();
  const std::string file = sourcePath("tests/data/cycles-3.4-passes.exr");
  const auto r = runGraph(dir, {
      {"first", {{"op", "read"}, {"file", file}}},
      {"second", {{"op", "read"}, {"file", file}}},
      {"a", {{"op", "write"}, {"input", "first.DiffCol"}, {"file", "a.exr"}}},
      {"b", {{"op", "write"}, {"input", "second.DiffCol"}, {"file", "b.exr"}}}});
  const auto& first = r.result.node("first");
  const auto& second = r.result.node("second");
  EXPECT_EQ(first.computes + second.computes, 1);
  EXPECT_EQ(first.computes ? second.sharedWith : first.sharedWith, first.computes ? "first" : "second");
  // Only the three channels read downstream were decoded, of the file's 44.
  EXPECT_EQ(counter(first.computes ? first : second, "channels_read"), 3);
}

TEST(GraphPixelOps, FusedChainEqualsTheArithmetic) {
  // 300x70 spans several 4096-pixel spans, the last one partial.
  const std::string dir = scratchDir();
  const auto r = runGraph(dir, {
      {"a", {{"op", "constant"}, {"width", 300}, {"height", 70}, {"value", {1.5, 2.0, -3.0}}}},
      {"b", {{"op", "constant"}, {"width", 300}, {"height", 70}, {"value", {0.5, 0.0, 2.0}}}},
      {"sum", {{"op", "add"}, {"inputs", {"a", "b", "b"}}}},
      {"diff", {{"op", "subtract"}, {"a", "sum"}, {"b", "a"}}},
      {"prod", {{"op", "multiply"}, {"a", "diff"}, {"b", "a"}}},
      {"quot", {{"op", "divide"}, {"a", "prod"}, {"b", "b"}}},
      {"clamped", {{"op", "clamp"}, {"input", "quot"}, {"min", -5}, {"max", 5}}},
      {"out", {{"op", "write"}, {"input", "clamped"}, {"file", "chain.exr"}}}});
  for (const char* n : {"sum", "diff", "prod", "quot"}) EXPECT_EQ(r.result.node(n).fusedInto, "clamped") << n;
  const Image out = readExr(dir + "/out/chain.exr");
  // (a + 2b - a) * a / b, safe where b = 0, then clamped: R 1.5*2*0.5... computed per channel:
  const float expect[3] = {std::fmin(5.f, (1.5f + 1.0f - 1.5f) * 1.5f / 0.5f), 0.0f,
                           std::fmax(-5.f, (-3.f + 4.f + 3.f) * -3.f / 2.f)};
  const char* names[3] = {"R", "G", "B"};
  for (int c = 0; c < 3; ++c)
    for (int y : {0, 35, 69})
      for (int x : {0, 150, 299}) EXPECT_FLOAT_EQ(at(out, names[c], x, y), expect[c]) << names[c];
}

TEST(GraphPixelOps, MixOverGradeAndShuffle) {
  const std::string dir = scratchDir();
  const auto r = runGraph(dir, {
      {"fg", {{"op", "constant"}, {"width", 8}, {"height", 4}, {"channels", {"R", "G", "B", "A"}},
              {"value", {0.2, 0.1, 0.0, 0.25}}}},
      {"bg", {{"op", "constant"}, {"like", "fg"}, {"channels", {"R", "G", "B", "A"}}, {"value", {1.0, 0.5, 0.2, 1.0}}}},
      {"mask", {{"op", "constant"}, {"like", "fg"}, {"channels", {"Y"}}, {"value", 0.5}}},
      {"over", {{"op", "over"}, {"a", "fg"}, {"b", "bg"}}},
      {"mix", {{"op", "mix"}, {"a", "fg"}, {"b", "bg"}, {"mask", "mask"}, {"factor", 0.5}}},
      {"grade", {{"op", "grade"}, {"input", "bg"}, {"lift", 0.1}, {"gain", {2.0, 1.0, 1.0}}, {"gamma", 2.0}}},
      {"merged", {{"op", "shuffle"}, {"inputs", {"over", "mix", "grade"}}, {"names", {"over", "mix", "grade"}},
                  {"channels", {"over.R", "over.A", "mix.R", "grade.R", "grade.G", "alpha=grade.A"}}}},
      {"out", {{"op", "write"}, {"input", "merged"}, {"file", "m.exr"}}}});
  const Image m = readExr(dir + "/out/m.exr");
  EXPECT_FLOAT_EQ(at(m, "over.R", 3, 2), 0.2f + 1.0f * 0.75f);
  EXPECT_FLOAT_EQ(at(m, "over.A", 3, 2), 0.25f + 1.0f * 0.75f);
  EXPECT_FLOAT_EQ(at(m, "mix.R", 3, 2), 0.2f * 0.75f + 1.0f * 0.25f);
  EXPECT_FLOAT_EQ(at(m, "grade.R", 3, 2), std::pow(1.0f * (2.0f - 0.1f) + 0.1f, 0.5f));
  EXPECT_FLOAT_EQ(at(m, "grade.G", 3, 2), std::pow(0.5f * 0.9f + 0.1f, 0.5f));
  EXPECT_FLOAT_EQ(at(m, "alpha", 3, 2), 1.0f) << "grade leaves alpha alone";
  EXPECT_EQ(m.channels().size(), 6u);
  EXPECT_EQ(r.result.node("bg").computes, 1);
}

// mix by its factor alone (no mask) and clamp above its maximum: paths no other test took, where
// the factor's two sides swapped and a value above the maximum clamped to the minimum passed
// every test before (the campaign's rows 50 and 53).
TEST(GraphPixelOps, MixByAFactorAloneAndClampAboveTheMaximum) {
  const std::string dir = scratchDir();
  runGraph(dir, {{"a", {{"op", "constant"}, {"width", 4}, {"height", 4}, {"value", {1.0, 0.0, 2.0}}}},
                 {"b", {{"op", "constant"}, {"like", "a"}, {"value", {0.0, 1.0, -2.0}}}},
                 {"mix", {{"op", "mix"}, {"a", "a"}, {"b", "b"}, {"factor", 0.25}}},
                 {"clamp", {{"op", "clamp"}, {"input", "a"}, {"min", 0.5}, {"max", 1.5}}},
                 {"m", {{"op", "write"}, {"input", "mix"}, {"file", "mix.exr"}}},
                 {"c", {{"op", "write"}, {"input", "clamp"}, {"file", "clamp.exr"}}}});
  const Image mix = readExr(dir + "/out/mix.exr"), clamp = readExr(dir + "/out/clamp.exr");
  EXPECT_FLOAT_EQ(at(mix, "R", 1, 1), 0.75f);   // a (1 - t) + b t
  EXPECT_FLOAT_EQ(at(mix, "G", 1, 1), 0.25f);
  EXPECT_FLOAT_EQ(at(mix, "B", 1, 1), 1.0f);
  EXPECT_FLOAT_EQ(at(clamp, "R", 1, 1), 1.0f);  // within
  EXPECT_FLOAT_EQ(at(clamp, "G", 1, 1), 0.5f);  // below the minimum
  EXPECT_FLOAT_EQ(at(clamp, "B", 1, 1), 1.5f);  // above the maximum
}

TEST(GraphPixelOps, ColorspaceMatchesOpenColorIO) {
  const std::string dir = scratchDir();
  runGraph(dir, {{"c", {{"op", "constant"}, {"width", 4}, {"height", 4}, {"value", {0.18, 0.5, 1.0}}}},
                 {"srgb", {{"op", "colorspace"}, {"input", "c"}, {"from", "linear"}, {"to", "sRGB"}}},
                 {"out", {{"op", "write"}, {"input", "srgb"}, {"file", "s.exr"}}}});
  const Image s = readExr(dir + "/out/s.exr");
  // The sRGB encoding of 0.18 is about 0.4614; 1.0 stays 1.0.
  EXPECT_NEAR(at(s, "R", 1, 1), 0.4614f, 2e-3);
  EXPECT_NEAR(at(s, "B", 1, 1), 1.0f, 1e-4);
}

TEST(GraphPixelOps, DivideIsZeroWhereTheDenominatorIsZero) {
  const std::string dir = scratchDir();
  runGraph(dir, {{"a", {{"op", "constant"}, {"width", 4}, {"height", 4}, {"value", {1.0, -2.0, 0.0}}}},
                 {"zero", {{"op", "constant"}, {"like", "a"}, {"value", 0.0}}},
                 {"q", {{"op", "divide"}, {"a", "a"}, {"b", "zero"}}},
                 {"out", {{"op", "write"}, {"input", "q"}, {"file", "q.exr"}}}});
  const Image q = readExr(dir + "/out/q.exr");
  for (const char* c : {"R", "G", "B"}) EXPECT_EQ(at(q, c, 2, 2), 0.0f) << c;
}

TEST(GraphWrite, SeparateFilesPerLayerAndHalfFloat) {
  const std::string dir = scratchDir();
  const auto r = runGraph(dir, {
      {"passes", {{"op", "render"}, {"scene", lightScene("spot")}}},
      {"layers", {{"op", "write"}, {"input", "passes"}, {"file", "passes/{layer}.exr"}, {"separate", true},
                  {"layers", {"beauty", "diffuse", "N"}}, {"pixel_type", "half"}, {"compression", "piz"}}}});
  EXPECT_EQ(counter(r.result.node("layers"), "files_written"), 3);
  for (const char* l : {"beauty", "diffuse", "N"}) EXPECT_TRUE(fs::is_regular_file(dir + "/out/passes/" + std::string(l) + ".exr")) << l;
  const Image n = readExr(dir + "/out/passes/N.exr");
  EXPECT_EQ(n.channelNames(), (std::vector<std::string>{"X", "Y", "Z"}));
  EXPECT_EQ(r.result.node("passes").demanded.size(), 4u + 3u + 3u);
}

TEST(GraphRead, CyclesLayersAreFoundByTheirShortNamesAndByAliases) {
  const std::string dir = scratchDir();
  runGraph(dir, {{"c", {{"op", "read"}, {"file", sourcePath("tests/data/cycles-3.4-passes.exr")},
                        {"aliases", {{"beauty", "ViewLayer.Combined"}}}}},
                 {"out", {{"op", "write"}, {"input", "c.beauty"}, {"file", "combined.exr"}}},
                 {"col", {{"op", "write"}, {"input", "c.ViewLayer.DiffCol"}, {"file", "col.exr"}}}});
  const Image cycles = readExr(sourcePath("tests/data/cycles-3.4-passes.exr"));
  EXPECT_EQ(compareLayers(readExr(dir + "/out/combined.exr"), "", cycles, "ViewLayer.Combined").maxAbs, 0);
  EXPECT_EQ(compareLayers(readExr(dir + "/out/col.exr"), "", cycles, "ViewLayer.DiffCol").maxAbs, 0);
}

// The op API itself, through a probe op that records what its contexts told it. The graphs are
// parsed in memory against a registry of the probe and `constant`, so no built-in op has to use
// an API for it to be tested.
namespace {

struct Probed {
  std::optional<size_t> a, extra, last;
  graph::InputRange more;
  std::vector<std::string> slots;
  std::optional<double> focus;
  std::string computeError;  // when set, compute fails with it through ComputeContext::fail
};

class Probe : public graph::Op {
 public:
  explicit Probe(Probed& p) : p_(p) {}
  void configure(graph::NodeContext& ctx) override { p_.focus = ctx.optionalNumber("focus"); }
  graph::Layout layout(graph::NodeContext& ctx, const std::vector<graph::Layout>& in) override {
    p_.a = ctx.input("a");
    p_.extra = ctx.input("extra");
    p_.more = ctx.inputs("more");
    p_.last = ctx.input("last");
    p_.slots.clear();
    for (size_t k = 0; k < ctx.referenceCount(); ++k) p_.slots.push_back(ctx.inputSlot(k));
    return in[0];
  }
  Image compute(graph::ComputeContext& ctx, const std::vector<Image>&, const graph::ChannelSet&) override {
    if (!p_.computeError.empty()) ctx.fail("focus", p_.computeError);
    ctx.warn("probe warning");
    return {};
  }
  bool isSink() const override { return true; }

 private:
  Probed& p_;
};

graph::OpRegistry probeOps(Probed& p) {
  graph::OpRegistry ops;
  ops.add(*nodes::builtinOps().find("constant"));
  ops.add({"probe", "records its context",
           {{"a", graph::InputArity::One, ""},
            {"extra", graph::InputArity::Optional, ""},
            {"more", graph::InputArity::Many, ""},
            {"last", graph::InputArity::Optional, ""}},
           {{"focus", graph::ParamType::OptionalNumber, nullptr, "", {}, 0.0, 100.0}},
           [&p] { return std::make_unique<Probe>(p); }});
  return ops;
}

graph::Graph parseProbe(const graph::OpRegistry& ops, const nlohmann::json& probe) {
  nlohmann::json p = probe;
  p["op"] = "probe";
  const nlohmann::json g = {{"prism_graph", 1},
                            {"nodes", {{"c", {{"op", "constant"}, {"width", 2}, {"height", 2}}}, {"p", p}}}};
  return graph::parseGraph(g, "probe.json", ops);
}

std::string parseError(const graph::OpRegistry& ops, const nlohmann::json& probe) {
  try {
    parseProbe(ops, probe);
  } catch (const std::exception& e) {
    return e.what();
  }
  return "(no error)";
}

}  // namespace

TEST(GraphOpApi, InputsAreFoundByName) {
  Probed p;
  const auto ops = probeOps(p);
  parseProbe(ops, {{"a", "c"}, {"more", {"c", "c.beauty"}}, {"last", "c"}});
  EXPECT_EQ(p.a, std::optional<size_t>(0));
  EXPECT_EQ(p.extra, std::nullopt) << "an absent optional input has no reference";
  EXPECT_EQ(p.more.begin, 1u);
  EXPECT_EQ(p.more.size(), 2u);
  EXPECT_EQ(p.last, std::optional<size_t>(3)) << "shifted down by the absent 'extra'";
  EXPECT_EQ(p.slots, (std::vector<std::string>{"a", "more", "more", "last"}));

  parseProbe(ops, {{"a", "c"}, {"extra", "c"}, {"more", {"c"}}});
  EXPECT_EQ(p.extra, std::optional<size_t>(1));
  EXPECT_EQ(p.more.begin, 2u);
  EXPECT_EQ(p.more.size(), 1u);
  EXPECT_EQ(p.last, std::nullopt);
}

TEST(GraphOpApi, OptionalNumberIsUnsetWhenAbsentOrNull) {
  Probed p;
  const auto ops = probeOps(p);
  const nlohmann::json refs = {{"a", "c"}, {"more", {"c"}}};
  parseProbe(ops, refs);
  EXPECT_EQ(p.focus, std::nullopt);
  nlohmann::json given = refs;
  given["focus"] = 2.5;
  parseProbe(ops, given);
  EXPECT_EQ(p.focus, std::optional<double>(2.5));
  given["focus"] = nullptr;
  p.focus = 1.0;
  parseProbe(ops, given);
  EXPECT_EQ(p.focus, std::nullopt) << "null is unset, as when absent";
  // Absent and null are the same node: the same hash, so the same cached result.
  const uint64_t nullHash = parseProbe(ops, given).nodes[1].hash;
  EXPECT_EQ(parseProbe(ops, refs).nodes[1].hash, nullHash);
}

TEST(GraphOpApi, OptionalNumberIsCheckedLikeANumber) {
  Probed p;
  const auto ops = probeOps(p);
  nlohmann::json bad = {{"a", "c"}, {"more", {"c"}}, {"focus", 200}};
  EXPECT_EQ(parseError(ops, bad),
            "probe.json: node 'p': parameter 'focus': expected a number in [0, 100] or null (unset), got 200");
  bad["focus"] = "near";
  EXPECT_EQ(parseError(ops, bad),
            "probe.json: node 'p': parameter 'focus': expected a number in [0, 100] or null (unset), got \"near\"");
  const graph::ParamSpec* focus = ops.find("probe")->param("focus");
  EXPECT_FALSE(focus->required()) << "an optional number is never required";
  EXPECT_STREQ(graph::paramTypeName(focus->type), "number (optional)");
  EXPECT_TRUE(nodes::builtinOps().find("write")->param("file")->required());
}

TEST(GraphOpApi, AnOptionalNumberCannotHaveANumberDefault) {
  graph::OpRegistry ops;
  EXPECT_THROW(ops.add({"odd", "", {}, {{"x", graph::ParamType::OptionalNumber, 1.0, ""}}, [] {
                          return std::unique_ptr<graph::Op>();
                        }}),
               Error);
}

TEST(GraphOpApi, ComputeFailuresAndWarningsNameTheNode) {
  Probed p;
  const auto ops = probeOps(p);
  graph::Graph g = parseProbe(ops, {{"a", "c"}, {"more", {"c"}}});
  testing::internal::CaptureStderr();
  graph::run(g);
  EXPECT_EQ(testing::internal::GetCapturedStderr(), "prism: warning: node 'p': probe warning\n");
  p.computeError = "the inputs carry no camera";
  try {
    graph::run(g);
    ADD_FAILURE() << "compute did not fail";
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), "probe.json: node 'p': parameter 'focus': the inputs carry no camera");
  }
}

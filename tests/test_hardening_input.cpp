// Bad input found by the hardening campaign (issue 15): each is refused with exit status 2 and a
// message naming the file and the JSON path (or the node and parameter), nothing is written, and
// nothing crashes, hangs or reads out of bounds on the way.
#include "core/error.h"
#include "core/image_io.h"
#include "core/json_reader.h"
#include "tests/support.h"

#include <gtest/gtest.h>

#include <filesystem>

namespace fs = std::filesystem;
using namespace prism;
using nlohmann::json;

namespace {

// Long enough for every refusal here, short enough that a hang (reading /dev/zero) fails the test.
constexpr int kTimeout = 60;

json goodScene() {
  return {{"prism_scene", 1},
          {"camera", {{"from", {0, 1, 5}}, {"to", {0, 0.5, 0}}, {"resolution", {16, 12}}}},
          {"materials", {{"m", {{"model", "plastic"}}}}},
          {"lights", {{{"type", "point"}, {"name", "key"}, {"from", {2, 3, 3}}, {"intensity", 10}}}},
          {"objects", {{{"type", "sphere"}, {"center", {0, 0.5, 0}}, {"radius", 0.5}, {"material", "m"}},
                       {{"type", "plane"}, {"material", "m"}}}}};
}

// Renders `sceneText` from `dir`/`name`.json; returns the run and the output it must not write.
struct SceneRun {
  test::CommandResult result;
  std::string scene, output;
};

SceneRun renderText(const std::string& dir, const std::string& name, const std::string& sceneText,
               const std::string& extra = "") {
  SceneRun r;
  r.scene = dir + "/" + name + ".json";
  r.output = dir + "/" + name + ".exr";
  test::writeText(r.scene, sceneText);
  r.result = test::runPrism("render " + r.scene + " -o " + r.output + " -q " + extra, kTimeout);
  return r;
}

SceneRun render(const std::string& dir, const std::string& name, const std::function<void(json&)>& edit) {
  json s = goodScene();
  edit(s);
  return renderText(dir, name, s.dump(2));
}

void expectRefused(const SceneRun& r, const std::vector<std::string>& words) {
  EXPECT_EQ(r.result.status, 2) << r.scene << ": " << r.result.output;
  EXPECT_NE(r.result.output.find("prism: error: " + r.scene + ": "), std::string::npos) << r.result.output;
  for (const auto& w : words) EXPECT_NE(r.result.output.find(w), std::string::npos) << w << " in " << r.result.output;
  EXPECT_EQ(r.result.output.find("unexpected error"), std::string::npos) << r.result.output;
  EXPECT_FALSE(fs::exists(r.output)) << r.scene;
}

// A graph of `nodes` with a write node, run with its outputs in `dir`/out.
struct GraphRun {
  test::CommandResult result;
  std::string file;
};

GraphRun runGraphText(const std::string& dir, const std::string& text) {
  GraphRun g{{}, dir + "/graph.json"};
  test::writeText(g.file, text);
  g.result = test::runPrism("run " + g.file + " --out-dir " + dir + "/out -q", kTimeout);
  return g;
}

std::string deepArray(size_t levels) { return std::string(levels, '[') + std::string(levels, ']'); }

}  // namespace
TEST(HardeningJson, DeepNestingIsRefusedAtTheDepthLimit) {
  const std::string dir = test::scratchDir();
  const std::string deep = deepArray(100000);
  const std::string limit = "nested at most " + std::to_string(kMaxJsonDepth) + " levels deep";
  for (const std::string key : {"radius", "Cs", "comment"}) {
    json s = goodScene();
    if (key == "radius") s["objects"][0]["radius"] = "DEEP";
    if (key == "Cs") s["materials"]["m"]["Cs"] = "DEEP";
    if (key == "comment") s["comment"] = "DEEP";
    std::string text = s.dump();
    text.replace(text.find("\"DEEP\""), 6, deep);
    const SceneRun r = renderText(dir, key, text);
    expectRefused(r, {limit});
    EXPECT_LT(r.result.output.size(), 1000u) << key;
  }
  const SceneRun top = renderText(dir, "top", deep);
  expectRefused(top, {"$[0][0][0]", limit});
  EXPECT_LT(top.result.output.size(), 1000u);
  // Graphs are read by the same reader.
  std::string graph = json{{"prism_graph", 1},
                           {"nodes",
                            {{"c", {{"op", "constant"}, {"width", 4}, {"height", 4}}},
                             {"w", {{"op", "write"}, {"input", "c"}, {"file", "c.exr"}, {"layers", "DEEP"}}}}}}
                          .dump();
  graph.replace(graph.find("\"DEEP\""), 6, deep);
  const GraphRun g = runGraphText(dir, graph);
  EXPECT_EQ(g.result.status, 2) << g.result.output;
  EXPECT_NE(g.result.output.find(g.file + ": $.nodes.w.layers"), std::string::npos) << g.result.output;
  EXPECT_NE(g.result.output.find(limit), std::string::npos) << g.result.output;
  EXPECT_FALSE(fs::exists(dir + "/out"));
}

TEST(HardeningJson, DescribeJsonReadsNoMoreThanItPrints) {
  json deep = json::array();
  for (int i = 0; i < 100000; ++i) {
    json outer = json::array();
    outer.push_back(std::move(deep));
    deep = std::move(outer);
  }
  const std::string text = describeJson(deep);
  EXPECT_LE(text.size(), 60u);
  EXPECT_EQ(text.substr(0, 4), "[[[[");
  EXPECT_EQ(describeJson(json{{"a", 1}, {"b", {1, 2}}}), "{\"a\":1,\"b\":[1,2]}");
  EXPECT_EQ(describeJson(json(std::string(1000000, 'x'))).size(), 60u);
}

TEST(HardeningNumbers, ValuesBeyondFloatAreRefusedNamingThePath) {
  const std::string dir = test::scratchDir();
  expectRefused(render(dir, "aperture", [](json& s) { s["camera"]["aperture"] = 1e39; }),
                {"$.camera.aperture: expected a number that fits a float", "1e+39"});
  expectRefused(render(dir, "fstop", [](json& s) { s["camera"]["fstop"] = 1e-300; }),
                {"$.camera.fstop: expected a positive number of at least"});
  expectRefused(render(dir, "light-radius",
                       [](json& s) {
                         s["lights"][0]["radius"] = 1e39;
                         s["lights"][0]["samples"] = 4;
                       }),
                {"$.lights[0].radius: expected a number that fits a float"});
  expectRefused(render(dir, "from", [](json& s) { s["camera"]["from"] = {1e39, 0, 0}; }),
                {"$.camera.from: expected 3 numbers that fit a float"});
}

TEST(HardeningNumbers, IntegersAreRangeCheckedBeforeConversion) {
  const std::string dir = test::scratchDir();
  expectRefused(render(dir, "resolution", [](json& s) { s["camera"]["resolution"] = {4294967328ull, 24}; }),
                {"$.camera.resolution", "4294967328"});
  expectRefused(render(dir, "spp", [](json& s) { s["settings"] = {{"spp", 18446744073709551615ull}}; }),
                {"$.settings.spp: expected an integer in [1, 65536], got 18446744073709551615"});
  expectRefused(render(dir, "samples", [](json& s) { s["lights"][0]["samples"] = 4294967297ll; }),
                {"$.lights[0].samples", "got 4294967297"});
  expectRefused(render(dir, "negative", [](json& s) { s["settings"] = {{"reflection_depth", -4294967295ll}}; }),
                {"$.settings.reflection_depth", "got -4294967295"});
}

TEST(HardeningJson, DuplicateKeysAreRefusedNamingTheKeyAndPath) {
  const std::string dir = test::scratchDir();
  std::string text = goodScene().dump();
  text.replace(text.find("\"radius\":0.5"), 12, "\"radius\":-1,\"radius\":0.5");
  expectRefused(renderText(dir, "radius", text), {"$.objects[0].radius: expected each key once, got \"radius\""});
  text = goodScene().dump();
  const std::string material = "\"m\":{\"model\":\"plastic\"}";
  text.replace(text.find(material), material.size(), material + ",\"m\":{\"model\":\"lambert\"}");
  expectRefused(renderText(dir, "material", text), {"$.materials.m: expected each key once"});
  // In a graph: two nodes of one name.
  const GraphRun g = runGraphText(
      dir, "{\"prism_graph\": 1, \"nodes\": {\"c\": {\"op\": \"constant\", \"width\": 4, \"height\": 4},\n"
           "  \"c\": {\"op\": \"constant\", \"width\": 8, \"height\": 8},\n"
           "  \"w\": {\"op\": \"write\", \"input\": \"c\", \"file\": \"c.exr\"}}}");
  EXPECT_EQ(g.result.status, 2) << g.result.output;
  EXPECT_NE(g.result.output.find(g.file + ": $.nodes.c: expected each key once"), std::string::npos)
      << g.result.output;
  EXPECT_FALSE(fs::exists(dir + "/out"));
}

TEST(HardeningExr, LightNamesMustFitOpenExrChannelNames) {
  const std::string dir = test::scratchDir();
  const size_t longest = kMaxExrChannelName - std::string("specular_.R").size();
  const std::string fits(longest, 'a');
  expectRefused(render(dir, "long", [&](json& s) { s["lights"][0]["name"] = fits + "a"; }),
                {"$.lights[0].name: expected a name of at most " + std::to_string(longest)});
  const SceneRun ok = render(dir, "longest", [&](json& s) { s["lights"][0]["name"] = fits; });
  ASSERT_EQ(ok.result.status, 0) << ok.result.output;
  const Image image = readExr(ok.output);
  for (const char* pass : {"diffuse_", "specular_"})
    for (const char* c : {".R", ".G", ".B"}) EXPECT_TRUE(image.find(pass + fits + c)) << pass << c;
}

TEST(HardeningExr, WriterRefusesChannelNamesOpenExrWouldCut) {
  const std::string dir = test::scratchDir();
  Image image(2, 2);
  const std::string layer(kMaxExrChannelName, 'x');
  image.addChannel(layer + ".R", std::vector<float>(4, 1.0f));
  image.addChannel(layer + ".G", std::vector<float>(4, 1.0f));
  try {
    writeExr(image, dir + "/cut.exr");
    FAIL() << "wrote channels OpenEXR cuts to one name";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(dir + "/cut.exr: "), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("at most 255"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(dir + "/cut.exr"));
  for (auto& e : fs::directory_iterator(dir)) ADD_FAILURE() << "left behind: " << e.path();
}

TEST(HardeningJson, ParseErrorsNameTheFileLineAndColumn) {
  const std::string dir = test::scratchDir();
  std::string text = goodScene().dump(2);
  text.replace(text.find("\"radius\": 0.5"), 13, "\"radius\": 1e999");
  const SceneRun overflow = renderText(dir, "overflow", text);
  expectRefused(overflow, {"not valid JSON: line ", "number overflow parsing '1e999'"});
  const SceneRun syntax = renderText(dir, "syntax", "{\n  \"a\": [1,,2]\n}");
  expectRefused(syntax, {"not valid JSON: line 2, column 11: "});
}

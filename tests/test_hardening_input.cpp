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

const std::string kObjHeader = "# three vertices, one texture coordinate, one normal\n"
                               "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\n"
                               "f 1 2 3\n";  // line 7: fine

// A scene of one mesh, `obj` beside it.
SceneRun renderObj(const std::string& dir, const std::string& name, const std::string& obj) {
  test::writeText(dir + "/" + name + ".obj", obj);
  return render(dir, name, [&](json& s) {
    s["objects"] = {{{"type", "mesh"}, {"file", name + ".obj"}, {"material", "m"}}};
  });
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

// Case 1: tinyobjloader leaves face indices unchecked.
TEST(HardeningObj, FaceIndicesOutOfRangeAreRefusedNamingTheLine) {
  const std::string dir = test::scratchDir();
  const std::vector<std::pair<std::string, std::string>> faces = {
      {"huge", "f 1 2 1000000000"},          // idx*3 overflowed an int: SIGSEGV
      {"normal", "f 1//1 2//1 3//99999"},     // normal index
      {"texcoord", "f 1/1 2/1 3/99999"},      // texture coordinate index
      {"negative", "f -1 -2 -100"},           // counts back past the first vertex
      {"one-past", "f 1 2 4"},                // read past the end, exit 0
      {"overflow", "f 1 2 99999999999999999999"},
  };
  for (const auto& [name, face] : faces) {
    const SceneRun r = renderObj(dir, name, kObjHeader + face + "\n");
    expectRefused(r, {"$.objects[0].file", name + ".obj, line 8: index out of range"});
  }
  // A negative index refers back from the line it is on, not from the end of the file.
  const SceneRun late = renderObj(dir, "late", "v 0 0 0\nv 1 0 0\nf -1 -2 -3\nv 0 1 0\n");
  expectRefused(late, {"late.obj, line 3: index out of range"});
}

TEST(HardeningObj, IndicesWithinRangeStillLoad) {
  const std::string dir = test::scratchDir();
  // Relative, absolute, forward (a vertex defined after the face) and CRLF line ends.
  const SceneRun r = renderObj(dir, "ok", "v 0 0 0\r\nv 1 0 0\r\nvt 0 0\r\nvn 0 0 1\r\nf -2/1/1 -1/1/1 3/-1/-1\r\nv 0 1 0\r\n");
  EXPECT_EQ(r.result.status, 0) << r.result.output;
}

// Case 2: 100k levels of nesting overflowed the stack where a message dumped the value.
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

// Case 3: values that fit a double but not a float reached Embree as Inf and aborted it.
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

TEST(HardeningNumbers, DerivedQuantitiesStayWithinTheRayTracersRange) {
  const std::string dir = test::scratchDir();
  // fstop 1e-37 is a float, but the lens radius it gives (1.6e35) puts ray origins out of range.
  expectRefused(render(dir, "fstop", [](json& s) { s["camera"]["fstop"] = 1e-37; }), {"$.camera.fstop", "lens radius"});
  // With fov 0.001 degrees the focal length is 1.4 km: fstop 2e-38 overflows the radius itself.
  expectRefused(render(dir, "fstop-fov",
                       [](json& s) {
                         s["camera"]["fstop"] = 2e-38;
                         s["camera"]["fov"] = 1e-3;
                       }),
                {"$.camera.fstop", "lens radius"});
  expectRefused(render(dir, "aperture", [](json& s) { s["camera"]["aperture"] = 1e30; }), {"$.camera.aperture", "within +-1e18"});
  expectRefused(render(dir, "from", [](json& s) { s["camera"]["from"] = {1e30, 0, 0}; }), {"$.camera.from", "1e+30"});
  expectRefused(render(dir, "light-from", [](json& s) { s["lights"][0]["from"] = {0, -1e19, 0}; }),
                {"$.lights[0].from", "within +-1e18"});
  expectRefused(render(dir, "light-radius",
                       [](json& s) {
                         s["lights"][0]["radius"] = 1e30;
                         s["lights"][0]["samples"] = 4;
                       }),
                {"$.lights[0].radius", "at most 1e18"});
}

// Case 4: oversized or degenerate geometry was dropped by Embree and the render exited 0.
TEST(HardeningGeometry, OversizedOrSingularObjectsAreRefusedNamingTheObject) {
  const std::string dir = test::scratchDir();
  const std::vector<std::tuple<std::string, std::function<void(json&)>, std::string>> cases = {
      {"sphere-1e308", [](json& s) { s["objects"][0]["radius"] = 1e308; }, "$.objects[0].radius"},
      {"sphere-1e30", [](json& s) { s["objects"][0]["radius"] = 1e30; }, "$.objects[0]: expected an object within"},
      {"scale-1e39", [](json& s) { s["objects"][0]["transform"] = {{"scale", 1e39}}; }, "$.objects[0].transform.scale"},
      {"scale-1e30", [](json& s) { s["objects"][1]["transform"] = {{"scale", 1e30}}; },
       "$.objects[1].transform: expected a transform float math can invert"},
      {"scaled-out", [](json& s) {
         s["objects"][1]["size"] = 1e10;
         s["objects"][1]["transform"] = {{"scale", 1e10}};
       }, "$.objects[1]: expected an object within"},
      {"zero-matrix", [](json& s) { s["objects"][1]["transform"] = {{"matrix", std::vector<int>(16, 0)}}; },
       "$.objects[1].transform: expected an invertible transform"},
      {"zero-matrix-sphere", [](json& s) { s["objects"][0]["transform"] = {{"matrix", std::vector<int>(16, 0)}}; },
       "$.objects[0].transform: expected an invertible transform"},
      {"plane-1e39", [](json& s) { s["objects"][1]["size"] = 1e39; }, "$.objects[1].size"},
      {"plane-pair-1e39", [](json& s) { s["objects"][1]["size"] = {1e39, 1}; }, "$.objects[1].size"},
      {"plane-1e30", [](json& s) { s["objects"][1]["size"] = 1e30; }, "$.objects[1]: expected an object within"},
      {"box-translate", [](json& s) {
         s["objects"][1] = {{"type", "box"}, {"material", "m"}, {"transform", {{"translate", {0, 3e38, 0}}}}};
       }, "$.objects[1].transform.translate: expected 3 numbers within +-1e18"},
  };
  for (const auto& [name, edit, path] : cases) expectRefused(render(dir, name, edit), {path});
  // An OBJ's own coordinates (1e30 fits a float: it got into Embree and vanished).
  expectRefused(renderObj(dir, "far", "v 0 0 0\nv 1e30 0 0\nv 0 1 0\nf 1 2 3\n"), {"$.objects[0]: expected an object within"});
}

// Case 6: integers wrapped in conversion.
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

// Case 7: a key given twice was accepted, the last one winning.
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

// Case 8: OpenEXR cut long channel names, merging a light's R, G and B into one channel.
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

// Case 17: a device given as an input was read forever.
TEST(HardeningFiles, NonRegularInputFilesAreRefused) {
  const std::string dir = test::scratchDir();
  expectRefused(render(dir, "obj",
                       [](json& s) { s["objects"][1] = {{"type", "mesh"}, {"file", "/dev/zero"}, {"material", "m"}}; }),
                {"$.objects[1].file", "/dev/zero", "not a regular file"});
  expectRefused(render(dir, "texture", [](json& s) { s["materials"]["m"]["texture"] = "/dev/zero"; }),
                {"$.materials.m.texture", "/dev/zero", "not a regular file"});
  auto scene = test::runPrism("render /dev/zero -o " + dir + "/zero.exr -q", kTimeout);
  EXPECT_EQ(scene.status, 2) << scene.output;
  EXPECT_NE(scene.output.find("/dev/zero: not a regular file"), std::string::npos) << scene.output;
  auto graph = test::runPrism("run /dev/zero --out-dir " + dir + "/out -q", kTimeout);
  EXPECT_EQ(graph.status, 2) << graph.output;
  EXPECT_NE(graph.output.find("/dev/zero: not a regular file"), std::string::npos) << graph.output;
  auto folder = test::runPrism("render " + dir + " -o " + dir + "/folder.exr -q", kTimeout);
  EXPECT_EQ(folder.status, 2) << folder.output;
  EXPECT_NE(folder.output.find(dir + ": not a regular file (a directory)"), std::string::npos) << folder.output;
}

// Case 18: parse errors named no file (out_of_range.406 carries no position either).
TEST(HardeningJson, ParseErrorsNameTheFileLineAndColumn) {
  const std::string dir = test::scratchDir();
  std::string text = goodScene().dump(2);
  text.replace(text.find("\"radius\": 0.5"), 13, "\"radius\": 1e999");
  const SceneRun overflow = renderText(dir, "overflow", text);
  expectRefused(overflow, {"not valid JSON: line ", "number overflow parsing '1e999'"});
  const SceneRun syntax = renderText(dir, "syntax", "{\n  \"a\": [1,,2]\n}");
  expectRefused(syntax, {"not valid JSON: line 2, column 11: "});
}

// Case 19's clipping is for echoed input, not for the file a message must name: under a deep
// folder a missing OBJ's or texture's path is longer than kMaxEchoedInput and must stay whole.
TEST(HardeningJson, MessagesNameAMissingFileWholeUnderADeepFolder) {
  const std::string dir = test::scratchDir() + "/" + std::string(120, 'd');
  fs::create_directories(dir);
  const SceneRun obj = render(dir, "obj", [](json& s) {
    s["objects"][1] = {{"type", "mesh"}, {"file", "missing-mesh.obj"}, {"material", "m"}};
  });
  expectRefused(obj, {dir + "/missing-mesh.obj: no such file"});
  const SceneRun texture = render(dir, "texture", [](json& s) { s["materials"]["m"]["texture"] = "missing-tex.png"; });
  expectRefused(texture, {dir + "/missing-tex.png: no such file"});
}

// Case 19: input was echoed in full.
TEST(HardeningJson, MessagesEchoAtMostAHundredCharactersOfInput) {
  const std::string dir = test::scratchDir();
  const std::string huge(10 << 20, 'k');
  const std::vector<std::pair<std::string, std::function<void(json&)>>> cases = {
      {"key", [&](json& s) { s["objects"][0][huge] = 1; }},
      {"choice", [&](json& s) { s["lights"][0]["type"] = huge; }},
      {"material", [&](json& s) { s["objects"][0]["material"] = huge; }},
      {"light-name", [&](json& s) { s["lights"][0]["name"] = huge; }},
      {"value", [&](json& s) { s["objects"][0]["radius"] = huge; }},
      {"material-key", [&](json& s) { s["materials"][huge] = {{"model", "velvet"}}; }},
      {"obj", [&](json& s) { s["objects"][1] = {{"type", "mesh"}, {"file", huge}, {"material", "m"}}; }},
  };
  for (const auto& [name, edit] : cases) {
    const SceneRun r = render(dir, name, edit);
    expectRefused(r, {});
    EXPECT_LT(r.result.output.size(), r.scene.size() + 400) << name << ": " << r.result.output.substr(0, 400);
  }
  const SceneRun unterminated = renderText(dir, "unterminated", "{\"comment\": \"" + huge);
  expectRefused(unterminated, {"not valid JSON"});
  EXPECT_LT(unterminated.result.output.size(), unterminated.scene.size() + 400);
}

// Case 20: names and sizes that were not checked.
TEST(HardeningNames, ConstantChannelsMustBeNamedOnce) {
  const std::string dir = test::scratchDir();
  for (const json& channels : {json{"R", "R"}, json{""}, json{"R", "layer."}}) {
    const GraphRun g = runGraphText(
        dir, json{{"prism_graph", 1},
                  {"nodes",
                   {{"c", {{"op", "constant"}, {"width", 4}, {"height", 4}, {"channels", channels}}},
                    {"w", {{"op", "write"}, {"input", "c"}, {"file", "c.exr"}}}}}}
                 .dump());
    EXPECT_EQ(g.result.status, 2) << g.result.output;
    EXPECT_NE(g.result.output.find(g.file + ": node 'c': parameter 'channels': expected"), std::string::npos)
        << channels << ": " << g.result.output;
    EXPECT_FALSE(fs::exists(dir + "/out"));
  }
}

TEST(HardeningNames, RenderSizeMustBeWidthXHeightAndNothingElse) {
  const std::string dir = test::scratchDir();
  test::writeText(dir + "/scene.json", goodScene().dump());
  for (const std::string size : {"64x48junk", "64x", "x48", "0x48", "64x-48", "99999999999x48", "40000x2", "64 x48"}) {
    auto r = test::runPrism("render " + dir + "/scene.json -o " + dir + "/out.exr -q --size '" + size + "'", kTimeout);
    EXPECT_EQ(r.status, 2) << size << ": " << r.output;
    EXPECT_NE(r.output.find("--size: expected WIDTHxHEIGHT"), std::string::npos) << size << ": " << r.output;
    EXPECT_FALSE(fs::exists(dir + "/out.exr")) << size;
  }
  auto ok = test::runPrism("render " + dir + "/scene.json -o " + dir + "/out.exr -q --size 8X6", kTimeout);
  ASSERT_EQ(ok.status, 0) << ok.output;
  EXPECT_EQ(readExr(dir + "/out.exr").width(), 8);
}

// Bad graphs: each is refused before anything runs, with a message naming the node and the
// parameter, a non-zero exit, and nothing written.
#include "core/image_io.h"
#include "tests/support.h"

#include <gtest/gtest.h>

#include <filesystem>

namespace fs = std::filesystem;
using namespace prism;
using namespace prism::test;

namespace {

std::string scene() { return sourcePath("tests/data/light_point.json"); }

// Runs `nodes` as a graph; the graph always has a valid write node first so "nothing written" is
// a real check: a run that did not validate everything up front would write it.
CommandResult runBad(const std::string& dir, nlohmann::json nodes, const std::string& extra = "") {
  nodes["early"] = {{"op", "write"}, {"input", "early_src"}, {"file", "early.exr"}};
  nodes["early_src"] = {{"op", "constant"}, {"width", 4}, {"height", 4}};
  const std::string file = dir + "/bad.json";
  writeText(file, nlohmann::json{{"prism_graph", 1}, {"nodes", nodes}}.dump(2));
  return runPrism("run " + file + " --out-dir " + dir + "/out -q " + extra);
}

void expectRefused(const std::string& dir, const CommandResult& r, const std::string& node, const std::string& param,
                   const std::string& detail) {
  EXPECT_NE(r.status, 0) << r.output;
  // `param` may carry its own index and reference: "inputs'[1] ('big')".
  const std::string named = "parameter '" + param + (param.find('\'') == std::string::npos ? "'" : "");
  EXPECT_NE(r.output.find("bad.json: node '" + node + "': " + named), std::string::npos) << r.output;
  EXPECT_NE(r.output.find(detail), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(dir + "/out")) << "something was written: " << r.output;
}

const nlohmann::json kRender = {{"op", "render"}, {"scene", scene()}};

}  // namespace

TEST(GraphErrors, UnknownOp) {
  const auto dir = scratchDir();
  expectRefused(dir, runBad(dir, {{"x", {{"op", "sharpen"}}}}), "x", "op", "unknown op 'sharpen' (known: read, write");
}

TEST(GraphErrors, UnknownParameter) {
  const auto dir = scratchDir();
  expectRefused(dir,
                runBad(dir, {{"g", {{"op", "grade"}, {"input", "early_src"}, {"gian", 2}}},
                             {"w", {{"op", "write"}, {"input", "g"}, {"file", "g.exr"}}}}),
                "g", "gian", "unknown parameter of op 'grade' (it has: input, lift, gain, gamma, offset)");
}

TEST(GraphErrors, MissingInput) {
  const auto dir = scratchDir();
  expectRefused(dir, runBad(dir, {{"m", {{"op", "multiply"}, {"a", "early_src"}}}}), "m", "b", "missing input");
}

TEST(GraphErrors, MissingRequiredParameter) {
  const auto dir = scratchDir();
  expectRefused(dir, runBad(dir, {{"w", {{"op", "write"}, {"input", "early_src"}}}}), "w", "file", "missing (required");
}

TEST(GraphErrors, DanglingNodeReference) {
  const auto dir = scratchDir();
  expectRefused(dir, runBad(dir, {{"sum", {{"op", "add"}, {"inputs", {"early_src", "nope.diffuse"}}}}}), "sum",
                "inputs'[1]", "'nope.diffuse': no node 'nope'");
}

TEST(GraphErrors, DanglingLayerReference) {
  const auto dir = scratchDir();
  expectRefused(dir,
                runBad(dir, {{"passes", kRender},
                             {"sum", {{"op", "add"}, {"inputs", {"passes.diffuse", "passes.difuse"}}}}}),
                "sum", "inputs'[1] ('passes.difuse')", "node 'passes' has no layer 'difuse' (it has: beauty, ambient");
}

TEST(GraphErrors, WrongTypes) {
  const auto dir = scratchDir();
  expectRefused(dir, runBad(dir, {{"g", {{"op", "grade"}, {"input", "early_src"}, {"gain", "bright"}}}}), "g", "gain",
                "expected a colour: [r, g, b] or one number, got \"bright\"");
  expectRefused(dir, runBad(dir, {{"m", {{"op", "mix"}, {"a", "early_src"}, {"b", "early_src"}, {"factor", 2}}}}), "m",
                "factor", "expected a number in [0, 1], got 2");
  expectRefused(dir, runBad(dir, {{"w", {{"op", "write"}, {"input", "early_src"}, {"file", "x.exr"}, {"compression", "lzw"}}}}),
                "w", "compression", "expected one of none, rle");
  expectRefused(dir, runBad(dir, {{"s", {{"op", "add"}, {"inputs", "early_src"}}}}), "s", "inputs",
                "expected an array of one or more references");
  expectRefused(dir, runBad(dir, {{"r", {{"op", "render"}, {"scene", scene()}, {"spp", 1.5}}}}), "r", "spp",
                "expected an integer");
}

TEST(GraphErrors, Cycle) {
  const auto dir = scratchDir();
  expectRefused(dir,
                runBad(dir, {{"a", {{"op", "add"}, {"inputs", {"early_src", "b"}}}},
                             {"b", {{"op", "grade"}, {"input", "a"}}},
                             {"w", {{"op", "write"}, {"input", "b"}, {"file", "w.exr"}}}}),
                "b", "input", "'a' makes a cycle: a -> b -> a");
}

TEST(GraphErrors, DifferentFramesAreNotCropped) {
  const auto dir = scratchDir();
  const auto r = runBad(dir, {{"big", {{"op", "constant"}, {"width", 8}, {"height", 4}}},
                              {"sum", {{"op", "add"}, {"inputs", {"early_src", "big"}}}}});
  expectRefused(dir, r, "sum", "inputs'[1] ('big')",
                "has display window 8x4 at (0, 0) but parameter 'inputs'[0] ('early_src') has display window 4x4 at "
                "(0, 0); inputs must have the same display window");
  EXPECT_EQ(r.status, 2) << r.output;
}

TEST(GraphErrors, DifferentChannelsSayWhich) {
  const auto dir = scratchDir();
  expectRefused(dir, runBad(dir, {{"passes", kRender}, {"m", {{"op", "multiply"}, {"a", "passes.diffuse"}, {"b", "passes.N"}}}}),
                "m", "b", "has channels X Y Z but parameter 'a' ('passes.diffuse') has R G B");
}

TEST(GraphErrors, MissingInputFile) {
  const auto dir = scratchDir();
  expectRefused(dir, runBad(dir, {{"r", {{"op", "read"}, {"file", "missing.exr"}}}}), "r", "file",
                "no such file: " + dir + "/missing.exr");
}

TEST(GraphErrors, UnknownColourSpace) {
  const auto dir = scratchDir();
  expectRefused(dir, runBad(dir, {{"c", {{"op", "colorspace"}, {"input", "early_src"}, {"from", "linear"}, {"to", "sRBG"}}}}),
                "c", "to", "colour space 'sRBG' is not in");
}

TEST(GraphErrors, OutputWouldOverwriteAnInput) {
  const auto dir = scratchDir();
  const std::string input = dir + "/in.exr";
  fs::copy_file(sourcePath("tests/data/cycles-3.4-passes.exr"), input);
  const auto before = fs::file_size(input);
  expectRefused(dir,
                runBad(dir, {{"r", {{"op", "read"}, {"file", input}}},
                             {"w", {{"op", "write"}, {"input", "r"}, {"file", input}}}}),
                "w", "file", "is an input of node 'r'; refusing to overwrite it");
  EXPECT_EQ(fs::file_size(input), before);
}

TEST(GraphErrors, SetNamesAnUnknownNodeOrParameter) {
  const auto dir = scratchDir();
  auto r = runBad(dir, {}, "--set nope.gain=2");
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.output.find("--set 'nope.gain=2': no node 'nope'"), std::string::npos) << r.output;
  expectRefused(dir, runBad(dir, {}, "--set early_src.gain=2"), "early_src", "gain", "unknown parameter of op 'constant'");
}

TEST(GraphErrors, FailedRunLeavesEarlierOutputsIntact) {
  const auto dir = scratchDir();
  const std::string file = dir + "/good.json";
  writeText(file, nlohmann::json{{"prism_graph", 1},
                                 {"nodes", {{"c", {{"op", "constant"}, {"width", 4}, {"height", 4}, {"value", 0.25}}},
                                            {"w", {{"op", "write"}, {"input", "c"}, {"file", "c.exr"}}}}}}
                      .dump());
  ASSERT_EQ(runPrism("run " + file + " --out-dir " + dir + "/out -q").status, 0);
  const auto r = runPrism("run " + file + " --out-dir " + dir + "/out -q --set c.value='[1,2]'");
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.output.find("node 'c': parameter 'value'"), std::string::npos) << r.output;
  EXPECT_FLOAT_EQ(at(readExr(dir + "/out/c.exr"), "G", 1, 1), 0.25f);
}

TEST(GraphErrors, FormatVersionIsChecked) {
  const auto dir = scratchDir();
  writeText(dir + "/v.json", R"({"prism_graph": 2, "nodes": {}})");
  const auto r = runPrism("run " + dir + "/v.json");
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.output.find("expected format version 1, got 2"), std::string::npos) << r.output;
}

TEST(GraphWarnings, NonFiniteValuesAreReportedWithACount) {
  const auto dir = scratchDir();
  Image img(4, 4);
  std::vector<float> r(16, 1.0f);
  r[3] = NAN;
  r[7] = INFINITY;
  img.addChannel("R", r);
  writeExr(img, dir + "/nan.exr");
  writeText(dir + "/g.json", nlohmann::json{{"prism_graph", 1},
                                            {"nodes", {{"r", {{"op", "read"}, {"file", "nan.exr"}}},
                                                       {"w", {{"op", "write"}, {"input", "r"}, {"file", "o.exr"}}}}}}
                                 .dump());
  const auto res = runPrism("run " + dir + "/g.json --out-dir " + dir + "/out -q");
  EXPECT_EQ(res.status, 0) << res.output;
  EXPECT_NE(res.output.find("node 'r': channel R has 2 NaN/Inf values"), std::string::npos) << res.output;
}

// One spelling, "color", in every key; "colour" is refused with the spelling prism reads.
TEST(GraphErrors, ColourIsRefusedSuggestingColor) {
  const auto dir = scratchDir();
  expectRefused(dir,
                runBad(dir, {{"f", {{"op", "fresnel_mix"}, {"a", "early_src"}, {"b", "early_src"}, {"N", "early_src"},
                                    {"P", "early_src"}, {"colour", {1, 0.5, 0.5}}}},
                             {"w", {{"op", "write"}, {"input", "f"}, {"file", "f.exr"}}}}),
                "f", "colour", "prism spells it 'color'");
  const std::string sceneFile = dir + "/scene.json";
  nlohmann::json s = nlohmann::json::parse(readText(scene()));
  s["materials"].begin().value()["reflection"] = {{"Kr", 0.5}, {"colour", 1}};
  writeText(sceneFile, s.dump());
  const auto r = runPrism("render " + sceneFile + " -o " + dir + "/r.exr");
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("reflection.colour: unknown field; prism spells it 'color'"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(dir + "/r.exr"));
}

// The relight's bounce approximations: a cut beyond a radian, a negative one, or a resolution
// factor (the bounce's or the shadows') other than 0, 1, 2 or 4 stops the graph by name before
// anything runs.
TEST(GraphErrors, RelightBounceCutAndResolutionOutOfRange) {
  const auto dir = scratchDir();
  auto relight = [](const char* param, nlohmann::json value) {
    nlohmann::json r = {{"op", "relight"},       {"N", "passes.N"},   {"P", "passes.P"},
                        {"albedo", "passes.albedo"}, {"bounce", true},   {"material", {{"model", "lambert"}}},
                        {"lights", {{{"name", "k"}, {"type", "point"}, {"from", {0, 2, 0}}}}}};
    r[param] = value;
    return r;
  };
  for (const double cut : {1.5, -0.1})
    expectRefused(dir, runBad(dir, {{"passes", kRender}, {"relit", relight("bounce_cut", cut)}}), "relit", "bounce_cut",
                  "expected a number in [0, 1]");
  for (const int factor : {3, 8, -1})
    expectRefused(dir, runBad(dir, {{"passes", kRender}, {"relit", relight("bounce_resolution", factor)}}), "relit",
                  "bounce_resolution", factor == 3 ? "expected 1, 2 or 4" : "expected an integer in [0, 4]");
  // The shadows' resolution likewise.
  for (const int factor : {3, 8, -1})
    expectRefused(dir, runBad(dir, {{"passes", kRender}, {"relit", relight("shadow_resolution", factor)}}), "relit",
                  "shadow_resolution", factor == 3 ? "expected 1, 2 or 4" : "expected an integer in [0, 4]");
}

// Parameters read from a JSON file beside the graph, {"file": ..., "pointer": ...} (issue 27):
// the value at the pointer is the parameter's, resolved as the graph loads; a pointer that leads
// nowhere, a file outside the graph's folder (through '..' or a link) or a missing file stops the
// graph with exit 2, naming node, parameter, file and pointer, and nothing is written.
#include "core/image_io.h"
#include "tests/support.h"

#include <gtest/gtest.h>

#include <filesystem>

namespace fs = std::filesystem;
using namespace prism;
using namespace prism::test;
using nlohmann::json;

namespace {

// A graph in `dir`: a constant of `width` and `value` (pointers or plain values),
// written to c.exr after a write of another constant, so "nothing written" is a real check.
CommandResult runWithWidth(const std::string& dir, const json& width, const json& value = 0.5,
                           const std::string& graphName = "graph.json") {
  const json nodes = {{"early_src", {{"op", "constant"}, {"width", 4}, {"height", 4}}},
                      {"early", {{"op", "write"}, {"input", "early_src"}, {"file", "early.exr"}}},
                      {"c", {{"op", "constant"}, {"width", width}, {"height", 3},
                             {"value", value}}},
                      {"w", {{"op", "write"}, {"input", "c"}, {"file", "c.exr"}}}};
  writeText(dir + "/" + graphName, json{{"prism_graph", 1}, {"nodes", nodes}}.dump(2));
  return runPrism("run " + dir + "/" + graphName + " --out-dir " + dir + "/out");
}

json pointer(const std::string& file, const std::string& p) { return {{"file", file}, {"pointer", p}}; }

void expectRefused(const std::string& dir, const CommandResult& r, const std::vector<std::string>& parts) {
  EXPECT_EQ(r.status, 2) << r.output;
  for (const auto& p : parts) EXPECT_NE(r.output.find(p), std::string::npos) << p << "\n" << r.output;
  EXPECT_FALSE(fs::exists(dir + "/out")) << "something was written: " << r.output;
}

void writeValues(const std::string& dir) {
  writeText(dir + "/values.json", R"({"sizes": {"wide": 5, "list": [7, 9]}, "shot": {"a/b": [0.25, 0.5, 0.75]}})");
}

}  // namespace

TEST(GraphPointers, AParameterTakesTheValueAtAPointerIntoAFileBesideTheGraph) {
  const std::string dir = scratchDir();
  writeValues(dir);
  const CommandResult r = runWithWidth(dir, pointer("values.json", "/sizes/list/1"), pointer("values.json", "/shot/a~1b"));
  ASSERT_EQ(r.status, 0) << r.output;
  const Image c = readExr(dir + "/out/c.exr");
  EXPECT_EQ(c.width(), 9);
  EXPECT_EQ(at(c, "G", 0, 0), 0.5f);  // "/shot/a~1b": RFC 6901's escape of '/' in a key
  // A file in a folder below the graph's is beside it too.
  fs::create_directories(dir + "/sub");
  writeText(dir + "/sub/more.json", R"({"w": 6})");
  ASSERT_EQ(runWithWidth(dir, pointer("sub/more.json", "/w")).status, 0);
  EXPECT_EQ(readExr(dir + "/out/c.exr").width(), 6);
}

TEST(GraphPointers, APointerThatLeadsNowhereIsRefusedNamingNodeParameterFileAndPointer) {
  const std::string dir = scratchDir();
  writeValues(dir);
  for (const char* p : {"/sizes/narrow", "/sizes/list/2", "sizes/wide"}) {
    expectRefused(dir, runWithWidth(dir, pointer("values.json", p)),
                  {"graph.json: node 'c': parameter 'width': {\"file\": \"values.json\", \"pointer\": \"" +
                       std::string(p) + "\"}: the pointer leads nowhere in " + fs::canonical(dir).string() +
                       "/values.json"});
  }
  expectRefused(dir, runWithWidth(dir, pointer("absent.json", "/w")),
                {"node 'c': parameter 'width': {\"file\": \"absent.json\", \"pointer\": \"/w\"}: no file"});
}

TEST(GraphPointers, AFileOutsideTheGraphsFolderIsRefusedThroughDotDotOrALink) {
  const std::string root = scratchDir(), dir = root + "/graph";
  fs::create_directories(dir);
  writeValues(root);  // beside the graph's folder, not in it
  expectRefused(dir, runWithWidth(dir, pointer("../values.json", "/sizes/wide")),
                {"node 'c': parameter 'width': {\"file\": \"../values.json\"", "lies outside the graph's folder"});
  fs::create_symlink(root + "/values.json", dir + "/values.json");
  expectRefused(dir, runWithWidth(dir, pointer("values.json", "/sizes/wide")),
                {"node 'c': parameter 'width'", "lies outside the graph's folder"});
}

// Evaluation in bands of rows (docs/graph-format.md, "Bands"): every op's declared rows are
// enough, so a graph gives the same bits in bands of 1, 7 and all rows; a band's edge inside a
// filter's margin is exact; a file cut short fails by name and leaves nothing.
#include "core/image_io.h"
#include "nodes/nodes.h"
#include "tests/support.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <string>
#include <vector>

namespace fs = std::filesystem;
using nlohmann::json;
using namespace prism;
using namespace prism::test;

namespace {

std::string writeGraph(const std::string& dir, const std::string& name, const json& nodes) {
  const std::string file = dir + "/" + name + ".json";
  writeText(file, json{{"prism_graph", 1}, {"nodes", nodes}}.dump(2));
  return file;
}

// A node of one of the example graphs, its inputs left as they are there.
json exampleNode(const std::string& graph, const std::string& node) {
  return json::parse(readText(sourcePath("graphs/" + graph + ".json")))["nodes"][node];
}

std::string bytesOf(const std::string& file) {
  std::ifstream in(file, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// Every EXR a graph wrote under `out`, by name relative to it.
std::set<std::string> exrsUnder(const std::string& out) {
  std::set<std::string> files;
  for (const auto& e : fs::recursive_directory_iterator(out))
    if (e.is_regular_file() && e.path().extension() == ".exr") files.insert(fs::relative(e.path(), out).string());
  return files;
}

// Runs `graph` in bands of 1, 7 and all rows, each into its own folder, and checks the three wrote
// the same files byte for byte. Returns the --stats table of the 7-row run.
std::string expectSameBitsInEveryBanding(const std::string& dir, const std::string& graph) {
  std::string stats;
  std::set<std::string> reference;
  for (const int rows : {100000, 7, 1}) {
    const std::string out = dir + "/out_" + fs::path(graph).stem().string() + "_" + std::to_string(rows);
    const auto r = runPrism("run " + graph + " -q --stats --band-rows " + std::to_string(rows) + " --out-dir " + out);
    EXPECT_EQ(r.status, 0) << r.output;
    if (rows == 7) stats = r.output;
    const auto files = exrsUnder(out);
    if (rows == 100000) {
      reference = files;
      EXPECT_GE(files.size(), 2u);
      continue;
    }
    EXPECT_EQ(files, reference) << "bands of " << rows;
    const std::string whole = dir + "/out_" + fs::path(graph).stem().string() + "_100000";
    for (const auto& f : reference)
      EXPECT_TRUE(bytesOf(out + "/" + f) == bytesOf(whole + "/" + f)) << f << " differs in bands of " << rows << " rows";
  }
  return stats;
}

// The --stats row of `node`.
std::string statsRow(const std::string& stats, const std::string& node) {
  size_t at = 0;
  while ((at = stats.find("\n" + node + " ", at)) != std::string::npos) {
    const size_t end = stats.find('\n', at + 1);
    return stats.substr(at + 1, end - at - 1);
  }
  return {};
}

}  // namespace

// Every op in `prism nodes` runs in one of two graphs, in bands of 1, 7 and all rows, with the
// same bits written. The banded ops (read, write, the per-pixel ops, shuffle, constant,
// premultiply, blur, median) meet band edges everywhere in 1- and 7-row bands, blurs inside each
// other's margins (the margins add); whole-frame ops (relight, zdefocus, ...) run whole and are
// cut into bands for what reads them.
TEST(Bands, EveryOpGivesTheSameBitsInBandsOfOneSevenAndAllRows) {
  const std::string dir = scratchDir();
  const std::string passes = sourcePath("tests/data/cycles-set/passes.exr");
  // The example graphs read the set's passes as node "passes", as this one does.
  json cycles = {
      {"passes", {{"op", "read"}, {"file", passes}}},
      {"layers", {{"op", "shuffle"}, {"inputs", {"passes.ViewLayer.DiffDir", "passes.ViewLayer.GlossDir"}},
                  {"names", {"diff", "gloss"}}}},
      {"sum", {{"op", "add"}, {"inputs", {"passes.ViewLayer.DiffDir", "passes.ViewLayer.DiffInd", "passes.ViewLayer.GlossDir"}}}},
      {"sub", {{"op", "subtract"}, {"a", "passes.ViewLayer.Combined_key"}, {"b", "passes.ViewLayer.DiffDir"}}},
      {"mul", {{"op", "multiply"}, {"a", "passes.ViewLayer.GlossDir"}, {"b", "passes.ViewLayer.GlossCol"}}},
      {"div", {{"op", "divide"}, {"a", "passes.ViewLayer.DiffDir"}, {"b", "passes.ViewLayer.DiffCol"}}},
      {"matte", {{"op", "cryptomatte"}, {"cryptomatte", "passes.ViewLayer.CryptoObject"}, {"names", {"ball"}}}},
      {"mixed", {{"op", "mix"}, {"a", "sum"}, {"b", "mul"}, {"mask", "matte"}, {"factor", 0.75}}},
      {"graded", {{"op", "grade"}, {"input", "passes.ViewLayer.Combined"}, {"gain", 0.5}, {"offset", 0.1}}},
      {"over", {{"op", "over"}, {"a", "passes.ViewLayer.Combined"}, {"b", "graded"}}},
      {"clamped", {{"op", "clamp"}, {"input", "sum"}}},
      {"srgb", {{"op", "colorspace"}, {"input", "sum"}, {"from", "linear"}, {"to", "sRGB"}}},
      {"expr", {{"op", "expression"}, {"input", "passes"},
                {"expressions", {"R = ViewLayer.DiffDir.R * 2 + (ViewLayer.Depth.Z > 10)"}}}},
      {"blurred", {{"op", "blur"}, {"input", "sum"}, {"size", 5}}},
      {"blurred2", {{"op", "blur"}, {"input", "blurred"}, {"size", json::array({3, 9})}}},
      {"median", {{"op", "median"}, {"input", "sum"}, {"size", 3}}},
      {"fixed", {{"op", "fixnan"}, {"input", "div"}}},
      {"pre", {{"op", "premultiply"}, {"input", "passes.ViewLayer.Combined"}}},
      {"unpre", {{"op", "unpremultiply"}, {"input", "pre"}}},
      {"flat", {{"op", "constant"}, {"like", "passes.ViewLayer.Combined"}, {"value", 0.25}}},
      {"flat_sum", {{"op", "add"}, {"inputs", {"flat", "sum"}}}},
      {"cropped", {{"op", "crop"}, {"input", "sum"}, {"x", 10}, {"y", 21}, {"width", 100}, {"height", 60}}},
      {"cropped_blur", {{"op", "blur"}, {"input", "cropped"}, {"size", 4}}},
      {"reformatted", {{"op", "reformat"}, {"input", "sum"}, {"width", 96}, {"height", 64}}},
      {"moved", {{"op", "transform"}, {"input", "sum"}, {"translate", json::array({3.5, -2})}}},
      {"dof", exampleNode("cycles_dof", "dof")},
      {"reflection", exampleNode("cycles_dof", "reflection")},
      {"lightmix", exampleNode("cycles_lightmix", "mix")},
      {"relit", exampleNode("cycles_relight", "relit")},
      {"direct_diffuse", exampleNode("cycles_relight", "direct_diffuse")},
      {"direct_specular", exampleNode("cycles_relight", "direct_specular")},
      {"old_direct", exampleNode("cycles_relight", "old_direct")},
      {"relit_plus", {{"op", "add"}, {"inputs", {"relit.beauty", "sum"}}}},
  };
  // Each result to its own file; some through the writer's other paths (other compressions, half,
  // one part per layer, one file per layer).
  json withWrites = cycles;
  for (const auto& [name, node] : cycles.items())
    if (name != "passes") withWrites["w_" + name] = {{"op", "write"}, {"input", name}, {"file", name + ".exr"}};
  withWrites["w_sum_piz"] = {{"op", "write"}, {"input", "sum"}, {"file", "sum_piz.exr"}, {"compression", "piz"}};
  withWrites["w_sum_none_half"] = {
      {"op", "write"}, {"input", "sum"}, {"file", "sum_none_half.exr"}, {"compression", "none"}, {"pixel_type", "half"}};
  withWrites["w_sum_zips"] = {{"op", "write"}, {"input", "sum"}, {"file", "sum_zips.exr"}, {"compression", "zips"}};
  withWrites["w_layers_parts"] = {{"op", "write"}, {"input", "layers"}, {"file", "layers_parts.exr"}, {"parts", "per_layer"}};
  withWrites["w_layers_separate"] = {
      {"op", "write"}, {"input", "layers"}, {"file", "layer_{layer}.exr"}, {"separate", true}, {"pixel_type", "half"}};
  const std::string cyclesGraph = writeGraph(dir, "cycles", withWrites);

  // fresnel_mix and vectorblur on prism's own renders (their passes), the render node among them.
  json renders = {
      {"fres_passes", {{"op", "render"}, {"scene", sourcePath("graphs/scenes/fresnel.json")}, {"width", 48}, {"height", 36}, {"spp", 1}}},
      {"fres", {{"op", "fresnel_mix"}, {"a", "fres_passes.local"}, {"b", "fres_passes.reflected"}, {"N", "fres_passes.N"},
                {"P", "fres_passes.P"}, {"id", "fres_passes.material"}}},
      {"fres_sum", {{"op", "add"}, {"inputs", {"fres", "fres_passes.background"}}}},
      {"moving", {{"op", "render"}, {"scene", sourcePath("graphs/scenes/motion.json")}, {"width", 48}, {"height", 36}, {"spp", 1}}},
      {"vblur", {{"op", "vectorblur"}, {"image", "moving.beauty"}, {"motion", "moving.motion"}, {"depth", "moving.depth"}, {"samples", 8}}},
      {"w_fres", {{"op", "write"}, {"input", "fres_sum"}, {"file", "fres.exr"}}},
      {"w_vblur", {{"op", "write"}, {"input", "vblur"}, {"file", "vblur.exr"}}},
      {"w_beauty", {{"op", "write"}, {"input", "moving.beauty"}, {"file", "moving.exr"}}},
  };
  const std::string renderGraph = writeGraph(dir, "renders", renders);

  std::set<std::string> covered;
  for (const json* g : {&withWrites, &renders})
    for (const auto& [name, node] : g->items()) covered.insert(node["op"].get<std::string>());
  for (const auto& op : nodes::builtinOps().all())
    EXPECT_TRUE(covered.count(op.name)) << "op '" << op.name << "' is in no graph of this test";

  const std::string stats = expectSameBitsInEveryBanding(dir, cyclesGraph);
  // The 128 rows in 7-row bands are 19 bands: the clamp, the blurs and the writes ran band by band.
  // The relight ran whole, and so did what it reads (the read) and what a transform reads (the sum).
  EXPECT_NE(statsRow(stats, "clamped").find("19 bands"), std::string::npos) << stats;
  EXPECT_EQ(statsRow(stats, "sum").find(" band"), std::string::npos) << stats;
  EXPECT_NE(statsRow(stats, "w_sum").find("19 bands"), std::string::npos) << stats;
  EXPECT_NE(statsRow(stats, "blurred2").find("19 bands"), std::string::npos) << stats;
  EXPECT_EQ(statsRow(stats, "relit").find(" band"), std::string::npos) << stats;
  EXPECT_EQ(statsRow(stats, "passes").find(" band"), std::string::npos) << stats;
  expectSameBitsInEveryBanding(dir, renderGraph);

  // A file whose data window starts inside its frame (the crop written above), read in bands.
  const std::string cropped = dir + "/out_cycles_100000/cropped.exr";
  ASSERT_EQ(readImageHeader(cropped).dataWindow, (Box{10, 21, 110, 81}));
  const std::string croppedGraph =
      writeGraph(dir, "cropped", {{"in", {{"op", "read"}, {"file", cropped}}},
                                  {"b", {{"op", "blur"}, {"input", "in"}, {"size", 6}}},
                                  {"g", {{"op", "grade"}, {"input", "b"}, {"gain", 2}}},
                                  {"w", {{"op", "write"}, {"input", "g"}, {"file", "g.exr"}}},
                                  {"w_in", {{"op", "write"}, {"input", "in"}, {"file", "in.exr"}}}});
  // Its 60 rows from row 21 in bands of 7 from there: 9 bands, the read among them.
  const std::string croppedStats = expectSameBitsInEveryBanding(dir, croppedGraph);
  EXPECT_NE(statsRow(croppedStats, "in").find("9 bands"), std::string::npos) << croppedStats;
  // Read and written again in bands, the pixels are the file's (its header differs: the writing node's hash).
  const Image before = readExr(cropped), after = readExr(dir + "/out_cropped_7/in.exr");
  ASSERT_EQ(after.dataWindow(), before.dataWindow());
  ASSERT_EQ(after.channels().size(), before.channels().size());
  for (const auto& c : before.channels()) EXPECT_TRUE(*c.data == *after.channel(c.name).data) << c.name;
}

// The blur's margin: in bands the rows each side of a band are read too, so the result equals the
// whole-frame filter; with the margin taken away (bands of the blur's own rows only) it would not.
TEST(Bands, BlurAcrossBandEdgesEqualsTheWholeFrameBlur) {
  const std::string dir = scratchDir();
  const std::string passes = sourcePath("tests/data/cycles-set/passes.exr");
  const std::string graph = writeGraph(
      dir, "blur",
      {{"passes", {{"op", "read"}, {"file", passes}}},
       {"b", {{"op", "blur"}, {"input", "passes.ViewLayer.GlossDir"}, {"size", json::array({2, 11})}}},
       {"w", {{"op", "write"}, {"input", "b"}, {"file", "b.exr"}, {"compression", "none"}}}});
  const auto banded = runPrism("run " + graph + " -q --band-rows 5 --out-dir " + dir + "/banded");
  ASSERT_EQ(banded.status, 0) << banded.output;
  // The whole-frame blur, as a transform (which takes whole frames) by nothing makes it.
  const std::string whole = writeGraph(
      dir, "whole",
      {{"passes", {{"op", "read"}, {"file", passes}}},
       {"b", {{"op", "blur"}, {"input", "passes.ViewLayer.GlossDir"}, {"size", json::array({2, 11})}}},
       {"t", {{"op", "transform"}, {"input", "b"}, {"filter", "box"}}},
       {"w", {{"op", "write"}, {"input", "b"}, {"file", "b.exr"}, {"compression", "none"}}},
       {"wt", {{"op", "write"}, {"input", "t"}, {"file", "t.exr"}}}});
  const auto r = runPrism("run " + whole + " -q --stats --band-rows 5 --out-dir " + dir + "/whole");
  ASSERT_EQ(r.status, 0) << r.output;
  // The blur feeds a transform there, so it ran whole, and its write was cut from that.
  EXPECT_EQ(statsRow(r.output, "b").find("band"), std::string::npos) << r.output;
  const Image a = readExr(dir + "/banded/b.exr"), b = readExr(dir + "/whole/b.exr");
  ASSERT_EQ(a.dataWindow(), b.dataWindow());
  const auto& pa = *a.channel("R").data;
  const auto& pb = *b.channel("R").data;
  size_t differ = 0;
  for (size_t i = 0; i < pa.size(); ++i) differ += pa[i] != pb[i];
  EXPECT_EQ(differ, 0u);
  // And the blur did something across the band edges: rows 5 apart differ from the sharp pass.
  const Image sharp = readExr(passes);
  size_t blurred = 0;
  const auto& ps = *sharp.channel("ViewLayer.GlossDir.R").data;
  for (size_t i = 0; i < pa.size(); ++i) blurred += pa[i] != ps[i];
  EXPECT_GT(blurred, pa.size() / 4);
}

// A file cut part way through its chunks, read in bands: the run fails naming the file, exit 2,
// and the write it fed leaves no file and no temporary behind.
TEST(Bands, ATruncatedInputFailsByNameAndWritesNothing) {
  const std::string dir = scratchDir();
  const std::string passes = dir + "/cut.exr";
  {
    const std::string whole = bytesOf(sourcePath("tests/data/cycles-set/passes.exr"));
    std::ofstream(passes, std::ios::binary) << whole.substr(0, whole.size() * 3 / 5);
  }
  const std::string graph = writeGraph(
      dir, "cut",
      {{"passes", {{"op", "read"}, {"file", passes}}},
       {"sum", {{"op", "add"}, {"inputs", {"passes.ViewLayer.DiffDir", "passes.ViewLayer.GlossDir"}}}},
       {"w", {{"op", "write"}, {"input", "sum"}, {"file", "sum.exr"}}}});
  const auto r = runPrism("run " + graph + " -q --band-rows 16 --out-dir " + dir + "/out");
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find(passes), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(dir + "/out/sum.exr"));
  if (fs::exists(dir + "/out"))
    for (const auto& e : fs::directory_iterator(dir + "/out")) ADD_FAILURE() << "left behind: " << e.path();
}

// A data window running past the frame's top and bottom (a reformat's fill of a wider frame):
// OpenImageIO takes a filter's taps outside the data window from the frame's edge rows, which a
// band below the frame does not hold, so such a blur runs whole; in bands of 7 it equals the blur
// a transform forces whole, bit for bit (before, the rows at the bottom came out up to 0.48 dark).
TEST(Bands, ABlurOfADataWindowPastTheFrameEqualsTheWholeFrameBlur) {
  const std::string dir = scratchDir();
  const std::string passes = sourcePath("tests/data/cycles-set/passes.exr");
  const json base = {{"passes", {{"op", "read"}, {"file", passes}}},
                     {"wide", {{"op", "reformat"}, {"input", "passes.ViewLayer.Combined"}, {"width", 288},
                               {"height", 128}, {"fit", "fill"}}},
                     {"b", {{"op", "blur"}, {"input", "wide"}, {"size", json::array({3, 9})}}},
                     {"w", {{"op", "write"}, {"input", "b"}, {"file", "b.exr"}}}};
  const auto banded = runPrism("run " + writeGraph(dir, "banded", base) + " -q --stats --band-rows 7 --out-dir " +
                               dir + "/banded");
  ASSERT_EQ(banded.status, 0) << banded.output;
  EXPECT_EQ(statsRow(banded.output, "b").find(" band"), std::string::npos) << banded.output;
  json whole = base;
  whole["t"] = {{"op", "transform"}, {"input", "b"}};
  whole["wt"] = {{"op", "write"}, {"input", "t"}, {"file", "t.exr"}};
  const auto r = runPrism("run " + writeGraph(dir, "whole", whole) + " -q --band-rows 7 --out-dir " + dir + "/whole");
  ASSERT_EQ(r.status, 0) << r.output;
  const Image a = readExr(dir + "/banded/b.exr"), b = readExr(dir + "/whole/b.exr");
  ASSERT_LT(a.dataWindow().y0, 0);  // the window does run past the frame
  for (const char* c : {"R", "G", "B"}) EXPECT_TRUE(*a.channel(c).data == *b.channel(c).data) << c;
}

// A node read with a margin computes the rows round each band again for the next band; its NaN
// count is of its rows, each once: the same in bands of 1, 7 and all rows, and the count of the
// NaNs it wrote.
TEST(Bands, NanCountsAreOfEachRowOnce) {
  const std::string dir = scratchDir();
  const std::string graph = writeGraph(
      dir, "nan",
      {{"passes", {{"op", "read"}, {"file", sourcePath("tests/data/cycles-set/passes.exr")}}},
       {"e", {{"op", "expression"}, {"input", "passes.ViewLayer.Position"}, {"expressions", {"X = sqrt(Y - 0.5)"}}}},
       {"m", {{"op", "median"}, {"input", "e"}, {"size", json::array({3, 3})}}},
       {"we", {{"op", "write"}, {"input", "e"}, {"file", "e.exr"}}},
       {"wm", {{"op", "write"}, {"input", "m"}, {"file", "m.exr"}}}});
  std::set<std::string> warnings;
  for (const int rows : {1, 7, 100000}) {
    const auto r = runPrism("run " + graph + " -q --band-rows " + std::to_string(rows) + " --out-dir " + dir + "/out");
    ASSERT_EQ(r.status, 0) << r.output;
    const size_t at = r.output.find("node 'e': channel X has ");
    ASSERT_NE(at, std::string::npos) << r.output;
    warnings.insert(r.output.substr(at, r.output.find('\n', at) - at));
  }
  EXPECT_EQ(warnings.size(), 1u) << *warnings.begin() << " / " << *warnings.rbegin();
  size_t nan = 0;
  const Image written = readExr(dir + "/out/e.exr");
  for (float v : *written.channel("X").data) nan += !std::isfinite(v);
  ASSERT_GT(nan, 0u);
  EXPECT_EQ(*warnings.begin(), "node 'e': channel X has " + std::to_string(nan) + " NaN/Inf values");
}

// Equal nodes compute once whichever way their readers take them, as a run without bands shares
// them: three equal grades, one read by a write, one by a median (a margin), one by fixnan (whole
// frames); the whole one computes and the banded two read its result, in every banding.
TEST(Bands, EqualNodesComputeOnceWhateverReadsThem) {
  const std::string dir = scratchDir();
  const std::string passes = sourcePath("tests/data/cycles-set/passes.exr");
  const json grade = {{"op", "grade"}, {"input", "passes.ViewLayer.DiffDir"}, {"gain", 3}};
  json nodes = {{"passes", {{"op", "read"}, {"file", passes}}},
                {"g1", grade},
                {"g2", grade},
                {"g3", grade},
                {"m", {{"op", "median"}, {"input", "g2"}, {"size", json::array({3, 9})}}},
                {"f", {{"op", "fixnan"}, {"input", "g3"}}},
                {"w1", {{"op", "write"}, {"input", "g1"}, {"file", "g1.exr"}}},
                {"w2", {{"op", "write"}, {"input", "m"}, {"file", "m.exr"}}},
                {"w3", {{"op", "write"}, {"input", "f"}, {"file", "f.exr"}}}};
  const std::string stats = expectSameBitsInEveryBanding(dir, writeGraph(dir, "equal", nodes));
  int computed = 0;
  for (const char* g : {"g1", "g2", "g3"}) {
    const std::string row = statsRow(stats, g);
    computed += row.find("same hash as") == std::string::npos;
  }
  EXPECT_EQ(computed, 1) << stats;
  EXPECT_EQ(statsRow(stats, "g3").find("same hash"), std::string::npos) << "the whole one computes: " << stats;
  // Without the whole reader, the first banded one computes, for the rows of both.
  nodes.erase("f");
  nodes.erase("w3");
  nodes.erase("g3");
  const std::string banded = expectSameBitsInEveryBanding(dir, writeGraph(dir, "equal_banded", nodes));
  EXPECT_NE(statsRow(banded, "g2").find("same hash as g1"), std::string::npos) << banded;
  EXPECT_NE(statsRow(banded, "g1").find("19 bands"), std::string::npos) << banded;
}

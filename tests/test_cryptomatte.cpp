// Cryptomatte from a Cycles render (tests/data/cycles-set/passes.exr, depth 4: two rank layers per
// group, the manifests in the header): the engine's group references, the cryptomatte op, and the
// relight's materials by coverage, with the edge pixels whose one Position sample missed.
#include "core/cryptomatte.h"
#include "core/image_io.h"
#include "nodes/relight.h"
#include "tests/support.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>

namespace fs = std::filesystem;
using namespace prism;
using namespace prism::test;
using nlohmann::json;

namespace {

const std::string& passesFile() {
  static const std::string f = sourcePath("tests/data/cycles-set/passes.exr");
  return f;
}

const Image& passes() {
  static const Image p = readExr(passesFile());
  return p;
}

// A folder of its own for each call within one test (scratchDir() empties the test's folder).
std::string freshDir() {
  static std::string test;
  static int calls = 0;
  static std::string base;
  const std::string name = ::testing::UnitTest::GetInstance()->current_test_info()->name();
  if (name != test) {
    test = name;
    base = scratchDir();
    calls = 0;
  }
  const std::string dir = base + "/" + std::to_string(calls++);
  fs::create_directories(dir);
  return dir;
}

// Runs a graph of `nodes` in a fresh folder; the folder, or fails the test.
std::string runGraph(const json& nodes, CommandResult* result = nullptr, const std::string& flags = " -q") {
  const std::string dir = freshDir();
  writeText(dir + "/graph.json", json{{"prism_graph", 1}, {"nodes", nodes}}.dump());
  const auto r = runPrism("run " + dir + "/graph.json --out-dir " + dir + "/out" + flags);
  if (result) *result = r;
  else EXPECT_EQ(r.status, 0) << r.output;
  return dir;
}

Image matte(const json& params, const std::string& source = "passes.ViewLayer.CryptoObject") {
  json node = {{"op", "cryptomatte"}, {"cryptomatte", source}};
  node.update(params);
  const std::string dir = runGraph({{"passes", {{"op", "read"}, {"file", passesFile()}}},
                                    {"matte", node},
                                    {"w", {{"op", "write"}, {"input", "matte"}, {"file", "matte.exr"}}}});
  return readExr(dir + "/out/matte.exr");
}

// Whether the pixels within two of (x, y) share its object index: well inside one object, beyond
// the reach of Cycles' pixel filter (1.5 pixels wide).
bool interior(const std::vector<float>& index, int w, int h, int x, int y) {
  if (x < 2 || y < 2 || x >= w - 2 || y >= h - 2) return false;
  const float v = index[size_t(y) * w + x];
  for (int dy = -2; dy <= 2; ++dy)
    for (int dx = -2; dx <= 2; ++dx)
      if (index[size_t(y + dy) * w + x + dx] != v) return false;
  return true;
}

}  // namespace

TEST(Cryptomatte, ManifestAndRanksAreReadFromTheHeader) {
  const auto group = cryptomatte::keysOfGroup(passes().attributes, "ViewLayer.CryptoMaterial");
  const cryptomatte::Manifest m = cryptomatte::findManifest(group, "test", "input");
  EXPECT_EQ(m.layer, "ViewLayer.CryptoMaterial");
  ASSERT_EQ(m.idOf.count("concrete"), 1u);
  EXPECT_EQ(m.idOf.at("concrete"), 0x3c000c71u);
  // Both groups at once are ambiguous: a consumer must be given one.
  EXPECT_NE(errorOf([&] { cryptomatte::findManifest(passes().attributes, "test", "input"); }).find("2 Cryptomatte groups"),
            std::string::npos);
  EXPECT_EQ(cryptomatte::groupNames(passes().attributes),
            (std::vector<std::string>{"ViewLayer.CryptoMaterial", "ViewLayer.CryptoObject"}));
  EXPECT_TRUE(cryptomatte::groupNames({{"cryptomatte//name", "x"}, {"prism:lights", "[]"}}).empty());
  const auto r = cryptomatte::ranks({"00.r", "00.g", "00.b", "00.a", "01.r", "01.g", "01.b", "01.a"});
  ASSERT_EQ(r.size(), 4u);
  EXPECT_EQ(r[3].id, "01.b");
  EXPECT_EQ(r[3].coverage, "01.a");
  EXPECT_TRUE(cryptomatte::ranks({"R", "G", "B"}).empty());
}

// The matte of one object is its antialiased coverage: 1 inside it, 0 well outside, between at
// its edge, and over the frame it adds up to the pixels the object covers (its IndexOB pixels,
// give or take half its edge).
TEST(Cryptomatte, MatteOfOneObjectSumsToItsCoverage) {
  const Image ball = matte({{"names", {"ball"}}});
  const auto& a = plane(ball, "A");
  const auto& index = plane(passes(), "ViewLayer.IndexOB.X");
  const int w = passes().width(), h = passes().height();
  double sum = 0, inside = 0;
  size_t edge = 0, between = 0;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const size_t i = size_t(y) * w + x;
      sum += a[i];
      const bool isBall = index[i] == 4.0f;
      inside += isBall;
      if (interior(index, w, h, x, y)) {
        ASSERT_NEAR(a[i], isBall ? 1.0f : 0.0f, 1e-6) << x << "," << y;
      } else if (isBall) {
        ++edge;
      }
      between += a[i] > 0.01f && a[i] < 0.99f;
    }
  ASSERT_GT(inside, 500);
  EXPECT_GT(between, edge / 2) << "the edge is antialiased";
  EXPECT_NEAR(sum, inside, 0.5 * double(edge)) << "edge pixels " << edge;
  // Every object keyed at once: each pixel's whole coverage, every rank summed (an edge pixel
  // holds two or three objects), and never more than 1.
  const Image all = matte({{"names", {"floor", "crate", "pillar", "ball", "ring"}}});
  size_t shared = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    float cover = 0;
    int ranksHeld = 0;
    for (const char* c : {"ViewLayer.CryptoObject00.g", "ViewLayer.CryptoObject00.a", "ViewLayer.CryptoObject01.g",
                          "ViewLayer.CryptoObject01.a"}) {
      cover += plane(passes(), c)[i];
      ranksHeld += plane(passes(), c)[i] > 0;
    }
    ASSERT_NEAR(plane(all, "A")[i], cover, 1e-6f) << i;
    ASSERT_LE(plane(all, "A")[i], 1.0f + 1e-5f);
    shared += ranksHeld > 1;
  }
  EXPECT_GT(shared, 100u) << "pixels that hold more than one object";
}

// An id pass keys ids instead, one sample's id per pixel: exactly the pixels of that index.
TEST(Cryptomatte, IdPassKeysPassIndices) {
  const Image m = matte({{"ids", {4, 5}}}, "passes.ViewLayer.IndexOB");
  const auto& a = plane(m, "A");
  const auto& index = plane(passes(), "ViewLayer.IndexOB.X");
  size_t keyed = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    ASSERT_EQ(a[i], index[i] == 4.0f || index[i] == 5.0f ? 1.0f : 0.0f) << i;
    keyed += a[i] > 0;
  }
  EXPECT_GT(keyed, 500u);
}

// A name the manifest does not have, and a header without the manifest: exit 2, naming the node
// and the parameter or input, nothing written.
TEST(Cryptomatte, UnknownNameAndMissingManifestAreRefusedByName) {
  CommandResult r;
  std::string dir = runGraph({{"passes", {{"op", "read"}, {"file", passesFile()}}},
                              {"matte", {{"op", "cryptomatte"}, {"cryptomatte", "passes.ViewLayer.CryptoObject"},
                                         {"names", {"ball", "teapot"}}}},
                              {"w", {{"op", "write"}, {"input", "matte"}, {"file", "matte.exr"}}}},
                             &r);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("node 'matte': parameter 'names': no 'teapot' in Cryptomatte group 'ViewLayer.CryptoObject'"),
            std::string::npos)
      << r.output;
  EXPECT_FALSE(fs::exists(dir + "/out/matte.exr"));

  // The same render with its manifests taken out of the header (the names kept).
  const std::string bare = freshDir() + "/bare.exr";
  Image stripped = passes();
  for (auto it = stripped.attributes.begin(); it != stripped.attributes.end();)
    it = it->first.find("/manifest") != std::string::npos ? stripped.attributes.erase(it) : std::next(it);
  writeExr(stripped, bare);
  dir = runGraph({{"passes", {{"op", "read"}, {"file", bare}}},
                  {"matte", {{"op", "cryptomatte"}, {"cryptomatte", "passes.ViewLayer.CryptoObject"}, {"names", {"ball"}}}},
                  {"w", {{"op", "write"}, {"input", "matte"}, {"file", "matte.exr"}}}},
                 &r);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("node 'matte': input 'cryptomatte': Cryptomatte group 'ViewLayer.CryptoObject'"),
            std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find("has no manifest in the header"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(dir + "/out/matte.exr"));
}

namespace {

// A counter of the relight node's line in --stats ("name=value").
double stat(const std::string& output, const std::string& name) {
  const size_t at = output.find(name + "=");
  return at == std::string::npos ? -1.0 : std::stod(output.substr(at + name.size() + 1));
}

json blenderCamera() {
  const json j = json::parse(std::ifstream(sourcePath("tests/data/cycles-set/camera.json")));
  return {{"blender", j["camera"]}};
}

// A relight of the Cycles set by Cryptomatte material, one Lambert material per name.
json relightNodes(const std::string& file, const json& lights, const json& materials) {
  return {{"passes", {{"op", "read"}, {"file", file}}},
          {"relit",
           {{"op", "relight"}, {"N", "passes.ViewLayer.Normal"}, {"P", "passes.ViewLayer.Position"},
            {"albedo", "passes.ViewLayer.DiffCol"}, {"depth", "passes.ViewLayer.Depth"},
            {"cryptomatte", "passes.ViewLayer.CryptoMaterial"}, {"lights", lights}, {"materials", materials},
            {"camera", blenderCamera()}}},
          {"w", {{"op", "write"}, {"input", "relit"}, {"file", "relit.exr"}}}};
}

// The Cycles set with its Position pass replaced, written to a fresh folder: its path.
std::string withPosition(const std::vector<float>& X, const std::vector<float>& Y, const std::vector<float>& Z) {
  Image rebuilt(passes().dataWindow(), passes().displayWindow());
  rebuilt.attributes = passes().attributes;
  for (const auto& c : passes().channels()) {
    if (c.name == "ViewLayer.Position.X") rebuilt.addChannel(c.name, X);
    else if (c.name == "ViewLayer.Position.Y") rebuilt.addChannel(c.name, Y);
    else if (c.name == "ViewLayer.Position.Z") rebuilt.addChannel(c.name, Z);
    else rebuilt.addChannel(c.name, c.data);
  }
  const std::string file = freshDir() + "/passes.exr";
  writeExr(rebuilt, file);
  return file;
}

json lambertMaterials() {
  json m;
  for (const char* name : {"concrete", "red_plastic", "copper", "blue_gloss", "chalk"}) m[name] = {{"model", "lambert"}};
  return m;
}

}  // namespace

// Materials by coverage: a pixel is lit once per material it holds, weighted by that material's
// Cryptomatte coverage, so the same Lambert everywhere gives the covered part's colour lit and
// scaled by the coverage; a material left out of 'materials' takes its share away.
TEST(Cryptomatte, RelightShadesEachMaterialByItsCoverage) {
  const json lights = json::array({{{"type", "distant"}, {"name", "sun"}, {"to", {0.3, 0.5, -1}}, {"intensity", 2}}});
  const Image all = readExr(runGraph(relightNodes(passesFile(), lights, lambertMaterials())) + "/out/relit.exr");
  json most = lambertMaterials();
  most.erase("concrete");
  CommandResult r;
  const std::string dir = runGraph(relightNodes(passesFile(), lights, most), &r, "");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("a material 'materials' does not name"), std::string::npos) << r.output;
  const Image without = readExr(dir + "/out/relit.exr");
  const Image floor = matte({{"names", {"floor"}}});
  const auto& N = plane(passes(), "ViewLayer.Normal.Z");
  const glm::vec3 L = -glm::normalize(glm::vec3(0.3f, 0.5f, -1.0f));
  size_t checked = 0;
  for (size_t i = 0; i < N.size(); ++i) {
    const float full = plane(all, "diffuse.R")[i], part = plane(without, "diffuse.R")[i];
    const float floorCover = plane(floor, "A")[i];
    // Coverage in the ranks adds to 1 on a covered pixel: lit in full, whatever the mix.
    const glm::vec3 n(plane(passes(), "ViewLayer.Normal.X")[i], plane(passes(), "ViewLayer.Normal.Y")[i], N[i]);
    if (glm::dot(n, n) == 0.0f || plane(passes(), "ViewLayer.Position.X")[i] == 0.0f) continue;
    // A normal this short may be a silhouette's, each material lit on its own surface
    // (RelightEdges in test_relight.cpp).
    if (glm::dot(n, n) < relight::kEdgeNormal * relight::kEdgeNormal) continue;
    float cover = 0;
    for (const char* c : {"ViewLayer.CryptoMaterial00.g", "ViewLayer.CryptoMaterial00.a", "ViewLayer.CryptoMaterial01.g",
                          "ViewLayer.CryptoMaterial01.a"})
      cover += plane(passes(), c)[i];
    // DiffCol is filtered like the beauty (its covered part's colour times the coverage): taken
    // back to the covered part's colour, then weighted by the coverage once.
    const float colour = plane(passes(), "ViewLayer.DiffCol.R")[i] / std::min(1.0f, std::max(cover, 1e-6f));
    const float expected = 2.0f * colour * std::max(0.0f, glm::dot(glm::normalize(n), L));
    ASSERT_NEAR(full, expected * cover, 1e-4f + 1e-4f * expected) << i;
    // The concrete's share (the floor is the only concrete object) is what the other lacks.
    ASSERT_NEAR(part, full * (1.0f - floorCover / std::max(cover, 1e-6f)), 1e-4f + 1e-4f * full) << i;
    ++checked;
  }
  EXPECT_GT(checked, 10000u);
}

TEST(Cryptomatte, RelightRefusesAMaterialNameTheManifestLacks) {
  json materials = lambertMaterials();
  materials["marble"] = {{"model", "lambert"}};
  CommandResult r;
  const std::string dir = runGraph(
      relightNodes(passesFile(), json::array({{{"type", "point"}, {"name", "k"}, {"from", {0, -3, 4}}, {"intensity", 10}}}),
                   materials),
      &r);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("node 'relit': parameter 'materials'.marble: no 'marble' in Cryptomatte group "
                          "'ViewLayer.CryptoMaterial'"),
            std::string::npos)
      << r.output;
  EXPECT_FALSE(fs::exists(dir + "/out/relit.exr"));
}

// Cycles keeps one sample's Position, so an edge pixel whose sample saw the sky has P = 0 under
// a normal filtered from the others (216 on the test set). --stats counts how each was placed:
// its depth is the sky's too, so nearly all take a neighbour's P, and the rest stay unlit.
TEST(Cryptomatte, EdgePixelsWithoutPositionAreCountedInStats) {
  const json lights = json::array({{{"type", "point"}, {"name", "k"}, {"from", {2.0, -3.0, 4.0}}, {"intensity", 30}}});
  CommandResult r;
  const std::string dir = runGraph(relightNodes(passesFile(), lights, lambertMaterials()), &r, " --stats");
  ASSERT_EQ(r.status, 0) << r.output;
  const auto& X = plane(passes(), "ViewLayer.Position.X");
  const auto& NX = plane(passes(), "ViewLayer.Normal.X");
  const auto& NZ = plane(passes(), "ViewLayer.Normal.Z");
  size_t edges = 0;
  for (size_t i = 0; i < X.size(); ++i) edges += (NX[i] != 0 || NZ[i] != 0) && X[i] == 0;
  ASSERT_GT(edges, 100u);
  EXPECT_EQ(stat(r.output, "edge_position_from_neighbour") + stat(r.output, "edge_without_position"), double(edges))
      << r.output;
  EXPECT_EQ(stat(r.output, "edge_position_from_depth"), 0.0) << r.output;
  EXPECT_GT(stat(r.output, "edge_position_from_neighbour"), 0.9 * double(edges)) << r.output;
  EXPECT_NE(r.output.find("have a normal but no position"), std::string::npos) << "the unlit rest is warned";
}

// Where Depth is finite, a missing P comes back from it and the camera, on the pixel's ray: the
// same pixels relit with P taken out light as they did with it.
TEST(Cryptomatte, MissingPositionComesBackFromDepth) {
  const int w = passes().width();
  std::vector<float> X = plane(passes(), "ViewLayer.Position.X"), Y = plane(passes(), "ViewLayer.Position.Y"),
                     Z = plane(passes(), "ViewLayer.Position.Z");
  std::vector<size_t> holes;
  for (int y = 20; y < 120; y += 7)
    for (int x = 10; x < 180; x += 9) {
      const size_t i = size_t(y) * w + x;
      if (X[i] == 0 || plane(passes(), "ViewLayer.Depth.Z")[i] > 1e9f) continue;
      X[i] = Y[i] = Z[i] = 0;
      holes.push_back(i);
    }
  ASSERT_GT(holes.size(), 100u);
  const std::string file = withPosition(X, Y, Z);
  const json lights = json::array({{{"type", "point"}, {"name", "k"}, {"from", {1, -3, 4}}, {"intensity", 30}}});
  CommandResult r;
  const std::string dir = runGraph(relightNodes(file, lights, lambertMaterials()), &r, " --stats");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_EQ(stat(r.output, "edge_position_from_depth"), double(holes.size())) << r.output;
  const Image with = readExr(runGraph(relightNodes(passesFile(), lights, lambertMaterials())) + "/out/relit.exr");
  const Image without = readExr(dir + "/out/relit.exr");
  for (size_t i : holes)
    ASSERT_NEAR(plane(without, "diffuse.R")[i], plane(with, "diffuse.R")[i], 2e-3f * plane(with, "diffuse.R")[i] + 1e-6f)
        << i;
}

// fresnel_mix by coverage: the copper's own reflection where the Cryptomatte has copper, in
// proportion to its coverage; the parameters (Kr 0 here: A unchanged) wherever it has none.
TEST(Cryptomatte, FresnelMixBlendsEachMaterialByItsCoverage) {
  auto graph = [&](const json& mix) {
    json node = {{"op", "fresnel_mix"}, {"a", "passes.ViewLayer.DiffCol"}, {"b", "passes.ViewLayer.GlossCol"},
                 {"N", "passes.ViewLayer.Normal"}, {"P", "passes.ViewLayer.Position"}, {"camera", blenderCamera()}};
    node.update(mix);
    const std::string dir = runGraph({{"passes", {{"op", "read"}, {"file", passesFile()}}},
                                      {"mix", node},
                                      {"w", {{"op", "write"}, {"input", "mix"}, {"file", "mix.exr"}}}});
    return readExr(dir + "/out/mix.exr");
  };
  const Image byCoverage = graph({{"cryptomatte", "passes.ViewLayer.CryptoMaterial"},
                                  {"Kr", 0},
                                  {"materials", {{"copper", {{"Kr", 1}, {"fresnel", "exact"}, {"ior", 1.8}}}}}});
  const Image everywhere = graph({{"Kr", 1}, {"method", "exact"}, {"ior", 1.8}});
  const Image copper = matte({{"names", {"copper"}}}, "passes.ViewLayer.CryptoMaterial");
  const auto& a = plane(passes(), "ViewLayer.DiffCol.G");
  size_t full = 0, partial = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    const float m = plane(copper, "A")[i], got = plane(byCoverage, "G")[i], all = plane(everywhere, "G")[i];
    float cover = 0;
    for (const char* c : {"ViewLayer.CryptoMaterial00.g", "ViewLayer.CryptoMaterial00.a", "ViewLayer.CryptoMaterial01.g",
                          "ViewLayer.CryptoMaterial01.a"})
      cover += plane(passes(), c)[i];
    if (plane(passes(), "ViewLayer.Normal.Z")[i] == 0 && plane(passes(), "ViewLayer.Normal.X")[i] == 0) continue;
    const float share = cover > 0 ? m / cover : 0.0f;
    ASSERT_NEAR(got, a[i] + share * (all - a[i]), 1e-5f + 1e-5f * std::fabs(all)) << i;
    full += share == 1.0f;
    partial += share > 0.0f && share < 1.0f;
  }
  EXPECT_GT(full, 500u);
  EXPECT_GT(partial, 20u);
}

// The neighbour an edge pixel takes its P from is the first of its eight, in reading order, that
// has one: relit so, the pixel lights exactly as it does when that P is written into the pass.
TEST(Cryptomatte, EdgePixelTakesTheFirstNeighbourWithAPosition) {
  const int w = passes().width(), h = passes().height();
  std::vector<float> X = plane(passes(), "ViewLayer.Position.X"), Y = plane(passes(), "ViewLayer.Position.Y"),
                     Z = plane(passes(), "ViewLayer.Position.Z");
  const auto& NX = plane(passes(), "ViewLayer.Normal.X");
  const auto& NZ = plane(passes(), "ViewLayer.Normal.Z");
  std::vector<size_t> filled;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const size_t i = size_t(y) * w + x;
      const auto has = [&](size_t k) { return X[k] != 0 || Y[k] != 0 || Z[k] != 0; };
      if (has(i) || (NX[i] == 0 && NZ[i] == 0)) continue;
      for (int dy = -1, done = 0; dy <= 1 && !done; ++dy)
        for (int dx = -1; dx <= 1 && !done; ++dx) {
          const int nx = x + dx, ny = y + dy;
          if ((dx == 0 && dy == 0) || nx < 0 || ny < 0 || nx >= w || ny >= h) continue;
          const size_t k = size_t(ny) * w + nx;
          // The original pass's neighbours, not those filled in already.
          const float px = plane(passes(), "ViewLayer.Position.X")[k], py = plane(passes(), "ViewLayer.Position.Y")[k],
                      pz = plane(passes(), "ViewLayer.Position.Z")[k];
          if (px == 0 && py == 0 && pz == 0) continue;
          X[i] = px, Y[i] = py, Z[i] = pz;
          filled.push_back(i);
          done = 1;
        }
    }
  ASSERT_GT(filled.size(), 150u);
  const std::string file = withPosition(X, Y, Z);
  const json lights = json::array({{{"type", "point"}, {"name", "k"}, {"from", {2, -3, 4}}, {"intensity", 30}}});
  const Image recovered = readExr(runGraph(relightNodes(passesFile(), lights, lambertMaterials())) + "/out/relit.exr");
  const Image given = readExr(runGraph(relightNodes(file, lights, lambertMaterials())) + "/out/relit.exr");
  for (size_t i : filled)
    ASSERT_EQ(plane(recovered, "diffuse.G")[i], plane(given, "diffuse.G")[i]) << i;
}

// Issue 32, case 10: JSON keeps the last of two equal keys, so a manifest naming "ball" twice keyed
// the second id's pixels (another object's) as the ball's. Refused, naming the group and the name.
TEST(Cryptomatte, ManifestNamingAnObjectTwiceIsRefused) {
  const std::map<std::string, std::string> twice = {
      {"cryptomatte/abc1234/name", "ViewLayer.CryptoObject"},
      {"cryptomatte/abc1234/manifest", R"({"ball": "3c000c71", "floor": "12345678", "ball": "7f000001"})"}};
  const std::string error = errorOf([&] { cryptomatte::findManifest(twice, "g.json", "input 'cryptomatte'"); });
  EXPECT_NE(error.find("g.json: input 'cryptomatte': Cryptomatte group 'ViewLayer.CryptoObject' (cryptomatte/abc1234): "
                       "the manifest names 'ball' twice"),
            std::string::npos)
      << error;
  // Equal names in different groups, or an equal id under two names, are not the same fault.
  const std::map<std::string, std::string> once = {
      {"cryptomatte/abc1234/name", "ViewLayer.CryptoObject"},
      {"cryptomatte/abc1234/manifest", R"({"ball": "3c000c71", "floor": "12345678"})"}};
  EXPECT_EQ(cryptomatte::findManifest(once, "g.json", "input").idOf.at("ball"), 0x3c000c71u);

  // Through a graph: exit 2 naming the node, nothing written.
  const std::string file = freshDir() + "/twice.exr";
  Image doubled = passes();
  for (auto& [name, value] : doubled.attributes)
    if (name.find("/manifest") != std::string::npos && value.find("\"ball\"") != std::string::npos)
      value.insert(1, "\"ball\":\"12345678\",");
  writeExr(doubled, file);
  CommandResult r;
  const std::string dir =
      runGraph({{"passes", {{"op", "read"}, {"file", file}}},
                {"matte", {{"op", "cryptomatte"}, {"cryptomatte", "passes.ViewLayer.CryptoObject"}, {"names", {"ball"}}}},
                {"w", {{"op", "write"}, {"input", "matte"}, {"file", "matte.exr"}}}},
               &r);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("node 'matte': input 'cryptomatte': "), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("the manifest names 'ball' twice"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(dir + "/out/matte.exr"));
}

// Materials fitted from the render (relight's `materials: "fit"`) and old lights taken out of a
// render without light groups (`replaces`), on prism's own renders, where the relight is the
// renderer (docs/relight.md, "Materials fitted from the render", "Renders without light groups").
#include "core/image_io.h"
#include "tests/support.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

using nlohmann::json;
using namespace prism;
using namespace prism::test;

namespace {

// The fit's k-th candidate roughness, 0.02 x 1.12^k, computed as nodes/relight/fit.cpp does.
double candidate(int k) {
  float x = 0.02f;
  for (int i = 0; i < k; ++i) x *= 1.12f;
  return x;
}

// Four Principled materials of known inputs, their roughnesses among the fit's candidates, on a
// floor under a point light and a sun. "cs": "diffuse" makes the albedo pass the diffuse colour,
// as Cycles' DiffCol: 0 for the metal.
const json& scene() {
  static const json s = [] {
    json j = json::parse(R"({
   "prism_scene": 1,
   "camera": {"from": [0, 2.2, 7.5], "to": [0, 0.6, 0], "up": [0, 1, 0], "fov": 40, "near": 0.1, "far": 40,
              "resolution": [128, 96]},
   "background": [0, 0, 0],
   "settings": {"spp": 1},
   "materials": {
    "floor": {"model": "principled", "cs": "diffuse", "Cs": [0.5, 0.5, 0.45], "base_color": [0.5, 0.5, 0.45],
              "roughness": 0.6, "specular": 0.5},
    "plastic": {"model": "principled", "cs": "diffuse", "Cs": [0.7, 0.15, 0.1], "base_color": [0.7, 0.15, 0.1],
                "roughness": 0.3, "specular": 0.5},
    "gold": {"model": "principled", "cs": "diffuse", "Cs": [0, 0, 0], "base_color": [0.9, 0.65, 0.3],
             "roughness": 0.25, "metallic": 1},
    "glaze": {"model": "principled", "cs": "diffuse", "Cs": [0.1, 0.2, 0.6], "base_color": [0.1, 0.2, 0.6],
              "roughness": 0.12, "specular": 0.8}
   },
   "lights": [
    {"type": "point", "name": "key", "from": [-3, 4, 4], "intensity": 30, "color": [1, 0.95, 0.9]},
    {"type": "distant", "name": "sun", "from": [3, 5, 2], "to": [0, 0, 0], "intensity": 0.8, "color": [0.9, 0.95, 1]}
   ],
   "objects": [
    {"type": "plane", "name": "ground", "size": 20, "material": "floor"},
    {"type": "sphere", "name": "a", "center": [-1.4, 0.6, 0], "radius": 0.6, "material": "plastic"},
    {"type": "sphere", "name": "b", "center": [0, 0.6, 0.3], "radius": 0.6, "material": "gold"},
    {"type": "sphere", "name": "c", "center": [1.4, 0.6, 0], "radius": 0.6, "material": "glaze"}
   ]})");
    const std::pair<const char*, int> roughness[] = {{"floor", 30}, {"plastic", 24}, {"gold", 22}, {"glaze", 16}};
    for (const auto& [name, k] : roughness) j["materials"][name]["roughness"] = candidate(k);
    return j;
  }();
  return s;
}

// The render's lights as the relight takes them, each marching screen-space shadows.
json oldLights() {
  json lights = scene()["lights"];
  for (auto& l : lights) l["screen_space_shadows"] = true;
  return lights;
}

json movedKey() {
  json key = oldLights()[0];
  key["from"] = {2.5, 3.5, 4};
  return key;
}

// A folder of its own for each name within the running test (scratchDir() empties the test's).
std::string folder(const std::string& name) {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  const auto dir = std::filesystem::current_path() / "scratch" /
                   (std::string(info->test_suite_name()) + "." + info->name()) / name;
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir.string();
}

// Renders shared by the tests, in a folder none of them empties.
std::string render(const json& s, const std::string& name) {
  static const std::string dir = [] {
    const auto d = std::filesystem::current_path() / "scratch" / "RelightFit.renders";
    std::filesystem::create_directories(d);
    return d.string();
  }();
  const std::string file = dir + "/" + name + ".json", out = dir + "/" + name + ".exr";
  writeText(file, s.dump());
  const auto r = runPrism("render " + file + " -o " + out + " -q");
  EXPECT_EQ(r.status, 0) << r.output;
  return out;
}

const std::string& passes() {
  static const std::string file = render(scene(), "passes");
  return file;
}

// A relight graph on the passes: `relit` is the relight node's parameters over the common ones.
json graph(const json& relit) {
  json node = {{"op", "relight"},
               {"N", "passes.N"},
               {"P", "passes.P"},
               {"albedo", "passes.albedo"},
               {"id", "passes.material"},
               {"depth", "passes.depth"},
               {"old_diffuse_direct", "passes.diffuse"},
               {"old_specular_direct", "passes.specular"},
               {"lights", json::array({movedKey()})},
               {"old_lights", oldLights()},
               {"materials", "fit"}};
  for (auto it = relit.begin(); it != relit.end(); ++it) {
    if (it.value().is_null()) node.erase(it.key());
    else node[it.key()] = it.value();
  }
  return {{"prism_graph", 1},
          {"nodes",
           {{"passes", {{"op", "read"}, {"file", passes()}}},
            {"relit", node},
            {"w", {{"op", "write"}, {"input", "relit"}, {"file", "relit.exr"}}}}}};
}

struct Outcome {
  CommandResult result;
  std::string out;  // the output folder
};

Outcome run(const std::string& name, const json& g) {
  const std::string dir = folder(name);
  const std::string file = dir + "/" + name + ".json";
  writeText(file, g.dump());
  return {runPrism("run " + file + " --stats --out-dir " + dir + "/out"), dir + "/out"};
}

double counter(const std::string& output, const std::string& name) {
  const size_t at = output.find(" " + name + "=");
  if (at == std::string::npos) {
    ADD_FAILURE() << name << " not in " << output;
    return -1;
  }
  return std::stod(output.substr(at + name.size() + 2));
}

// RGB RMSE between two beauties, each a relight's R G B or a render's beauty layer.
double rmse(const Image& a, const Image& b) {
  const auto beauty = [](const Image& im, const char* c) -> const std::vector<float>& {
    return plane(im, (im.find("beauty.R") ? std::string("beauty.") : std::string()) + c);
  };
  double sum = 0;
  size_t n = 0;
  for (const char* c : {"R", "G", "B"}) {
    const auto& pa = beauty(a, c);
    const auto& pb = beauty(b, c);
    for (size_t i = 0; i < pa.size(); ++i, ++n) sum += double(pa[i] - pb[i]) * (pa[i] - pb[i]);
  }
  return std::sqrt(sum / double(n));
}

}  // namespace

// On prism's own render the relight is the renderer, so the fit finds each material's inputs: the
// roughness exactly (the truths are candidates), the metal by its black albedo and its colour from
// its glossy light, each dielectric's specular level. Pasted back as 'materials', the fit gives the
// residual it reported.
TEST(RelightFit, RecoversThePrincipledInputsOfPrismsOwnRender) {
  const Outcome r = run("fit", graph({{"fit_file", "fit.json"}}));
  ASSERT_EQ(r.result.status, 0) << r.result.output;
  const json fit = json::parse(readText(r.out + "/fit.json"));
  // Material ids are the scene's materials in name order: floor, glaze, gold, plastic.
  const json& m = fit["materials"];
  ASSERT_EQ(m.size(), 4u) << fit.dump(1);
  const struct {
    const char* name;
    double roughness, metallic, specular;
    std::array<double, 3> colour;
  } truth[] = {{"floor", candidate(30), 0, 0.5, {0.5, 0.5, 0.45}},
               {"glaze", candidate(16), 0, 0.8, {0.1, 0.2, 0.6}},
               {"gold", candidate(22), 1, 0.5, {0.9, 0.65, 0.3}},
               {"plastic", candidate(24), 0, 0.5, {0.7, 0.15, 0.1}}};
  for (size_t i = 0; i < 4; ++i) {
    SCOPED_TRACE(truth[i].name);
    EXPECT_NEAR(m[i]["roughness"].get<double>(), truth[i].roughness, 1e-6);
    EXPECT_EQ(m[i]["metallic"].get<double>(), truth[i].metallic);
    EXPECT_NEAR(m[i]["specular"].get<double>(), truth[i].specular, 0.02);
    for (size_t c = 0; c < 3; ++c) EXPECT_NEAR(m[i]["base_color"][c].get<double>(), truth[i].colour[c], 2e-3);
    EXPECT_TRUE(fit["fit"][std::to_string(i)]["constrained"].get<bool>());
    // What is left is the shadows the screen-space march misses, and the floor's own.
    EXPECT_LT(fit["fit"][std::to_string(i)]["residual"].get<double>(), 0.07);
  }
  EXPECT_EQ(counter(r.result.output, "fit_materials"), 4);
  EXPECT_EQ(counter(r.result.output, "fit_unconstrained"), 0);
  const double fitted = counter(r.result.output, "residual_permille");
  const Outcome pasted = run("pasted", graph({{"materials", m}, {"fit_file", nullptr}}));
  ASSERT_EQ(pasted.result.status, 0) << pasted.result.output;
  EXPECT_EQ(counter(pasted.result.output, "residual_permille"), fitted);
  EXPECT_EQ(pasted.result.output.find("fit_materials"), std::string::npos);
}

// A light behind a back wall lit nothing in the render; relit without the frame's planes it lights
// the floor and the balls' tops, and every candidate with it. The fit relights its candidates
// without marching but with the planes, so it finds each material as without the hidden light,
// from nearly all of its pixels.
TEST(RelightFit, ALightBehindTheBackWallLightsNoCandidate) {
  json walled = scene();
  walled["objects"].push_back({{"type", "plane"}, {"name", "wall"}, {"size", {20, 8}}, {"material", "floor"},
                               {"transform", {{"rotate", {90, 0, 0}}, {"translate", {0, 4, -3}}}}});
  walled["lights"].push_back({{"type", "point"}, {"name", "hidden"}, {"from", {0, 2, -4}}, {"intensity", 30}});
  const std::string file = render(walled, "walled");
  json old = walled["lights"];
  for (auto& l : old) l["screen_space_shadows"] = true;
  json g = graph({{"fit_file", "fit.json"}, {"old_lights", old}});
  g["nodes"]["passes"]["file"] = file;
  const Outcome r = run("walled", g);
  ASSERT_EQ(r.result.status, 0) << r.result.output;
  EXPECT_EQ(counter(r.result.output, "shadow_planes"), 2) << "the floor and the wall";
  const json fit = json::parse(readText(r.out + "/fit.json"));
  const std::array<const char*, 4> names = {"floor", "glaze", "gold", "plastic"};
  for (size_t i = 0; i < 4; ++i) {
    SCOPED_TRACE(names[i]);
    EXPECT_NEAR(fit["materials"][i]["roughness"].get<double>(), scene()["materials"][names[i]]["roughness"].get<double>(),
                1e-6);
    // Relit without the planes, the hidden light's pixels looked shadowed by the march alone and were
    // left out: half of the floor's.
    const int fitted = fit["fit"][std::to_string(i)]["pixels"].get<int>();
    const int distrusted = fit["fit"][std::to_string(i)]["distrusted_pixels"].get<int>();
    std::printf("[ figure ] %s: %d pixels fitted, %d distrusted\n", names[i], fitted, distrusted);
    EXPECT_LT(distrusted, (fitted + distrusted) / 20);
  }
}

// Without ids or Cryptomatte the materials are the albedo's clusters: the scene's four, each with
// its material's pixels (the metal's black albedo its own), fitted as with ids; the node writes
// the clusters as material.id, which a pasted fit takes as its 'id'.
TEST(RelightFit, WithoutIdsTheAlbedosClustersAreTheMaterials) {
  const Outcome r = run("clusters", graph({{"id", nullptr}, {"fit_file", "fit.json"}}));
  ASSERT_EQ(r.result.status, 0) << r.result.output;
  EXPECT_EQ(counter(r.result.output, "fit_clusters"), 4);
  const json fit = json::parse(readText(r.out + "/fit.json"));
  const Image rendered = readExr(passes()), relit = readExr(r.out + "/relit.exr");
  const auto& ids = plane(rendered, "material.id");
  const auto& clusterOf = plane(relit, "material.id");
  for (const auto& c : fit["clusters"]) {
    SCOPED_TRACE(c.dump());
    // The scene's material with this albedo (ids in name order: floor, glaze, gold, plastic).
    const std::array<const char*, 4> names = {"floor", "glaze", "gold", "plastic"};
    int material = -1;
    for (int m = 0; m < 4; ++m) {
      const json& Cs = scene()["materials"][names[size_t(m)]]["Cs"];
      bool same = true;
      for (size_t k = 0; k < 3; ++k) same = same && std::fabs(c["albedo"][k].get<double>() - Cs[k].get<double>()) < 1e-4;
      if (same) material = m;
    }
    ASSERT_GE(material, 0);
    size_t pixels = 0, agree = 0;
    for (size_t i = 0; i < ids.size(); ++i) {
      pixels += std::lround(clusterOf[i]) == c["id"].get<int>();
      agree += std::lround(clusterOf[i]) == c["id"].get<int>() && std::lround(ids[i]) == material;
    }
    EXPECT_EQ(agree, pixels);
    EXPECT_EQ(c["pixels"].get<size_t>(), pixels);
    const json& m = fit["materials"][c["id"].get<size_t>()];
    EXPECT_NEAR(m["roughness"].get<double>(), scene()["materials"][names[size_t(material)]]["roughness"].get<double>(), 1e-6);
  }
}

// A render without light groups: the key taken out by its relight (bounded by the render's own
// direct light) and moved. Against prism's render of the moved key, it is within 0.05 of doing
// nothing's error, and within 0.03 of the relight that removes the key's own passes exactly.
TEST(RelightFit, ReplacesAnOldLightByItsRelightWithoutItsPasses) {
  json moved = scene();
  moved["lights"][0]["from"] = movedKey()["from"];
  const Image truth = readExr(render(moved, "moved"));
  const Image before = readExr(passes());
  const Outcome r = run("replaces", graph({{"beauty", "passes.beauty"}, {"replaces", {"key"}}}));
  ASSERT_EQ(r.result.status, 0) << r.result.output;
  const Image relit = readExr(r.out + "/relit.exr");
  const Outcome exact = run("exact", graph({{"beauty", "passes.beauty"},
                                        {"old_diffuse", "passes.diffuse_key"},
                                        {"old_specular", "passes.specular_key"}}));
  ASSERT_EQ(exact.result.status, 0) << exact.result.output;
  const Image byPasses = readExr(exact.out + "/relit.exr");
  const double nothing = rmse(before, truth);
  EXPECT_GT(nothing, 0.3);
  EXPECT_LT(rmse(relit, truth), 0.05 * nothing);
  EXPECT_LT(rmse(relit, byPasses), 0.03 * nothing);
  // Where the relight's shadows miss the render's, the share bound takes less than the relight:
  // nowhere is more taken out than the render's own direct light, so the beauty stays at or above
  // what the render holds besides it plus the new light.
  EXPECT_GT(counter(r.result.output, "replaces_diffuse_bounded_pixels"), 0);
  EXPECT_EQ(counter(r.result.output, "replaces_negative_pixels"), 0);
  double below = 0;
  for (const char* c : {"R", "G", "B"}) {
    const auto& out = plane(relit, c);
    const auto& beauty = plane(before, c);
    const auto& diffuse = plane(before, std::string("diffuse.") + c);
    const auto& specular = plane(before, std::string("specular.") + c);
    const auto& lighting = plane(relit, std::string("lighting.") + c);
    for (size_t i = 0; i < out.size(); ++i)
      below = std::max(below, double(beauty[i] - diffuse[i] - specular[i] + lighting[i] - out[i]));
  }
  EXPECT_LT(below, 1e-4);
}

// Replacing every old light by a light that is off takes the render's whole direct light out of
// the beauty: all of it is theirs. prism's beauty here is its diffuse and specular, so nothing is
// left but the rounding of their sums.
TEST(RelightFit, ReplacingEveryOldLightTakesOutTheRendersWholeDirectLight) {
  json off = movedKey();
  off["enabled"] = false;
  const Outcome r =
      run("all", graph({{"beauty", "passes.beauty"}, {"replaces", {"key", "sun"}}, {"lights", json::array({off})}}));
  ASSERT_EQ(r.result.status, 0) << r.result.output;
  EXPECT_EQ(counter(r.result.output, "replaces_negative_pixels"), 0);
  EXPECT_EQ(counter(r.result.output, "replaces_diffuse_bounded_pixels"), 0);
  EXPECT_EQ(counter(r.result.output, "replaces_glossy_unplaced_pixels"), 0);
  const Image relit = readExr(r.out + "/relit.exr"), before = readExr(passes());
  double left = 0, light = 0, lowest = 0;
  for (const char* c : {"R", "G", "B"}) {
    const auto& a = plane(relit, c);
    const auto& b = plane(before, c);
    for (size_t i = 0; i < a.size(); ++i) {
      left += double(a[i]) * a[i];
      light += double(b[i]) * b[i];
      lowest = std::min(lowest, double(a[i]));
    }
  }
  EXPECT_EQ(lowest, 0.0);
  EXPECT_LT(std::sqrt(left / light), 1e-5);
}

// Bad input stops the run before anything is written, naming the node, the parameter and what
// was expected.
TEST(RelightFit, RefusesWhatItCannotFitByName) {
  const struct {
    const char* name;
    json relit;
    std::vector<std::string> said;
  } cases[] = {
      {"no_glossy", {{"old_specular_direct", nullptr}}, {"node 'relit'", "old_diffuse_direct", "old_specular_direct", "GlossDir"}},
      {"no_split", {{"old_specular_direct", nullptr}, {"old_diffuse_direct", nullptr}},
       {"node 'relit'", "parameter 'materials'", "old_specular_direct", "GlossDir x GlossCol"}},
      {"no_old_lights", {{"old_lights", json::array()}, {"old_diffuse_direct", nullptr}, {"old_specular_direct", nullptr}},
       {"node 'relit'", "parameter 'materials'", "'old_lights'"}},
      {"no_glossdir_layer", {{"old_specular_direct", "passes.GlossDir"}}, {"node 'relit'", "'old_specular_direct'", "GlossDir"}},
      {"unknown_light", {{"beauty", "passes.beauty"}, {"replaces", {"fill"}}},
       {"node 'relit'", "parameter 'replaces'", "\"fill\"", "key, sun"}},
      {"no_beauty", {{"replaces", {"key"}}}, {"node 'relit'", "parameter 'replaces'", "'beauty'"}},
      {"not_fit", {{"materials", "fitted"}}, {"node 'relit'", "parameter 'materials'", "\"fit\""}},
      {"replaces_and_its_passes", {{"beauty", "passes.beauty"}, {"replaces", {"key"}}, {"old_diffuse", "passes.diffuse_key"}},
       {"node 'relit'", "parameter 'replaces'", "'old_diffuse'"}},
      {"replaces_twice", {{"beauty", "passes.beauty"}, {"replaces", {"key", "key"}}},
       {"node 'relit'", "parameter 'replaces'", "twice"}},
      {"replaces_an_ambient_light",
       {{"beauty", "passes.beauty"},
        {"replaces", {"fill"}},
        {"old_lights", [] {
           json l = oldLights();
           l.push_back({{"type", "ambient"}, {"name", "fill"}, {"intensity", 0.1}});
           return l;
         }()}},
       {"node 'relit'", "parameter 'replaces'", "an ambient light", "'old_ambient'"}},
      {"old_light_disabled", {{"old_lights", [] {
                                 json l = oldLights();
                                 l[1]["enabled"] = false;
                                 return l;
                               }()}},
       {"node 'relit'", "parameter 'old_lights'", "[1]", "'enabled'"}},
      {"fit_file_over_an_output", {{"fit_file", "relit.exr"}}, {"node 'w'", "node 'relit'", "written by"}},
      {"fit_file_over_the_input", {{"fit_file", passes()}}, {"node 'relit'", "parameter 'fit_file'", "input of node 'passes'"}},
      {"fit_file_without_fit", {{"materials", json::array({scene()["materials"]["floor"]})}, {"fit_file", "f.json"}},
       {"node 'relit'", "parameter 'fit_file'"}},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.name);
    const Outcome r = run(c.name, graph(c.relit));
    EXPECT_EQ(r.result.status, 2) << r.result.output;
    for (const auto& s : c.said) EXPECT_NE(r.result.output.find(s), std::string::npos) << s << " in " << r.result.output;
    EXPECT_FALSE(std::filesystem::exists(r.out + "/relit.exr"));
  }
  // A fit file where a folder stands.
  const std::string dir = folder("taken");
  std::filesystem::create_directories(dir + "/out/taken.json");
  writeText(dir + "/g.json", graph({{"fit_file", "taken.json"}}).dump());
  const auto r = runPrism("run " + dir + "/g.json --out-dir " + dir + "/out");
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("parameter 'fit_file'"), std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists(dir + "/out/relit.exr"));
}

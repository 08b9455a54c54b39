// The relight's residual (docs/relight.md, "The residual"): the render's own lights relit as the
// new ones are, less the render's direct light of them. It is exact bookkeeping, it says where the
// relight is wrong (the shadows it does not march), and it grows when the lights it is given are
// not the render's.
#include "core/image_io.h"
#include "tests/support.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <string>

using nlohmann::json;
using namespace prism;
using namespace prism::test;

namespace {

struct Scene {
  std::string dir, passes;
  json lights;
};

// The lecture scene's passes at 160x120, 4 spp, and its lights as the relight takes them.
const Scene& lecture() {
  static const Scene scene = [] {
    Scene s;
    s.dir = scratchDir();
    s.passes = s.dir + "/passes.exr";
    const auto r = runPrism("render " + sourcePath("graphs/scenes/lecture.json") + " -o " + s.passes +
                            " --size 160x120 --spp 4 -q");
    EXPECT_EQ(r.status, 0) << r.output;
    s.lights = json::parse(readText(sourcePath("graphs/scenes/lecture.json")))["lights"];
    return s;
  }();
  return scene;
}

json withShadows(json lights) {
  for (auto& l : lights)
    if (l["type"] != "ambient") l["screen_space_shadows"] = true;
  return lights;
}

// Runs the relight of `lights` with `oldLights` as the render's, its direct light the passes'
// diffuse + specular; returns the relit image and the residual_permille counter.
std::pair<Image, double> relit(const std::string& name, const json& lights, const json& oldLights) {
  const Scene& s = lecture();
  const json graph = {{"prism_graph", 1},
                      {"nodes",
                       {{"passes", {{"op", "read"}, {"file", s.passes}}},
                        {"direct", {{"op", "add"}, {"inputs", {"passes.diffuse", "passes.specular"}}}},
                        {"relit",
                         {{"op", "relight"}, {"N", "passes.N"}, {"P", "passes.P"}, {"albedo", "passes.albedo"},
                          {"id", "passes.material"}, {"depth", "passes.depth"}, {"lights", lights},
                          {"old_lights", oldLights}, {"old_direct", "direct"}}},
                        {"w", {{"op", "write"}, {"input", "relit"}, {"file", name + ".exr"}}},
                        {"wd", {{"op", "write"}, {"input", "direct"}, {"file", name + "_direct.exr"}}}}}};
  const std::string file = s.dir + "/" + name + ".json";
  writeText(file, graph.dump());
  const auto r = runPrism("run " + file + " -q --stats --out-dir " + s.dir + "/out");
  EXPECT_EQ(r.status, 0) << r.output;
  const size_t at = r.output.find("residual_permille=");
  EXPECT_NE(at, std::string::npos) << r.output;
  const double permille = at == std::string::npos ? -1 : std::stod(r.output.substr(at + 18));
  return {readExr(s.dir + "/out/" + name + ".exr"), permille};
}

}  // namespace

// With the render's own lights as the new ones, the residual is the node's own diffuse and specular
// less the render's direct light, to the bit: the old lights are relit exactly as the new ones.
TEST(RelightResidual, IsTheRelitDirectLightLessTheRendersToTheBit) {
  const auto [image, permille] = relit("same", lecture().lights, lecture().lights);
  const Image direct = readExr(lecture().dir + "/out/same_direct.exr");
  size_t differ = 0, nonzero = 0;
  for (const char* c : {"R", "G", "B"}) {
    const auto& res = plane(image, std::string("residual.") + c);
    const auto& d = plane(image, std::string("diffuse.") + c);
    const auto& sp = plane(image, std::string("specular.") + c);
    const auto& given = plane(direct, c);
    for (size_t i = 0; i < res.size(); ++i) {
      const float predicted = d[i] + sp[i];
      differ += res[i] != predicted - given[i];
      nonzero += res[i] != 0;
    }
  }
  EXPECT_EQ(differ, 0u);
  EXPECT_GT(nonzero, 1000u);  // the shadows the relight does not march
  EXPECT_GT(permille, 0);
}

// Without screen-space shadows the relight lights what the render shadowed: the residual sits
// there, and on the silhouettes, whose pixels mix the surfaces a 4-spp render's filter saw. Every
// pixel it marks (above 0.05) but a handful is one the render's shadow darkened (diffuse_unshadowed
// above diffuse) or has a depth step within its 3 x 3, most of them shadows; marching the shadows
// halves it.
TEST(RelightResidual, MarksTheShadowsTheRelightDoesNotMarch) {
  const Image passes = readExr(lecture().passes);
  const auto [unshadowed, without] = relit("unshadowed", lecture().lights, lecture().lights);
  const int w = passes.width(), h = passes.height();
  const auto& res = plane(unshadowed, "residual.G");
  const auto& lit = plane(passes, "diffuse_unshadowed.G");
  const auto& shadowed = plane(passes, "diffuse.G");
  const auto& depth = plane(passes, "depth.Z");
  auto edge = [&](int x, int y) {
    const float z = depth[size_t(y) * size_t(w) + size_t(x)];
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) {
        const int u = std::clamp(x + dx, 0, w - 1), v = std::clamp(y + dy, 0, h - 1);
        if (std::fabs(depth[size_t(v) * size_t(w) + size_t(u)] - z) > 0.05f * std::fabs(z)) return true;
      }
    return false;
  };
  size_t marked = 0, inShadow = 0, explained = 0;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const size_t i = size_t(y) * size_t(w) + size_t(x);
      if (std::fabs(res[i]) <= 0.05f) continue;
      ++marked;
      const bool shadow = lit[i] > shadowed[i] + 1e-4f;
      inShadow += shadow;
      explained += shadow || edge(x, y);
    }
  ASSERT_GT(marked, 200u);
  EXPECT_GE(double(explained), 0.97 * double(marked)) << explained << " of " << marked;
  EXPECT_GE(double(inShadow), 0.6 * double(marked)) << inShadow << " of " << marked;
  const auto [marched, with] = relit("marched", withShadows(lecture().lights), withShadows(lecture().lights));
  EXPECT_LT(with, 0.6 * without) << with << " against " << without;
}

// Old lights that are not the render's (the key moved across the set) leave a residual several
// times the render's own: the layer tells a wrong light description from a right one.
TEST(RelightResidual, GrowsWhenTheOldLightsAreNotTheRenders) {
  json moved = withShadows(lecture().lights);
  for (auto& l : moved)
    if (l["name"] == "key") l["from"] = {4, 6, 5};
  const auto [right, rightPermille] = relit("right", withShadows(lecture().lights), withShadows(lecture().lights));
  const auto [wrong, wrongPermille] = relit("wrong", withShadows(lecture().lights), moved);
  EXPECT_GT(wrongPermille, 3 * rightPermille) << wrongPermille << " against " << rightPermille;
}

// Half of the pair is refused before anything runs, naming the node and what is missing.
TEST(RelightResidual, OldLightsAndOldDirectComeTogether) {
  const Scene& s = lecture();
  const json base = {{"op", "relight"}, {"N", "passes.N"}, {"P", "passes.P"}, {"albedo", "passes.albedo"},
                     {"id", "passes.material"}, {"lights", s.lights}};
  auto run = [&](const json& relight) {
    const json graph = {{"prism_graph", 1},
                        {"nodes",
                         {{"passes", {{"op", "read"}, {"file", s.passes}}},
                          {"relit", relight},
                          {"w", {{"op", "write"}, {"input", "relit"}, {"file", "half.exr"}}}}}};
    writeText(s.dir + "/half.json", graph.dump());
    return runPrism("run " + s.dir + "/half.json -q --out-dir " + s.dir + "/half");
  };
  json onlyLights = base;
  onlyLights["old_lights"] = s.lights;
  auto r = run(onlyLights);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("node 'relit': parameter 'old_lights': the residual compares their relight with the "
                          "render's direct light: give it as the 'old_direct' input"),
            std::string::npos)
      << r.output;
  json onlyDirect = base;
  onlyDirect["old_direct"] = "passes.diffuse";
  r = run(onlyDirect);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("node 'relit'"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("'old_direct'"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("give them as 'old_lights'"), std::string::npos) << r.output;
  json ambientOnly = base;
  ambientOnly["old_lights"] = json::array({s.lights[0]});
  ambientOnly["old_direct"] = "passes.diffuse";
  r = run(ambientOnly);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("expected at least one light that is not ambient"), std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists(s.dir + "/half/half.exr"));
}

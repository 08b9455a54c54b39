// Relighting, Fresnel mixing and light mixing from passes, against the renderer itself: a relight
// of the demo scene's N/P/albedo/material passes must equal a direct render of the new lights
// (shadows off) at 1 spp; where it cannot (antialiased edges, shadows, Fresnel at grazing angles)
// the error is measured, printed as a [ figure ] line and bounded.
#include "core/error.h"
#include "core/graph/engine.h"
#include "core/image_io.h"
#include "core/json_reader.h"
#include "core/shading/fresnel.h"
#include "core/shading/model.h"
#include "nodes/nodes.h"
#include "nodes/relight/bounce.h"
#include "nodes/relight/planes.h"
#include "nodes/relight/screen_shadows.h"
#include "renderer/render.h"
#include "renderer/scene.h"
#include "tests/fresnel_reference.h"
#include "tests/support.h"

#include <glm/geometric.hpp>
#include <glm/vector_relational.hpp>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <limits>

namespace fs = std::filesystem;
using namespace prism;
using namespace prism::test;
using nlohmann::json;

namespace {

constexpr int kW = 160, kH = 120;

json lecture() { return readJsonFile(sourcePath("graphs/scenes/lecture.json")); }

// The lecture scene with `lights` instead of its own.
json withLights(json scene, const json& lights) {
  scene["lights"] = lights;
  return scene;
}

Image renderJson(const json& scene, int spp, const std::vector<std::string>& passes) {
  RenderOptions o;
  o.spp = spp;
  o.width = kW;
  o.height = kH;
  o.passes = passes;
  return render(parseScene(scene, "relight-test-scene.json"), o).image;
}

struct GraphRun {
  Image image;
  graph::RunResult result;
};

// Runs `nodes` (plus a write of node `output`) in process; files are in `dir`.
GraphRun runGraph(const std::string& dir, json nodes, const std::string& output) {
  nodes["out"] = {{"op", "write"}, {"input", output}, {"file", "result.exr"}};
  graph::LoadOptions lo;
  lo.outDir = dir + "/out";
  graph::Graph g = graph::parseGraph(json{{"prism_graph", 1}, {"nodes", nodes}}, dir + "/graph.json",
                                     nodes::builtinOps(), lo);
  GraphRun r;
  r.result = graph::run(g);
  r.image = readExr(dir + "/out/result.exr");
  return r;
}

// The passes of `scene` as an EXR file in `dir`, header included (camera, prism:materials).
std::string writePasses(const std::string& dir, const json& scene, int spp, const std::vector<std::string>& passes,
                        const std::string& name = "passes.exr") {
  const std::string file = dir + "/" + name;
  writeExr(renderJson(scene, spp, passes), file);
  return file;
}

json relightNode(const json& lights) {
  return {{"op", "relight"}, {"N", "passes.N"},   {"P", "passes.P"},
          {"albedo", "passes.albedo"}, {"id", "passes.material"}, {"lights", lights}};
}

double counter(const graph::NodeStats& s, const std::string& name) {
  auto it = s.counters.find(name);
  return it == s.counters.end() ? -1 : it->second;
}

// Root-mean-square difference of one layer over the frame, relative to the reference's peak.
double rmsRelative(const Image& a, const std::string& la, const Image& b, const std::string& lb) {
  double sum = 0, peak = 0;
  size_t n = 0;
  for (const char* c : {"R", "G", "B"}) {
    const auto& x = *a.channel(joinChannelName(la, c)).data;
    const auto& y = *b.channel(joinChannelName(lb, c)).data;
    for (size_t i = 0; i < x.size(); ++i) {
      sum += (double(x[i]) - y[i]) * (double(x[i]) - y[i]);
      peak = std::max(peak, double(std::fabs(y[i])));
      ++n;
    }
  }
  return std::sqrt(sum / double(n)) / peak;
}

const json kPoint = {{"type", "point"}, {"name", "moved"}, {"from", {3, 5, 6}}, {"intensity", 40},
                     {"color", {1.0, 0.6, 0.4}}};
const json kSpot = {{"type", "spot"}, {"name", "cone"}, {"from", {-3, 6, 3}}, {"to", {-0.5, 0, 0}}, {"intensity", 45},
                    {"coneangle", 30}, {"conedeltaangle", 8}, {"beamdistribution", 2}, {"color", {0.7, 0.9, 1.0}}};
const json kDistant = {{"type", "distant"}, {"name", "sky"}, {"from", {-2, 5, 4}}, {"to", {0, 0, 0}},
                       {"intensity", 0.6}, {"color", {0.9, 0.95, 1.0}}};
const json kAmbientLight = {{"type", "ambient"}, {"name", "fill"}, {"intensity", 0.1}};

json unshadowed(json light) {
  light["shadows"] = false;
  return light;
}

// The first-hit part of a beauty: beauty − reflection. The per-light passes and the relight
// describe the surface the camera sees; light reflected in a mirror is part of the beauty only.
Image firstHit(const Image& beauty, const Image& reflection) {
  Image out(beauty.width(), beauty.height());
  for (const char* c : {"R", "G", "B"}) {
    std::vector<float> v = *beauty.channel(c).data;
    const auto& r = *reflection.channel(std::string("reflection.") + c).data;
    for (size_t i = 0; i < v.size(); ++i) v[i] -= r[i];
    out.addChannel(c, std::move(v));
  }
  return out;
}

// Checks the first-hit beauty to 1e-5 and prints how far the whole beauty is off (reflections of
// the changed light, which no pass holds).
void expectFirstHitBeauty(const Image& got, const Image& gotReflection, const Image& ref, const char* what) {
  const LayerError e = compareLayers(firstHit(got, gotReflection), "", firstHit(ref, ref), "");
  const LayerError whole = compareLayers(got, "", ref, "");
  std::printf("[ figure ] %s: beauty − reflection max abs %.3g, relative %.3g; whole beauty (mirror reflections of "
              "the changed light included) relative %.3g\n", what, e.maxAbs, e.relative(), whole.relative());
  EXPECT_GT(e.peak, 0.1) << what;
  EXPECT_LE(e.relative(), 1e-5) << what;
}

const std::vector<std::string> kGeometryPasses = {"N", "P", "albedo", "material", "depth"};

// Edge pixels of passes rendered here: partly covered (where the passes have an A), or a
// material boundary or a crease (the box's edges, where one pixel mixes two normals) inside the
// 3x3 neighbourhood. The background is no edge.
std::vector<bool> geometricEdges(const Image& p) {
  const auto& id = *p.channel("material.id").data;
  const Channel* alpha = p.find("A");
  auto normal = [&](size_t i) {
    return glm::vec3((*p.channel("N.X").data)[i], (*p.channel("N.Y").data)[i], (*p.channel("N.Z").data)[i]);
  };
  std::vector<bool> edge(id.size(), false);
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) {
      const size_t i = size_t(y) * kW + size_t(x);
      bool e = alpha && (*alpha->data)[i] > 0.0f && (*alpha->data)[i] < 1.0f;
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const int xx = std::clamp(x + dx, 0, kW - 1), yy = std::clamp(y + dy, 0, kH - 1);
          const size_t j = size_t(yy) * kW + size_t(xx);
          e = e || id[j] != id[i] || (id[j] >= 0 && glm::dot(normal(i), normal(j)) < 0.7f);
        }
      edge[i] = e && id[i] >= 0;
    }
  return edge;
}

}  // namespace

class RelightEqualsRender : public ::testing::TestWithParam<std::string> {};

TEST_P(RelightEqualsRender, At1Spp) {
  const std::string dir = scratchDir();
  json lights;
  // json::array: a one-element braced list would be a copy of the element, not an array.
  if (GetParam() == "point") lights = json::array({kPoint});
  if (GetParam() == "spot") lights = json::array({kSpot});
  if (GetParam() == "distant") lights = json::array({kDistant});
  if (GetParam() == "all") lights = json::array({kPoint, kSpot, kDistant, kAmbientLight});
  if (GetParam() == "disc") {
    // Cycles' disc light: its d²/(d² + r²) is in illuminate(), which both sides call.
    json disc = kPoint;
    disc["radius"] = 1.5;
    disc["shape"] = "disc";
    lights = json::array({disc});
  }
  // The passes come from the scene as it is; the reference renders the new lights, shadows off.
  const std::string passes = writePasses(dir, lecture(), 1, kGeometryPasses);
  json refLights = json::array();
  for (const auto& l : lights) refLights.push_back(l["type"] == "ambient" ? l : unshadowed(l));
  std::vector<std::string> layers = {"diffuse", "specular"};
  if (GetParam() == "all") {
    layers.push_back("ambient");
    // Each light's own layers: the relight writes them through its per-pixel path (not the
    // batched sums), so they are checked against the renderer's per-light passes too.
    for (const char* name : {"moved", "cone", "sky"})
      for (const char* part : {"diffuse_", "specular_"}) layers.push_back(std::string(part) + name);
  }
  const Image ref = renderJson(withLights(lecture(), refLights), 1, layers);
  const GraphRun r = runGraph(dir, {{"passes", {{"op", "read"}, {"file", passes}}}, {"relit", relightNode(lights)}},
                              "relit");
  for (const auto& layer : layers) {
    const LayerError e = compareLayers(r.image, layer, ref, layer);
    std::printf("[ figure ] relight %s vs render, %s, 1 spp: max abs %.3g, peak %.3g, relative %.3g\n",
                GetParam().c_str(), layer.c_str(), e.maxAbs, e.peak, e.relative());
    EXPECT_GT(e.peak, layer == "ambient" ? 0.01 : 0.05) << layer << ": an unlit frame would match trivially";
    // The renderer writes a one-sample pixel's N exactly as it shaded with, and the relight takes
    // every decision through the same code (core/shading/rules.h), so the match is to the bit, as
    // docs/relight.md and README.md claim: even the sharp specular lobes (exponent ~100, which
    // amplify the last bit of N) match.
    EXPECT_EQ(e.maxAbs, 0.0) << layer << " (relative " << e.relative() << ")";
  }
  // The background: every pixel the camera sees no surface in, and nothing else.
  const Image passImage = readExr(passes);
  const auto& id = *passImage.channel("material.id").data;
  size_t background = 0;
  for (float v : id) background += v < 0;
  EXPECT_GT(background, 0u);
  EXPECT_EQ(counter(r.result.node("relit"), "unlit_pixels"), double(background));
  EXPECT_EQ(counter(r.result.node("relit"), "non_finite_pixels"), 0.0);
}

INSTANTIATE_TEST_SUITE_P(Lights, RelightEqualsRender, ::testing::Values("point", "spot", "distant", "all", "disc"));

// The principled model through the same path: the lecture scene with its materials made principled
// (metals, dielectrics, tints, the two readings of Cs) relights from its own 1-spp passes to the bit,
// the parameters travelling in the header's prism:materials.
TEST(RelightEqualsRender, PrincipledMaterialsAt1Spp) {
  const std::string dir = scratchDir();
  json scene = lecture();
  int k = 0;
  for (auto& [name, material] : scene["materials"].items()) {
    if (name == "chrome") continue;  // the mirror stays: reflections are not the relight's
    const json cs = material.contains("Cs") ? material["Cs"] : json{1, 1, 1};
    material = {{"model", "principled"}, {"Cs", cs},         {"roughness", 0.1 + 0.08 * k},
                {"metallic", k % 3 == 0 ? 1.0 : 0.0},        {"specular_tint", k % 2 ? 0.5 : 0.0},
                {"cs", k % 4 == 1 ? "diffuse" : "base"},     {"base_color", {0.9, 0.7, 0.5}}};
    ++k;
  }
  const json lights = json::array({kPoint, kSpot, kDistant});
  const std::string passes = writePasses(dir, scene, 1, kGeometryPasses);
  json refLights = json::array();
  for (const auto& l : lights) refLights.push_back(unshadowed(l));
  const Image ref = renderJson(withLights(scene, refLights), 1, {"diffuse", "specular"});
  const GraphRun r = runGraph(dir, {{"passes", {{"op", "read"}, {"file", passes}}}, {"relit", relightNode(lights)}},
                              "relit");
  for (const char* layer : {"diffuse", "specular"}) {
    const LayerError e = compareLayers(r.image, layer, ref, layer);
    std::printf("[ figure ] relight vs render, principled materials, %s, 1 spp: max abs %.3g, peak %.3g\n", layer,
                e.maxAbs, e.peak);
    EXPECT_GT(e.peak, 0.05) << layer;
    EXPECT_EQ(e.maxAbs, 0.0) << layer;
  }
}

TEST(Relight, AntialiasedEdgesAt16Spp) {
  const std::string dir = scratchDir();
  const json lights = {kPoint, kSpot};
  const std::string passes = writePasses(dir, lecture(), 16, {"beauty", "N", "P", "albedo", "material"});
  const Image ref = renderJson(withLights(lecture(), {unshadowed(kPoint), unshadowed(kSpot)}), 16, {"diffuse", "specular"});
  json node = relightNode(lights);
  node["coverage"] = "passes.beauty";
  const GraphRun r = runGraph(dir, {{"passes", {{"op", "read"}, {"file", passes}}}, {"relit", node}}, "relit");
  const Image p = readExr(passes);
  const auto& A = *p.channel("A").data;
  const std::vector<bool> edge = geometricEdges(p);
  const size_t edges = size_t(std::count(edge.begin(), edge.end(), true));
  // Per layer: the largest error at edges and elsewhere, relative to the layer's peak.
  for (const char* layer : {"diffuse", "specular"}) {
    double peak = 0, edgeMax = 0, innerMax = 0, innerSum = 0;
    for (const char* c : {"R", "G", "B"}) {
      const auto& d = *r.image.channel(std::string(layer) + "." + c).data;
      const auto& want = *ref.channel(std::string(layer) + "." + c).data;
      for (size_t i = 0; i < d.size(); ++i) {
        const double err = std::fabs(double(d[i]) - want[i]);
        peak = std::max(peak, double(want[i]));
        if (edge[i]) edgeMax = std::max(edgeMax, err);
        else innerMax = std::max(innerMax, err), innerSum += err;
      }
    }
    const double innerMean = innerSum / (3.0 * double(A.size() - edges));
    std::printf("[ figure ] relight vs render at 16 spp, %s (coverage-weighted): %zu edge pixels of %d; max error "
                "at edges %.3g of peak, elsewhere max %.3g, mean %.3g of peak\n",
                layer, edges, kW * kH, edgeMax / peak, innerMax / peak, innerMean / peak);
    EXPECT_GT(edges, 100u);
    // Shading the mean N and P is not the mean of the shading: inside a surface the two differ by
    // the lobe's curvature across a pixel (large for a sharp highlight on a 15-pixel sphere, which
    // the lobe's widening by the normals' spread now follows), at edges by mixing two surfaces into
    // one N and P. Measured: inside, diffuse 0.0074 and specular 0.022 of the peak at most (means
    // 1.0e-4 and 2.2e-5; the specular from unit normals, unwidened: 0.147 and 1.15e-4); at edges
    // 0.39 and 0.093 (unwidened 0.209). The bounds allow about a fifth more.
    const bool diffuse = std::string(layer) == "diffuse";
    EXPECT_LE(innerMax / peak, diffuse ? 0.009 : 0.027) << layer;
    EXPECT_LE(innerMean / peak, diffuse ? 1.2e-4 : 2.7e-5) << layer;
    EXPECT_LE(edgeMax / peak, diffuse ? 0.47 : 0.11) << layer;
  }
}

TEST(Relight, ShadowsAreMissedAndScreenSpaceShadowsRecoverPart) {
  const std::string dir = scratchDir();
  const std::string passes = writePasses(dir, lecture(), 1, kGeometryPasses);
  const Image shadowed = renderJson(withLights(lecture(), {kPoint, kSpot}), 1, {"diffuse", "specular"});
  const Image unshadowedRef =
      renderJson(withLights(lecture(), {unshadowed(kPoint), unshadowed(kSpot)}), 1, {"diffuse", "specular"});
  json sss = {kPoint, kSpot};
  for (auto& l : sss) {
    l["screen_space_shadows"] = true;
    l["steps"] = 48;
    l["thickness"] = 1.5;
  }
  const GraphRun plain = runGraph(dir + "/plain", {{"passes", {{"op", "read"}, {"file", passes}}},
                                                  {"relit", relightNode({kPoint, kSpot})}}, "relit");
  json node = relightNode(sss);
  node["depth"] = "passes.depth";
  const GraphRun ss = runGraph(dir + "/sss", {{"passes", {{"op", "read"}, {"file", passes}}}, {"relit", node}}, "relit");
  // How many pixels the real shadows darken, and how many of them the screen-space march finds.
  const auto& dS = *shadowed.channel("diffuse.G").data;
  const auto& dU = *unshadowedRef.channel("diffuse.G").data;
  const auto& dR = *ss.image.channel("diffuse.G").data;
  size_t inShadow = 0, found = 0, wrong = 0;
  for (size_t i = 0; i < dS.size(); ++i) {
    const bool s = dS[i] < dU[i] - 1e-6f;
    const bool f = dR[i] < dU[i] - 1e-6f;
    inShadow += s;
    found += s && f;
    wrong += f && !s;
  }
  double errPlain = 0, errSss = 0;
  for (const char* layer : {"diffuse", "specular"}) {
    errPlain += rmsRelative(plain.image, layer, shadowed, layer);
    errSss += rmsRelative(ss.image, layer, shadowed, layer);
  }
  std::printf("[ figure ] relight vs shadowed render, 1 spp, RMS/peak (diffuse + specular): without SSS %.4g, "
              "with SSS %.4g; shadowed pixels %zu, found by SSS %zu, falsely shadowed %zu\n",
              errPlain, errSss, inShadow, found, wrong);
  EXPECT_GT(inShadow, 200u) << "the new lights must cast visible shadows for this test to mean anything";
  EXPECT_GT(errPlain, 1e-3);
  EXPECT_LT(errSss, 0.75 * errPlain) << "screen-space shadows should recover a good part of the shadows";
  EXPECT_GT(counter(ss.result.node("relit"), "screen_space_shadowed"), 0.0);
}

// A floor, a back wall `wallHeight` high and a pillar in front of the wall, in the lecture's camera
// and materials, lit by a point light 0.5 behind the wall that the pillar hides on screen; or with
// a doorway in the wall (x from -2.5 to -1) and the light behind the doorway.
json wallScene(double wallHeight, bool doorway) {
  const json light = {{"type", "point"}, {"name", "behind"}, {"from", {doorway ? -1.75 : 0.0, 2.5, -3.5}},
                      {"intensity", 40}, {"color", {1.0, 0.9, 0.8}}};
  json scene = withLights(lecture(), json::array({light}));
  scene["objects"] = json::array({
      {{"type", "plane"}, {"name", "ground"}, {"size", 30}, {"material", "ground"}},
      {{"type", "box"}, {"name", "pillar"}, {"size", {1.2, 3.5, 1.2}}, {"center", {0, 1.75, 0}}, {"material", "block"}}});
  // The wall from x0 to x1.
  auto wall = [&](double x0, double x1) {
    scene["objects"].push_back({{"type", "plane"}, {"name", "wall"}, {"size", {x1 - x0, wallHeight}},
                                {"material", "lambert"},
                                {"transform", {{"rotate", {90, 0, 0}}, {"translate", {(x0 + x1) / 2, wallHeight / 2, -3}}}}});
  };
  if (doorway) {
    wall(-15, -2.5);
    wall(-1, 15);
  } else {
    wall(-15, 15);
  }
  return scene;
}

// A scene's own first light relit with screen-space shadows (`steps` marches), with the relight's
// boolean `param` false and true, against the scene's render at 1 spp: the pixels each lights.
struct ShadowSwitch {
  size_t truthLit = 0;                    // pixels the render's light reaches
  size_t litWithout = 0, litWith = 0;     // pixels the relight lights, `param` false and true
  size_t wrongWithout = 0, wrongWith = 0; // pixels the relight lights or darkens against the render
  size_t darkenedLit = 0;                 // pixels `param` darkens that the render lights
  size_t litInShadow = 0;                 // pixels lit without `param` that the render does not light
  graph::RunResult with;                  // the run with `param` true (its counters)
};
ShadowSwitch shadowsWithAndWithout(const std::string& dir, const json& scene, int steps, const std::string& param) {
  const std::string passes = writePasses(dir, scene, 1, kGeometryPasses);
  const Image truth = renderJson(scene, 1, {"diffuse"});
  auto relit = [&](bool on) {
    json light = scene["lights"][0];
    light["screen_space_shadows"] = true;
    light["steps"] = steps;
    json node = relightNode(json::array({light}));
    node["depth"] = "passes.depth";
    node[param] = on;
    return runGraph(dir + (on ? "/with" : "/without"), {{"passes", {{"op", "read"}, {"file", passes}}}, {"relit", node}},
                    "relit");
  };
  const GraphRun without = relit(false), with = relit(true);
  const auto& t = *truth.channel("diffuse.G").data;
  const auto& a = *without.image.channel("diffuse.G").data;
  const auto& b = *with.image.channel("diffuse.G").data;
  ShadowSwitch r;
  constexpr float kLit = 1e-3f;
  for (size_t i = 0; i < t.size(); ++i) {
    r.truthLit += t[i] > kLit;
    r.litWithout += a[i] > kLit;
    r.litWith += b[i] > kLit;
    r.wrongWithout += (a[i] > kLit) != (t[i] > kLit);
    r.wrongWith += (b[i] > kLit) != (t[i] > kLit);
    r.darkenedLit += a[i] > kLit && !(b[i] > kLit) && t[i] > kLit;
    r.litInShadow += a[i] > kLit && !(t[i] > kLit);
  }
  r.with = with.result;
  return r;
}

// The wall scene relit with and without shadow_planes.
ShadowSwitch relightBehindAWall(const std::string& dir, double wallHeight, bool doorway = false) {
  const ShadowSwitch r = shadowsWithAndWithout(dir, wallScene(wallHeight, doorway), 48, "shadow_planes");
  std::printf("[ figure ] a light behind a wall %.0f high%s: lit pixels, render %zu, relight without planes %zu "
              "(%zu wrong), with %zu (%zu wrong, %zu of them darkened by the planes); planes %.0f\n",
              wallHeight, doorway ? " with a doorway" : "", r.truthLit, r.litWithout, r.wrongWithout, r.litWith,
              r.wrongWith, r.darkenedLit, counter(r.with.node("relit"), "shadow_planes"));
  return r;
}

// A light behind the back wall lights nothing in front of it. Where the pillar hides the wall on
// screen, the march's last steps, where it crosses the wall, see the pillar in front and pass: the
// floor is lit. The wall as a plane that continues behind what hides it shadows it (seed 3 of the
// family). Lowered below the light, the wall stops short of where the light's way crosses its
// plane over it, which the screen shows as background or the pillar with no wall around: lit
// there, as the render is, and the wall's own shadow on the floor in front of it exact where the
// march stepped over it. (What is wrong either way is the pillar's shadow toward the camera: the
// pillar is deeper than the march's thickness.) Through a doorway, which the screen shows as the
// floor beyond the wall between the wall's own pixels, the light passes.
TEST(RelightShadows, TheFramesPlanesHideALightBehindThemWhereTheScreenDoesNotShowThem) {
  const std::string dir = scratchDir();
  const ShadowSwitch tall = relightBehindAWall(dir + "/tall", 8.0);
  EXPECT_EQ(counter(tall.with.node("relit"), "shadow_planes"), 2.0) << "the floor and the wall";
  EXPECT_EQ(tall.truthLit, 0u) << "the wall hides the light from everything the camera sees";
  EXPECT_GT(tall.litWithout, 1000u) << "the march alone must miss it for this test to mean anything";
  EXPECT_EQ(tall.litWith, 0u);
  const ShadowSwitch low = relightBehindAWall(dir + "/low", 2.0);
  EXPECT_GT(low.truthLit, 1000u);
  EXPECT_EQ(low.darkenedLit, 0u) << "the low wall's plane shadows nothing the wall does not";
  EXPECT_LT(low.wrongWith + 200, low.wrongWithout) << "the wall's shadow on the floor, exact";
  const ShadowSwitch door = relightBehindAWall(dir + "/door", 8.0, true);
  EXPECT_EQ(counter(door.with.node("relit"), "shadow_planes"), 2.0) << "the floor and the wall, one plane on both sides of the doorway";
  EXPECT_GT(door.truthLit, 3000u) << "the light through the doorway";
  EXPECT_EQ(door.darkenedLit, 0u) << "the doorway shows what lies beyond the wall's plane: no wall there";
  EXPECT_LT(door.wrongWith + 100, door.wrongWithout) << "the wall beside the doorway shadows, exact";
}

// A shadow's edge crossing a pixel leaves a renderer's pixel partly lit: its samples fall on both
// sides. One march from the pixel's centre can only say lit or not; shadow_samples marches over the
// pixel's footprint say how much. Against a 16-spp render, at the pixels whose surface is one plane
// across them (no geometric edge) and that the real shadow covers only in part.
TEST(Relight, ShadowSamplesOverThePixelLeaveAShadowsEdgePixelsPartlyLit) {
  const std::string dir = scratchDir();
  const std::string passes = writePasses(dir, lecture(), 1, kGeometryPasses);
  const Image shadowed = renderJson(withLights(lecture(), {kPoint, kSpot}), 16, {"diffuse"});
  const Image unblocked = renderJson(withLights(lecture(), {unshadowed(kPoint), unshadowed(kSpot)}), 16, {"diffuse"});
  auto relit = [&](int samples) {
    json lights = {kPoint, kSpot};
    for (auto& l : lights) {
      l["screen_space_shadows"] = true;
      l["steps"] = 48;
      l["thickness"] = 1.5;
      l["shadow_samples"] = samples;
    }
    json node = relightNode(lights);
    node["depth"] = "passes.depth";
    return runGraph(dir + "/s" + std::to_string(samples),
                    {{"passes", {{"op", "read"}, {"file", passes}}}, {"relit", node}}, "relit");
  };
  const GraphRun one = relit(1), sixteen = relit(16);
  const std::vector<bool> edge = geometricEdges(readExr(passes));
  const auto& S = *shadowed.channel("diffuse.G").data;
  const auto& U = *unblocked.channel("diffuse.G").data;
  const auto& d1 = *one.image.channel("diffuse.G").data;
  const auto& d16 = *sixteen.image.channel("diffuse.G").data;
  // Only the shadows the screen shows its march: where one march's shadow has an edge within a
  // pixel (a shadow it misses altogether is ShadowsAreMissed...'s subject).
  auto marchEdgeNear = [&](size_t i) {
    const int x = int(i % kW), y = int(i / kW);
    bool dark = false, lit = false;
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) {
        const size_t j = size_t(std::clamp(y + dy, 0, kH - 1)) * kW + size_t(std::clamp(x + dx, 0, kW - 1));
        if (!(U[j] > 1e-3f)) continue;
        dark = dark || d1[j] < 0.5f * U[j];
        lit = lit || d1[j] > 0.5f * U[j];
      }
    return dark && lit;
  };
  size_t partial = 0, between = 0;
  double err1 = 0, err16 = 0;
  for (size_t i = 0; i < S.size(); ++i) {
    if (edge[i] || !(U[i] > 1e-3f) || !marchEdgeNear(i)) continue;
    const float share = S[i] / U[i];
    if (share < 0.1f || share > 0.9f) continue;
    ++partial;
    err1 += std::fabs(d1[i] - S[i]) / U[i];
    err16 += std::fabs(d16[i] - S[i]) / U[i];
    between += d16[i] > 0.05f * U[i] && d16[i] < 0.95f * U[i];
  }
  ASSERT_GT(partial, 40u) << "the shadows' edges must cross enough pixels for this test to mean anything";
  err1 /= double(partial);
  err16 /= double(partial);
  std::printf("[ figure ] %zu pixels a shadow's edge crosses: mean error in the light's share %.3f with one march, "
              "%.3f with 16 (%zu of them partly lit)\n", partial, err1, err16, between);
  EXPECT_GT(between, partial / 2) << "most edge pixels must come out partly lit";
  // The march's own edge lies up to a pixel off the real one (what the screen cannot show of the
  // occluder), which no sampling within the pixel mends: measured 0.233 and 0.187.
  EXPECT_LT(err16, 0.85 * err1);
  // The grid is square.
  json bad = relightNode(json::array({kPoint}));
  bad["lights"][0]["screen_space_shadows"] = true;
  bad["lights"][0]["shadow_samples"] = 5;
  const std::string e = errorOf(
      [&] { runGraph(dir + "/bad", {{"passes", {{"op", "read"}, {"file", passes}}}, {"relit", bad}}, "relit"); });
  EXPECT_NE(e.find("shadow_samples"), std::string::npos) << e;
  EXPECT_NE(e.find("1, 4, 9 or 16"), std::string::npos) << e;
}

// Synthetic passes for the ground fit: a floor (y = -1) over the lower rows, a wall (z = -6) over
// the upper ones, and between them a ball whose normals turn with every pixel.
struct GroundScene {
  int w = 64, h = 48;
  std::vector<float> N[3], P[3], albedo[3];
  size_t floorPixels = 0;
  relight::Inputs inputs() {
    relight::Inputs in;
    in.width = w;
    in.height = h;
    for (int c = 0; c < 3; ++c) {
      in.N[size_t(c)] = N[c].data();
      in.P[size_t(c)] = P[c].data();
      in.albedo[size_t(c)] = albedo[c].data();
    }
    return in;
  }
  void set(size_t i, glm::vec3 n, glm::vec3 p, glm::vec3 a) {
    for (int c = 0; c < 3; ++c) {
      N[c][i] = n[c];
      P[c][i] = p[c];
      albedo[c][i] = a[c];
    }
  }
  GroundScene(float floorShare, glm::vec3 floorNormal) {
    for (int c = 0; c < 3; ++c) N[c].assign(size_t(w * h), 0.0f), P[c].assign(size_t(w * h), 0.0f), albedo[c].assign(size_t(w * h), 0.0f);
    const int floorRows = int(std::lround(floorShare * float(h)));
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        const size_t i = size_t(y * w + x);
        if (y >= h - floorRows) {
          // A few pixels of another colour (an edge, a decal): the median albedo ignores them.
          const glm::vec3 a = x % 17 == 0 ? glm::vec3(0.9f) : glm::vec3(0.3f, 0.4f, 0.5f);
          set(i, floorNormal, {float(x) * 0.2f - 6.0f, -1.0f, -float(y - (h - floorRows)) * 0.3f - 1.0f}, a);
          ++floorPixels;
        } else if (y < h / 4) {
          set(i, {0, 0, 1}, {float(x) * 0.2f - 6.0f, float(h / 4 - y) * 0.2f, -6.0f}, glm::vec3(0.5f));
        } else {
          const float t = float(x) / float(w) * 6.283f, u = float(y) / float(h) * 3.14f;
          const glm::vec3 n(std::cos(t) * std::sin(u), std::cos(u), std::sin(t) * std::sin(u));
          set(i, n, glm::vec3(0.0f, 0.5f, -3.0f) + n, glm::vec3(0.7f));
        }
      }
  }
};

TEST(RelightBounce, TheGroundPlaneIsThePlaneMostPixelsLieOnFacingTheCamera) {
  const glm::vec3 camera(0.0f, 1.0f, 5.0f);
  // Normals stored pointing down (a renderer's back-facing convention): the fit turns them up.
  for (const glm::vec3 stored : {glm::vec3(0, 1, 0), glm::vec3(0, -1, 0)}) {
    GroundScene scene(0.4f, stored);
    const auto g = relight::fitGroundPlane(scene.inputs(), camera);
    ASSERT_TRUE(g.has_value());
    EXPECT_NEAR(g->normal.y, 1.0f, 1e-5f);
    EXPECT_NEAR(g->point.y, -1.0f, 1e-5f);
    EXPECT_EQ(g->pixels, scene.floorPixels);
    EXPECT_NEAR(g->albedo.r, 0.3f, 1e-6f);
    EXPECT_NEAR(g->albedo.g, 0.4f, 1e-6f);
    EXPECT_NEAR(g->albedo.b, 0.5f, 1e-6f);
  }
  // A floor of 5 % of the frame loses to the wall (a quarter of it); none under a tenth is taken.
  GroundScene small(0.05f, {0, 1, 0});
  const auto wall = relight::fitGroundPlane(small.inputs(), camera);
  ASSERT_TRUE(wall.has_value());
  EXPECT_NEAR(wall->normal.z, 1.0f, 1e-5f);
  GroundScene ball(0.0f, {0, 1, 0});
  for (int c = 0; c < 3; ++c)
    for (int y = 0; y < ball.h / 4; ++y)
      for (int x = 0; x < ball.w; ++x) ball.N[c][size_t(y * ball.w + x)] = ball.P[c][size_t(y * ball.w + x)] = 0.0f;
  EXPECT_FALSE(relight::fitGroundPlane(ball.inputs(), camera).has_value()) << "a ball has no plane";
}

// A floor that reaches the frame's left edge only, a box on it, and a distant light a hair under
// the horizon from the right: the light's way from the box's lit side crosses the floor's plane
// some 10^9 off the frame to the right, where the floor does not reach. The crossing's pixel was
// an int of it, past what an int holds (undefined; on x86 the left edge, where the floor is).
TEST(RelightShadows, ACrossingFarOffTheFrameIsTestedAtTheEdgeItLiesBeyond) {
  json scene = withLights(lecture(), json::array({json{{"type", "distant"}, {"name", "low"}, {"from", {1.0, -1e-9, 0.0}},
                                                        {"to", {0, 0, 0}}, {"intensity", 3}}}));
  scene["objects"] = json::array(
      {{{"type", "plane"}, {"name", "ground"}, {"size", 30}, {"material", "ground"}, {"transform", {{"translate", {-15, 0, 0}}}}},
       {{"type", "box"}, {"name", "box"}, {"size", {1.5, 3, 1.5}}, {"center", {-3, 1.5, 0}}, {"material", "block"}}});
  const ShadowSwitch r = shadowsWithAndWithout(scratchDir(), scene, 32, "shadow_planes");
  EXPECT_GT(r.truthLit, 100u) << "the box's side facing the light";
  EXPECT_EQ(counter(r.with.node("relit"), "shadow_planes"), 2.0) << "the floor and the box's lit side";
  EXPECT_EQ(r.darkenedLit, 0u);
}

// The frame's planes: the floor and the wall, each where its pixels are, and continuing between
// them along a column where a bar across the whole frame hides the floor's rows.
TEST(RelightShadows, TheFramesPlanesAreTheFloorAndTheWallAndContinueBehindABarAcrossTheFrame) {
  const glm::vec3 camera(0.0f, 1.0f, 5.0f);
  GroundScene scene(0.4f, {0, 1, 0});
  const int bar = scene.h - 11;
  for (int y = bar - 1; y <= bar + 1; ++y)
    for (int x = 0; x < scene.w; ++x)
      scene.set(size_t(y * scene.w + x), glm::normalize(glm::vec3(float(x % 5) - 2.0f, 1.0f, 1.0f)),
                {float(x) * 0.2f - 6.0f, 0.3f, -2.0f}, glm::vec3(0.5f));
  // A pixel of the wall's normal at 1e20 (a sky dome): its distance is past a float, and 1 % of it
  // would have taken it onto the wall and the wall's point with it.
  scene.set(5, {0, 0, 1}, {1e20f, 1e20f, -1e20f}, glm::vec3(0.5f));
  const relight::FramePlanes f = relight::fitFramePlanes(scene.inputs(), camera);
  ASSERT_EQ(f.planes.size(), 2u);
  EXPECT_NEAR(f.planes[1].point.z, -6.0f, 1e-4f) << "the wall where it is";
  EXPECT_NEAR(f.planes[0].normal.y, 1.0f, 1e-5f) << "the floor, the larger, first";
  EXPECT_NEAR(f.planes[1].normal.z, 1.0f, 1e-5f) << "the wall";
  EXPECT_EQ(f.planes[0].pixels, scene.floorPixels - 3 * size_t(scene.w));
  EXPECT_EQ(f.planes[1].pixels, size_t(scene.w * (scene.h / 4) - 1));
  for (int x : {0, 17, scene.w - 1}) {
    EXPECT_TRUE(f.spans(0, x, bar)) << "behind the bar, between the floor's pixels in column " << x;
    EXPECT_TRUE(f.spans(0, x, scene.h - 1));
    EXPECT_FALSE(f.spans(0, x, scene.h / 2)) << "the ball above the floor";
    EXPECT_TRUE(f.spans(1, x, 0));
    EXPECT_FALSE(f.spans(1, x, scene.h / 2)) << "the ball below the wall";
  }
}

// Passes traced here of a ball (radius 1) on a floor (y = 0) running to the horizon, under a
// distant light: unshadowed Lambert light of albedo 0.5 as each pixel's radiance (what the bounce
// takes its emitters from), the ball's albedo `ballAlbedo` (0 for a metal, as Cycles' DiffCol).
struct BallOnFloor {
  static constexpr size_t w = 96, h = 72, n = w * h;
  relight::Setup setup;
  Light sun;
  std::vector<float> N[3], P[3], albedo[3], radiance[3], id;
  std::vector<bool> ball = std::vector<bool>(n, false);
  glm::vec3 floorRadiance{0.0f};
  BallOnFloor(glm::vec3 eye, float ballAlbedo) {
    setup.camera.position = eye;
    setup.camera.target = {0.0f, 0.6f, 0.0f};
    setup.camera.fovY = 50.0f;
    setup.camera.width = int(w);
    setup.camera.height = int(h);
    sun.type = LightType::Distant;
    sun.from = {2.0f, 1.5f, 1.5f};  // 31 degrees above the floor: its cosine there is 0.52
    sun.to = {0.0f, 0.0f, 0.0f};
    setup.lights.push_back({sun, {}});
    for (int c = 0; c < 3; ++c) N[c].assign(n, 0.0f), P[c].assign(n, 0.0f), albedo[c].assign(n, 0.0f), radiance[c].assign(n, 0.0f);
    id.assign(n, -1.0f);
    const CameraFrame f = setup.camera.frame();
    const glm::vec3 centre(0.0f, 1.0f, 0.0f);
    for (size_t y = 0; y < h; ++y)
      for (size_t x = 0; x < w; ++x) {
        const Ray r = f.ray(float(x) + 0.5f, float(y) + 0.5f);
        const glm::vec3 oc = r.origin - centre;
        const float b = glm::dot(oc, r.direction), disc = b * b - (glm::dot(oc, oc) - 1.0f);
        glm::vec3 hit, normal;
        const size_t i = y * w + x;
        if (disc > 0.0f && -b - std::sqrt(disc) > 0.0f) {
          hit = r.origin + (-b - std::sqrt(disc)) * r.direction;
          normal = glm::normalize(hit - centre);
          ball[i] = true;
        } else if (r.direction.y < 0.0f) {
          hit = r.origin - r.origin.y / r.direction.y * r.direction;
          normal = {0.0f, 1.0f, 0.0f};
        } else {
          continue;
        }
        const glm::vec3 L = 0.5f * lit(hit, normal);
        const float a = ball[i] ? ballAlbedo : 0.5f;
        for (int c = 0; c < 3; ++c) {
          N[c][i] = normal[c];
          P[c][i] = hit[c];
          albedo[c][i] = a;
          radiance[c][i] = a > 0.0f ? L[c] : 0.0f;
        }
        id[i] = ball[i] ? 1.0f : 0.0f;
      }
    floorRadiance = 0.5f * lit(glm::vec3(0.0f), glm::vec3(0, 1, 0));
  }
  glm::vec3 lit(const glm::vec3& at, const glm::vec3& normal) const {
    shading::LightSample sample;
    float distance = 0.0f;
    if (!sun.illuminate(at, sample, distance)) return glm::vec3(0.0f);
    return sample.Cl * std::max(0.0f, glm::dot(normal, sample.L));
  }
  relight::Inputs inputs(int rows) const {
    relight::Inputs in;
    in.width = int(w);
    in.height = rows;
    for (int c = 0; c < 3; ++c) in.N[size_t(c)] = N[c].data(), in.P[size_t(c)] = P[c].data(), in.albedo[size_t(c)] = albedo[c].data();
    return in;
  }
  std::vector<float> bounce(const relight::Inputs& in, const relight::GroundPlane* ground, bool specular) const {
    std::vector<float> out(3 * n, 0.0f);
    relight::addScreenSpaceBounce(setup, in, {radiance[0].data(), radiance[1].data(), radiance[2].data()},
                                  {out.data(), out.data() + n, out.data() + 2 * n}, ground, specular, 1);
    return out;
  }
  // With the tree cut at `cut` and gathered at one pixel of every `factor` x `factor`.
  std::vector<float> bounce(const relight::Inputs& in, const relight::BounceGeometry& geometry, bool specular, float cut,
                            int factor, relight::BounceCounts* counts = nullptr,
                            float agreement = relight::kBounceAgreement) const {
    std::vector<float> out(3 * n, 0.0f);
    const relight::BounceCounts c = relight::addScreenSpaceBounce(
        setup, in, geometry, {radiance[0].data(), radiance[1].data(), radiance[2].data()},
        {out.data(), out.data() + n, out.data() + 2 * n}, specular, cut, 2, factor, agreement);
    if (counts) *counts = c;
    return out;
  }
};

// A floor the frame does not show sends, through the ground plane, what it sends when shown: the
// ball's bounce gathered from the whole frame, then from the frame without the rows below the ball.
// The light's cosine on the floor is 0.52, so a patch lit without it would send twice too much.
TEST(RelightBounce, TheGroundPlaneSendsWhatTheFloorItStandsForSendsWhenShown) {
  const BallOnFloor scene({0.0f, 2.0f, 5.0f}, 0.5f);
  const size_t w = BallOnFloor::w, h = BallOnFloor::h;
  // The ball's lowest pixel row: the crop keeps it and loses the floor below it.
  size_t lowest = 0;
  for (size_t i = 0; i < BallOnFloor::n; ++i)
    if (scene.ball[i]) lowest = std::max(lowest, i / w);
  ASSERT_LT(lowest + 8, h) << "the frame must show floor in front of the ball";
  const int kept = int(lowest) + 1;
  auto ballBounce = [&](const relight::Inputs& in, const relight::GroundPlane* ground) {
    const std::vector<float> out = scene.bounce(in, ground, false);
    double sum = 0.0;
    for (size_t i = 0; i < size_t(kept) * w; ++i)
      if (scene.ball[i]) sum += out[i];
    return sum;
  };
  // Both with the plane, so the floor hidden behind and under the ball is an emitter in both: what
  // differs is only whether the floor in front of the ball comes from the screen or from the plane.
  const relight::Inputs whole = scene.inputs(int(h)), cropped = scene.inputs(kept);
  const auto plane = relight::fitGroundPlane(whole, scene.setup.camera.position);
  const auto croppedPlane = relight::fitGroundPlane(cropped, scene.setup.camera.position);
  ASSERT_TRUE(plane.has_value() && croppedPlane.has_value());
  EXPECT_NEAR(croppedPlane->normal.y, 1.0f, 1e-5f);
  EXPECT_NEAR(croppedPlane->point.y, 0.0f, 1e-4f);
  const double shown = ballBounce(whole, &*plane);
  const double standIn = ballBounce(cropped, &*croppedPlane), lost = ballBounce(cropped, nullptr);
  std::printf("[ figure ] ball's bounce, the floor in front of it out of the frame, against it shown: %.3f with the "
              "ground plane, %.3f without\n", standIn / shown, lost / shown);
  EXPECT_LT(lost, 0.5 * shown) << "the floor in front of the ball must matter for this test to mean anything";
  EXPECT_NEAR(standIn / shown, 1.0, 0.1);
}

// A copper ball reflects the lit floor through its GGX lobe: bounce_specular against the same
// integral over the floor, on a polar grid fine enough that no patch is wider than the lobe, out to
// where the ground plane's patches stop (16 times the ball's radius; the floor beyond would add
// 4 %). Measured 0.86: the shortfall is at grazing pixels near the silhouette, which reflect the
// floor close by at grazing angles, where the screen's emitters stand for 2 x 2 pixels each.
TEST(RelightBounce, AMetalReflectsTheLitFloorItsLobeSees) {
  BallOnFloor scene({0.0f, 6.0f, 4.0f}, 0.0f);
  const json floorJson = {{"model", "lambert"}};
  const json copperJson = {{"model", "principled"}, {"base_color", {0.95, 0.64, 0.54}}, {"metallic", 1}, {"roughness", 0.35}};
  JsonReader floorReader(floorJson, "test", "$"), copperReader(copperJson, "test", "$");
  std::shared_ptr<const shading::Model> copper = shading::createModel(copperReader);
  scene.setup.materials = {shading::createModel(floorReader), copper};
  scene.setup.perId = true;
  relight::Inputs in = scene.inputs(int(BallOnFloor::h));
  in.id = scene.id.data();
  const auto plane = relight::fitGroundPlane(in, scene.setup.camera.position);
  ASSERT_TRUE(plane.has_value());
  const std::vector<float> diffuseOnly = scene.bounce(in, &*plane, false), glossy = scene.bounce(in, &*plane, true);
  // The reference: every patch of the floor a lit Lambert emitter, summed through the model's own
  // illuminate() (no widening: the patches subtend less than the lobe).
  std::vector<shading::LightSample> floor;
  for (int ring = 0; ring < 200; ++ring) {
    const double r0 = 16.0 * std::pow(ring / 200.0, 2.0), r1 = 16.0 * std::pow((ring + 1) / 200.0, 2.0);
    const int around = 32 + 4 * ring;
    for (int k = 0; k < around; ++k) {
      const double rm = 0.5 * (r0 + r1), phi = 2 * 3.14159265358979 * (k + 0.5) / around;
      const double area = 3.14159265358979 * (r1 * r1 - r0 * r0) / around;
      floor.push_back({glm::vec3(float(rm * std::cos(phi)), 0.0f, float(rm * std::sin(phi))), glm::vec3(float(area))});
    }
  }
  double got = 0, want = 0, without = 0;
  size_t pixels = 0;
  const glm::vec3 eye = scene.setup.camera.position;
  for (size_t i = 0; i < BallOnFloor::n; i += 3) {
    if (!scene.ball[i]) continue;
    const glm::vec3 P(scene.P[0][i], scene.P[1][i], scene.P[2][i]), n(scene.N[0][i], scene.N[1][i], scene.N[2][i]);
    const shading::SurfacePoint sp{n, glm::normalize(eye - P), glm::vec3(1, 0, 0), glm::vec3(0.0f)};
    glm::vec3 sum(0.0f);
    for (const auto& patch : floor) {
      const glm::vec3 d = patch.L - P;  // the patch's centre, its area in Cl
      const float r2 = glm::dot(d, d), r = std::sqrt(r2);
      const float cosFloor = -d.y / r, cosBall = glm::dot(d, n) / r;
      if (cosFloor <= 0.0f || cosBall <= 0.0f) continue;
      const float omega = cosFloor * patch.Cl.x / r2;
      sum += copper->illuminate(sp, {d / r, scene.floorRadiance * (omega / 3.14159265f)}).specular;
    }
    want += sum.g;
    got += glossy[BallOnFloor::n + i];
    without += diffuseOnly[BallOnFloor::n + i];
    ++pixels;
  }
  std::printf("[ figure ] copper ball over a lit floor, %zu pixels: glossy bounce %.4g against %.4g integrated "
              "(ratio %.3f)\n", pixels, got, want, got / want);
  ASSERT_GT(want, 0.0);
  EXPECT_EQ(without, 0.0) << "a metal has no diffuse bounce";
  // Measured 0.864; the floor it misses is named above, so more would be a gain, less a loss.
  EXPECT_GT(got / want, 0.83);
  EXPECT_LT(got / want, 1.05);
  // Weighted by coverage, as the direct light is: a pixel half covered reflects half.
  const std::vector<float> half(BallOnFloor::n, 0.5f);
  in.coverage = half.data();
  const std::vector<float> halfGlossy = scene.bounce(in, &*plane, true);
  double halfGot = 0;
  for (size_t i = 0; i < BallOnFloor::n; i += 3)
    if (scene.ball[i]) halfGot += halfGlossy[BallOnFloor::n + i];
  EXPECT_NEAR(halfGot, 0.5 * got, 1e-5 * got);
}

// The copper ball on its floor with a plastic floor: both lobes, diffuse and glossy, bounce.
struct GlossyBallOnFloor : BallOnFloor {
  std::shared_ptr<const shading::Model> copper, floorModel;
  relight::Inputs in;
  std::optional<relight::GroundPlane> plane;
  explicit GlossyBallOnFloor(float ballAlbedo = 0.0f) : BallOnFloor({0.0f, 3.0f, 4.0f}, ballAlbedo) {
    const json floorJson = {{"model", "principled"}, {"base_color", {0.5, 0.5, 0.5}}, {"roughness", 0.5}, {"cs", "diffuse"}};
    const json copperJson = {{"model", "principled"}, {"base_color", {0.95, 0.64, 0.54}}, {"metallic", 1}, {"roughness", 0.25}};
    JsonReader floorReader(floorJson, "test", "$"), copperReader(copperJson, "test", "$");
    floorModel = shading::createModel(floorReader);
    copper = shading::createModel(copperReader);
    setup.materials = {floorModel, copper};
    setup.perId = true;
    in = inputs(int(h));
    in.id = id.data();
    plane = relight::fitGroundPlane(in, setup.camera.position);
  }
  // The ball's worst pixel of `got` against `want` (any channel), as a fraction of `want`'s peak there.
  double ballWorstOfPeak(const std::vector<float>& got, const std::vector<float>& want) const {
    double peak = 0.0, worst = 0.0;
    for (size_t i = 0; i < n; ++i)
      if (ball[i])
        for (size_t c = 0; c < 3; ++c) {
          peak = std::max(peak, double(want[c * n + i]));
          worst = std::max(worst, std::fabs(double(got[c * n + i]) - want[c * n + i]));
        }
    return worst / peak;
  }
  // RMSE of `got` against `want` over the surface pixels, as a fraction of `want`'s RMS.
  double relativeError(const std::vector<float>& got, const std::vector<float>& want) const {
    double e = 0, r = 0;
    for (size_t k = 0; k < got.size(); ++k) {
      e += (double(got[k]) - want[k]) * (double(got[k]) - want[k]);
      r += double(want[k]) * want[k];
    }
    return std::sqrt(e / r);
  }
};

// The emitters' tree: the error against every emitter falls as the cut tightens, and at the
// cut the docs give (0.2 rad) a pixel takes a small part of the emitters. The figures are the
// bounce's alone (diffuse and glossy), not a relight's, where the direct light dilutes them.
TEST(RelightBounce, TheTreesCutApproachesEveryEmitterAsItTightens) {
  const GlossyBallOnFloor scene;
  ASSERT_TRUE(scene.plane.has_value());
  const relight::BounceGeometry geometry = relight::bounceGeometry(scene.setup, scene.in, &*scene.plane);
  const std::vector<float> exact = scene.bounce(scene.in, geometry, true, 0.0f, 1);
  // The tree's path at cut 0 is the old loop: the same sum, bit for bit.
  EXPECT_EQ(scene.bounce(scene.in, &*scene.plane, true), exact);
  double last = 0.0;
  for (float cut : {0.05f, 0.1f, 0.2f, 0.4f}) {
    relight::BounceCounts counts;
    const double error = scene.relativeError(scene.bounce(scene.in, geometry, true, cut, 1, &counts), exact);
    const double perPixel = counts.clusters / double(counts.receivers);
    std::printf("[ figure ] cut %.2f: bounce error %.4f of its RMS, %.0f of %zu emitters per pixel\n", cut, error,
                perPixel, geometry.sites.size());
    EXPECT_GT(error, last) << "a looser cut is never more accurate here";
    // Measured 0.030 at the docs' cut, with 0.15 of the emitters per pixel: the ball sits on the
    // floor, whose emitters crowd round it.
    if (cut >= 0.2f) {
      EXPECT_LT(perPixel, 0.2 * double(geometry.sites.size()));
    }
    if (cut == 0.2f) {
      EXPECT_LT(error, 0.035);
    }
    last = error;
  }
}

// A model that forwards to another and says nothing of its lobe's share (Model::specularShare's
// default, 1): the same material as the tree saw every lobe before it was told the share.
class WithoutShare final : public shading::Model {
 public:
  explicit WithoutShare(std::shared_ptr<const shading::Model> m) : m_(std::move(m)) {}
  glm::vec3 ambient(const shading::SurfacePoint& s, const glm::vec3& Ia) const override { return m_->ambient(s, Ia); }
  shading::Response illuminate(const shading::SurfacePoint& s, const shading::LightSample& l) const override {
    return m_->illuminate(s, l);
  }
  void illuminateBatch(const shading::SurfacePoint* sp, const shading::LightSample* ls, const uint8_t* lit,
                       shading::Response* sum, size_t n) const override {
    m_->illuminateBatch(sp, ls, lit, sum, n);
  }
  glm::vec3 specularFromAreas(const shading::SurfacePoint& sp, const shading::LightSample* ls, const float* solidAngle,
                              size_t n) const override {
    return m_->specularFromAreas(sp, ls, solidAngle, n);
  }
  float specularLobeWidth() const override { return m_->specularLobeWidth(); }

 private:
  std::shared_ptr<const shading::Model> m_;
};

// A dielectric's lobe carries a small share of what its pixel sends (Model::specularShare), so the
// tree resolves its sources less finely: a pale plastic ball (DiffCol 0.6) of the copper's
// roughness over the lit floor takes fewer clusters per pixel than the same plastic saying nothing
// of its share, and its bounce (diffuse and glossy) is as close to every emitter's; gathered at a
// reduced resolution, it is shared more widely.
TEST(RelightBounce, ADielectricsDimLobeResolvesItsSourcesLessFinely) {
  GlossyBallOnFloor scene(0.6f);
  ASSERT_TRUE(scene.plane.has_value());
  const json plasticJson = {{"model", "principled"}, {"base_color", {0.6, 0.6, 0.6}}, {"roughness", 0.25}, {"cs", "diffuse"}};
  JsonReader reader(plasticJson, "test", "$");
  const std::shared_ptr<const shading::Model> plastic = shading::createModel(reader);
  scene.setup.materials[1] = plastic;
  const relight::BounceGeometry geometry = relight::bounceGeometry(scene.setup, scene.in, &*scene.plane);
  const std::vector<float> exact = scene.bounce(scene.in, geometry, true, 0.0f, 1);
  relight::BounceCounts told, untold;
  const double toldError = scene.relativeError(scene.bounce(scene.in, geometry, true, 0.2f, 1, &told), exact);
  scene.setup.materials[1] = std::make_shared<WithoutShare>(plastic);
  EXPECT_EQ(scene.bounce(scene.in, geometry, true, 0.0f, 1), exact);  // the same material
  const double untoldError = scene.relativeError(scene.bounce(scene.in, geometry, true, 0.2f, 1, &untold), exact);
  const double toldPerPixel = told.clusters / double(told.receivers);
  const double untoldPerPixel = untold.clusters / double(untold.receivers);
  std::printf("[ figure ] cut 0.2, a plastic ball's share told: bounce error %.4f of its RMS with %.0f clusters per "
              "pixel; not told: %.4f with %.0f\n", toldError, toldPerPixel, untoldError, untoldPerPixel);
  EXPECT_LT(toldPerPixel, 0.95 * untoldPerPixel);  // measured 0.90: the floor receivers are most of them
  EXPECT_LT(toldError, untoldError + 0.005);

  // Gathered at one pixel of 4 x 4, a dim lobe's light is shared between normals further apart
  // (the reflection may move further for the same error in the pixel): fewer of the ball's pixels
  // gather for themselves. On this small curved ball that costs accuracy: measured 0.0624 of the
  // bounce's RMS against 0.0445 (and at 2 x 2, 0.084 against 0.053): docs/relight.md says so.
  constexpr int kFactor = 4;
  relight::BounceCounts toldReduced, untoldReduced;
  const double untoldReducedError =
      scene.relativeError(scene.bounce(scene.in, geometry, true, 0.0f, kFactor, &untoldReduced), exact);
  scene.setup.materials[1] = plastic;
  const double toldReducedError = scene.relativeError(scene.bounce(scene.in, geometry, true, 0.0f, kFactor, &toldReduced), exact);
  std::printf("[ figure ] factor 4: told, %zu receivers gathered for themselves, bounce error %.4f of its RMS; not "
              "told, %zu and %.4f\n", toldReduced.gatheredAlone, toldReducedError, untoldReduced.gatheredAlone,
              untoldReducedError);
  EXPECT_LT(toldReduced.gatheredAlone, untoldReduced.gatheredAlone / 2);
  EXPECT_LT(toldReducedError, 1.5 * untoldReducedError);
}

// The bounce gathered at one pixel of every 4 x 4: within a surface it is the full resolution's
// to a few per cent; a pixel on the ball's silhouette does not take the floor's gather behind it
// (nor the floor the ball's), so the ball's worst pixel stays close.
TEST(RelightBounce, AReducedResolutionSharesAGatherOnlyWithinASurface) {
  const GlossyBallOnFloor scene;
  const relight::BounceGeometry geometry = relight::bounceGeometry(scene.setup, scene.in, &*scene.plane);
  const std::vector<float> full = scene.bounce(scene.in, geometry, true, 0.0f, 1);
  relight::BounceCounts counts;
  const std::vector<float> reduced = scene.bounce(scene.in, geometry, true, 0.0f, 4, &counts);
  const double error = scene.relativeError(reduced, full);
  const double ballWorst = scene.ballWorstOfPeak(reduced, full);
  std::printf("[ figure ] factor 4: bounce error %.4f of its RMS; the ball's worst pixel off by %.3f of its peak; %zu "
              "of %zu receivers gathered for themselves\n", error, ballWorst, counts.gatheredAlone, counts.receivers);
  EXPECT_LT(error, 0.05);
  EXPECT_LT(ballWorst, 0.25);
  EXPECT_GT(counts.gatheredAlone, 0u) << "the silhouette's pixels share with no block";
  EXPECT_LT(counts.receivers, BallOnFloor::n / 4) << "most pixels take a block's gather";
}

// Gathered at one block of 4 x 4, and the blocks between taken from those round them where their
// light agrees to a tenth of the bounce (relight::kBounceAgreement): the floor's bounce from the
// pale plastic ball falls off within a few blocks of it, so the agreement takes few blocks here and
// the error stays what gathering every block gives (agreement 0: only blocks whose neighbours send
// the same, nothing, are taken); taken whatever their light, the blocks lose accuracy, but never
// take another surface's. (On the family's frames, whose floors and walls are lit by the lights,
// it halves the receivers: docs/relight.md, "The bounce at a reduced resolution".)
TEST(RelightBounce, BlocksBetweenTakeTheGathersRoundThemOnlyWhereTheyAgree) {
  GlossyBallOnFloor scene(0.6f);
  const json plasticJson = {{"model", "principled"}, {"base_color", {0.6, 0.6, 0.6}}, {"roughness", 0.25}, {"cs", "diffuse"}};
  JsonReader reader(plasticJson, "test", "$");
  scene.setup.materials[1] = shading::createModel(reader);
  const relight::BounceGeometry geometry = relight::bounceGeometry(scene.setup, scene.in, &*scene.plane);
  const std::vector<float> full = scene.bounce(scene.in, geometry, true, 0.0f, 1);
  relight::BounceCounts every, agreeing, loose;
  const double everyError = scene.relativeError(scene.bounce(scene.in, geometry, true, 0.0f, 4, &every, 0.0f), full);
  const double agreeingError = scene.relativeError(scene.bounce(scene.in, geometry, true, 0.0f, 4, &agreeing), full);
  const std::vector<float> looseBounce = scene.bounce(scene.in, geometry, true, 0.0f, 4, &loose, 10.0f);
  const double looseError = scene.relativeError(looseBounce, full), ballWorst = scene.ballWorstOfPeak(looseBounce, full);
  std::printf("[ figure ] factor 4: every block gathered, %zu receivers, bounce error %.4f of its RMS; taken where "
              "they agree to 0.1, %zu receivers (%zu blocks taken), %.4f; to 10, %zu receivers, %.4f, the ball's worst "
              "pixel off by %.3f of its peak\n",
              every.receivers, everyError, agreeing.receivers, agreeing.interpolated, agreeingError, loose.receivers,
              looseError, ballWorst);
  // Measured 532, 523 and 319 receivers; 0.0624, 0.0628 and 0.0664 of the bounce's RMS.
  EXPECT_LE(agreeing.receivers, every.receivers);
  EXPECT_GE(agreeing.interpolated, every.interpolated);
  EXPECT_LT(agreeingError, everyError + 0.001);
  // What the agreement guards: taking every block between from its neighbours, by the ball too.
  EXPECT_LT(loose.receivers, agreeing.receivers * 4 / 5);
  EXPECT_GT(looseError, agreeingError + 0.002);
  // But only from blocks on its own surface, whatever the agreement: measured 0.0664 and the ball's
  // worst pixel 0.125 of its peak (0.29 and 0.26 where a ball's block took the floor's gathers).
  EXPECT_LT(looseError, 0.08);
  EXPECT_LT(ballWorst, 0.18);
}

TEST(LightMix, EqualsARenderWithTheChangedLights) {
  const std::string dir = scratchDir();
  const json scene = lecture();
  const std::string passes = writePasses(dir, scene, 1, {});
  const json mix = {{"key", {{"intensity", 2.0}, {"color", {1.0, 0.8, 0.6}}}},
                    {"spot", {{"intensity", 0.5}}},
                    {"sun", {{"intensity", 0.0}}}};
  // The same change made in the scene: intensities scaled, colours multiplied.
  json changed = scene;
  for (auto& l : changed["lights"]) {
    const std::string name = l.value("name", "");
    if (!mix.contains(name)) continue;
    l["intensity"] = l["intensity"].get<double>() * mix[name]["intensity"].get<double>();
    if (mix[name].contains("color")) {
      json c = l.value("color", json{1.0, 1.0, 1.0});
      for (int k = 0; k < 3; ++k) c[k] = c[k].get<double>() * mix[name]["color"][k].get<double>();
      l["color"] = c;
    }
  }
  const Image ref = renderJson(changed, 1, {});
  const GraphRun r = runGraph(dir, {{"passes", {{"op", "read"}, {"file", passes}}},
                                    {"mixed", {{"op", "light_mix"}, {"passes", "passes"}, {"lights", mix}}}},
                              "mixed");
  expectFirstHitBeauty(r.image, readExr(passes), ref, "light_mix vs render, beauty");
  for (const char* layer : {"diffuse", "specular", "diffuse_key", "specular_key", "diffuse_spot", "diffuse_sun"}) {
    const LayerError e = compareLayers(r.image, layer, ref, layer);
    std::printf("[ figure ] light_mix vs render, %s: max abs %.3g, peak %.3g, relative %.3g\n",
                layer, e.maxAbs, e.peak, e.relative());
    if (std::string(layer) != "diffuse_sun") {
      EXPECT_GT(e.peak, 0.01) << layer;
    }
    EXPECT_LE(e.relative(), 1e-5) << layer;
  }
}

TEST(LightMix, UnknownLightIsAnErrorNamingTheLights) {
  const std::string dir = scratchDir();
  const std::string passes = writePasses(dir, lecture(), 1, {"diffuse_key", "specular_key", "diffuse_spot"});
  try {
    runGraph(dir, {{"passes", {{"op", "read"}, {"file", passes}}},
                   {"mixed", {{"op", "light_mix"}, {"passes", "passes"}, {"lights", {{"kee", {{"intensity", 2}}}}}}}},
             "mixed");
    FAIL() << "expected an error";
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("node 'mixed'"), std::string::npos) << m;
    EXPECT_NE(m.find("parameter 'lights'"), std::string::npos) << m;
    EXPECT_NE(m.find("no light 'kee'"), std::string::npos) << m;
    EXPECT_NE(m.find("key, spot"), std::string::npos) << m;
  }
}

TEST(Relight, BackgroundAndNaNGiveFiniteOutputAndAreCounted) {
  const std::string dir = scratchDir();
  Image passes = renderJson(lecture(), 1, {"beauty", "N", "P", "albedo", "material", "diffuse_key", "specular_key"});
  // Poison some surface pixels: NaN in N, Inf in P, NaN in the albedo, NaN in the beauty.
  const auto& id = *passes.channel("material.id").data;
  std::vector<size_t> surface;
  size_t background = 0;
  for (size_t i = 0; i < id.size(); ++i) (id[i] >= 0 ? surface.push_back(i) : void(++background));
  ASSERT_GT(surface.size(), 4000u);
  ASSERT_GT(background, 100u);
  Image poisoned(passes.width(), passes.height());
  poisoned.camera = passes.camera;
  poisoned.attributes = passes.attributes;
  const char* targets[] = {"N.X", "P.Y", "albedo.G", "G"};
  for (const auto& c : passes.channels()) {
    std::vector<float> data = *c.data;
    for (int k = 0; k < 4; ++k)
      if (c.name == targets[k])
        for (size_t j = size_t(k); j < 40; j += 4) data[surface[j * 97]] = k == 1 ? INFINITY : NAN;
    poisoned.addChannel(c.name, std::move(data));
  }
  const std::string file = dir + "/poisoned.exr";
  writeExr(poisoned, file);
  json node = relightNode({kPoint, kDistant});
  node["beauty"] = "passes.beauty";
  node["old_diffuse"] = "passes.diffuse_key";
  node["old_specular"] = "passes.specular_key";
  const GraphRun r = runGraph(dir, {{"passes", {{"op", "read"}, {"file", file}}}, {"relit", node}}, "relit");
  for (const auto& c : r.image.channels())
    for (float v : *c.data) ASSERT_TRUE(std::isfinite(v)) << c.name;
  const auto& s = r.result.node("relit");
  EXPECT_EQ(counter(s, "non_finite_pixels"), 40.0);
  EXPECT_EQ(counter(s, "background_pixels"), double(background));
  EXPECT_EQ(counter(s, "unlit_pixels"), double(background + 40));
  // Background pixels keep the beauty (the background colour); poisoned ones are 0.
  const auto& outR = *r.image.channel("R").data;
  for (size_t i = 0; i < id.size(); ++i)
    if (id[i] < 0) {
      ASSERT_EQ(outR[i], (*passes.channel("R").data)[i]);
    }
  EXPECT_EQ((*r.image.channel("diffuse.R").data)[surface[0]], 0.0f);

  // N = P = 0 is background even without a material id (a uniform material, as for Cycles files).
  json uniform = {{"op", "relight"}, {"N", "passes.N"}, {"P", "passes.P"}, {"albedo", "passes.albedo"},
                  {"lights", json::array({kPoint})}, {"material", {{"model", "lambert"}}}};
  const GraphRun u = runGraph(dir + "/uniform", {{"passes", {{"op", "read"}, {"file", file}}}, {"relit", uniform}},
                              "relit");
  EXPECT_EQ(counter(u.result.node("relit"), "unlit_pixels"), double(background + 30));  // the beauty's NaN is not read
}

TEST(Relight, DeltaModeRebuildsTheBeautyOfAMovedLight) {
  const std::string dir = scratchDir();
  const std::string passes = writePasses(dir, lecture(), 1, {});
  // The key light moved and recoloured; the reference renders it without shadows, the others as they were.
  json moved = lecture()["lights"];
  json key;
  for (auto& l : moved)
    if (l.value("name", "") == "key") {
      l["from"] = {2, 5, 6};
      l["color"] = {1.0, 0.7, 0.5};
      key = l;
      l["shadows"] = false;
    }
  const Image ref = renderJson(withLights(lecture(), moved), 1, {"beauty", "reflection"});
  json node = relightNode(json::array({key}));
  node["beauty"] = "passes.beauty";
  node["old_diffuse"] = "passes.diffuse_key";
  node["old_specular"] = "passes.specular_key";
  const GraphRun r = runGraph(dir, {{"passes", {{"op", "read"}, {"file", passes}}}, {"relit", node}}, "relit");
  expectFirstHitBeauty(r.image, readExr(passes), ref, "delta-mode beauty vs render with the moved key light");
}

// A downstream node that reads one channel of a layer demands only that channel; the kernel
// writes a layer's R G B together, so the one channel must still be computed, not left at 0.
TEST(Relight, OneDemandedChannelOfALayerEqualsTheWholeLayersChannel) {
  const std::string dir = scratchDir();
  const std::string passes = writePasses(dir, lecture(), 1, {});
  const json key = json::array({{{"type", "point"}, {"name", "key"}, {"from", {3, 5, 5}}, {"intensity", 32}}});
  const json nodes = {{"passes", {{"op", "read"}, {"file", passes}}}, {"relit", relightNode(key)}};
  json picked = nodes;
  picked["one"] = {{"op", "shuffle"}, {"inputs", {"relit"}}, {"channels", {"Y=diffuse.G"}}};
  // Two runs: in one run the whole layer's demand would reach the relight too.
  const GraphRun one = runGraph(dir + "/one", picked, "one");
  const GraphRun whole = runGraph(dir + "/whole", nodes, "relit");
  const std::vector<float>& values = *one.image.channel("Y").data;
  const std::vector<float>& expected = *whole.image.channel("diffuse.G").data;
  ASSERT_EQ(values.size(), expected.size());
  size_t lit = 0;
  for (size_t i = 0; i < values.size(); ++i) {
    ASSERT_EQ(values[i], expected[i]) << "pixel " << i;
    lit += expected[i] > 0.0f;
  }
  EXPECT_GT(lit, values.size() / 10) << "the key light should light a good part of the frame";
}

// "enabled": false, which prism view's on/off writes: the light lights nothing, its passes stay
// (black) so that no layer appears or goes with the switch, and everything else it had is kept.
TEST(Relight, ALightSwitchedOffLightsNothingAndKeepsItsPasses) {
  const std::string dir = scratchDir();
  const std::string passes = writePasses(dir, lecture(), 1, {});
  const json key = {{"type", "point"}, {"name", "key"}, {"from", {3, 5, 5}}, {"intensity", 32}};
  const json fill = {{"type", "point"}, {"name", "fill"}, {"from", {-4, 3, 5}}, {"intensity", 20}};
  // Blender's own keys, as camera.json writes them: the switch sits beside them.
  const json rim = {{"name", "rim"}, {"type", "POINT"}, {"location", {0, -3, 4}}, {"energy", 800}};
  const auto run = [&](const std::string& sub, const json& lights) {
    return runGraph(dir + "/" + sub, {{"passes", {{"op", "read"}, {"file", passes}}}, {"relit", relightNode(lights)}},
                    "relit");
  };
  json offFill = fill, offRim = rim;
  offFill["enabled"] = false;
  offRim["enabled"] = false;
  json onKey = key;
  onKey["enabled"] = true;
  const GraphRun keyAlone = run("alone", json::array({key}));
  const GraphRun off = run("off", json::array({onKey, offFill, offRim}));
  const GraphRun on = run("on", json::array({key, fill, rim}));
  for (const char* layer : {"diffuse_fill", "specular_fill", "diffuse_rim", "specular_rim"})
    for (const char* c : {"R", "G", "B"}) {
      const std::vector<float>& v = *off.image.channel(joinChannelName(layer, c)).data;
      EXPECT_TRUE(std::all_of(v.begin(), v.end(), [](float x) { return x == 0.0f; })) << layer << "." << c;
    }
  size_t brighter = 0;
  for (const char* c : {"R", "G", "B"}) {
    const std::string ch = joinChannelName("lighting", c);
    const std::vector<float>&a = *off.image.channel(ch).data, &b = *keyAlone.image.channel(ch).data,
                      &all = *on.image.channel(ch).data;
    ASSERT_EQ(a.size(), b.size());
    for (size_t i = 0; i < a.size(); ++i) {
      ASSERT_EQ(a[i], b[i]) << ch << " pixel " << i;
      brighter += all[i] > b[i] + 1e-4f;
    }
  }
  // Switched on, the same lights do light the frame (so the comparison above could fail).
  EXPECT_GT(brighter, keyAlone.image.pixelCount() / 10);
  // Solo: the soloed light alone, whatever the others' switches say.
  json soloKey = key;
  soloKey["solo"] = true;
  const GraphRun solo = run("solo", json::array({fill, soloKey, rim}));
  for (const char* c : {"R", "G", "B"}) {
    const std::string ch = joinChannelName("lighting", c);
    EXPECT_EQ(*solo.image.channel(ch).data, *keyAlone.image.channel(ch).data) << ch;
  }
  try {
    json bad = fill;
    bad["enabled"] = "no";
    run("bad", json::array({key, bad}));
    ADD_FAILURE() << "expected an error for enabled: \"no\"";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("parameter 'lights'[1].enabled: expected true or false"), std::string::npos)
        << e.what();
  }
}

TEST(Relight, CyclesPassesWithACameraFromParameters) {
  // Blender writes no camera; any camera position works for a Lambert material (no V), so the
  // result is the closed form Kd·Cs·Cl·max(N·L, 0) computed here from the passes.
  const std::string dir = scratchDir();
  const json sun = {{"type", "distant"}, {"from", {1, -2, 3}}, {"to", {0, 0, 0}}, {"intensity", 1.0}};
  json node = {{"op", "relight"},
               {"N", "cycles.Normal"},
               {"P", "cycles.Position"},
               {"albedo", "cycles.DiffCol"},
               {"lights", json::array({sun})},
               {"material", {{"model", "lambert"}, {"Kd", 1.0}}},
               {"camera", {{"from", {0, -8, 3}}, {"to", {0, 0, 1}}, {"up", {0, 0, 1}}, {"fov", 40}}}};
  const GraphRun r = runGraph(
      dir, {{"cycles", {{"op", "read"}, {"file", sourcePath("tests/data/cycles-3.4-passes.exr")}}}, {"relit", node}},
      "relit");
  const Image c = readExr(sourcePath("tests/data/cycles-3.4-passes.exr"));
  const glm::vec3 L = glm::normalize(glm::vec3(1, -2, 3));
  double maxErr = 0, peak = 0;
  for (size_t i = 0; i < c.pixelCount(); ++i) {
    glm::vec3 N((*c.channel("ViewLayer.Normal.X").data)[i], (*c.channel("ViewLayer.Normal.Y").data)[i],
                (*c.channel("ViewLayer.Normal.Z").data)[i]);
    // A shorter normal may be a silhouette's, lit as its two surfaces (RelightEdges).
    if (glm::dot(N, N) < relight::kEdgeNormal * relight::kEdgeNormal) continue;
    N = glm::normalize(N);
    const double want = (*c.channel("ViewLayer.DiffCol.R").data)[i] * std::max(0.0f, glm::dot(N, L));
    maxErr = std::max(maxErr, std::fabs((*r.image.channel("diffuse.R").data)[i] - want));
    peak = std::max(peak, want);
  }
  EXPECT_GT(peak, 0.1);
  EXPECT_LE(maxErr / peak, 1e-5);
}

TEST(Relight, ErrorsNameTheNodeAndParameter) {
  const std::string dir = scratchDir();
  const std::string passes = writePasses(dir, lecture(), 1, {"N", "P", "albedo"});
  auto expectError = [&](const json& relit, const std::string& part) {
    try {
      runGraph(dir, {{"passes", {{"op", "read"}, {"file", passes}}}, {"relit", relit}}, "relit");
      ADD_FAILURE() << "expected an error with " << part;
    } catch (const Error& e) {
      const std::string m = e.what();
      EXPECT_NE(m.find("node 'relit'"), std::string::npos) << m;
      EXPECT_NE(m.find(part), std::string::npos) << m;
    }
  };
  json bad = {{"op", "relight"}, {"N", "passes.N"}, {"P", "passes.P"}, {"albedo", "passes.albedo"},
              {"material", {{"model", "lambert"}}}};
  bad["lights"] = {{{"type", "point"}, {"from", {0, 1, 0}}, {"intensty", 3}}};
  expectError(bad, "parameter 'lights'[0].intensty: unknown field");
  bad["lights"] = {{{"type", "point"}, {"from", {0, 1, 0}}}};
  bad["material"] = {{"model", "lambrt"}};
  expectError(bad, "parameter 'material'.model");
  bad.erase("material");
  expectError(bad, "parameter 'material'");  // no material and no id input
}

namespace {

// fresnel_mix over the local and reflected passes, plus the background the local pass lacks.
GraphRun fresnelRebuild(const std::string& dir, const std::string& passes) {
  return runGraph(dir,
                  {{"passes", {{"op", "read"}, {"file", passes}}},
                   {"mixed", {{"op", "fresnel_mix"}, {"a", "passes.local"}, {"b", "passes.reflected"}, {"N", "passes.N"},
                              {"P", "passes.P"}, {"id", "passes.material"}}},
                   {"rebuilt", {{"op", "add"}, {"inputs", {"mixed", "passes.background"}}}}},
                  "rebuilt");
}

json fresnelScene() { return readJsonFile(sourcePath("graphs/scenes/fresnel.json")); }

// Largest |rebuilt − beauty| over pixels split by grazing (|N·V| < 0.25) or not, relative to the peak.
struct SplitError {
  double grazing = 0, other = 0, peak = 0;
  size_t grazingPixels = 0;
};
SplitError splitError(const Image& rebuilt, const Image& passes) {
  SplitError e;
  const Camera cam = *passes.camera;
  const auto& id = *passes.channel("material.id").data;
  for (size_t i = 0; i < id.size(); ++i) {
    const glm::vec3 N((*passes.channel("N.X").data)[i], (*passes.channel("N.Y").data)[i],
                      (*passes.channel("N.Z").data)[i]);
    const glm::vec3 P((*passes.channel("P.X").data)[i], (*passes.channel("P.Y").data)[i],
                      (*passes.channel("P.Z").data)[i]);
    const bool grazing = id[i] >= 0 && std::fabs(glm::dot(N, glm::normalize(cam.position - P))) < 0.25f;
    e.grazingPixels += grazing;
    for (const char* c : {"R", "G", "B"}) {
      const double want = (*passes.channel(c).data)[i];
      const double err = std::fabs((*rebuilt.channel(c).data)[i] - want);
      e.peak = std::max(e.peak, want);
      (grazing ? e.grazing : e.other) = std::max(grazing ? e.grazing : e.other, err);
    }
  }
  return e;
}

const std::vector<std::string> kFresnelPasses = {"beauty", "local", "reflected", "background", "N", "P", "material"};

}  // namespace

TEST(FresnelMix, RebuildsTheRenderersFresnelBlendAt1Spp) {
  const std::string dir = scratchDir();
  const std::string passes = writePasses(dir, fresnelScene(), 1, kFresnelPasses);
  const GraphRun r = fresnelRebuild(dir, passes);
  const Image p = readExr(passes);
  const LayerError e = compareLayers(r.image, "", p, "");
  const SplitError s = splitError(r.image, p);
  std::printf("[ figure ] fresnel_mix(local, reflected) + background vs beauty, 1 spp: max abs %.3g, peak %.3g, "
              "relative %.3g; at grazing angles (|N.V| < 0.25, %zu pixels) %.3g, elsewhere %.3g of peak\n",
              e.maxAbs, e.peak, e.relative(), s.grazingPixels, s.grazing / s.peak, s.other / s.peak);
  EXPECT_GT(e.peak, 0.5);
  EXPECT_GT(s.grazingPixels, 50u);
  EXPECT_LE(e.relative(), 1e-5);
  // The test is not vacuous: the reflection changes the beauty by much more than the tolerance.
  const LayerError local = compareLayers(p, "local", p, "");
  EXPECT_GT(local.maxAbs, 0.05);
}

TEST(FresnelMix, ErrorAtAntialiasedEdgesAt16Spp) {
  const std::string dir = scratchDir();
  const std::string passes = writePasses(dir, fresnelScene(), 16, kFresnelPasses);
  const GraphRun r = fresnelRebuild(dir, passes);
  const Image p = readExr(passes);
  const SplitError s = splitError(r.image, p);
  const LayerError e = compareLayers(r.image, "", p, "");
  std::printf("[ figure ] fresnel_mix rebuild vs beauty, 16 spp: max %.3g of peak; at grazing angles %.3g, "
              "elsewhere %.3g\n", e.relative(), s.grazing / s.peak, s.other / s.peak);
  // One F for the pixel's mean N and P instead of the mean of each sample's F, and one material
  // for a pixel that straddles two: small inside, largest at silhouettes, where F changes fastest.
  EXPECT_LE(s.other / s.peak, 0.12);
  EXPECT_LE(s.grazing / s.peak, 0.15);
  EXPECT_GT(e.maxAbs, 1e-4) << "at 16 spp the edges cannot be exact; a zero error means nothing was compared";
}

TEST(FresnelMix, UniformParametersMatchTheClosedForm) {
  // Without an id: one method, ior, Kr and colour everywhere; checked against Schlick written out
  // again (tests/fresnel_reference.h), not against the fresnel.h the node calls.
  const std::string dir = scratchDir();
  const std::string passes = writePasses(dir, fresnelScene(), 1, kFresnelPasses);
  const GraphRun r = runGraph(dir,
                              {{"passes", {{"op", "read"}, {"file", passes}}},
                               {"mixed", {{"op", "fresnel_mix"}, {"a", "passes.local"}, {"b", "passes.reflected"},
                                          {"N", "passes.N"}, {"P", "passes.P"}, {"method", "schlick"},
                                          {"ior", 2.0}, {"Kr", 0.5}, {"color", {1.0, 0.5, 0.25}}}}},
                              "mixed");
  const Image p = readExr(passes);
  const Camera cam = *p.camera;
  double maxErr = 0;
  size_t checked = 0;
  for (size_t i = 0; i < p.pixelCount(); ++i) {
    const glm::vec3 N((*p.channel("N.X").data)[i], (*p.channel("N.Y").data)[i], (*p.channel("N.Z").data)[i]);
    const glm::vec3 P((*p.channel("P.X").data)[i], (*p.channel("P.Y").data)[i], (*p.channel("P.Z").data)[i]);
    if (glm::dot(N, N) == 0.0f) continue;
    const double t = 0.5 * schlickReference(glm::dot(N, glm::normalize(cam.position - P)), 2.0);
    const double a = (*p.channel("local.B").data)[i], b = (*p.channel("reflected.B").data)[i];
    maxErr = std::max(maxErr, std::fabs((*r.image.channel("B").data)[i] - ((1 - t) * a + t * 0.25 * b)));
    ++checked;
  }
  EXPECT_GT(checked, 10000u);
  EXPECT_LE(maxErr, 1e-5);
}

// The example graphs, run as a user runs them, cut down to 160x120 at 1 spp.
namespace {
std::string runExample(const std::string& graph, const std::string& out) {
  const auto r = runPrism("run " + sourcePath("graphs/" + graph) + " --out-dir " + out +
                          " -q --set passes.width=160 --set passes.height=120 --set passes.spp=1");
  EXPECT_EQ(r.status, 0) << r.output;
  return r.output;
}
}  // namespace

TEST(RelightExamples, RelightGraphEqualsARenderWithTheMovedKey) {
  const std::string out = scratchDir();
  runExample("relight.json", out);
  const json graph = readJsonFile(sourcePath("graphs/relight.json"));
  const json key = graph["nodes"]["relit"]["lights"][0];
  json lights = lecture()["lights"];
  for (auto& l : lights)
    if (l.value("name", "") == "key") {
      l = key;
      l["shadows"] = false;
    }
  const Image ref = renderJson(withLights(lecture(), lights), 1, {"beauty", "reflection"});
  expectFirstHitBeauty(readExr(out + "/relit.exr"), renderJson(lecture(), 1, {"reflection"}), ref,
                       "graphs/relight.json vs render with the moved key (shadows off)");
  EXPECT_TRUE(fs::is_regular_file(out + "/relit.png"));
  EXPECT_TRUE(fs::is_regular_file(out + "/relit_sss.png"));
}

TEST(RelightExamples, FresnelGraphEqualsTheDirectBeauty) {
  const std::string out = scratchDir();
  runExample("fresnel.json", out);
  const LayerError e = compareLayers(readExr(out + "/fresnel_rebuilt.exr"), "", readExr(out + "/fresnel_direct.exr"), "");
  std::printf("[ figure ] graphs/fresnel.json rebuilt vs direct: relative %.3g\n", e.relative());
  EXPECT_GT(e.peak, 0.5);
  EXPECT_LE(e.relative(), 1e-5);
}

TEST(RelightExamples, LightMixGraphEqualsARenderWithTheMixedLights) {
  const std::string out = scratchDir();
  runExample("lightmix.json", out);
  const json mix = readJsonFile(sourcePath("graphs/lightmix.json"))["nodes"]["mixed"]["lights"];
  json scene = lecture();
  for (auto& l : scene["lights"]) {
    const std::string name = l.value("name", "");
    if (!mix.contains(name)) continue;
    l["intensity"] = l["intensity"].get<double>() * mix[name]["intensity"].get<double>();
    if (mix[name].contains("color"))
      for (int k = 0; k < 3; ++k)
        l["color"][k] = l.value("color", json{1.0, 1.0, 1.0})[k].get<double>() * mix[name]["color"][k].get<double>();
  }
  expectFirstHitBeauty(readExr(out + "/lightmix.exr"), renderJson(lecture(), 1, {"reflection"}),
                       renderJson(scene, 1, {"beauty", "reflection"}), "graphs/lightmix.json vs render with the mixed lights");
}

// Issue 27: a pixel-filtered normal shorter than 1 (a crease, where the pixel's samples saw two
// faces) lined up with a new light's half vector made a sharp metal lobe sparkle. The crease is a
// tipped box of roughness-0.2 metal rendered by prism at 16 spp, relit by a point light placed
// where the shortest crease normal mirrors the eye into it, against prism's own render of that
// light.
namespace {

const json kCreaseMetal = {{"model", "principled"}, {"base_color", {0.95, 0.64, 0.54}}, {"metallic", 1.0},
                           {"roughness", 0.2}};

json creaseScene(bool sphere, const json& metal) {
  json object = sphere ? json{{"type", "sphere"}, {"name", "ball"}, {"center", {0, 0.7, 0}}, {"radius", 0.8},
                              {"material", "metal"}}
                       : json{{"type", "box"}, {"name", "box"}, {"size", 1.2}, {"material", "metal"},
                              {"transform", {{"rotate", {35, 40, 0}}, {"translate", {0, 0.7, 0}}}}};
  return {{"prism_scene", 1},
          {"camera", {{"from", {0, 1.2, 4.5}}, {"to", {0, 0.7, 0}}, {"up", {0, 1, 0}}, {"fov", 30}, {"resolution", {kW, kH}}}},
          {"background", {0, 0, 0}},
          {"materials", {{"metal", metal}}},
          {"lights", json::array({{{"type", "point"}, {"name", "old"}, {"from", {2, 4, 3}}, {"intensity", 10}}})},
          {"objects", json::array({object})}};
}

glm::vec3 pixelOf(const Image& im, const std::string& layer, size_t i) {
  const auto c = [&](const char* k) { return (*im.channel(layer + "." + k).data)[i]; };
  return {c(layer == "N" || layer == "P" ? "X" : "R"), c(layer == "N" || layer == "P" ? "Y" : "G"),
          c(layer == "N" || layer == "P" ? "Z" : "B")};
}

// The squared length the kernel widens by: the covered samples' normal (prism's N is their mean
// already, so dividing by the coverage takes it to 1 or past it, where it counts as 1).
float coveredLength2(const Image& passes, size_t i) {
  const glm::vec3 N = pixelOf(passes, "N", i);
  const float A = (*passes.channel("A").data)[i];
  const float l2 = glm::dot(N, N);
  return std::min(1.0f, A > 0 && A < 1 ? l2 / (A * A) : l2);
}

struct CreaseRun {
  Image passes, truth, relit;
  graph::NodeStats stats;
  json light, metal;
  std::vector<size_t> crease;  // wholly covered pixels whose normal is shorter than 0.97
  size_t shortNormals = 0;     // pixels whose covered normal is, as the kernel counts them
};

// Renders the passes at 16 spp, places the new light, renders the truth and relights.
CreaseRun relightCrease(const std::string& dir, bool sphere, const json& metal = kCreaseMetal) {
  CreaseRun c;
  c.metal = metal;
  const json scene = creaseScene(sphere, metal);
  const std::string file = writePasses(dir, scene, 16, {"beauty", "N", "P", "albedo", "material"});
  c.passes = readExr(file);
  const glm::vec3 eye(0, 1.2, 4.5);
  size_t shortest = 0;
  float shortestLength2 = 2;
  for (size_t i = 0; i < size_t(kW * kH); ++i) {
    const float A = (*c.passes.channel("A").data)[i], l2 = coveredLength2(c.passes, i);
    c.shortNormals += A > 0 && l2 < 0.97f * 0.97f;
    if (A < 1.0f) continue;
    if (l2 < 0.97f * 0.97f) c.crease.push_back(i);
    if (l2 < shortestLength2) shortestLength2 = l2, shortest = i;
  }
  // The light where the shortest normal's mirror direction points: its half vector is that normal.
  const glm::vec3 P = pixelOf(c.passes, "P", shortest), n = glm::normalize(pixelOf(c.passes, "N", shortest));
  const glm::vec3 from = P + 2.5f * glm::reflect(-glm::normalize(eye - P), n);
  c.light = {{"type", "point"}, {"name", "moved"}, {"from", {from.x, from.y, from.z}}, {"intensity", 12},
             {"shadows", false}};
  c.truth = renderJson(withLights(scene, json::array({c.light})), 16, {"diffuse", "specular"});
  json node = relightNode(json::array({c.light}));
  node["coverage"] = "passes.beauty";
  const GraphRun r = runGraph(dir, {{"passes", {{"op", "read"}, {"file", file}}}, {"relit", node}}, "relit");
  c.relit = r.image;
  c.stats = r.result.node("relit");
  return c;
}

// Largest and RMS error of diffuse + specular over `pixels`, and the truth's largest value there.
struct PixelErrors {
  double max = 0, rms = 0, truthMax = 0, relitMax = 0;
};
PixelErrors lightingErrors(const Image& relit, const Image& truth, const std::vector<size_t>& pixels) {
  PixelErrors e;
  double sum = 0;
  for (size_t i : pixels) {
    const glm::vec3 got = pixelOf(relit, "diffuse", i) + pixelOf(relit, "specular", i);
    const glm::vec3 want = pixelOf(truth, "diffuse", i) + pixelOf(truth, "specular", i);
    for (int k = 0; k < 3; ++k) {
      const double d = std::fabs(double(got[k]) - want[k]);
      e.max = std::max(e.max, d);
      e.truthMax = std::max(e.truthMax, double(want[k]));
      e.relitMax = std::max(e.relitMax, double(got[k]));
      sum += d * d;
    }
  }
  e.rms = pixels.empty() ? 0 : std::sqrt(sum / (3.0 * double(pixels.size())));
  return e;
}

// The relight's inputs from prism's own passes: N, P and the albedo, and depth where asked.
relight::Inputs passesInputs(const Image& p, bool depth = false) {
  relight::Inputs in;
  in.width = p.width();
  in.height = p.height();
  in.N = {plane(p, "N.X").data(), plane(p, "N.Y").data(), plane(p, "N.Z").data()};
  in.P = {plane(p, "P.X").data(), plane(p, "P.Y").data(), plane(p, "P.Z").data()};
  in.albedo = {plane(p, "albedo.R").data(), plane(p, "albedo.G").data(), plane(p, "albedo.B").data()};
  if (depth) in.depth = plane(p, "depth.Z").data();
  return in;
}

// A relight's diffuse light (R) of prism's passes `p` with the shadows marched adaptively against
// every sample marched (Setup::adaptiveShadows): lit pixels, those that differ by more than
// `tolerance` (relative above 1), the RMSE and mean, and each run's counts.
struct AdaptiveGap {
  size_t lit = 0, differ = 0;
  double rmse = 0, mean = 0;
  relight::Counts adaptive, every;
};
// The relit diffuse light's R plane, and the run's counts.
std::vector<float> relitDiffuseR(const relight::Setup& setup, const relight::Inputs& in, relight::Counts& counts) {
  const size_t n = size_t(in.width) * size_t(in.height);
  std::vector<float> out(3 * n);
  relight::Outputs o;
  o.diffuse = {out.data(), out.data() + n, out.data() + 2 * n};
  counts = relight::run(setup, in, o, 2);
  out.resize(n);
  return out;
}
AdaptiveGap adaptiveAgainstEvery(relight::Setup& setup, const Image& p, float tolerance) {
  setup.camera = *p.camera;
  const relight::Inputs in = passesInputs(p, true);
  const size_t n = size_t(in.width) * size_t(in.height);
  AdaptiveGap g;
  auto diffuseR = [&](bool adaptive, relight::Counts& counts) {
    setup.adaptiveShadows = adaptive;
    return relitDiffuseR(setup, in, counts);
  };
  const std::vector<float> adaptive = diffuseR(true, g.adaptive), every = diffuseR(false, g.every);
  double se = 0, sum = 0;
  for (size_t i = 0; i < n; ++i) {
    g.lit += every[i] > 0.0f;
    g.differ += std::fabs(adaptive[i] - every[i]) > tolerance * std::max(1.0f, every[i]);
    se += double(adaptive[i] - every[i]) * (adaptive[i] - every[i]);
    sum += every[i];
  }
  g.rmse = std::sqrt(se / double(n));
  g.mean = sum / double(n);
  return g;
}

// Every short-normal pixel's relit light recomputed in process: at most its coverage times what
// reflectableBound allows (checked here), and how many pixels' widened lobes exceed the bound.
struct BoundCheck {
  size_t checked = 0, over = 0;
};
BoundCheck checkBound(const CreaseRun& run) {
  const Image& p = run.passes;
  relight::Setup setup;
  setup.lights = relight::parseLights(json::array({run.light}), "test", "lights");
  setup.materials = {relight::parseMaterial(run.metal, "test", "material", true).model};
  setup.camera = *p.camera;
  relight::Inputs in = passesInputs(p);
  in.coverage = plane(p, "A").data();
  const size_t n = size_t(kW * kH);
  std::vector<float> out(3 * n);
  relight::Outputs o;
  o.specular = {out.data(), out.data() + n, out.data() + 2 * n};
  const relight::Counts counts = relight::run(setup, in, o, 1);
  EXPECT_EQ(double(counts.bounded), counter(run.stats, "bounded_light_samples"));
  const relight::ViewDirections view(setup.camera);
  BoundCheck r;
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) {
      const size_t i = size_t(y) * kW + size_t(x);
      const glm::vec3 P = pixelOf(p, "P", i);
      const float A = plane(p, "A")[i];
      shading::SurfacePoint sp;
      sp.spread = shading::normalSpread(coveredLength2(p, i));
      if (!(A > 0) || !(sp.spread > 0)) continue;
      sp.N = glm::normalize(pixelOf(p, "N", i));
      sp.V = view(x, y, P);
      sp.Cs = pixelOf(p, "albedo", i);
      shading::LightSample l;
      float distance = 0;
      if (!setup.lights[0].light.illuminate(P, l, distance) || !(glm::dot(sp.N, l.L) > 0)) continue;
      const shading::Response bound = relight::reflectableBound(*setup.materials[0], sp, l);
      const shading::Response widened = setup.materials[0]->illuminate(sp, l);
      const bool over = glm::any(glm::greaterThan(widened.specular, bound.specular * 1.001f + glm::vec3(1e-9f)));
      r.over += over;
      ++r.checked;
      for (int k = 0; k < 3; ++k) EXPECT_LE(out[size_t(k) * n + i], A * bound.specular[k] * (1 + 1e-6f) + 1e-20f) << i;
    }
  return r;
}

// The same passes relit from normals made unit first, as the relight did before issue 27.
Image relitFromUnitNormals(const std::string& dir, const CreaseRun& c) {
  std::vector<float> N[3] = {plane(c.passes, "N.X"), plane(c.passes, "N.Y"), plane(c.passes, "N.Z")};
  for (size_t i = 0; i < N[0].size(); ++i) {
    const float l = std::sqrt(N[0][i] * N[0][i] + N[1][i] * N[1][i] + N[2][i] * N[2][i]);
    if (l > 0)
      for (auto& n : N) n[i] /= l;
  }
  Image unit(c.passes.width(), c.passes.height());
  unit.camera = c.passes.camera;
  unit.attributes = c.passes.attributes;
  for (const auto& ch : c.passes.channels()) {
    const int k = ch.name == "N.X" ? 0 : ch.name == "N.Y" ? 1 : ch.name == "N.Z" ? 2 : -1;
    unit.addChannel(ch.name, k < 0 ? *ch.data : N[k]);
  }
  fs::create_directories(dir);
  writeExr(unit, dir + "/unit.exr");
  json node = relightNode(json::array({c.light}));
  node["coverage"] = "passes.beauty";
  return runGraph(dir, {{"passes", {{"op", "read"}, {"file", dir + "/unit.exr"}}}, {"relit", node}}, "relit").image;
}

// The covered pixels of a run.
std::vector<size_t> coveredPixels(const CreaseRun& c) {
  std::vector<size_t> out;
  for (size_t i = 0; i < size_t(kW * kH); ++i)
    if (plane(c.passes, "A")[i] > 0) out.push_back(i);
  return out;
}

}  // namespace

TEST(RelightCrease, AMetalCreaseRelitAt16SppDoesNotSparkle) {
  const std::string dir = scratchDir();
  const CreaseRun c = relightCrease(dir, false);
  ASSERT_GT(c.crease.size(), 50u);
  const PixelErrors e = lightingErrors(c.relit, c.truth, c.crease);
  const PixelErrors sparkle = lightingErrors(relitFromUnitNormals(dir + "/unit", c), c.truth, c.crease);
  std::printf("[ figure ] metal crease (principled, roughness 0.2, 16 spp, %zu pixels with |N| < 0.97), relit vs "
              "prism's render of the moved light: max error %.4g, RMSE %.4g (truth's max %.4g); from unit normals max "
              "error %.4g, RMSE %.4g\n",
              c.crease.size(), e.max, e.rms, e.truthMax, sparkle.max, sparkle.rms);
  EXPECT_EQ(counter(c.stats, "short_normals"), double(c.shortNormals));
  // Measured: 404 (RMSE 25) from unit normals, 1.49 (RMSE 0.371) filtered, where the truth is at
  // most 0.007. What is left is a smooth lobe standing for two faces' sharp ones: the crease
  // relights as a thin bevel would, a line on the metal where no sample's normal lines the light
  // up (GGX widened alone, without the spherical Gaussian, gave 1.15 and 0.297 here, but raised a
  // smooth sphere's highlight tails 2.3-fold). The bounds allow 10 % over the measured.
  EXPECT_GT(sparkle.max, 100 * e.max) << "the light no longer lines up a sparkle: the test lost its point";
  EXPECT_LE(e.max, 1.65);
  EXPECT_LE(e.rms, 0.41);
}

// A smooth sphere's pixels at 16 spp have normals a little short of 1 (their spread across the
// pixel): filtering the lobe by it must bring the relight nearer the render, not further, over
// the sphere and at its sharp highlight.
TEST(RelightCrease, FilteringBySpreadBringsASmoothSphereNearerItsRender) {
  const std::string dir = scratchDir();
  const CreaseRun c = relightCrease(dir, true);
  const std::vector<size_t> covered = coveredPixels(c);
  const PixelErrors e = lightingErrors(c.relit, c.truth, covered);
  const PixelErrors unit = lightingErrors(relitFromUnitNormals(dir + "/unit", c), c.truth, covered);
  std::printf("[ figure ] smooth metal sphere (principled, roughness 0.2, 16 spp, %zu pixels), relit vs prism's render "
              "of the moved light: max error %.4g, RMSE %.4g (truth's max %.4g); from unit normals max error %.4g, "
              "RMSE %.4g; %g light samples bounded\n",
              covered.size(), e.max, e.rms, e.truthMax, unit.max, unit.rms, counter(c.stats, "bounded_light_samples"));
  EXPECT_GT(e.truthMax, 10.0);
  EXPECT_LE(e.rms, unit.rms);
  EXPECT_LE(e.max, unit.max);
  EXPECT_EQ(counter(c.stats, "bounded_light_samples"), 0.0);
}

// The stability bound (issue 27, item 2). Principled's filtered GGX falls off as the normals'
// spread does and never exceeds what a normal within the spread reflects: on the crease and the
// sphere above, 0 samples are clamped. A model widened more crudely does: Blinn-Phong's widened
// exponent (Toksvig's own case) reaches past the spread on the crease, where samples are clamped
// and the node warns once, and not on the smooth sphere. Each clamped value is below the bound.
TEST(RelightCrease, TheStabilityBoundClampsTheCreaseAndLeavesASmoothSphere) {
  const std::string dir = scratchDir();
  const json blinnPhong = {{"model", "blinn_phong"}, {"Kd", 0.0}, {"Ks", 1.0}, {"size", 1000},
                           {"specularcolor", {0.95, 0.64, 0.54}}};
  const CreaseRun crease = relightCrease(dir + "/crease", false, blinnPhong),
                  sphere = relightCrease(dir + "/sphere", true, blinnPhong),
                  principled = relightCrease(dir + "/principled", false);
  const double clamped = counter(crease.stats, "bounded_light_samples");
  std::printf("[ figure ] stability bound, Blinn-Phong metal: %g light samples clamped on the crease (%zu short "
              "normals), %g on the smooth sphere; principled on the crease: %g\n",
              clamped, crease.shortNormals, counter(sphere.stats, "bounded_light_samples"),
              counter(principled.stats, "bounded_light_samples"));
  EXPECT_GT(clamped, 0.0);
  EXPECT_EQ(counter(sphere.stats, "bounded_light_samples"), 0.0);
  EXPECT_EQ(counter(principled.stats, "bounded_light_samples"), 0.0);
  EXPECT_EQ(counter(sphere.stats, "short_normals"), double(sphere.shortNormals));
  EXPECT_LT(sphere.shortNormals, crease.shortNormals / 4);
  const BoundCheck c = checkBound(crease), b = checkBound(sphere), p = checkBound(principled);
  EXPECT_GT(c.checked, 50u);
  EXPECT_EQ(double(c.over), clamped);
  EXPECT_EQ(b.over, 0u);
  EXPECT_EQ(p.over, 0u);
}

// Passes made here as planes, lit per material id: the diffuse's R, and the run's counts.
struct PlanePasses {
  relight::Setup setup;
  std::vector<float> N[3], P[3], albedo[3], id;
  // Materials by coverage instead of the id where given: per rank, each pixel's material and coverage.
  std::vector<std::vector<float>> rankMaterial, rankCoverage;
  std::vector<float> diffuseR(int w, int h, relight::Counts& counts) const {
    relight::Inputs in;
    in.width = w;
    in.height = h;
    for (int c = 0; c < 3; ++c) in.N[size_t(c)] = N[c].data(), in.P[size_t(c)] = P[c].data(), in.albedo[size_t(c)] = albedo[c].data();
    if (rankMaterial.empty()) in.id = id.data();
    for (size_t r = 0; r < rankMaterial.size(); ++r) in.ranks.push_back({rankMaterial[r].data(), rankCoverage[r].data()});
    return relitDiffuseR(setup, in, counts);
  }
};

// Passes of an edge between two planes as Cycles writes them: the frame's right part a wall
// (z = -6, facing the camera), its left part a plane facing `tilt`, and in the column between
// them, 30 % of the pixel the tilted plane's and 70 % the wall's (albedo 0.5): the mean of the two normals,
// the mixed albedo, and the one sample's Position and material, the wall's. `silhouette`: the
// tilted plane stands 3 m in front of the wall; else it meets the wall along the edge (a crease).
struct TwoPlaneEdge : PlanePasses {
  static constexpr int w = 32, h = 8;
  static constexpr float edge = 16.3f;  // the film x where the tilted plane ends
  const glm::vec3 wallN{0.0f, 0.0f, 1.0f}, tiltN;
  const float wallAlbedo = 0.5f, tiltAlbedo, tiltShare = edge - float(int(edge));
  TwoPlaneEdge(bool silhouette, const glm::vec3& tilt, float tiltAlbedo)
      : tiltN(glm::normalize(tilt)), tiltAlbedo(tiltAlbedo) {
    setup.camera.position = {0.0f, 0.0f, 0.0f};
    setup.camera.target = {0.0f, 0.0f, -1.0f};
    setup.camera.fovY = 2.0f;  // pixels of 2.6 cm on the wall, as in a frame of 1000 rows at 35 degrees
    setup.camera.width = w;
    setup.camera.height = h;
    setup.perId = true;
    const auto lambert = relight::parseMaterial({{"model", "lambert"}}, "test", "material", true).model;
    setup.materials = {lambert, lambert};
    const CameraFrame f = setup.camera.frame();
    // The tilted plane passes through the point of the wall on the edge's ray, or 3 m nearer.
    const Ray e = f.ray(edge, 0.5f * float(h));
    const glm::vec3 through = e.origin + e.direction * ((silhouette ? -3.0f : -6.0f) / e.direction.z);
    for (int c = 0; c < 3; ++c) N[c].assign(w * h, 0.0f), P[c].assign(w * h, 0.0f), albedo[c].assign(w * h, 0.0f);
    id.assign(w * h, 0.0f);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        const size_t i = size_t(y * w + x);
        const Ray r = f.ray(float(x) + 0.5f, float(y) + 0.5f);
        const glm::vec3 onWall = r.origin + r.direction * (-6.0f / r.direction.z);
        const glm::vec3 onTilt =
            r.origin + r.direction * (glm::dot(through - r.origin, tiltN) / glm::dot(r.direction, tiltN));
        const float share = x < int(edge) ? 1.0f : x == int(edge) ? tiltShare : 0.0f;
        const glm::vec3 n = share * tiltN + (1.0f - share) * wallN;
        const glm::vec3 p = share > 0.5f ? onTilt : onWall;
        for (int c = 0; c < 3; ++c) {
          N[c][i] = n[c];
          P[c][i] = p[c];
          albedo[c][i] = share * tiltAlbedo + (1.0f - share) * wallAlbedo;
        }
        id[i] = share > 0.5f ? 0.0f : 1.0f;
      }
  }
  // The diffuse (R) lit by a sun shining along `to`, and the run's counts; `shadows`: its
  // screen-space shadows marched, from one pixel of 2 x 2 where the others agree.
  std::vector<float> relit(const glm::vec3& to, relight::Counts& counts, bool shadows = false) {
    json sun = {{"type", "distant"}, {"to", {to.x, to.y, to.z}}, {"intensity", 1}};
    if (shadows) sun.update({{"screen_space_shadows", true}, {"thickness", 5.0}, {"steps", 64}});
    setup.lights = relight::parseLights(json::array({sun}), "test", "lights");
    setup.shadowFactor = shadows ? 2 : 1;
    return diffuseR(w, h, counts);
  }
  size_t edgePixel(int y) const { return size_t(y * w + int(edge)); }
};

// The edge column of a silhouette is lit as its two surfaces are, each by its own normal and
// colour in its share; lit by the mean normal instead (the crease's way, where one surface bends),
// it is a third off or more. The shares come from the albedo where the two differ, else from the
// normals. A plane in front seen almost edge-on (its normal 89 degrees from the view) holds the
// point behind on its tangent plane: the surfaces are told apart by the pixel's own mean normal
// as well.
TEST(RelightEdges, ASilhouettePixelIsLitAsItsTwoSurfacesAndACreasePixelByItsMeanNormal) {
  struct Case {
    const char* name;
    bool silhouette;
    glm::vec3 tilt, toLight;
    float tiltAlbedo;
  };
  for (const Case& k : {Case{"silhouette", true, {1, 0, 1}, {-1, 0, 1}, 0.9f},
                        Case{"crease", false, {1, 0, 1}, {-1, 0, 1}, 0.9f},
                        Case{"edge-on silhouette", true, {1, 0, 0.02f}, {0.3f, 0, 1}, 0.9f},
                        Case{"silhouette of one colour", true, {1, 0, 1}, {-1, 0, 0.2f}, 0.5f}}) {
    SCOPED_TRACE(k.name);
    TwoPlaneEdge scene(k.silhouette, k.tilt, k.tiltAlbedo);
    const glm::vec3 L = glm::normalize(k.toLight);
    relight::Counts counts;
    const std::vector<float> diffuse = scene.relit(-L, counts);
    const float a = scene.tiltShare;
    const float bySurfaces = (1.0f - a) * scene.wallAlbedo * glm::dot(scene.wallN, L) +
                             a * scene.tiltAlbedo * std::max(0.0f, glm::dot(scene.tiltN, L));
    const glm::vec3 mean = a * scene.tiltN + (1.0f - a) * scene.wallN;
    const float byMean = (a * scene.tiltAlbedo + (1.0f - a) * scene.wallAlbedo) *
                         std::max(0.0f, glm::dot(glm::normalize(mean), L));
    ASSERT_GT(std::fabs(byMean - bySurfaces), 0.3f * bySurfaces);
    for (int y = 0; y < TwoPlaneEdge::h; ++y) {
      const float got = diffuse[size_t(y * TwoPlaneEdge::w + int(TwoPlaneEdge::edge))];
      EXPECT_NEAR(got, k.silhouette ? bySurfaces : byMean, 1e-4f) << "row " << y;
    }
    EXPECT_EQ(counts.edgesSplit, k.silhouette ? size_t(TwoPlaneEdge::h) : 0u);
  }
}

// The other surface of a silhouette is lit from its own place: a sun from the left grazes the
// tilted plane in front and its shadow falls on the wall right of the edge, where the edge pixel's
// one Position sample lies. The wall's 70 % is dark; the plane's 30 % is lit, marched from the
// plane's own points, though every second row's pixel would take the marched centres' shadow
// round it (shadowFactor 2), which are the wall's.
TEST(RelightEdges, TheOtherSurfaceOfASilhouetteMarchesItsOwnShadow) {
  TwoPlaneEdge scene(true, {-1, 0, 1}, 0.9f);
  const glm::vec3 L = glm::normalize(glm::vec3(-1.0f, 0.0f, 0.3f));
  relight::Counts counts;
  const std::vector<float> diffuse = scene.relit(-L, counts, true);
  const float plane = scene.tiltShare * scene.tiltAlbedo * glm::dot(scene.tiltN, L);
  ASSERT_GT(plane, 0.2f);
  // The wall beside the edge is in the plane's shadow, the plane lit, or this means nothing.
  EXPECT_EQ(diffuse[scene.edgePixel(3) + 1], 0.0f);
  EXPECT_NEAR(diffuse[scene.edgePixel(3) - 1], scene.tiltAlbedo * glm::dot(scene.tiltN, L), 1e-4f);
  for (int y = 0; y < TwoPlaneEdge::h; ++y) EXPECT_NEAR(diffuse[scene.edgePixel(y)], plane, 1e-4f) << "row " << y;
  EXPECT_EQ(counts.edgesSplit, size_t(TwoPlaneEdge::h));
}

// Where two ranks of a pixel name one material (a Cryptomatte that repeats an id), the pixel is
// not split, since its parts would outgrow the span, and is lit by its mean normal; a neighbour
// whose albedo is not finite is no neighbour, and the pixel is split by the others.
TEST(RelightEdges, ARepeatedMaterialIsNotSplitAndANonFiniteNeighbourIsPassedOver) {
  const glm::vec3 L = glm::normalize(glm::vec3(-1.0f, 0.0f, 1.0f));
  TwoPlaneEdge scene(true, {1, 0, 1}, 0.9f);
  const size_t n = size_t(TwoPlaneEdge::w * TwoPlaneEdge::h);
  const float a = scene.tiltShare;
  scene.albedo[0][scene.edgePixel(2) + 1] = std::numeric_limits<float>::quiet_NaN();
  relight::Counts counts;
  std::vector<float> diffuse = scene.relit(-L, counts);
  EXPECT_NEAR(diffuse[scene.edgePixel(2)], (1.0f - a) * scene.wallAlbedo * glm::dot(scene.wallN, L), 1e-4f);
  EXPECT_EQ(counts.edgesSplit, size_t(TwoPlaneEdge::h));
  EXPECT_EQ(counts.nonFinite, 1u);

  scene.rankMaterial.assign(2, std::vector<float>(n, 0.0f));  // every pixel's two ranks material 0
  scene.rankCoverage.assign(2, std::vector<float>(n, 0.5f));
  diffuse = scene.relit(-L, counts);
  const glm::vec3 mean = a * scene.tiltN + (1.0f - a) * scene.wallN;
  const float colour = a * scene.tiltAlbedo + (1.0f - a) * scene.wallAlbedo;
  for (int y = 0; y < TwoPlaneEdge::h; ++y)
    if (y != 2)
      EXPECT_NEAR(diffuse[scene.edgePixel(y)], colour * std::max(0.0f, glm::dot(glm::normalize(mean), L)), 1e-4f)
          << "row " << y;
  EXPECT_EQ(counts.edgesSplit, 0u);
}

// Neighbours of the other surface whose whole normals cancel (a fin a pixel thick, seen edge-on)
// have no mean direction: the edge pixel between them is lit by its mean normal, not split with
// a normal of NaN (which would leave it unlit).
TEST(RelightEdges, NeighboursFacingOppositeWaysGiveNoSplit) {
  const glm::vec3 L = glm::normalize(glm::vec3(-1.0f, 0.0f, 1.0f));
  TwoPlaneEdge scene(true, {1, 0, 1}, 0.9f);
  const int y = 4;
  const size_t edge = scene.edgePixel(y);
  const glm::vec3 normals[3] = {{1, 0, 0}, {0.3f, 0, 0.3f}, {-1, 0, 0}};  // the middle one short
  for (int k = 0; k < 3; ++k)
    for (int c = 0; c < 3; ++c) scene.N[c][edge - 1 + size_t((k - 1) * TwoPlaneEdge::w)] = normals[k][c];
  relight::Counts counts;
  const std::vector<float> diffuse = scene.relit(-L, counts);
  const float a = scene.tiltShare;
  const glm::vec3 mean = a * scene.tiltN + (1.0f - a) * scene.wallN;
  const float colour = a * scene.tiltAlbedo + (1.0f - a) * scene.wallAlbedo;
  EXPECT_NEAR(diffuse[edge], colour * std::max(0.0f, glm::dot(glm::normalize(mean), L)), 1e-4f);
}

// A ball 1 m in front of a wall, its passes made here as Cycles makes them from 8 x 8 samples a
// pixel: N and the albedo the samples' means, Position and the material the one sample's nearest
// the pixel's centre, and the truth the mean of each sample's Lambert light. Its rim's pixels are
// the silhouette's: their ball samples' normals lie near the view's perpendicular.
struct BallBeforeWall : PlanePasses {
  static constexpr int w = 128, h = 128, kSide = 8;
  const glm::vec3 centre{0.0f, 0.0f, -5.0f}, toLight = glm::normalize(glm::vec3(-1.0f, 0.4f, 0.8f));
  static constexpr float radius = 0.3f, wallAlbedo = 0.5f;
  const float ballAlbedo;
  std::vector<float> truth, byMean, ballCoverage;
  explicit BallBeforeWall(float ballAlbedo = 0.9f) : ballAlbedo(ballAlbedo) {
    setup.camera.position = {0.0f, 0.0f, 0.0f};
    setup.camera.target = {0.0f, 0.0f, -1.0f};
    setup.camera.fovY = 10.0f;  // the ball 88 pixels across
    setup.camera.width = w;
    setup.camera.height = h;
    setup.perId = true;
    const auto lambert = relight::parseMaterial({{"model", "lambert"}}, "test", "material", true).model;
    setup.materials = {lambert, lambert};
    setup.lights = relight::parseLights(
        json::array({{{"type", "distant"}, {"to", {-toLight.x, -toLight.y, -toLight.z}}, {"intensity", 1}}}), "test", "lights");
    const CameraFrame f = setup.camera.frame();
    for (int c = 0; c < 3; ++c) N[c].assign(w * h, 0.0f), P[c].assign(w * h, 0.0f), albedo[c].assign(w * h, 0.0f);
    id.assign(w * h, 0.0f);
    truth.assign(w * h, 0.0f);
    byMean.assign(w * h, 0.0f);
    ballCoverage.assign(w * h, 0.0f);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        const size_t i = size_t(y * w + x);
        glm::vec3 sumN(0.0f);
        float sumAlbedo = 0.0f, sumLight = 0.0f;
        for (int sy = 0; sy < kSide; ++sy)
          for (int sx = 0; sx < kSide; ++sx) {
            const Ray r = f.ray(float(x) + (float(sx) + 0.5f) / kSide, float(y) + (float(sy) + 0.5f) / kSide);
            const glm::vec3 oc = r.origin - centre;
            const float b = glm::dot(oc, r.direction), disc = b * b - (glm::dot(oc, oc) - radius * radius);
            const bool ball = disc > 0.0f;
            const glm::vec3 hit = ball ? r.origin + (-b - std::sqrt(disc)) * r.direction
                                       : r.origin + r.direction * (-6.0f / r.direction.z);
            const glm::vec3 n = ball ? (hit - centre) / radius : glm::vec3(0.0f, 0.0f, 1.0f);
            const float a = ball ? ballAlbedo : wallAlbedo;
            sumN += n;
            sumAlbedo += a;
            ballCoverage[i] += ball ? 1.0f / float(kSide * kSide) : 0.0f;
            sumLight += a * std::max(0.0f, glm::dot(n, toLight));
            if (sx == kSide / 2 && sy == kSide / 2) {
              for (int c = 0; c < 3; ++c) P[c][i] = hit[c];
              id[i] = ball ? 0.0f : 1.0f;
            }
          }
        constexpr float samples = float(kSide * kSide);
        const glm::vec3 mean = sumN / samples;
        for (int c = 0; c < 3; ++c) {
          N[c][i] = mean[c];
          albedo[c][i] = sumAlbedo / samples;
        }
        truth[i] = sumLight / samples;
        byMean[i] = sumAlbedo / samples * std::max(0.0f, glm::dot(glm::normalize(mean), toLight));
      }
  }
  std::vector<float> relit(relight::Counts& counts) const { return diffuseR(w, h, counts); }
  // The RMSE of `image` against the samples' light over the silhouette's pixels (a normal shorter
  // than kEdgeNormal), and how many they are.
  double silhouetteRmse(const std::vector<float>& image, size_t& pixels) const {
    double se = 0;
    pixels = 0;
    for (size_t i = 0; i < image.size(); ++i) {
      const glm::vec3 n(N[0][i], N[1][i], N[2][i]);
      if (glm::dot(n, n) >= relight::kEdgeNormal * relight::kEdgeNormal) continue;
      ++pixels;
      se += double(image[i] - truth[i]) * (image[i] - truth[i]);
    }
    return std::sqrt(se / double(pixels));
  }
  // Materials by coverage, as a Cryptomatte gives them: the larger share first.
  void byCoverage() {
    rankMaterial.assign(2, std::vector<float>(w * h, -1.0f));
    rankCoverage.assign(2, std::vector<float>(w * h, 0.0f));
    for (size_t i = 0; i < size_t(w * h); ++i) {
      const float ball = ballCoverage[i];
      const int first = ball >= 0.5f ? 0 : 1;  // the ball is material 0
      rankMaterial[0][i] = float(first);
      rankCoverage[0][i] = first == 0 ? ball : 1.0f - ball;
      if (ball > 0.0f && ball < 1.0f) {
        rankMaterial[1][i] = float(1 - first);
        rankCoverage[1][i] = 1.0f - rankCoverage[0][i];
      }
    }
  }
};

// On the ball's rim, where its samples' normals turn away from the view, a tangent plane holds the
// rays behind it too: the wall's samples are told from the ball's by their distance from the
// tangent planes of both the neighbour's normal and the pixel's own mean.
TEST(RelightEdges, ABallsSilhouetteIsLitNearerItsSamplesThanByItsMeanNormal) {
  BallBeforeWall scene;
  relight::Counts counts;
  size_t edge = 0;
  const double relitRmse = scene.silhouetteRmse(scene.relit(counts), edge), meanRmse = scene.silhouetteRmse(scene.byMean, edge);
  std::printf("silhouette: %zu pixels, %zu split; RMSE against the samples %.4f, by the mean normal %.4f\n", edge,
              counts.edgesSplit, relitRmse, meanRmse);
  EXPECT_GT(edge, 60u);
  EXPECT_EQ(counts.edgesSplit, edge);
  EXPECT_LT(relitRmse, 0.1 * meanRmse);
}

// Where the ball and the wall have one colour, the albedo says nothing of their shares, and the
// normals' least squares mistakes the rim's turn for share; a Cryptomatte's coverage by material
// is the share the render counted.
TEST(RelightEdges, CoverageByMaterialGivesASilhouettesSharesWhereTheColoursAgree) {
  BallBeforeWall scene(BallBeforeWall::wallAlbedo);
  relight::Counts counts;
  size_t edge = 0;
  const double byNormals = scene.silhouetteRmse(scene.relit(counts), edge);
  scene.byCoverage();
  const double byCoverage = scene.silhouetteRmse(scene.relit(counts), edge);
  std::printf("[ figure ] a ball and a wall of one colour: silhouette RMSE %.4f with the shares from the normals, %.4f from the coverage\n",
              byNormals, byCoverage);
  EXPECT_LT(byCoverage, 0.2 * byNormals);  // measured 0.0011 against 0.0108
}

// shadow_samples marches its grid only where a shadow's edge is near: where the pixel's centre
// march and its eight neighbours' disagree. Elsewhere every grid point would agree with the centre,
// so the result is the everywhere-grid one but at the pixels where a shadow is thinner than the
// pixels between two centres; on the lecture scene's two shadowed lights, against the grid marched
// at every pixel.
// A plane shadows a light only from the camera's side of it: a point behind the wall (as a doorway
// shows one) with the light further behind has no wall between them, though the line through them
// meets the wall's plane where the wall is on screen. On prism's own passes, the planes' test alone
// (the march stopped at once).
TEST(RelightShadows, APlaneShadowsOnlyWhatLiesOnTheCamerasSideOfIt) {
  const Image p = renderJson(wallScene(8.0, true), 1, kGeometryPasses);
  relight::Inputs in = passesInputs(p, true);
  relight::Setup setup;
  setup.camera = *p.camera;
  const relight::FramePlanes planes = relight::fitFramePlanes(in, setup.camera.frame().position);
  ASSERT_EQ(planes.planes.size(), 2u);
  in.planes = &planes;
  const relight::ScreenShadowMap map(setup, in);
  relight::ScreenShadows s;
  s.enabled = true;
  s.maxDistance = 1e-3f;
  auto occluded = [&](glm::vec3 P, glm::vec3 light) {
    const glm::vec3 d = light - P;
    return map.occluded(P, {0, 1, 0}, glm::normalize(d), glm::length(d), s);
  };
  EXPECT_TRUE(occluded({-5, 2, -1}, {-5, 1, -4})) << "from the camera's side the wall is between";
  EXPECT_FALSE(occluded({-5, 2, -3.4f}, {-5, 1, -4})) << "both behind the wall";
  EXPECT_FALSE(occluded({-1.75f, 2, -1}, {-1.75f, 1, -4})) << "through the doorway";
  // A light on the wall's plane is not beyond it (its fitted plane's rounding decided which side
  // it was on); 9 cm behind it, as family seed 3's spot, it is.
  // (1e-4 behind the plane: within the fitted plane's tolerance, though not on the camera's side.)
  EXPECT_FALSE(occluded({-5, 2, -1}, {-5, 1, -3.0001f}));
  EXPECT_TRUE(occluded({-5, 2, -1}, {-5, 1, -3.09f}));
  // A NaN in N or P says nothing of the wall, with no depth pass to say more: a crossing at such a
  // pixel is still the wall's.
  const glm::vec3 crossing = p.camera->frame().project({-5, 2.0f - 2.0f / 3.0f, -3});
  const size_t at = size_t(int(crossing.y)) * size_t(p.width()) + size_t(int(crossing.x));
  std::vector<float> nx(in.N[0], in.N[0] + size_t(p.width()) * size_t(p.height()));
  nx[at] = std::numeric_limits<float>::quiet_NaN();
  relight::Inputs holed = in;
  holed.N[0] = nx.data();
  holed.depth = nullptr;
  const relight::FramePlanes holedPlanes = relight::fitFramePlanes(holed, setup.camera.frame().position);
  holed.planes = &holedPlanes;
  const relight::ScreenShadowMap holedMap(setup, holed);
  const glm::vec3 from(-5, 2, -1), to(-5, 1, -4);
  EXPECT_TRUE(holedMap.occluded(from, {0, 1, 0}, glm::normalize(to - from), glm::length(to - from), s));
}

// A ball of radius 1.5 on the floor beside a box, in the lecture's camera, lit from behind and
// above: the ball's shadow falls toward the camera.
json ballScene() {
  json scene = withLights(lecture(), json::array({json{{"type", "point"}, {"name", "back"}, {"from", {1.5, 5, -6}},
                                                        {"intensity", 60}, {"color", {1.0, 1.0, 1.0}}}}));
  scene["objects"] = json::array(
      {{{"type", "plane"}, {"name", "ground"}, {"size", 30}, {"material", "ground"}},
       {{"type", "sphere"}, {"name", "ball"}, {"center", {0, 1.5, 0}}, {"radius", 1.5}, {"material", "lambert"}},
       {{"type", "box"}, {"name", "block"}, {"size", {1.2, 1.2, 1.2}}, {"center", {3.2, 0.6, 0.5}}, {"material", "block"}}});
  return scene;
}

// A curved surface's depth behind each pixel (convexChords), on prism's own 16-spp passes, whose
// normals are pixel-filtered as Cycles' are: on the ball, its chord along the view ray, 2 R (N.V);
// on the floor and the box's faces, nothing, the floor's pixels beside the ball (whose normals mix
// the ball's) included.
TEST(RelightShadows, ACurvedSurfacesDepthIsItsChordAndAFlatOnesNothing) {
  const Image p = renderJson(ballScene(), 16, kGeometryPasses);
  const relight::Inputs in = passesInputs(p);
  const std::vector<float> chords = relight::convexChords(*p.camera, in);
  const auto& id = plane(p, "material.id");
  const glm::vec3 eye = p.camera->frame().position, centre(0, 1.5f, 0);
  const glm::vec3 onScreen = p.camera->frame().project(centre);
  const float ballId = id[size_t(int(onScreen.y)) * size_t(kW) + size_t(int(onScreen.x))];
  size_t ball = 0, flat = 0, flatWithChord = 0, shortFlat = 0;
  float flatChord = 0.0f;  // the deepest a flat pixel is taken to be
  std::vector<double> errors;
  for (size_t i = 0; i < chords.size(); ++i) {
    const glm::vec3 P(plane(p, "P.X")[i], plane(p, "P.Y")[i], plane(p, "P.Z")[i]);
    const glm::vec3 rawN(plane(p, "N.X")[i], plane(p, "N.Y")[i], plane(p, "N.Z")[i]);
    if (P == glm::vec3(0.0f)) continue;
    // The ball's own pixels, away from its outline: its chord there is 2 R (N.V) of the true normal.
    if (std::fabs(glm::length(P - centre) - 1.5f) < 1e-3f && glm::length(rawN) > 0.999f) {
      const glm::vec3 N = glm::normalize(P - centre);
      const float expected = 2.0f * 1.5f * glm::dot(N, glm::normalize(eye - P));
      if (expected < 1.0f) continue;  // near the outline, where the neighbours leave the ball
      errors.push_back(std::fabs(chords[i] - expected) / expected);
      ++ball;
    } else if (id[i] != ballId) {  // the floor and the box
      ++flat;
      flatWithChord += chords[i] != 0.0f;
      flatChord = std::max(flatChord, chords[i]);
      shortFlat += glm::length(rawN) < 0.999f;
    }
  }
  std::sort(errors.begin(), errors.end());
  std::printf("[ figure ] convex chords on a ball of radius 1.5 at 16 spp: %zu pixels, relative error median %.3g, "
              "worst %.3g; flat pixels %zu (%zu of them with a filtered normal shorter than 0.999), with a chord %zu, "
              "the deepest %.3g\n",
              ball, errors[errors.size() / 2], errors.back(), flat, shortFlat, flatWithChord, flatChord);
  ASSERT_GT(ball, 1000u);
  EXPECT_LT(errors[errors.size() / 2], 0.02);
  EXPECT_LT(errors.back(), 0.1);
  EXPECT_GT(shortFlat, 20u) << "edge pixels whose normal mixes the ball's";
  // Edge pixels of the floor's id whose normals turn fast into the ball's have a chord of a few
  // pixels, under the thickness the march takes every surface to have (0.5): no flat surface is
  // made deeper.
  EXPECT_LT(flatChord, 0.5f);
}

// A flat floor whose normals differ by a pass's rounding (1e-5, and a length a little over 1, as
// float sums leave them) is flat: no chord, where reading the turn as a curve made it kilometres
// deep.
TEST(RelightShadows, AFlatSurfacesRoundedNormalsAreNoCurve) {
  GroundScene scene(0.4f, {0, 1, 0});
  for (int y = 0; y < scene.h; ++y)
    for (int x = 0; x < scene.w; ++x) {
      const size_t i = size_t(y * scene.w + x);
      if (scene.P[1][i] == -1.0f) {  // the floor's
        scene.N[0][i] = x % 2 ? 1e-5f : 0.0f;
        scene.N[1][i] = 1.0000001f;
      }
    }
  Camera camera;
  camera.position = {0.0f, 1.0f, 5.0f};
  camera.target = {0.0f, -1.0f, -3.0f};
  camera.width = scene.w;
  camera.height = scene.h;
  const std::vector<float> chords = relight::convexChords(camera, scene.inputs());
  float deepest = 0.0f;
  for (size_t i = 0; i < chords.size(); ++i)
    if (scene.P[1][i] == -1.0f) deepest = std::max(deepest, chords[i]);
  EXPECT_EQ(deepest, 0.0f);
}

// The ball's shadow on the floor: the march from the floor passes behind the ball's middle by
// more than its 0.5 `thickness`, so it leaks through there; the ball as deep as its chord shadows
// it as the render does (1 spp), and darkens nothing the render lights.
TEST(RelightShadows, ABallDeeperThanTheThicknessShadowsThroughItsMiddle) {
  const ShadowSwitch r = shadowsWithAndWithout(scratchDir(), ballScene(), 64, "shadow_curvature");
  std::printf("[ figure ] a ball of radius 1.5's shadow: pixels wrong without its chord %zu (%zu lit in its shadow), "
              "with it %zu; darkened that the render lights %zu\n",
              r.wrongWithout, r.litInShadow, r.wrongWith, r.darkenedLit);
  EXPECT_GT(r.litInShadow, 300u) << "the march alone must leak for this test to mean anything";
  EXPECT_LT(r.wrongWith + 100, r.wrongWithout);
  EXPECT_LT(r.darkenedLit, 20u);
}

TEST(RelightShadows, TheGridIsMarchedWhereAShadowsEdgeIsAndAgreesWithMarchingItEverywhere) {
  const std::string dir = scratchDir();
  const Image p = readExr(writePasses(dir, lecture(), 1, kGeometryPasses));
  json lights = {kPoint, kSpot};
  for (auto& l : lights) {
    l["screen_space_shadows"] = true;
    l["steps"] = 48;
    l["thickness"] = 1.5;
    l["shadow_samples"] = 4;
  }
  relight::Setup setup;
  setup.lights = relight::parseLights(lights, "test", "lights");
  setup.materials = {relight::parseMaterial(json{{"model", "lambert"}}, "test", "material", true).model};
  const AdaptiveGap g = adaptiveAgainstEvery(setup, p, 1e-6f);
  std::printf("[ figure ] adaptive shadow grid: %zu of %d light samples marched the grid; %zu of %zu lit pixels "
              "differ from the grid everywhere, RMSE %.5f against a mean of %.4f\n",
              g.adaptive.shadowGrids, 2 * kW * kH, g.differ, g.lit, g.rmse, g.mean);
  EXPECT_EQ(g.every.shadowGrids, 0u);
  EXPECT_GT(g.adaptive.shadowGrids, 0u);        // the edges marched their grids...
  EXPECT_LT(g.adaptive.shadowGrids, g.lit / 5);  // ...and only they
  EXPECT_GT(g.adaptive.shadowed, 200u);          // the lights cast shadows for this to mean anything
  EXPECT_LT(g.differ, g.lit / 1000);             // at most a thousandth of the pixels differ
  EXPECT_LT(g.rmse, 0.005 * g.mean);
}

// Shadows marched from one pixel of every 2 x 2 (Setup::shadowFactor): the pixels between take
// the marched centres' answer where those are on their surface and agree. The ball's and the
// block's shadows come out as every pixel marched, to a few pixels along their edges; what it
// loses is a shadow narrower than the centres' spacing, as a thin pole's is here, the failure
// docs/relight.md states ("Shadows at a reduced resolution").
TEST(RelightShadows, AtAReducedShadowResolutionOnlyAShadowNarrowerThanTheCentresSpacingIsLost) {
  json scene = ballScene();
  scene["lights"][0]["from"] = {-6, 4, 2};
  auto diffuseAt = [&](const json& s, int factor, relight::Counts& counts) {
    const Image p = renderJson(s, 1, kGeometryPasses);
    json light = s["lights"][0];
    light["screen_space_shadows"] = true;
    light["steps"] = 64;
    light["thickness"] = 0.3;
    relight::Setup setup;
    setup.lights = relight::parseLights(json::array({light}), "test", "lights");
    setup.materials = {relight::parseMaterial(json{{"model", "lambert"}}, "test", "material", true).model};
    setup.camera = *p.camera;
    setup.shadowFactor = factor;
    return relitDiffuseR(setup, passesInputs(p, true), counts);
  };
  json withPole = scene;
  withPole["objects"].push_back({{"type", "box"}, {"name", "pole"}, {"size", {0.05, 3.0, 0.05}},
                                 {"center", {-2.5, 1.5, 2.5}}, {"material", "block"}});
  relight::Counts c1, c2, cNoPole;
  const std::vector<float> every = diffuseAt(withPole, 1, c1), reduced = diffuseAt(withPole, 2, c2);
  const std::vector<float> noPole = diffuseAt(scene, 1, cNoPole);
  size_t lit = 0, edges = 0, poleShadow = 0, poleLost = 0, otherDiffer = 0, otherFarFromEdge = 0;
  auto shadowedAt = [&](size_t i) { return !(every[i] > 0.0f); };
  for (size_t i = 0; i < every.size(); ++i) {
    lit += every[i] > 0.0f;
    const size_t x = i % kW;
    edges += x + 1 < size_t(kW) && shadowedAt(i) != shadowedAt(i + 1);
    const bool differs = (every[i] > 0.0f) != (reduced[i] > 0.0f);
    if (shadowedAt(i) && noPole[i] > 0.0f) {  // the pole's own shadow
      ++poleShadow;
      poleLost += reduced[i] > 0.0f;
    } else if (differs) {
      ++otherDiffer;
      // An edge is within two pixels: a neighbour every pixel marched answers otherwise.
      const int x = int(i % kW), y = int(i / kW);
      bool nearEdge = false;
      for (int dy = -2; dy <= 2; ++dy)
        for (int dx = -2; dx <= 2; ++dx) {
          const int nx = x + dx, ny = y + dy;
          if (nx >= 0 && ny >= 0 && nx < kW && ny < kH) nearEdge = nearEdge || shadowedAt(size_t(ny * kW + nx)) != shadowedAt(i);
        }
      otherFarFromEdge += !nearEdge;
    }
  }
  std::printf("[ figure ] shadows from 1 of 2 x 2 centres: %zu of %zu light samples took them; the ball's and the "
              "block's shadows %zu pixels differ (%zu away from an edge) of %zu lit, %zu edges along rows; the pole's "
              "%zu-pixel shadow lost %zu\n", c2.shadowsShared, size_t(kW * kH), otherDiffer, otherFarFromEdge, lit,
              edges, poleShadow, poleLost);
  EXPECT_EQ(c1.shadowsShared, 0u);
  EXPECT_GT(c2.shadowsShared, lit / 2) << "most lit pixels take the marched centres' answer";
  EXPECT_GT(c1.shadowed, 300u) << "the shadows must be there for this to mean anything";
  // Measured 20 pixels, every one beside an edge, of 309 edges along the rows.
  EXPECT_EQ(otherFarFromEdge, 0u);
  EXPECT_LT(otherDiffer, edges / 5);
  ASSERT_GT(poleShadow, 50u) << "the pole must cast its thin shadow";
  // Measured 23 of 145: where the shadow runs between the marched centres.
  EXPECT_GT(poleLost, poleShadow / 10) << "the failure the docs state: a shadow under two pixels wide";
}

// The node's shadow_resolution: 2 marches one pixel of 2 x 2 (the counter says how many took the
// marched centres' answer), 0 chooses from the frame's size and keeps every pixel below 1280x720.
TEST(RelightShadows, ShadowResolutionTwoMarchesOnePixelOfTwoByTwoAndZeroChoosesByTheFramesSize) {
  const std::string dir = scratchDir();
  const json scene = ballScene();
  const std::string passes = writePasses(dir, scene, 1, kGeometryPasses);
  auto shared = [&](int factor) {
    json light = scene["lights"][0];
    light["screen_space_shadows"] = true;
    json node = relightNode(json::array({light}));
    node["depth"] = "passes.depth";
    node["shadow_resolution"] = factor;
    const GraphRun r = runGraph(dir + "/f" + std::to_string(factor),
                                {{"passes", {{"op", "read"}, {"file", passes}}}, {"relit", node}}, "relit");
    return counter(r.result.node("relit"), "shadows_from_marched_centres");
  };
  EXPECT_GT(shared(2), double(kW * kH) / 4);
  EXPECT_EQ(shared(0), 0.0);
  EXPECT_EQ(shared(1), 0.0);
}

// An area light's samples: 4 x 4 in full, the four corners first (the others follow their shadows
// where they agree), and one for a drag's preview (its one shadow march), each standing for its
// share of the light's power and surface.
TEST(RelightAreaLights, AnAreaLightIsItsCornersFirstAndAPreviewTakesOneSample) {
  const json panel = {{"name", "panel"},
                      {"blender",
                       {{"type", "AREA"}, {"shape", "SQUARE"}, {"size", 2.0}, {"energy", 100}, {"location", {0, 0, 3}}}}};
  const auto lights = relight::parseLights(json::array({panel}), "test", "lights");
  for (const int side : {relight::kAreaSide, relight::kPreviewAreaSide}) {
    const auto samples = relight::expandAreaLights(lights, side);
    ASSERT_EQ(samples.size(), size_t(side * side));
    float power = 0.0f, area = 0.0f;
    for (size_t k = 0; k < samples.size(); ++k) {
      EXPECT_EQ(samples[k].areaSample, int(k));
      power += samples[k].light.intensity;
      area += samples[k].sampleArea;
    }
    EXPECT_NEAR(power, lights[0].light.intensity, 1e-5f * lights[0].light.intensity);
    EXPECT_NEAR(area, 4.0f, 1e-5f);
    // The first four are the light's corners: the farthest of its samples from its centre.
    float cornerNearest = 1e9f, othersFarthest = 0.0f;
    for (size_t k = 0; k < samples.size(); ++k) {
      const float r = glm::length(samples[k].light.from - lights[0].light.from);
      if (k < 4) cornerNearest = std::min(cornerNearest, r);
      else othersFarthest = std::max(othersFarthest, r);
    }
    EXPECT_GT(cornerNearest, othersFarthest - 1e-6f) << side;
  }
}

// An area light's 16 samples each march a shadow; where its four corner samples all reach a pixel,
// or none does, the others take their answer. What that misses: an occluder (or a gap in one) that
// falls between the corners as the pixel sees them. A 1.5 m square light over the lecture scene,
// against every sample marched.
TEST(RelightShadows, AnAreaLightsSamplesFollowItsCornersWhereTheyAgree) {
  const std::string dir = scratchDir();
  const Image p = readExr(writePasses(dir, lecture(), 1, kGeometryPasses));
  // Facing down the scene's -y (Blender's local -z), its sides along x and z.
  const json panel = {{"name", "panel"},
                      {"screen_space_shadows", true},
                      {"steps", 48},
                      {"thickness", 1.5},
                      {"blender",
                       {{"type", "AREA"},
                        {"shape", "SQUARE"},
                        {"size", 1.5},
                        {"energy", 500},
                        {"location", {3, 5, 6}},
                        {"light_to_world", {{1, 0, 0, 3}, {0, 0, 1, 5}, {0, -1, 0, 6}, {0, 0, 0, 1}}}}}};
  relight::Setup setup;
  setup.lights = relight::expandAreaLights(relight::parseLights(json::array({panel}), "test", "lights"));
  ASSERT_EQ(setup.lights.size(), 16u);
  setup.materials = {relight::parseMaterial(json{{"model", "lambert"}}, "test", "material", true).model};
  const AdaptiveGap g = adaptiveAgainstEvery(setup, p, 1e-5f);
  std::printf("[ figure ] area light, 16 samples over %zu lit pixels: %zu samples took their corners' shadow; %zu "
              "pixels differ from every sample marched, RMSE %.5f against a mean of %.4f\n",
              g.lit, g.adaptive.areaShared, g.differ, g.rmse, g.mean);
  EXPECT_EQ(g.every.areaShared, 0u);
  EXPECT_GT(g.adaptive.areaShared, 6 * g.lit);  // most of the 12 non-corner samples of most pixels
  EXPECT_GT(g.every.shadowed, 200u);            // the light casts a shadow for this to mean anything
  EXPECT_LT(g.differ, g.lit / 1000);            // measured 2 of 10728
  EXPECT_LT(g.rmse, 0.002 * g.mean);            // measured 0.0009 of it
}

// A footprint test's scene: W x H seen from `eye` toward `target` over `fovY` degrees, a point
// light of intensity 20 at `light`, and a principled metal (base colour 0.9) of `roughness`.
struct MetalUnderPoint {
  relight::Setup setup;
  Light point;
  std::shared_ptr<const shading::Model> model;
  MetalUnderPoint(glm::vec3 eye, glm::vec3 target, float fovY, int W, int H, glm::vec3 light, double roughness) {
    setup.camera.position = eye;
    setup.camera.target = target;
    setup.camera.fovY = fovY;
    setup.camera.width = W;
    setup.camera.height = H;
    point.type = LightType::Point;
    point.from = light;
    point.intensity = 20.0f;
    setup.lights.push_back({point, {}});
    const json metal = {{"model", "principled"}, {"base_color", {0.9, 0.9, 0.9}}, {"metallic", 1}, {"roughness", roughness}};
    JsonReader reader(metal, "test", "$");
    model = shading::createModel(reader);
    setup.materials = {model};
  }
};

// Cycles' pixel filter, Blackman-Harris of width 1.5 doubled: over [-1.5, 1.5] pixels, u in [0, 1].
double blackmanHarrisWindow(double u) {
  const double v = 2 * 3.14159265358979 * u;
  return 0.35875 - 0.48829 * std::cos(v) + 0.14128 * std::cos(2 * v) - 0.01168 * std::cos(3 * v);
}

// A point light in a glossy metal (roughness 0.1, then 0.06) seen at 64 x 48 over a 60-degree
// field: its highlight is narrower than a pixel (0.6 and 0.2 pixels). A render with a Blackman-Harris pixel filter averages it
// over the filter's footprint; with `pixelFilter` the relight does too. The reference here is an
// independent quadrature: 48 x 48 sub-pixel rays per pixel over [-w, w], weighted by the window,
// each meeting the plane and lit there. The centre alone (pixelFilter 0) misses it.
TEST(RelightFootprint, AHighlightNarrowerThanAPixelIsAveragedOverThePixelFilter) {
  for (const double roughness : {0.1, 0.06}) {
  SCOPED_TRACE(roughness);
  constexpr int W = 64, H = 48;
  constexpr size_t n = size_t(W) * H;
  MetalUnderPoint scene({0.0f, 3.0f, 6.0f}, {0.0f, 0.0f, 0.0f}, 60.0f, W, H, {0.3f, 2.0f, -3.3f}, roughness);
  relight::Setup& setup = scene.setup;
  const Light& point = scene.point;
  const std::shared_ptr<const shading::Model> model = scene.model;
  const CameraFrame f = setup.camera.frame();
  std::vector<float> N[3], P[3], albedo[3];
  for (int c = 0; c < 3; ++c) N[c].assign(n, 0.0f), P[c].assign(n, 0.0f), albedo[c].assign(n, 0.0f);
  auto hit = [&](float px, float py, glm::vec3& at, glm::vec3& dir) {
    const Ray r = f.ray(px, py);
    dir = r.direction;
    if (!(r.direction.y < 0.0f)) return false;
    at = r.origin - r.origin.y / r.direction.y * r.direction;
    return true;
  };
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      glm::vec3 at, dir;
      if (!hit(float(x) + 0.5f, float(y) + 0.5f, at, dir)) continue;
      const size_t i = size_t(y) * W + size_t(x);
      for (int c = 0; c < 3; ++c) P[c][i] = at[c];
      N[1][i] = 1.0f;
    }
  relight::Inputs in;
  in.width = W;
  in.height = H;
  for (int c = 0; c < 3; ++c) in.N[size_t(c)] = N[c].data(), in.P[size_t(c)] = P[c].data(), in.albedo[size_t(c)] = albedo[c].data();
  relight::Counts counts;
  auto relit = [&](float filter) {
    setup.pixelFilter = filter;
    std::vector<float> out(n, 0.0f), g(n), b(n);
    relight::Outputs o;
    o.specular = {out.data(), g.data(), b.data()};
    counts = relight::run(setup, in, o, 1);
    return out;
  };
  const std::vector<float> centre = relit(0.0f), filtered = relit(1.5f);
  const relight::Counts filteredCounts = counts;
  // The reference, per pixel: the window over [-1.5, 1.5] pixels (Cycles' width 1.5, doubled).
  const auto window = blackmanHarrisWindow;
  std::vector<double> reference(n, 0.0);
  constexpr int kSub = 48;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      double sum = 0.0, weights = 0.0;
      for (int b = 0; b < kSub; ++b)
        for (int a = 0; a < kSub; ++a) {
          const double u = (a + 0.5) / kSub, v = (b + 0.5) / kSub;
          const double weight = window(u) * window(v);
          glm::vec3 at, dir;
          weights += weight;
          if (!hit(float(x) + 0.5f + float((u - 0.5) * 3.0), float(y) + 0.5f + float((v - 0.5) * 3.0), at, dir)) continue;
          shading::SurfacePoint sp{glm::vec3(0, 1, 0), -dir, glm::vec3(1, 0, 0), glm::vec3(0.0f)};
          shading::LightSample ls;
          float distance = 0.0f;
          if (!point.illuminate(at, ls, distance) || ls.L.y <= 0.0f) continue;
          sum += weight * model->illuminate(sp, ls).specular.r;
        }
      reference[size_t(y) * W + size_t(x)] = sum / weights;
    }
  size_t peak = 0;
  for (size_t i = 0; i < n; ++i)
    if (reference[i] > reference[peak]) peak = i;
  // The highlight: every pixel within a quarter of the peak's value.
  double refSum = 0, filteredSum = 0, centreSum = 0, worst = 0;
  size_t pixels = 0;
  for (size_t i = 0; i < n; ++i) {
    if (reference[i] < 0.25 * reference[peak]) continue;
    ++pixels;
    refSum += reference[i];
    filteredSum += filtered[i];
    centreSum += centre[i];
    worst = std::max(worst, std::fabs(filtered[i] - reference[i]) / reference[peak]);
  }
  std::printf("[ figure ] roughness %.2f, sub-pixel highlight over %zu pixels, peak %.3g: averaged %.4f of the reference, its "
              "worst pixel off by %.3f of the peak; the pixel centres alone %.3f of it\n",
              roughness, pixels, reference[peak], filteredSum / refSum, worst, centreSum / refSum);
  ASSERT_GE(pixels, 2u) << "the highlight must span pixels for this to mean anything";
  // Measured 0.938 and 0.934, the worst pixels 0.17 and 0.22 of the peak off: six strata a side,
  // each a source as wide as its spread of half vectors; the centres alone 0.32 and 0.05.
  EXPECT_NEAR(filteredSum / refSum, 1.0, 0.08);
  EXPECT_LT(worst, 0.25);
  // Beyond the highlight the footprint is not averaged (its tail is the centre's, kTailReaches):
  // only the pixels round the highlight take it. The tail's worst pixel, on the highlight's flank,
  // is off by what the footprint's average leaves there (measured 0.055 and 0.079 of the peak,
  // the same to the last figure with every pixel averaged).
  double tailWorst = 0;
  size_t plane = 0;
  for (size_t i = 0; i < n; ++i) {
    plane += P[0][i] != 0.0f || P[1][i] != 0.0f || P[2][i] != 0.0f;
    if (reference[i] < 0.25 * reference[peak])
      tailWorst = std::max(tailWorst, std::fabs(filtered[i] - reference[i]) / reference[peak]);
  }
  std::printf("[ figure ] the footprint averaged at %zu of %zu pixels; the tail's worst pixel off by %.4f of the peak\n",
              filteredCounts.footprint, plane, tailWorst);
  EXPECT_LT(filteredCounts.footprint, plane / 10);
  EXPECT_LT(tailWorst, roughness > 0.08 ? 0.06 : 0.085);
  EXPECT_GT(std::fabs(centreSum / refSum - 1.0), 0.3) << "the centres alone must miss it, or the test shows nothing";
  }
}

// The same on a curved surface: a glossy metal ball (roughness 0.1) 60 pixels across, its N the
// window-weighted mean of its sub-pixel normals as Cycles' Normal pass is, so shorter than 1 by the
// curvature across the footprint. The footprint's normals (the centre's carried along the
// neighbours' gradient) hold that spread already: widening each of their lobes by the whole of it
// as well counts the curvature twice, and the highlight comes out too low and too wide.
TEST(RelightFootprint, OnACurvedSurfaceTheFootprintDoesNotWidenItsLobesByTheCurvatureTwice) {
  constexpr int W = 64, H = 64, kSub = 32;
  constexpr size_t n = size_t(W) * H;
  MetalUnderPoint scene({0.0f, 0.0f, 6.0f}, {0.0f, 0.0f, 0.0f}, 20.0f, W, H, {2.0f, 3.0f, 5.0f}, 0.1);
  relight::Setup& setup = scene.setup;
  const Light& point = scene.point;
  const std::shared_ptr<const shading::Model> model = scene.model;
  setup.pixelFilter = 1.5f;
  const CameraFrame f = setup.camera.frame();
  auto hit = [&](float px, float py, glm::vec3& at, glm::vec3& dir) {
    const Ray r = f.ray(px, py);
    dir = r.direction;
    const float b = glm::dot(r.origin, r.direction), disc = b * b - (glm::dot(r.origin, r.origin) - 1.0f);
    if (!(disc > 0.0f)) return false;
    at = r.origin + (-b - std::sqrt(disc)) * r.direction;
    return true;
  };
  const auto window = blackmanHarrisWindow;
  std::vector<float> N[3], P[3], albedo[3];
  for (int c = 0; c < 3; ++c) N[c].assign(n, 0.0f), P[c].assign(n, 0.0f), albedo[c].assign(n, 0.0f);
  std::vector<double> reference(n, 0.0);
  std::vector<bool> whole(n, false);  // every sub-pixel ray on the ball: no silhouette
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const size_t i = size_t(y) * W + size_t(x);
      glm::vec3 at, dir;
      if (!hit(float(x) + 0.5f, float(y) + 0.5f, at, dir)) continue;
      for (int c = 0; c < 3; ++c) P[c][i] = at[c];
      double sum = 0.0, weights = 0.0;
      glm::dvec3 normal(0.0);
      bool all = true;
      for (int b = 0; b < kSub; ++b)
        for (int a = 0; a < kSub; ++a) {
          const double u = (a + 0.5) / kSub, v = (b + 0.5) / kSub, weight = window(u) * window(v);
          weights += weight;
          if (!hit(float(x) + 0.5f + float((u - 0.5) * 3.0), float(y) + 0.5f + float((v - 0.5) * 3.0), at, dir)) {
            all = false;
            continue;
          }
          normal += weight * glm::dvec3(at);
          shading::SurfacePoint sp{at, -dir, glm::vec3(1, 0, 0), glm::vec3(0.0f)};
          shading::LightSample ls;
          float distance = 0.0f;
          if (!point.illuminate(at, ls, distance) || glm::dot(ls.L, at) <= 0.0f) continue;
          sum += weight * model->illuminate(sp, ls).specular.r;
        }
      for (int c = 0; c < 3; ++c) N[c][i] = float(normal[c] / weights);
      reference[i] = sum / weights;
      whole[i] = all;
    }
  relight::Inputs in;
  in.width = W;
  in.height = H;
  for (int c = 0; c < 3; ++c) in.N[size_t(c)] = N[c].data(), in.P[size_t(c)] = P[c].data(), in.albedo[size_t(c)] = albedo[c].data();
  std::vector<float> relit(n, 0.0f), g(n), b(n);
  relight::Outputs o;
  o.specular = {relit.data(), g.data(), b.data()};
  const relight::Counts counts = relight::run(setup, in, o, 1);
  size_t peak = 0;
  for (size_t i = 0; i < n; ++i)
    if (reference[i] > reference[peak]) peak = i;
  double se = 0;
  size_t pixels = 0;
  float shortest = 1.0f;
  for (size_t i = 0; i < n; ++i) {
    if (!whole[i] || reference[i] < 0.05 * reference[peak]) continue;
    ++pixels;
    se += (relit[i] - reference[i]) * (relit[i] - reference[i]);
    shortest = std::min(shortest, std::sqrt(N[0][i] * N[0][i] + N[1][i] * N[1][i] + N[2][i] * N[2][i]));
  }
  const double rmse = std::sqrt(se / double(pixels)) / reference[peak];
  std::printf("[ figure ] curved highlight over %zu pixels (|N| down to %.5f), peak %.3g: relit %.3g there, RMSE %.3f of the peak\n",
              pixels, shortest, reference[peak], relit[peak], rmse);
  ASSERT_GE(pixels, 4u);
  EXPECT_LT(shortest, 0.9999f) << "the curvature must shorten the normals for this to mean anything";
  EXPECT_GT(counts.footprint, 0u);
  // Measured 0.047 of the peak (the relit peak 0.0645 for 0.0671); widened by the whole spread,
  // 0.085 (0.0565).
  EXPECT_LT(rmse, 0.05);
}

namespace {

// A floor (y = 0, Lambert, albedo 1) seen straight down from above, as N, P and albedo passes,
// relit by the lights given: each pixel's diffuse light (R).
// `ownPass`: the first direct light's own diffuse pass (diffuse_<light>), R.
std::vector<float> floorDiffuse(const json& lights, int w, int h, float halfWidth, std::vector<glm::vec3>& points,
                                std::vector<float>* ownPass = nullptr) {
  relight::Setup setup;
  setup.lights = relight::expandAreaLights(relight::parseLights(lights, "test", "lights"));
  const json lambertJson = {{"model", "lambert"}};
  JsonReader lambert(lambertJson, "test", "m");
  setup.materials = {shading::createModel(lambert)};
  setup.camera.position = {0.0f, 50.0f, 0.0f};
  setup.camera.target = {0.0f, 0.0f, 0.0f};
  setup.camera.up = {0.0f, 0.0f, -1.0f};
  setup.camera.width = w;
  setup.camera.height = h;
  setup.camera.fovY = float(2.0 * std::atan(halfWidth / 50.0) * 180.0 / M_PI);
  const size_t n = size_t(w) * size_t(h);
  std::vector<float> N[3], P[3], albedo[3];
  for (int c = 0; c < 3; ++c) N[c].assign(n, 0.0f), P[c].assign(n, 0.0f), albedo[c].assign(n, 1.0f);
  const CameraFrame f = setup.camera.frame();
  points.assign(n, glm::vec3(0.0f));
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const Ray r = f.ray(float(x) + 0.5f, float(y) + 0.5f);
      const glm::vec3 hit = r.origin - r.origin.y / r.direction.y * r.direction;
      const size_t i = size_t(y) * size_t(w) + size_t(x);
      points[i] = hit;
      N[1][i] = 1.0f;
      for (int c = 0; c < 3; ++c) P[c][i] = hit[c];
    }
  relight::Inputs in;
  in.width = w;
  in.height = h;
  for (int c = 0; c < 3; ++c) {
    in.N[size_t(c)] = N[c].data();
    in.P[size_t(c)] = P[c].data();
    in.albedo[size_t(c)] = albedo[c].data();
  }
  std::vector<float> out(3 * n), own(3 * n);
  relight::Outputs o;
  o.diffuse = {out.data(), out.data() + n, out.data() + 2 * n};
  o.lightDiffuse = {{own.data(), own.data() + n, own.data() + 2 * n}};
  relight::run(setup, in, o, 1);
  out.resize(n);
  own.resize(n);
  if (ownPass) *ownPass = own;
  return out;
}

}  // namespace

// A Blender DISK area light of radius R facing the floor from height h: straight below it the
// floor's irradiance is a disc's, pi L R^2 / (h^2 + R^2), with Cycles' radiance L = P / (4 area)
// (kernel/light/area.h: eval_fac = invarea / 4), which against the lecture's Lambert (no 1/pi) is
// P / (4 pi (h^2 + R^2)); off the axis by r, the parallel disc's closed form. The 4 x 4 samples
// are a quadrature of the disc: measured within 2.3% over a floor 3R about the axis at h = 2R
// (worst off the axis, near the rim's shadow line of grazing angles) and 0.33% at h = 6R, which is
// nearer the family's lights (0.3-2 m wide, 3-7 m away).
TEST(RelightAreaLights, ADiscLightLightsTheFloorAsTheDiscsClosedForm) {
  const double power = 500, radius = 1.0;
  for (double height : {2.0, 6.0}) {
    const json disk = {{"name", "area"},
                       {"blender",
                        {{"type", "AREA"},
                         {"shape", "DISK"},
                         {"size", 2 * radius},
                         {"energy", power},
                         {"location", {0, height, 0}},
                         {"rotation_euler_deg", {-90, 0, 0}}}}};
    std::vector<glm::vec3> points;
    std::vector<float> own;
    const int w = 41, h = 41;
    const std::vector<float> diffuse = floorDiffuse(json::array({disk}), w, h, 3.0f, points, &own);
    double worst = 0;
    for (size_t i = 0; i < diffuse.size(); ++i) {
      // The light's 16 samples all add to its own pass: alone, it is the whole diffuse light.
      ASSERT_NEAR(own[i], diffuse[i], 1e-6f * diffuse[i]) << i;
      const double r = std::hypot(points[i].x, points[i].z);
      // Irradiance from a parallel disc of radiance L at height H, off its axis by r (Modest,
      // Radiative Heat Transfer, configuration 10): E = pi L / 2 (1 - (H^2 + r^2 - R^2) / sqrt(...)).
      const double H2 = height * height, R2 = radius * radius, r2 = r * r;
      const double E = 0.5 * M_PI * (1.0 - (H2 + r2 - R2) / std::sqrt((H2 + r2 + R2) * (H2 + r2 + R2) - 4 * r2 * R2));
      const double L = power / (4.0 * M_PI * R2);
      const double expected = L * E / M_PI;
      worst = std::max(worst, std::fabs(diffuse[i] - expected) / expected);
    }
    std::printf("[ figure ] disc light at h = %.0f R: worst relative error over the floor %.4f\n", height, worst);
    EXPECT_LT(worst, height < 3 ? 0.035 : 0.005);
  }
}

// Blender's area keys: the sides from rotation_euler_deg (or light_to_world, whose columns carry
// the object's scale, as Cycles' axes do), the ellipse's area pi/4 of its rectangle's, and what
// prism does not model refused by name. prism's renderer renders no AREA light.
TEST(RelightAreaLights, BlenderAreaKeysAreReadAndWhatIsNotModelledIsRefused) {
  const json rect = {{"type", "AREA"},        {"shape", "RECTANGLE"}, {"size", 2.0},
                     {"size_y", 0.5},         {"energy", 100},        {"location", {1, 2, 3}},
                     {"rotation_euler_deg", {0, 0, 90}}};
  auto light = [](const json& b) {
    const json param = {{"name", "a"}, {"blender", b}};
    JsonReader r(param, "test", "light");
    return parseLight(r, 0);
  };
  const Light l = light(rect);
  ASSERT_TRUE(l.area.has_value());
  EXPECT_NEAR(l.intensity, 100.0 / (4.0 * M_PI), 1e-5);
  EXPECT_NEAR(glm::length(l.area->u - glm::vec3(0, 2, 0)), 0.0f, 1e-6f);  // local x turned 90 degrees about z
  EXPECT_NEAR(glm::length(l.area->v - glm::vec3(-0.5f, 0, 0)), 0.0f, 1e-6f);
  EXPECT_NEAR(glm::length(glm::normalize(l.to - l.from) - glm::vec3(0, 0, -1)), 0.0f, 1e-6f);
  EXPECT_NEAR(l.area->area(), 1.0f, 1e-6f);
  json ellipse = rect;
  ellipse["shape"] = "ELLIPSE";
  EXPECT_NEAR(light(ellipse).area->area(), 0.25f * float(M_PI), 1e-6f);
  json scaled = rect;
  scaled.erase("rotation_euler_deg");
  scaled["light_to_world"] = {{0, -3, 0, 1}, {3, 0, 0, 2}, {0, 0, 3, 3}, {0, 0, 0, 1}};  // the same turn, scale 3
  EXPECT_NEAR(light(scaled).area->area(), 9.0f, 1e-5f);
  const std::vector<std::pair<std::function<void(json&)>, std::string>> bad = {
      {[](json& b) { b["spread_deg"] = 90; }, "light.blender.spread_deg: expected 180"},
      {[](json& b) { b.erase("size"); }, "light.blender.size"},
      {[](json& b) { b.erase("size_y"); }, "light.blender.size_y"},
      {[](json& b) { b.erase("rotation_euler_deg"); }, "light.blender.shape: a RECTANGLE light needs its rotation"},
      {[](json& b) { b["light_to_world"] = {{1, 0, 0, 9}, {0, 1, 0, 2}, {0, 0, 1, 3}, {0, 0, 0, 1}}; },
       "light.blender.light_to_world: places the light at 9"},
  };
  for (const auto& [change, message] : bad) {
    json b = rect;
    change(b);
    const std::string e = errorOf([&] { light(b); });
    EXPECT_NE(e.find(message), std::string::npos) << e;
  }
  json scene = {{"prism_scene", 1},
                {"camera", {{"from", {0, 0, 5}}, {"to", {0, 0, 0}}, {"resolution", {8, 8}}}},
                {"materials", {{"m", {{"model", "lambert"}}}}},
                {"lights", json::array({{{"name", "a"}, {"blender", rect}}})},
                {"objects", json::array({{{"type", "sphere"}, {"material", "m"}}})}};
  const std::string e = errorOf([&] { parseScene(scene, "s.json"); });
  EXPECT_NE(e.find("$.lights[0].blender: an AREA light: prism's ray tracer renders"), std::string::npos) << e;
}

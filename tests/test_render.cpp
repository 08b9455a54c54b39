// The renderer's passes: the beauty identity, closed forms for each light type, background
// pixels, demand-driven computation and thread-count independence.
#include "core/error.h"
#include "core/image_io.h"
#include "core/shading/model.h"
#include "renderer/render.h"
#include "tests/support.h"

#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfInputFile.h>
#include <OpenEXR/ImfStandardAttributes.h>
#include <glm/geometric.hpp>
#include <glm/trigonometric.hpp>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

using namespace prism;
using namespace prism::test;
using nlohmann::json;

namespace {

// A small scene: a ground plane and two spheres under the given lights.
json baseScene(const json& lights, int w = 96, int h = 72) {
  return {
      {"prism_scene", 1},
      {"camera",
       {{"from", {0, 2.5, 7}}, {"to", {0, 0.6, 0}}, {"fov", 40}, {"near", 0.1}, {"far", 30}, {"resolution", {w, h}}}},
      {"background", {0.1, 0.2, 0.3}},
      {"materials",
       {{"ground", {{"model", "lambert"}, {"Cs", {0.8, 0.7, 0.6}}, {"Kd", 0.9}}},
        {"shiny", {{"model", "plastic"}, {"Cs", {0.9, 0.3, 0.2}}, {"roughness", 0.08}}},
        {"glow", {{"model", "constant"}, {"Cs", {0.2, 0.9, 0.4}}}},
        {"phong", {{"model", "phong"}, {"Cs", {0.3, 0.4, 0.9}}, {"size", 20}}},
        {"blinn_phong", {{"model", "blinn_phong"}, {"Cs", {0.5, 0.5, 0.2}}}}}},
      {"lights", lights},
      {"objects",
       {{{"type", "plane"}, {"size", 20}, {"material", "ground"}},
        {{"type", "sphere"}, {"center", {-1.2, 0.7, 0}}, {"radius", 0.7}, {"material", "shiny"}},
        {{"type", "sphere"}, {"center", {1.2, 0.7, 0}}, {"radius", 0.7}, {"material", "phong"}},
        {{"type", "box"}, {"size", 0.6}, {"center", {0, 0.3, 1.2}}, {"material", "blinn_phong"}},
        {{"type", "sphere"}, {"center", {0, 0.35, -1.5}}, {"radius", 0.35}, {"material", "glow"}}}}};
}

const json kAmbient = {{"type", "ambient"}, {"intensity", 0.1}};
const json kPoint = {{"type", "point"}, {"name", "key"}, {"from", {-3, 5, 4}}, {"intensity", 30}};
const json kDistant = {
    {"type", "distant"}, {"name", "sun"}, {"from", {2, 4, 3}}, {"to", {0, 0, 0}}, {"intensity", 0.8}};
const json kSpot = {{"type", "spot"},  {"name", "spot"},  {"from", {2, 6, 2}},   {"to", {0, 0, 0}},
                    {"intensity", 40}, {"coneangle", 25}, {"conedeltaangle", 8}, {"beamdistribution", 3}};

RenderResult renderJson(const json& scene, RenderOptions opt = {}) {
  return render(parseScene(scene, "test-scene.json"), opt);
}

}  // namespace

class BeautyIdentity : public ::testing::TestWithParam<int> {};

TEST_P(BeautyIdentity, HoldsOnTheDemoScene) {
  Scene scene = loadScene(test::sourcePath("graphs/scenes/lecture.json"));
  RenderOptions opt;
  opt.spp = GetParam();
  opt.width = 160;
  opt.height = 120;
  RenderResult r = render(scene, opt);
  EXPECT_LE(passIdentityError(r.image), 1e-5);
  // The check is not vacuous: every summand is present somewhere in the frame.
  for (const char* l : {"ambient", "diffuse", "specular", "emission", "background"})
    EXPECT_GT(channelStats(*r.image.channel(std::string(l) + ".R").data).max, 0.0f) << l;
}

TEST_P(BeautyIdentity, HoldsForEachLightType) {
  for (const json& light : {kPoint, kDistant, kSpot, kAmbient}) {
    RenderOptions opt;
    opt.spp = GetParam();
    RenderResult r = renderJson(baseScene(json::array({light, kAmbient}), 64, 48), opt);
    EXPECT_LE(passIdentityError(r.image), 1e-5) << light.dump();
  }
}

INSTANTIATE_TEST_SUITE_P(Spp, BeautyIdentity, ::testing::Values(1, 16));

// The renderer shares every model: each registered one, named in a scene, renders (a new model is
// picked up from the registry), finite and non-negative, and the models that see lights are lit
// by them (the others show their ambient or emission).
TEST(EveryModel, RendersFromASceneAndIsLitByItsLights) {
  for (const auto& info : shading::models()) {
    json scene = baseScene(json::array({kAmbient, kPoint, kSpot}), 48, 36);
    // Every material: what lights the frame is then the model under test alone.
    for (auto& [name, material] : scene["materials"].items())
      material = {{"model", info.name}, {"Cs", {0.9, 0.5, 0.3}}};
    RenderOptions opt;
    opt.spp = 1;
    opt.passes = {"beauty", "diffuse", "specular", "ambient", "emission"};
    const Image img = renderJson(scene, opt).image;
    double lit = 0, other = 0;
    for (const char* layer : {"diffuse", "specular", "ambient", "emission"})
      for (const char* c : {"R", "G", "B"}) {
        const auto& v = *img.channel(std::string(layer) + "." + c).data;
        for (float x : v) {
          ASSERT_TRUE(std::isfinite(x) && x >= 0) << info.name << " " << layer;
          (std::string(layer) == "diffuse" || std::string(layer) == "specular" ? lit : other) += x;
        }
      }
    JsonReader r(scene["materials"]["shiny"], "t", "$");
    if (shading::createModel(r)->usesLights())
      EXPECT_GT(lit, 1.0) << info.name;
    else
      EXPECT_GT(other, 1.0) << info.name;
  }
}

TEST(ClosedForm, LambertSphereUnderDistantLightSeenFromAfar) {
  // A distant camera (narrow field of view far away) sees a sphere nearly orthographically.
  const glm::vec3 center(0, 0, 0), toLight = glm::normalize(glm::vec3(1, 2, 3));
  const float Kd = 0.7f, I = 1.5f;
  json scene = {
      {"prism_scene", 1},
      {"camera",
       {{"from", {0, 0, 200}}, {"to", {0, 0, 0}}, {"fov", 0.7}, {"near", 100}, {"far", 300}, {"resolution", {64, 64}}}},
      {"materials", {{"m", {{"model", "lambert"}, {"Ka", 0}, {"Kd", Kd}, {"Cs", 1}}}}},
      {"lights", {{{"type", "distant"}, {"from", {1, 2, 3}}, {"to", {0, 0, 0}}, {"intensity", I}}}},
      {"objects", {{{"type", "sphere"}, {"radius", 1}, {"material", "m"}}}}};
  RenderResult r = renderJson(scene);
  int lit = 0;
  for (int y = 0; y < 64; ++y)
    for (int x = 0; x < 64; ++x) {
      if (test::at(r.image, "A", x, y) == 0) continue;
      const glm::vec3 P(test::at(r.image, "P.X", x, y), test::at(r.image, "P.Y", x, y), test::at(r.image, "P.Z", x, y));
      ASSERT_NEAR(glm::length(P - center), 1.0f, 1e-4f);
      const float expected = Kd * I * std::max(glm::dot(glm::normalize(P - center), toLight), 0.0f);
      ASSERT_NEAR(test::at(r.image, "diffuse.R", x, y), expected, 1e-5f) << x << "," << y;
      lit += expected > 0.1f;
    }
  EXPECT_GT(lit, 500);
}

TEST(ClosedForm, PlaneUnderPointLightFollowsInverseSquareCosine) {
  const glm::vec3 light(0.5f, 2.0f, 0.3f);
  const float I = 10.0f;
  json scene = {{"prism_scene", 1},
                {"camera", {{"from", {0, 6, 6}}, {"to", {0, 0, 0}}, {"fov", 50}, {"resolution", {64, 48}}}},
                {"materials", {{"m", {{"model", "lambert"}, {"Ka", 0}, {"Kd", 1}}}}},
                {"lights", {{{"type", "point"}, {"from", {light.x, light.y, light.z}}, {"intensity", I}}}},
                {"objects", {{{"type", "plane"}, {"size", 40}, {"material", "m"}}}}};
  RenderResult r = renderJson(scene);
  int checked = 0;
  for (int y = 0; y < 48; ++y)
    for (int x = 0; x < 64; ++x) {
      if (test::at(r.image, "A", x, y) == 0) continue;
      const glm::vec3 P(test::at(r.image, "P.X", x, y), test::at(r.image, "P.Y", x, y), test::at(r.image, "P.Z", x, y));
      ASSERT_NEAR(P.y, 0.0f, 1e-5f);
      const glm::vec3 d = light - P;
      const float expected = I * (d.y / glm::length(d)) / glm::dot(d, d);
      ASSERT_NEAR(test::at(r.image, "diffuse.G", x, y), expected, 1e-5f * std::max(1.0f, expected));
      ++checked;
    }
  EXPECT_GT(checked, 1000);
}

TEST(ClosedForm, SpotFalloffIsSmoothstepTimesCosPowerOverDistanceSquared) {
  const glm::vec3 from(0, 4, 0), to(0.5f, 0, 0);
  const float cone = 30, delta = 10, beam = 2.5f, I = 20;
  json scene = {{"prism_scene", 1},
                {"camera", {{"from", {0, 8, 8}}, {"to", {0, 0, 0}}, {"fov", 45}, {"resolution", {80, 60}}}},
                {"materials", {{"m", {{"model", "lambert"}, {"Ka", 0}, {"Kd", 1}}}}},
                {"lights",
                 {{{"type", "spot"},
                   {"from", {from.x, from.y, from.z}},
                   {"to", {to.x, to.y, to.z}},
                   {"intensity", I},
                   {"coneangle", cone},
                   {"conedeltaangle", delta},
                   {"beamdistribution", beam}}}},
                {"objects", {{{"type", "plane"}, {"size", 40}, {"material", "m"}}}}};
  RenderResult r = renderJson(scene);
  const glm::vec3 axis = glm::normalize(to - from);
  const float cosOut = std::cos(glm::radians(cone)), cosIn = std::cos(glm::radians(cone - delta));
  int inside = 0, edge = 0, outside = 0;
  for (int y = 0; y < 60; ++y)
    for (int x = 0; x < 80; ++x) {
      if (test::at(r.image, "A", x, y) == 0) continue;
      const glm::vec3 P(test::at(r.image, "P.X", x, y), test::at(r.image, "P.Y", x, y), test::at(r.image, "P.Z", x, y));
      const glm::vec3 d = from - P;
      const float cosAngle = glm::dot(-glm::normalize(d), axis);
      float t = std::clamp((cosAngle - cosOut) / (cosIn - cosOut), 0.0f, 1.0f);
      const float smooth = cosAngle < cosOut ? 0.0f : t * t * (3 - 2 * t);
      const float cosTheta = d.y / glm::length(d);
      const float expected = I * smooth * std::pow(std::max(cosAngle, 0.0f), beam) / glm::dot(d, d) * cosTheta;
      ASSERT_NEAR(test::at(r.image, "diffuse.R", x, y), expected, 2e-5f * std::max(1.0f, expected)) << x << "," << y;
      if (smooth == 1)
        ++inside;
      else if (smooth > 0)
        ++edge;
      else
        ++outside;
    }
  // The frame covers the full cone, its soft edge and the dark outside.
  EXPECT_GT(inside, 50);
  EXPECT_GT(edge, 50);
  EXPECT_GT(outside, 50);
}

TEST(Passes, PerLightPassesSumToTotalsAndShadowsOnlyRemoveLight) {
  RenderOptions opt;
  opt.spp = 4;
  RenderResult r = renderJson(baseScene(json::array({kAmbient, kPoint, kDistant, kSpot})), opt);
  const Image& img = r.image;
  size_t shadowed = 0;
  for (const std::string lobe : {"diffuse", "specular"})
    for (const char* c : {"R", "G", "B"}) {
      const auto& total = *img.channel(lobe + "." + c).data;
      const auto& unshadowed = *img.channel(lobe + "_unshadowed." + c).data;
      for (size_t i = 0; i < total.size(); ++i) {
        double sum = 0;
        for (const char* l : {"key", "sun", "spot"}) sum += (*img.channel(lobe + "_" + l + "." + c).data)[i];
        ASSERT_NEAR(sum, total[i], 1e-5 * std::max(1.0f, total[i]));
        ASSERT_LE(total[i], unshadowed[i] * (1 + 1e-6f) + 1e-7f);
        shadowed += total[i] < unshadowed[i] * 0.9f;
      }
    }
  EXPECT_GT(shadowed, 100u);                     // the scene does cast shadows
  EXPECT_FALSE(img.hasLayer("diffuse_light0"));  // ambient lights have no light-group pass
}

TEST(Passes, BackgroundPixelsHaveNoCoverageNoGeometryAndFarDepth) {
  RenderOptions opt;
  opt.spp = 4;
  json scene = baseScene(json::array({kPoint}));
  scene["objects"] =
      json::array({{{"type", "sphere"}, {"radius", 0.7}, {"center", {0, 0.6, 0}}, {"material", "shiny"}}});
  RenderResult r = renderJson(scene, opt);
  const Image& img = r.image;
  size_t background = 0;
  for (int y = 0; y < img.height(); ++y)
    for (int x = 0; x < img.width(); ++x) {
      if (test::at(img, "A", x, y) != 0) continue;
      ++background;
      for (const char* c : {"N.X", "N.Y", "N.Z", "P.X", "P.Y", "P.Z"}) ASSERT_EQ(test::at(img, c, x, y), 0.0f);
      ASSERT_EQ(test::at(img, "depth.Z", x, y), 30.0f);
      ASSERT_EQ(test::at(img, "zdepth.Y", x, y), 0.0f);
      ASSERT_FLOAT_EQ(test::at(img, "R", x, y), 0.1f);
      ASSERT_FLOAT_EQ(test::at(img, "background.B", x, y), 0.3f);
    }
  EXPECT_GT(background, size_t(img.pixelCount() / 2));
  // Covered pixels carry the mean of their samples' unit normals, faced toward the camera: not
  // renormalised (issue 27), so at most 1 long, and on this smooth sphere at 4 spp shorter than 1
  // only by the curvature across a pixel (measured down to 0.9950, at its rim).
  float shortest = 1;
  for (int y = 0; y < img.height(); ++y)
    for (int x = 0; x < img.width(); ++x) {
      if (test::at(img, "A", x, y) < 1) continue;
      glm::vec3 N(test::at(img, "N.X", x, y), test::at(img, "N.Y", x, y), test::at(img, "N.Z", x, y));
      glm::vec3 P(test::at(img, "P.X", x, y), test::at(img, "P.Y", x, y), test::at(img, "P.Z", x, y));
      ASSERT_LE(glm::length(N), 1.0f + 1e-6f);
      shortest = std::min(shortest, glm::length(N));
      ASSERT_GT(glm::dot(N, img.camera->position - P), 0.0f);
    }
  EXPECT_GT(shortest, 0.99f);
  EXPECT_LT(shortest, 0.9999f);  // the mean of different normals, as the relight needs it
}

TEST(Demand, NAndPAloneCastNoShadowRayAndCallNoModel) {
  RenderOptions opt;
  opt.spp = 2;
  opt.passes = {"N", "P"};
  RenderResult r = renderJson(baseScene(json::array({kAmbient, kPoint, kSpot})), opt);
  EXPECT_EQ(r.stats.shadowRays, 0u);
  EXPECT_EQ(r.stats.shaderCalls, 0u);
  EXPECT_EQ(r.stats.primaryRays, uint64_t(96 * 72 * 2));
  EXPECT_EQ(r.image.channelNames(), (std::vector<std::string>{"N.X", "N.Y", "N.Z", "P.X", "P.Y", "P.Z"}));
  // The full render of the same scene does both, so the counters are live.
  opt.passes = {};
  RenderResult full = renderJson(baseScene(json::array({kAmbient, kPoint, kSpot})), opt);
  EXPECT_GT(full.stats.shadowRays, 0u);
  EXPECT_GT(full.stats.shaderCalls, 0u);
  // And the data passes agree with the full render's.
  EXPECT_EQ(test::compareLayers(r.image, "N", full.image, "N").maxAbs, 0.0);
}

TEST(Demand, UnshadowedPassesAloneCastNoShadowRay) {
  RenderOptions opt;
  opt.passes = {"diffuse_unshadowed"};
  RenderResult r = renderJson(baseScene(json::array({kPoint})), opt);
  EXPECT_EQ(r.stats.shadowRays, 0u);
  EXPECT_GT(r.stats.shaderCalls, 0u);
}

TEST(Demand, UnknownPassIsAnErrorListingTheValidOnes) {
  RenderOptions opt;
  opt.passes = {"difuse"};
  try {
    renderJson(baseScene(json::array({kPoint})), opt);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("difuse"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("diffuse_key"), std::string::npos);
  }
}

TEST(Determinism, SameImageForOneAndTwoThreads) {
  RenderOptions opt;
  opt.spp = 9;
  opt.threads = 1;
  json scene = baseScene(json::array({kAmbient, kPoint, kSpot}));
  RenderResult one = renderJson(scene, opt);
  opt.threads = 2;
  RenderResult two = renderJson(scene, opt);
  ASSERT_EQ(one.image.channelNames(), two.image.channelNames());
  for (size_t c = 0; c < one.image.channels().size(); ++c)
    ASSERT_EQ(*one.image.channels()[c].data, *two.image.channels()[c].data) << one.image.channels()[c].name;
}

TEST(Sampling, MoreSamplesAntialiasEdges) {
  json scene = baseScene(json::array({kPoint}));
  RenderOptions opt;
  opt.spp = 1;
  RenderResult one = renderJson(scene, opt);
  opt.spp = 16;
  RenderResult many = renderJson(scene, opt);
  size_t partial1 = 0, partial16 = 0;
  for (float a : *one.image.channel("A").data) partial1 += a > 0 && a < 1;
  for (float a : *many.image.channel("A").data) partial16 += a > 0 && a < 1;
  EXPECT_EQ(partial1, 0u);
  EXPECT_GT(partial16, 20u);
}

TEST(Header, CameraRoundTripsAndWorldToNDCProjectsPToItsPixel) {
  std::string dir = test::scratchDir();
  RenderResult r = renderJson(baseScene(json::array({kPoint})));
  writeExr(r.image, dir + "/passes.exr");
  Image back = readExr(dir + "/passes.exr");
  ASSERT_TRUE(back.camera.has_value());
  EXPECT_EQ(back.camera->position, r.image.camera->position);
  EXPECT_EQ(back.camera->fovY, r.image.camera->fovY);
  EXPECT_EQ(back.camera->far, 30.0f);
  EXPECT_EQ(test::compareLayers(r.image, "diffuse", back, "diffuse").maxAbs, 0.0);
  const glm::mat4 ndc = back.camera->worldToNDC();
  int checked = 0;
  for (int y = 0; y < back.height(); y += 7)
    for (int x = 0; x < back.width(); x += 7) {
      if (test::at(back, "A", x, y) == 0) continue;
      glm::vec4 P(test::at(back, "P.X", x, y), test::at(back, "P.Y", x, y), test::at(back, "P.Z", x, y), 1);
      glm::vec4 q = ndc * P;
      EXPECT_NEAR(q.x / q.w * back.width(), x + 0.5f, 1e-2f);
      EXPECT_NEAR(q.y / q.w * back.height(), y + 0.5f, 1e-2f);
      ++checked;
    }
  EXPECT_GT(checked, 20);
}

// The test above rebuilds worldToNDC from the camera parameters read back, so it cannot see what
// the writer stored: a transposed (column-vector) matrix in the file passes it. Other programs
// read only the stored attribute, so this one projects through that, as OpenEXR defines it.
TEST(Header, StoredWorldToNDCProjectsEachHitToItsPixelCentre) {
  const std::string dir = test::scratchDir();
  const int W = 64, H = 48;
  RenderOptions opt;
  opt.spp = 1;  // one sample per pixel is its centre, so P is the hit through (x + ½, y + ½)
  RenderResult r = renderJson(baseScene(json::array({kPoint}), W, H), opt);
  writeExr(r.image, dir + "/passes.exr");
  Imf::InputFile in((dir + "/passes.exr").c_str());
  ASSERT_TRUE(Imf::hasWorldToNDC(in.header()));
  const Imath::M44f M = Imf::worldToNDC(in.header());
  // prism writes no screen window, so the header's is the default (centre 0, width 1), and its
  // NDC is RenderMan's (core/camera.h): (0,0) the frame's top-left corner, (1,1) its bottom-right.
  EXPECT_EQ(in.header().screenWindowWidth(), 1.0f);
  EXPECT_EQ(in.header().screenWindowCenter(), Imath::V2f(0, 0));
  // Float P of a scene ~7 units away is good to ~1e-6 units, about 1e-5 px; a transposed matrix
  // or a half-pixel offset is off by whole pixels.
  constexpr double kTolerancePx = 1e-3;
  double worst = 0;
  int checked = 0;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      if (test::at(r.image, "A", x, y) == 0) continue;
      const double p[4] = {test::at(r.image, "P.X", x, y), test::at(r.image, "P.Y", x, y),
                           test::at(r.image, "P.Z", x, y), 1.0};
      double q[4] = {0, 0, 0, 0};  // OpenEXR's row-vector convention: q = p M
      for (int j = 0; j < 4; ++j)
        for (int i = 0; i < 4; ++i) q[j] += p[i] * double(M[i][j]);
      ASSERT_GT(q[3], 0.0) << x << "," << y;
      const double px = q[0] / q[3] * W, py = q[1] / q[3] * H;
      ASSERT_NEAR(px, x + 0.5, kTolerancePx) << x << "," << y;
      ASSERT_NEAR(py, y + 0.5, kTolerancePx) << x << "," << y;
      // z/w runs 0..1 over near..far.
      ASSERT_GT(q[2] / q[3], 0.0);
      ASSERT_LT(q[2] / q[3], 1.0);
      worst = std::max({worst, std::fabs(px - x - 0.5), std::fabs(py - y - 0.5)});
      ++checked;
    }
  std::printf("[ figure ] stored worldToNDC: worst reprojection error %.3g px over %d pixels\n", worst, checked);
  EXPECT_GT(checked, W * H / 2);
}

TEST(Passes, PassChannelsNamesExactlyWhatAFullRenderWrites) {
  json source = baseScene(json::array({kAmbient, kPoint, kSpot}), 8, 6);
  const Scene still = parseScene(source, "t.json");
  std::vector<std::string> channels = passChannels(still);
  // A still's full render leaves out the motion pass, whose planes would all be 0.
  ASSERT_GE(channels.size(), 4u);
  EXPECT_EQ(std::vector<std::string>(channels.end() - 4, channels.end()),
            (std::vector<std::string>{"motion.u", "motion.v", "motion.bu", "motion.bv"}));
  channels.resize(channels.size() - 4);
  EXPECT_EQ(channels, render(still, {}).image.channelNames());
  // An animated scene's full render writes it.
  source["camera"]["from"] = {{"keys", {{1, {0, 0, 5}}, {10, {1, 0, 5}}}}};
  const Scene animated = parseScene(source, "t.json");
  EXPECT_EQ(passChannels(animated), render(animated, {}).image.channelNames());
}

namespace {

// Soft-shadowed lights: each shadow ray draws two random numbers from the pixel's stream.
const json kSoft = {{"type", "point"}, {"name", "soft"}, {"from", {2, 5, 3}},
                    {"intensity", 25}, {"radius", 0.5},  {"samples", 4}};
const json kRim = {{"type", "point"}, {"name", "rim"}, {"from", {-2, 3, -3}},
                   {"intensity", 20}, {"radius", 0.4}, {"samples", 3}};

RenderResult renderPasses(const json& scene, std::vector<std::string> passes) {
  RenderOptions opt;
  opt.spp = 4;
  opt.passes = std::move(passes);
  return renderJson(scene, opt);
}

}  // namespace

TEST(Demand, OneLightsPassShadesAndShadowsThatLightAlone) {
  const json both = baseScene(json::array({kAmbient, kPoint, kSoft}), 64, 48);
  const RenderResult perLight = renderPasses(both, {"diffuse_soft"});
  const RenderResult allLights = renderPasses(both, {"diffuse"});
  const RenderResult softAlone = renderPasses(baseScene(json::array({kAmbient, kSoft}), 64, 48), {"diffuse"});
  const RenderResult keyAlone = renderPasses(baseScene(json::array({kAmbient, kPoint}), 64, 48), {"diffuse"});
  // The key light is neither shaded nor shadow-tested: the render costs what the soft light alone does.
  EXPECT_EQ(perLight.stats.shadowRays, softAlone.stats.shadowRays);
  EXPECT_EQ(perLight.stats.shaderCalls, softAlone.stats.shaderCalls);
  EXPECT_EQ(allLights.stats.shadowRays, softAlone.stats.shadowRays + keyAlone.stats.shadowRays);
  EXPECT_EQ(allLights.stats.shaderCalls, softAlone.stats.shaderCalls + keyAlone.stats.shaderCalls);
  EXPECT_GT(keyAlone.stats.shadowRays, 0u);
  EXPECT_GT(keyAlone.stats.shaderCalls, 0u);
  // And the pass is the full render's, bit for bit (the scene traces no reflection or indirect ray:
  // those draw random numbers between one sample's lights and the next's in a full render).
  const RenderResult full = renderPasses(both, {});
  const std::vector<std::string> channels{"diffuse_soft.R", "diffuse_soft.G", "diffuse_soft.B"};
  ASSERT_EQ(perLight.image.channelNames(), channels);
  for (const auto& c : channels) EXPECT_EQ(*perLight.image.channel(c).data, *full.image.channel(c).data) << c;
}

TEST(Demand, ALightsPassAfterAnUnwantedSoftLightReadsTheSameRandomNumbers) {
  // The soft light comes first and is not wanted; its shadow rays would draw random numbers that
  // the rim light's shadow rays, and the next samples', draw after them in a full render.
  const json both = baseScene(json::array({kSoft, kRim}), 64, 48);
  const RenderResult perLight = renderPasses(both, {"diffuse_rim", "specular_rim"});
  const RenderResult allLights = renderPasses(both, {"diffuse", "specular"});
  const RenderResult rimAlone = renderPasses(baseScene(json::array({kRim}), 64, 48), {"diffuse", "specular"});
  EXPECT_EQ(perLight.stats.shadowRays, rimAlone.stats.shadowRays);
  EXPECT_LT(perLight.stats.shadowRays, allLights.stats.shadowRays);
  // The soft light is still shaded, to know whether its shadow rays would have drawn.
  EXPECT_EQ(perLight.stats.shaderCalls, allLights.stats.shaderCalls);
  const RenderResult full = renderPasses(both, {});
  for (const char* c :
       {"diffuse_rim.R", "diffuse_rim.G", "diffuse_rim.B", "specular_rim.R", "specular_rim.G", "specular_rim.B"})
    EXPECT_EQ(*perLight.image.channel(c).data, *full.image.channel(c).data) << c;
}

TEST(Demand, ALightsPassAloneTracesNoReflectionOrIndirectRay) {
  Scene scene = loadScene(test::sourcePath("graphs/scenes/cornell.json"));
  RenderOptions opt;
  opt.width = 32;
  opt.height = 24;
  opt.spp = 2;
  opt.passes = {"diffuse_key"};
  const RenderResult r = render(scene, opt);
  EXPECT_GT(r.stats.shadowRays, 0u);
  EXPECT_EQ(r.stats.reflectionRays, 0u);
  EXPECT_EQ(r.stats.indirectRays, 0u);
}

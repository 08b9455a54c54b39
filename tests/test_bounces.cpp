// What ray tracing adds to the passes: mirror and Fresnel reflection to a bounce limit, indirect
// diffuse gathered by Monte Carlo, soft shadows from lights with a radius. Each checked against a
// closed form where one exists, and for the demand rule: no ray a material does not ask for.
#include "core/image_io.h"
#include "core/json_reader.h"
#include "core/shading/fresnel.h"
#include "core/shading/reflection.h"
#include "renderer/render.h"
#include "tests/fresnel_reference.h"
#include "tests/support.h"

#include <glm/geometric.hpp>
#include <gtest/gtest.h>

#include <cmath>

using namespace prism;
using namespace prism::test;
using nlohmann::json;

namespace {

json camera(int w, int h, json from = {0, 3, 4}, json to = {0, 0, 0}) {
  return {{"from", from}, {"to", to}, {"fov", 45}, {"near", 0.1}, {"far", 50}, {"resolution", {w, h}}};
}

RenderResult renderJson(const json& scene, RenderOptions opt = {}) {
  return render(parseScene(scene, "bounces-test.json"), opt);
}

// A black mirror floor under a glowing sphere: what the floor shows is the sphere's colour or the
// background, nothing in between, at one sample per pixel.
json mirrorScene(const json& reflection, int depth = 2) {
  return {{"prism_scene", 1},
          {"camera", camera(64, 48)},
          {"background", {0.1, 0.2, 0.3}},
          {"settings", {{"spp", 1}, {"reflection_depth", depth}}},
          {"materials",
           {{"floor", {{"model", "constant"}, {"Cs", {0, 0, 0}}, {"reflection", reflection}}},
            {"glow", {{"model", "constant"}, {"Cs", {0.2, 0.9, 0.4}}}}}},
          {"lights", json::array()},
          {"objects",
           {{{"type", "plane"}, {"size", 40}, {"material", "floor"}},
            {{"type", "sphere"}, {"center", {0, 1, -0.5}}, {"radius", 0.8}, {"material", "glow"}}}}};
}

}  // namespace

// A reflection object's defaults are the documented ones (docs/scene-format.md: Kr 1, color 1,
// fresnel none, ior 1.5, blend false): a default of 0.5 for Kr passed every test before (the
// campaign's row 17), each test giving Kr.
TEST(Reflection, ADefaultReflectionIsTheDocumentedOne) {
  const nlohmann::json empty = nlohmann::json::object();
  const Reflection r = parseReflection(JsonReader(empty, "test", "$.reflection"));
  EXPECT_EQ(r.Kr, 1.0f);
  EXPECT_EQ(r.colour, glm::vec3(1.0f));
  EXPECT_FALSE(r.blend);
  EXPECT_EQ(r.weight(0.3f), 1.0f);  // no Fresnel: Kr at every angle
}

TEST(Reflection, MirrorShowsExactlyWhatItReflects) {
  RenderResult r = renderJson(mirrorScene({{"Kr", 1.0}}));
  const Image& img = r.image;
  const auto &N = plane(img, "N.Y"), &refl = plane(img, "reflection.G"), &reflR = plane(img, "reflection.R");
  const auto& id = plane(img, "material.id");
  size_t sphereSeen = 0, skySeen = 0;
  for (size_t i = 0; i < refl.size(); ++i) {
    if (id[i] != 0.0f) continue;  // floor pixels only
    ASSERT_GT(N[i], 0.99f);
    const bool sphere = std::fabs(reflR[i] - 0.2f) < 1e-6f && std::fabs(refl[i] - 0.9f) < 1e-6f;
    const bool sky = std::fabs(reflR[i] - 0.1f) < 1e-6f && std::fabs(refl[i] - 0.2f) < 1e-6f;
    EXPECT_TRUE(sphere || sky) << "pixel " << i << ": " << reflR[i] << " " << refl[i];
    sphereSeen += sphere;
    skySeen += sky;
  }
  EXPECT_GT(sphereSeen, 50u);
  EXPECT_GT(skySeen, 50u);
  EXPECT_LE(passIdentityError(img), 1e-5);
  // One reflection ray per floor pixel: the glowing sphere does not reflect, so casts none.
  size_t floorPixels = 0;
  for (float v : id) floorPixels += v == 0.0f;
  EXPECT_EQ(r.stats.reflectionRays, floorPixels);
}

TEST(Reflection, FresnelWeightFollowsTheViewAngle) {
  for (const char* method : {"exact", "schlick"}) {
    RenderResult r = renderJson(mirrorScene({{"Kr", 1.0}, {"fresnel", method}, {"ior", 1.5}}));
    const Image& img = r.image;
    const glm::vec3 eye(0, 3, 4);
    const auto& id = plane(img, "material.id");
    int checked = 0;
    for (size_t i = 0; i < id.size(); ++i) {
      if (id[i] != 0.0f) continue;
      const glm::vec3 P(plane(img, "P.X")[i], plane(img, "P.Y")[i], plane(img, "P.Z")[i]);
      const float cosV = glm::dot(glm::normalize(eye - P), glm::vec3(0, 1, 0));
      // Independent of fresnel.h, which the renderer calls: an expectation taken from it would
      // follow a wrong exponent or sign there.
      const double F = std::string(method) == "exact" ? test::dielectricReference(cosV, 1.5)
                                                      : test::schlickReference(cosV, 1.5);
      EXPECT_NEAR(plane(img, "reflection.G")[i], F * plane(img, "reflected.G")[i], 2e-5) << method << " " << i;
      ++checked;
    }
    EXPECT_GT(checked, 500);
  }
}

// A blended material's every local pass carries its keep (1 - Kr F), as its beauty does: its
// indirect light and its emission too, so the passes still sum to the beauty; and its unshadowed
// specular is the unshadowed one, above the shadowed where the sphere's shadow falls. Each of
// the three written without the keep, or the shadowed lobe for the unshadowed, passed every test
// before (the campaign's rows 32, 33 and 36): no test had a blended material with indirect light,
// emission or a shadow.
TEST(Reflection, EveryLocalPassOfABlendedMaterialCarriesItsKeep) {
  const json blend = {{"Kr", 0.6}, {"fresnel", "none"}, {"blend", true}};
  json scene = mirrorScene(blend);
  scene["settings"]["indirect_samples"] = 4;
  scene["settings"]["spp"] = 4;
  scene["materials"]["floor"] = {
      {"model", "blinn_phong"}, {"Cs", {0.8, 0.6, 0.4}}, {"Ks", 0.8}, {"size", 8}, {"reflection", blend}};
  scene["materials"]["glow"] = {{"model", "constant"}, {"Cs", {0.2, 0.9, 0.4}}, {"reflection", blend}};
  scene["lights"] = {{{"type", "point"}, {"from", {0, 4, -0.5}}, {"intensity", 20}},
                     {{"type", "ambient"}, {"intensity", 0.1}}};
  const Image img = renderJson(scene).image;
  EXPECT_LE(passIdentityError(img), 1e-5);
  const auto &id = plane(img, "material.id"), &emission = plane(img, "emission.G"), &indirect = plane(img, "indirect.G");
  const auto &spec = plane(img, "specular.R"), &specU = plane(img, "specular_unshadowed.R");
  size_t glowing = 0, bounced = 0, shadowed = 0;
  for (size_t i = 0; i < id.size(); ++i) {
    glowing += emission[i] > 0.0f;
    bounced += id[i] == 0.0f && indirect[i] > 0.0f;
    shadowed += id[i] == 0.0f && specU[i] > 2.0f * spec[i] + 1e-4f;
  }
  EXPECT_GT(glowing, 50u);
  EXPECT_GT(bounced, 200u);
  EXPECT_GT(shadowed, 20u);  // under the sphere, lit unshadowed, dark shadowed
}

TEST(Reflection, BlendedMaterialIsAFresnelMixOfLocalAndReflected) {
  json scene = mirrorScene({{"Kr", 1.0}, {"fresnel", "exact"}, {"ior", 1.5}, {"blend", true}});
  scene["materials"]["floor"] = {{"model", "lambert"},
                                 {"Cs", {0.8, 0.6, 0.4}},
                                 {"reflection", {{"Kr", 1.0}, {"fresnel", "exact"}, {"ior", 1.5}, {"blend", true}}}};
  scene["lights"] = {{{"type", "distant"}, {"from", {1, 3, 2}}, {"to", {0, 0, 0}}, {"shadows", false}},
                     {{"type", "ambient"}, {"intensity", 0.1}}};
  RenderResult r = renderJson(scene);
  const Image& img = r.image;
  EXPECT_LE(passIdentityError(img), 1e-5);
  const glm::vec3 eye(0, 3, 4);
  const auto& id = plane(img, "material.id");
  for (size_t i = 0; i < id.size(); ++i) {
    if (id[i] != 0.0f) continue;
    const glm::vec3 P(plane(img, "P.X")[i], plane(img, "P.Y")[i], plane(img, "P.Z")[i]);
    const double F = test::dielectricReference(glm::dot(glm::normalize(eye - P), glm::vec3(0, 1, 0)), 1.5);
    for (const char* c : {"R", "G", "B"}) {
      const double mix = (1 - F) * plane(img, std::string("local.") + c)[i] + F * plane(img, std::string("reflected.") + c)[i];
      ASSERT_NEAR(plane(img, c)[i], mix, 2e-5f) << i;
    }
  }
}

TEST(Reflection, BounceLimitCapsTheRays) {
  // Two facing mirrors: every extra bounce allowed is taken by the rays that stay between them.
  auto twoMirrors = [](int depth) {
    json s = mirrorScene({{"Kr", 0.5}}, depth);
    s["camera"] = camera(64, 48, {0, 1.2, 6}, {0, 1.0, 0});
    s["objects"].push_back({{"type", "plane"}, {"size", 40}, {"material", "floor"},
                            {"transform", {{"rotate", {180, 0, 0}}, {"translate", {0, 2.5, 0}}}}});
    return s;
  };
  RenderOptions opt;
  opt.passes = {"beauty"};
  uint64_t previous = 0;
  for (int depth : {0, 1, 2, 4}) {
    RenderResult r = renderJson(twoMirrors(depth), opt);
    EXPECT_LE(r.stats.reflectionRays, uint64_t(depth) * r.stats.primaryRays) << depth;
    if (depth == 0) EXPECT_EQ(r.stats.reflectionRays, 0u);
    else EXPECT_GT(r.stats.reflectionRays, previous) << depth;
    previous = r.stats.reflectionRays;
  }
}

TEST(Reflection, NoRaysWhereNothingReflectsOrNoPassNeedsThem) {
  RenderResult none = renderJson(mirrorScene({{"Kr", 0.0}}));
  EXPECT_EQ(none.stats.reflectionRays, 0u);
  RenderOptions opt;
  opt.passes = {"diffuse", "N"};
  RenderResult unasked = renderJson(mirrorScene({{"Kr", 1.0}}), opt);
  EXPECT_EQ(unasked.stats.reflectionRays, 0u);
}

namespace {

// A diffuse floor under a uniform sky and no lights: every gathered direction sees the sky, so
// indirect = Kd·Cs·sky exactly, whatever the sample count.
json skyScene(int samples, int depth = 1) {
  return {{"prism_scene", 1},
          {"camera", camera(48, 36, {0, 2, 3})},
          {"background", {0.5, 0.8, 1.0}},
          {"settings", {{"spp", 1}, {"indirect_samples", samples}, {"indirect_depth", depth}}},
          {"materials", {{"floor", {{"model", "lambert"}, {"Cs", {0.8, 0.6, 0.4}}, {"Kd", 0.9}}}}},
          {"lights", json::array()},
          {"objects", {{{"type", "plane"}, {"size", 1000}, {"material", "floor"}}}}};
}

double rmse(const Image& a, const Image& b, const std::string& layer) {
  double sum = 0;
  size_t n = 0;
  for (const char* c : {"R", "G", "B"}) {
    const auto &x = plane(a, layer + "." + c), &y = plane(b, layer + "." + c);
    for (size_t i = 0; i < x.size(); ++i, ++n) sum += double(x[i] - y[i]) * double(x[i] - y[i]);
  }
  return std::sqrt(sum / double(n));
}

json cornell(int w, int h) {
  json s = json::parse(test::readText(test::sourcePath("graphs/scenes/cornell.json")));
  s["camera"]["resolution"] = {w, h};
  return s;
}

}  // namespace

TEST(Indirect, UniformSkyGivesTheClosedForm) {
  RenderResult r = renderJson(skyScene(4));
  const float expected[3] = {0.9f * 0.8f * 0.5f, 0.9f * 0.6f * 0.8f, 0.9f * 0.4f * 1.0f};
  const auto& id = plane(r.image, "material.id");
  int floor = 0;
  for (size_t i = 0; i < id.size(); ++i) {
    if (id[i] != 0.0f) continue;
    ++floor;
    for (int c = 0; c < 3; ++c) ASSERT_NEAR(plane(r.image, std::string("indirect.") + "RGB"[c])[i], expected[c], 1e-5f);
  }
  EXPECT_GT(floor, 500);
  EXPECT_LE(passIdentityError(r.image), 1e-5);
  EXPECT_EQ(r.stats.indirectRays, uint64_t(4 * floor));
}

TEST(Indirect, OffMeansNoRays) {
  EXPECT_EQ(renderJson(skyScene(0)).stats.indirectRays, 0u);
  EXPECT_EQ(renderJson(skyScene(8, 0)).stats.indirectRays, 0u);
  RenderOptions opt;
  opt.passes = {"N", "P", "diffuse"};
  EXPECT_EQ(renderJson(skyScene(8), opt).stats.indirectRays, 0u);
}

TEST(Indirect, RedWallBleedsOntoTheFloor) {
  RenderOptions opt;
  opt.spp = 4;
  RenderResult r = renderJson(cornell(40, 40), opt);
  EXPECT_LE(passIdentityError(r.image), 1e-5);
  // Floor pixels near the red (left) wall against those near the green (right) wall.
  double redLeft = 0, greenLeft = 0, redRight = 0, greenRight = 0;
  for (int y = 30; y < 40; ++y)
    for (int x = 0; x < 40; ++x) {
      const float px = test::at(r.image, "P.X", x, y), py = test::at(r.image, "P.Y", x, y);
      if (py > 0.01f) continue;  // floor only
      const float R = test::at(r.image, "indirect.R", x, y), G = test::at(r.image, "indirect.G", x, y);
      if (px < -0.5f) redLeft += R, greenLeft += G;
      if (px > 0.5f) redRight += R, greenRight += G;
    }
  EXPECT_GT(redLeft, 1.3 * greenLeft);
  EXPECT_GT(greenRight, 1.3 * redRight);
}

TEST(Indirect, ErrorFallsWithSamples) {
  // The Monte Carlo error of the indirect pass against a many-sample reference falls roughly as
  // 1/sqrt(samples): 16x the samples must cut it at least 2.5x (4x in expectation).
  auto at = [](int samples, uint32_t seed) {
    json s = cornell(24, 24);
    s["settings"]["indirect_samples"] = samples;
    s["settings"]["indirect_depth"] = 1;
    RenderOptions opt;
    opt.spp = 1;
    opt.seed = seed;
    opt.passes = {"indirect"};
    return renderJson(s, opt).image;
  };
  const Image reference = at(1024, 99);
  const double e4 = rmse(at(4, 1), reference, "indirect"), e64 = rmse(at(64, 1), reference, "indirect");
  EXPECT_GT(e4, 2.5 * e64) << e4 << " " << e64;
}

namespace {

// A small ball just above a floor, lit from above by a point light of the given radius.
json shadowScene(double radius, int samples, int spp = 1) {
  return {{"prism_scene", 1},
          {"camera", camera(64, 48, {0, 4, 3})},
          {"settings", {{"spp", spp}}},
          {"materials", {{"floor", {{"model", "lambert"}, {"Kd", 1.0}}}}},
          {"lights", {{{"type", "point"}, {"from", {0, 3, 0}}, {"intensity", 9}, {"radius", radius}, {"samples", samples}}}},
          {"objects",
           {{{"type", "plane"}, {"size", 20}, {"material", "floor"}},
            {{"type", "sphere"}, {"center", {0, 0.6, 0}}, {"radius", 0.4}, {"material", "floor"}}}}};
}

// Floor pixels in full shadow, in penumbra and fully lit.
struct ShadowCensus {
  int umbra = 0, penumbra = 0, lit = 0;
};
ShadowCensus census(const Image& img) {
  ShadowCensus c;
  const auto &d = plane(img, "diffuse.R"), &u = plane(img, "diffuse_unshadowed.R"), &Py = plane(img, "P.Y");
  for (size_t i = 0; i < d.size(); ++i) {
    if (Py[i] > 1e-3f || !(u[i] > 0)) continue;
    const float f = d[i] / u[i];
    if (f < 1e-6f) ++c.umbra;
    else if (f > 1 - 1e-6f) ++c.lit;
    else ++c.penumbra;
  }
  return c;
}

}  // namespace

TEST(SoftShadows, RadiusMakesAPenumbraAndKeepsTheUnshadowedPasses) {
  RenderResult hard = renderJson(shadowScene(0.0, 1));
  RenderResult soft = renderJson(shadowScene(0.5, 16));
  const ShadowCensus h = census(hard.image), s = census(soft.image);
  EXPECT_EQ(h.penumbra, 0);
  EXPECT_GT(h.umbra, 20);
  EXPECT_GT(s.penumbra, 20);
  EXPECT_LT(s.umbra, h.umbra);
  // Shading comes from the light's centre either way: only the visibility differs.
  EXPECT_EQ(plane(hard.image, "diffuse_unshadowed.R"), plane(soft.image, "diffuse_unshadowed.R"));
  EXPECT_LE(passIdentityError(soft.image), 1e-5);
  // One shadow ray per lit floor pixel for the hard light, `samples` for the soft one.
  EXPECT_GT(soft.stats.shadowRays, 15 * hard.stats.shadowRays);
}

TEST(SoftShadows, DistantLightAngleSoftensToo) {
  json s = shadowScene(0.0, 1);
  s["lights"] = {{{"type", "distant"}, {"from", {0, 3, 0}}, {"to", {0, 0, 0}}, {"angle", 10}, {"samples", 16}}};
  EXPECT_GT(census(renderJson(s).image).penumbra, 20);
  s["lights"][0]["angle"] = 0;
  EXPECT_EQ(census(renderJson(s).image).penumbra, 0);
}

TEST(Passes, IdentityHoldsWithEveryBounceAtOnce) {
  RenderOptions opt;
  opt.spp = 4;
  RenderResult r = renderJson(cornell(32, 32), opt);
  EXPECT_LE(passIdentityError(r.image), 1e-5);
  for (const char* l : {"diffuse", "reflection", "indirect"})
    EXPECT_GT(channelStats(plane(r.image, std::string(l) + ".R")).max, 0.0f) << l;
  // The header carries the scene's materials and lights for the relight nodes.
  const json materials = json::parse(r.image.attributes.at("prism:materials"));
  ASSERT_EQ(materials.size(), 4u);
  int mirrors = 0;
  for (const auto& m : materials) mirrors += m["name"] == "mirror" && m["reflection"]["Kr"] == 0.9;
  EXPECT_EQ(mirrors, 1);
  EXPECT_EQ(json::parse(r.image.attributes.at("prism:lights"))[0]["name"], "key");
}

TEST(Passes, HeaderAttributesSurviveTheFile) {
  RenderResult r = renderJson(mirrorScene({{"Kr", 1.0}}));
  const std::string file = test::scratchDir() + "/mirror.exr";
  writeExr(r.image, file);
  Image back = readExr(file);
  EXPECT_EQ(back.attributes.at("prism:materials"), r.image.attributes.at("prism:materials"));
  EXPECT_EQ(back.attributes.at("prism:lights"), "[]");
}

// Blender's camera and lights in Blender's terms (core/blender.h), checked against the Cycles 3.4
// render in tests/data/cycles-set/ (camera.json gives the camera and lights as Blender has them).
#include "core/blender.h"
#include "core/image_io.h"
#include "tests/support.h"

#include <gtest/gtest.h>

#include <tuple>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>

namespace fs = std::filesystem;
using namespace prism;
using namespace prism::test;
using nlohmann::json;

namespace {

constexpr double kPi = 3.14159265358979323846;

Camera blenderCamera(const json& blender, int w, int h) {
  const json param = {{"blender", blender}};
  return parseCamera(JsonReader(param, "test", "camera"), std::pair{w, h});
}

Light blenderLight(const json& blender, const std::string& name) {
  const json param = {{"name", name}, {"blender", blender}};
  JsonReader r(param, "test", "light");
  return parseLight(r, 0);
}

}  // namespace

// Cycles writes Position at each pixel's centre, so the camera as Blender describes it must put
// every surface pixel's P back on that centre: this fails for a wrong fit, sensor, lens or roll.
TEST(BlenderCamera, ReprojectsCyclesPositionsOntoTheirOwnPixels) {
  const Image passes = readExr(sourcePath("tests/data/cycles-set/passes.exr"));
  const int w = passes.width(), h = passes.height();
  ASSERT_EQ(w, cyclesSetJson()["width"].get<int>());
  const Camera cam = blenderCamera(cyclesSetJson()["camera"], w, h);
  const auto& X = *passes.channel("ViewLayer.Position.X").data;
  const auto& Y = *passes.channel("ViewLayer.Position.Y").data;
  const auto& Z = *passes.channel("ViewLayer.Position.Z").data;
  std::vector<double> errors;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const size_t i = size_t(y) * w + x;
      const glm::vec3 P(X[i], Y[i], Z[i]);
      if (P == glm::vec3(0.0f)) continue;  // the sky, and the edge pixels issue 11 describes
      const glm::vec3 film = cam.project(P);
      errors.push_back(std::hypot(film.x - (x + 0.5), film.y - (y + 0.5)));
    }
  ASSERT_GT(errors.size(), size_t(w * h / 2));
  std::sort(errors.begin(), errors.end());
  EXPECT_LT(errors[errors.size() / 2], 0.05) << "median reprojection error, pixels";
  EXPECT_LT(errors.back(), 0.05) << "largest reprojection error, pixels";
}

// Blender's sensor fit: AUTO fits the sensor's width to the longer side, HORIZONTAL to the width,
// VERTICAL the sensor's height to the height. The focal length stays the lens, so that an f-stop
// gives Blender's aperture radius, lens / (2 N).
TEST(BlenderCamera, SensorFitAndFocalLengthAreBlenders) {
  json b = cyclesSetJson()["camera"];
  const double lens = b["lens_mm"], sw = b["sensor_width_mm"], sh = b["sensor_height_mm"];
  const auto tanHalf = [](const Camera& c) { return std::tan(c.fovY * kPi / 360.0); };
  // 192 x 128, wider than tall: AUTO is HORIZONTAL.
  EXPECT_NEAR(tanHalf(blenderCamera(b, 192, 128)), sw / (2 * lens) * 128 / 192, 1e-6);
  // Taller than wide: AUTO puts the sensor's width along the height.
  EXPECT_NEAR(tanHalf(blenderCamera(b, 128, 192)), sw / (2 * lens), 1e-6);
  b["sensor_fit"] = "HORIZONTAL";
  EXPECT_NEAR(tanHalf(blenderCamera(b, 128, 192)), sw / (2 * lens) * 192 / 128, 1e-6);
  b["sensor_fit"] = "VERTICAL";
  const Camera vertical = blenderCamera(b, 192, 128);
  EXPECT_NEAR(tanHalf(vertical), sh / (2 * lens), 1e-6);
  for (const Camera& c : {blenderCamera(cyclesSetJson()["camera"], 192, 128), vertical}) {
    EXPECT_NEAR(c.focalLengthMm(), lens, 1e-3);
    EXPECT_NEAR(c.fStopToApertureRadius(2.0f), lens * 1e-3 / 4.0, 1e-7);
  }
  // The camera looks down its -Z with +Y up: the matrix's third column points backwards.
  const Camera c = blenderCamera(cyclesSetJson()["camera"], 192, 128);
  const auto& m = cyclesSetJson()["camera"]["camera_to_world"];
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(c.forward()[k], -m[k][2].get<double>(), 1e-6);
    EXPECT_NEAR(c.trueUp()[k], m[k][1].get<double>(), 1e-6);
    EXPECT_NEAR(c.position[k], m[k][3].get<double>(), 1e-6);
  }
}

TEST(BlenderCamera, BadCamerasAreRefusedByName) {
  const json good = cyclesSetJson()["camera"];
  json scaled = good;
  for (int r = 0; r < 3; ++r) scaled["camera_to_world"][r][0] = 2.0 * scaled["camera_to_world"][r][0].get<double>();
  EXPECT_NE(errorOf([&] { blenderCamera(scaled, 192, 128); })
                .find("camera.blender.camera_to_world: expected a rigid transform"),
            std::string::npos);
  json fit = good;
  fit["sensor_fit"] = "DIAGONAL";
  EXPECT_NE(errorOf([&] { blenderCamera(fit, 192, 128); }).find("camera.blender.sensor_fit"), std::string::npos);
  json moved = good;
  moved["location"] = {5, 5, 5};
  EXPECT_NE(errorOf([&] { blenderCamera(moved, 192, 128); }).find("camera.blender.location: disagrees"),
            std::string::npos);
  json rolled = good;
  rolled["rotation_euler_deg"][1] = 10.0;
  EXPECT_NE(errorOf([&] { blenderCamera(rolled, 192, 128); }).find("camera.blender.rotation_euler_deg: disagrees"),
            std::string::npos);
  // Blender's terms replace prism's, never mix with them.
  const json mixed = {{"blender", good}, {"fov", 40}};
  EXPECT_NE(errorOf([&] { parseCamera(JsonReader(mixed, "test", "camera"), std::pair{192, 128}); }).find("fov"),
            std::string::npos);
}

// Cycles' calibration against the lecture's Lambert (Kd I cos, no 1/pi): P watts is
// I = P / (4 pi^2), a sun of strength S is I = S / pi; the light's colour passes unchanged.
TEST(BlenderLights, ConvertWithCyclesCalibration) {
  const json& lights = cyclesSetJson()["lights_relit_move"];
  const Light fill = blenderLight(lights["fill"], "fill");
  EXPECT_EQ(fill.type, LightType::Point);
  EXPECT_NEAR(fill.intensity, 500.0 / (4 * kPi * kPi), 1e-5);
  EXPECT_EQ(fill.falloff, Falloff::InverseSquare);
  const Light sky = blenderLight(lights["sky"], "sky");
  EXPECT_EQ(sky.type, LightType::Distant);
  EXPECT_NEAR(sky.intensity, 0.8 / kPi, 1e-6);
  const Light key = blenderLight(lights["key"], "key");
  EXPECT_EQ(key.type, LightType::Spot);
  EXPECT_NEAR(key.colour.g, 0.8, 1e-6);
  // A point or spot light with a size is Cycles 3.4's disc facing the shaded point, not a sphere.
  json soft = lights["fill"];
  soft["shadow_soft_size"] = 0.25;
  const Light disc = blenderLight(soft, "fill");
  EXPECT_EQ(disc.shape, LightShape::Disc);
  EXPECT_NEAR(disc.radius, 0.25, 1e-7);
  for (const Light* l : {&sky, &key}) {
    const auto& d = lights[l->name]["direction"];
    const glm::vec3 axis = glm::normalize(l->to - l->from);
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(axis[k], d[k].get<double>(), 1e-6) << l->name;
  }
}

// A sun's angle (Blender's angular diameter), as camera.json records it for the family's suns, is a
// distant light's cone of half that for soft shadows; light_mix refused the key before.
TEST(BlenderLights, ASunsAngleIsItsShadowsCone) {
  json sun = cyclesSetJson()["lights_passes"]["sky"];
  sun["angle_deg"] = 3.0;
  const Light soft = blenderLight(sun, "sky");
  EXPECT_NEAR(soft.angularRadius, 1.5 * kPi / 180, 1e-7);
  EXPECT_EQ(soft.shadowSamples, 16);
  EXPECT_NEAR(soft.intensity, blenderLight(cyclesSetJson()["lights_passes"]["sky"], "sky").intensity, 0);
  sun["angle_deg"] = 0.0;
  EXPECT_EQ(blenderLight(sun, "sky").angularRadius, 0.0f);
  EXPECT_EQ(blenderLight(sun, "sky").shadowSamples, 1);
  sun["angle_deg"] = -1.0;
  EXPECT_NE(errorOf([&] { blenderLight(sun, "sky"); }).find("angle_deg"), std::string::npos);
}

// Cycles' spot (kernel/light/common.h, spot_light_attenuation): cos of the angle to the axis, times
// a smoothstep of (cos - cos(size/2)) / ((1 - cos(size/2)) blend). The converted spot, lit at the
// same distance, must follow that curve across the cone, its blend and outside.
TEST(BlenderLights, SpotFollowsCyclesConeAndBlend) {
  const json& k = cyclesSetJson()["lights_passes"]["key"];
  const Light key = blenderLight(k, "key");
  const double half = 0.5 * k["spot_size_deg"].get<double>() * kPi / 180, blend = k["spot_blend"];
  const double cosHalf = std::cos(half), smooth = (1 - cosHalf) * blend;
  const glm::vec3 axis = glm::normalize(key.to - key.from);
  const glm::vec3 side = glm::normalize(glm::cross(axis, glm::vec3(0, 0, 1)));
  for (double angle = 0; angle < half * 1.2; angle += half / 50) {
    const glm::vec3 dir = float(std::cos(angle)) * axis + float(std::sin(angle)) * side;
    const glm::vec3 P = key.from + 2.0f * dir;
    shading::LightSample s;
    float distance = 0;
    const bool lit = key.illuminate(P, s, distance);
    const double c = std::cos(angle), t = (c - cosHalf) / smooth;
    const double step = t >= 1 ? 1 : t * t * (3 - 2 * t);
    const double expected = c <= cosHalf ? 0 : c * step * key.intensity / 4.0;  // inverse square at 2
    EXPECT_NEAR(lit ? s.Cl.r : 0.0, expected, 1e-5 * key.intensity) << "angle " << angle;
  }
}

// A spot with a radius (shadow_soft_size) is a disc facing the shaded point, and Cycles 3.4 takes
// the cone for each point of the disc along its own ray to P (spot_light_sample): the cone's edge
// is blurred by the disc's angular radius, 0.5 m at 2 m 14 degrees. The converted spot must follow
// the disc's average of Cycles' curve, measured with 64 x 64 points of the disc, to 1.5 % of the
// light inside the cone at the set's blend, 0.25, at 2 m (its 8 x 8 strata; measured 1.2 %), and to
// 2 % at a blend of 1 at 4 m (its edge wide against the disc: four points exact to second order;
// measured 1.5 %, where the blend's smoothstep reaches 1 on the axis), and light what lies beyond
// the hard edge.
TEST(BlenderLights, ASpotsRadiusBlursItsConesEdgeAsItsDiscDoes) {
  for (const auto& [spotBlend, far] : {std::pair{0.25, 2.0}, std::pair{1.0, 4.0}}) {
    json k = cyclesSetJson()["lights_passes"]["key"];
    k["shadow_soft_size"] = 0.5;
    k["spot_blend"] = spotBlend;
    const Light key = blenderLight(k, "key");
    const double half = 0.5 * k["spot_size_deg"].get<double>() * kPi / 180, blend = k["spot_blend"];
    const double cosHalf = std::cos(half), smooth = (1 - cosHalf) * blend;
    const glm::dvec3 axis = glm::normalize(glm::dvec3(key.to - key.from)), from(key.from);
    const glm::dvec3 side = glm::normalize(glm::cross(axis, glm::dvec3(0, 0, 1)));
    auto cycles = [&](const glm::dvec3& dir) {
      const double c = glm::dot(dir, axis), t = (c - cosHalf) / smooth;
      return c <= cosHalf ? 0.0 : c * (t >= 1 ? 1 : t * t * (3 - 2 * t));
    };
    const double inside = key.intensity / (far * far) * (far * far / (far * far + 0.25));  // inverse square, the disc's
    double beyond = 0.0, worst = 0.0;
    for (double angle = 0; angle < half * 1.5; angle += half / 40) {
      const glm::dvec3 dir = std::cos(angle) * axis + std::sin(angle) * side;
      const glm::dvec3 P = from + far * dir;
      // The disc facing P, 64 x 64 points of its square kept where they fall on it.
      const glm::dvec3 u = glm::normalize(glm::cross(dir, glm::dvec3(0, 0, 1))), v = glm::cross(dir, u);
      double sum = 0;
      int count = 0;
      for (int a = 0; a < 64; ++a)
        for (int b = 0; b < 64; ++b) {
          const double x = (a + 0.5) / 32 - 1, y = (b + 0.5) / 32 - 1;
          if (x * x + y * y > 1) continue;
          sum += cycles(glm::normalize(P - (from + 0.5 * (x * u + y * v))));
          ++count;
        }
      shading::LightSample s;
      float distance = 0;
      const double got = key.illuminate(glm::vec3(P), s, distance) ? s.Cl.r : 0.0;
      worst = std::max(worst, std::fabs(got - inside * sum / count) / inside);
      EXPECT_NEAR(got, inside * sum / count, (spotBlend < 0.5 ? 0.015 : 0.02) * inside) << "blend " << spotBlend << ", angle " << angle;
      if (angle > half * 1.05 && angle < half * 1.1) beyond = std::max(beyond, got);
    }
    std::printf("[ figure ] a spot of radius 0.5 at %.0f, blend %.2f: the disc's cone within %.4f of the light inside of "
                "a 64 x 64 integral\n", far, spotBlend, worst);
    EXPECT_GT(beyond, (spotBlend < 0.5 ? 0.05 : 0.01) * inside) << "the disc lights beyond the hard edge, blend " << spotBlend;
  }
}

TEST(BlenderLights, BadLightsAreRefusedByName) {
  json area = cyclesSetJson()["lights_passes"]["fill"];
  area["type"] = "AREA";  // a point's keys: an area light needs its size
  EXPECT_NE(errorOf([&] { blenderLight(area, "fill"); }).find("light.blender.size"), std::string::npos);
  json turned = cyclesSetJson()["lights_passes"]["key"];
  turned["direction"] = {1, 0, 0};
  EXPECT_NE(errorOf([&] { blenderLight(turned, "key"); }).find("light.blender.rotation_euler_deg: disagrees"),
            std::string::npos);
}

namespace {

double rgbRmse(const Image& a, const std::string& layerA, const Image& b, const std::string& layerB, bool clamp) {
  double sum = 0;
  for (const char* c : {"R", "G", "B"}) {
    const auto& x = *a.channel(joinChannelName(layerA, c)).data;
    const auto& y = *b.channel(joinChannelName(layerB, c)).data;
    for (size_t i = 0; i < x.size(); ++i) {
      const double u = clamp ? std::clamp(x[i], 0.0f, 1.0f) : x[i], v = clamp ? std::clamp(y[i], 0.0f, 1.0f) : y[i];
      sum += (u - v) * (u - v);
    }
  }
  return std::sqrt(sum / (3.0 * a.pixelCount()));
}

// Runs graphs/<recipe>.json as a user would and reads back its EXR, <recipe>.exr.
Image runRecipe(const std::string& recipe) {
  const std::string out = scratchDir();
  const auto r = runPrism("run " + sourcePath("graphs/" + recipe + ".json") + " --out-dir " + out + " -q");
  EXPECT_EQ(r.status, 0) << r.output;
  return readExr(out + "/" + recipe + ".exr");
}

Image cyclesSet(const std::string& file) { return readExr(sourcePath("tests/data/cycles-set/" + file)); }

}  // namespace

// graphs/cycles_dof.json, the camera pasted from camera.json: zdefocus with Blender's f-stop on
// the real lens, the lights' highlights (GlossDir x GlossCol) defocused at their virtual images,
// against Cycles' own thin lens, as the recipe ships (auto), with `method: gather` and `layered`,
// and without the reflection input. Issue 11 asks 0.3 and 0.5 of the sharp image's error
// (unclamped, clamped): the recipe, given the render's lights (where each highlight comes to
// focus), reaches 0.257 and 0.491 against the set's dof.exr (64 spp), 0.133 and 0.246 against the
// same frame at 1024 spp (make_set.py, same seed: dof_1024spp.exr); without the lights 0.262,
// 0.492, 0.139, 0.247; gather alone 0.257, 0.491, 0.133, 0.241 (the set has little foreground over
// other surfaces). Layered with the lights: 0.294 against 64 spp (0.281 without), 0.222 against
// 1024 spp (0.227).
// Without the reflection the ball's in-focus highlight, which Cycles' lens blurs at its virtual
// image, holds most of the excess (docs/dof.md); layered has no edge extension and stays over the
// clamped bound.
TEST(BlenderCamera, CyclesDofRecipeApproachesCyclesThinLens) {
  const Image sharp = cyclesSet("passes.exr"), truth = cyclesSet("dof.exr"), clean = cyclesSet("dof_1024spp.exr");
  const json graph = json::parse(std::ifstream(sourcePath("graphs/cycles_dof.json")));
  ASSERT_EQ(graph["nodes"]["dof"]["method"], "auto");
  struct Variant {
    const char* name;
    std::function<void(json&)> edit;
    double unclamped, clamped, cleanUnclamped, cleanClamped;  // bounds
  };
  const Variant variants[] = {
      {"recipe (auto)", nullptr, 0.3, 0.5, 0.16, 0.27},
      {"gather", [](json& dof) { dof["method"] = "gather"; }, 0.3, 0.5, 0.16, 0.27},
      {"layered", [](json& dof) { dof["method"] = "layered"; }, 0.3, 0.52, 0.3, 0.5},
      {"auto without the reflection",
       [](json& dof) {
         for (const char* k : {"reflection", "N", "P"}) dof.erase(k);
       },
       0.31, 0.51, 0.3, 0.5},
  };
  double recipe = 0, withoutReflection = 0;
  std::map<std::string, double> figure;  // variant, "clamped" or not, "1024" or not
  for (const Variant& v : variants) {
    Image dof;
    if (!v.edit) {
      dof = runRecipe("cycles_dof");
    } else {
      const std::string dir = scratchDir() + "/" + std::to_string(&v - variants);
      fs::create_directories(dir);
      json g = graph;
      g["nodes"]["passes"]["file"] = sourcePath("tests/data/cycles-set/passes.exr");
      v.edit(g["nodes"]["dof"]);
      writeText(dir + "/graph.json", g.dump());
      const auto r = runPrism("run " + dir + "/graph.json --out-dir " + dir + "/out -q");
      ASSERT_EQ(r.status, 0) << r.output;
      dof = readExr(dir + "/out/cycles_dof.exr");
    }
    for (bool clamp : {false, true}) {
      const double before = rgbRmse(sharp, "ViewLayer.Combined", truth, "ViewLayer.Combined", clamp);
      const double after = rgbRmse(dof, "", truth, "ViewLayer.Combined", clamp);
      std::printf("[ figure ] cycles_dof %s, %s: %.4f of the sharp image's error (%.5f against %.5f)\n", v.name,
                  clamp ? "clamped" : "unclamped", after / before, after, before);
      EXPECT_LT(after / before, clamp ? v.clamped : v.unclamped) << v.name << (clamp ? ", clamped" : ", unclamped");
      if (!clamp && !v.edit) recipe = after / before;
      if (!clamp && std::string(v.name).find("without") != std::string::npos) withoutReflection = after / before;
      const double cleanBefore = rgbRmse(sharp, "ViewLayer.Combined", clean, "ViewLayer.Combined", clamp);
      const double cleanAfter = rgbRmse(dof, "", clean, "ViewLayer.Combined", clamp);
      std::printf("[ figure ] cycles_dof %s, %s, against 1024 spp: %.4f of the sharp image's error (%.5f against %.5f)\n",
                  v.name, clamp ? "clamped" : "unclamped", cleanAfter / cleanBefore, cleanAfter, cleanBefore);
      EXPECT_LT(cleanAfter / cleanBefore, clamp ? v.cleanClamped : v.cleanUnclamped)
          << v.name << (clamp ? ", clamped" : ", unclamped");
      const std::string kind = clamp ? " clamped" : "";
      figure[std::string(v.name) + kind] = after / before;
      figure[std::string(v.name) + kind + " 1024"] = cleanAfter / cleanBefore;
    }
  }
  EXPECT_LT(recipe, 0.9 * withoutReflection) << "the reflection's own focus must pay its way";
  // Issue 27's bound for auto, here too: never worse than the better of the two by more than 10 %.
  for (const char* kind : {"", " clamped", " 1024", " clamped 1024"}) {
    const std::string k = kind;
    EXPECT_LE(figure["recipe (auto)" + k], 1.1 * std::min(figure["gather" + k], figure["layered" + k])) << k;
  }
}

// A bad Blender camera in a graph stops it before anything is written, naming the node and the
// parameter's path.
TEST(BlenderCamera, BadCameraInAGraphStopsItByName) {
  const std::string dir = scratchDir();
  json graph = json::parse(std::ifstream(sourcePath("graphs/cycles_dof.json")));
  graph["nodes"]["passes"]["file"] = sourcePath("tests/data/cycles-set/passes.exr");
  graph["nodes"]["dof"]["camera"]["blender"]["sensor_fit"] = "DIAGONAL";
  writeText(dir + "/graph.json", graph.dump());
  const auto r = runPrism("run " + dir + "/graph.json --out-dir " + dir + "/out");
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("node 'dof'"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("parameter 'camera'.blender.sensor_fit"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(dir + "/out/cycles_dof.exr"));
  EXPECT_FALSE(fs::exists(dir + "/out/cycles_dof.png"));
  // Placed by location alone (no matrix, no Euler angles): the same, naming what is missing.
  graph["nodes"]["dof"]["camera"]["blender"] = cyclesSetJson()["camera"];
  graph["nodes"]["dof"]["camera"]["blender"].erase("camera_to_world");
  graph["nodes"]["dof"]["camera"]["blender"].erase("rotation_euler_deg");
  writeText(dir + "/graph.json", graph.dump());
  const auto s = runPrism("run " + dir + "/graph.json --out-dir " + dir + "/out");
  EXPECT_EQ(s.status, 2) << s.output;
  EXPECT_NE(s.output.find("node 'dof': parameter 'camera'.blender.rotation_euler_deg: expected the camera's placement"),
            std::string::npos)
      << s.output;
  EXPECT_FALSE(fs::exists(dir + "/out"));
}

// graphs/cycles_lightmix.json: Cycles' light groups remixed with the lights pasted from
// camera.json as rendered and as wanted, against Cycles' render of the wanted lights. Issue 11
// asks 1e-3 (a numpy check of the same arithmetic gets 4.3e-4); measured 4.27e-4, against 0.204
// for doing nothing. What is left is the two renders' own sampling noise. Every layer the op
// writes is compared, not only Combined (issue 32: the groups' own layers written without their
// gains passed): Combined_key 4.2e-4 (0.143 doing nothing), Combined_fill 6.1e-5 (0.113),
// Combined_sky, whose light is unchanged, 6e-11.
TEST(BlenderLights, CyclesLightMixRecipeMatchesCyclesRelitRender) {
  const Image mix = runRecipe("cycles_lightmix"), truth = cyclesSet("relit_mix.exr"), passes = cyclesSet("passes.exr");
  const std::vector<std::string> layers = mix.layerNames();
  for (const char* group : {"ViewLayer.Combined", "ViewLayer.Combined_fill", "ViewLayer.Combined_key", "ViewLayer.Combined_sky"})
    EXPECT_NE(std::find(layers.begin(), layers.end(), group), layers.end()) << group;
  for (const std::string& layer : layers) {
    ASSERT_TRUE(truth.hasLayer(layer)) << layer << ": a layer relit_mix.exr does not have";
    const double error = rgbRmse(mix, layer, truth, layer, false);
    const double nothing = rgbRmse(passes, layer, truth, layer, false);
    std::printf("[ figure ] cycles_lightmix %s: RMSE %.3g against relit_mix.exr (doing nothing %.3g)\n", layer.c_str(),
                error, nothing);
    EXPECT_LT(error, 1e-3) << layer;
    // A group whose light changed is remixed; one whose light did not is left as it was.
    if (nothing > 1e-6) EXPECT_LT(error, 0.01 * nothing) << layer << ": doing nothing " << nothing;
    else EXPECT_LE(error, nothing) << layer;
  }
}

namespace {

// The set's fill light as Blender's area light of `shape` at the fill's place.
json areaFill(const std::string& shape, double size, double energy) {
  json a = cyclesSetJson()["lights_passes"]["fill"];
  a["type"] = "AREA";
  a["shape"] = shape;
  a["size"] = size;
  a["size_y"] = 0.5 * size;
  a["spread_deg"] = 180.000005;  // as Blender's float radians come back
  a["energy"] = energy;
  return a;
}

}  // namespace

// Issue 27, item 3 (its light_mix part): an area light's group scales with its power and colour
// like any other, whatever its shape, so a remix of one is exact without shading it: the fill
// group as a 1 m x 0.5 m rectangle, its power halved and its colour warmed, is the set's
// Combined with (gain - 1) Combined_fill added, to float rounding.
TEST(BlenderLights, LightMixScalesAnAreaLightsGroupByItsPowerAndColour) {
  const std::string dir = scratchDir();
  json graph = json::parse(std::ifstream(sourcePath("graphs/cycles_lightmix.json")));
  graph["nodes"]["passes"]["file"] = sourcePath("tests/data/cycles-set/passes.exr");
  json before = graph["nodes"]["mix"]["lights_before"], after = graph["nodes"]["mix"]["lights_before"];
  before["fill"] = {{"blender", areaFill("RECTANGLE", 1.0, 500)}};
  json warm = areaFill("RECTANGLE", 1.0, 250);
  warm["color"] = {1.0, 0.8, 0.5};
  after["fill"] = {{"blender", warm}};
  graph["nodes"]["mix"]["lights_before"] = before;
  graph["nodes"]["mix"]["lights_after"] = after;
  graph["nodes"].erase("preview");
  writeText(dir + "/graph.json", graph.dump());
  const auto r = runPrism("run " + dir + "/graph.json --out-dir " + dir + "/out -q");
  ASSERT_EQ(r.status, 0) << r.output;
  const Image mix = readExr(dir + "/out/cycles_lightmix.exr"), passes = cyclesSet("passes.exr");
  const double gain[3] = {0.5, 0.4, 0.25};
  double worst = 0;
  for (int c = 0; c < 3; ++c) {
    const std::string ch = std::string(1, "RGB"[c]);
    const auto& out = *mix.channel("ViewLayer.Combined." + ch).data;
    const auto& combined = *passes.channel("ViewLayer.Combined." + ch).data;
    const auto& fill = *passes.channel("ViewLayer.Combined_fill." + ch).data;
    for (size_t i = 0; i < out.size(); ++i)
      worst = std::max(worst, std::fabs(out[i] - (combined[i] + (gain[c] - 1) * fill[i])) / (1 + std::fabs(combined[i])));
  }
  EXPECT_LT(worst, 1e-6);
}

// What an area light may not be, by node and parameter, nothing written: no size, a shape Blender
// does not have, and moved between before and after.
TEST(BlenderLights, BadAreaLightsAreRefusedByNodeAndParameter) {
  const std::string dir = scratchDir();
  json graph = json::parse(std::ifstream(sourcePath("graphs/cycles_lightmix.json")));
  graph["nodes"]["passes"]["file"] = sourcePath("tests/data/cycles-set/passes.exr");
  json moved = areaFill("SQUARE", 1.0, 500);
  moved["location"][0] = moved["location"][0].get<double>() + 1;
  const std::vector<std::tuple<json, json, std::string>> cases = {
      {areaFill("SQUARE", 0.0, 500), areaFill("SQUARE", 0.0, 500),
       "parameter 'lights_before'.fill.blender.size: expected a size in metres above 0, got 0"},
      {areaFill("TRIANGLE", 1.0, 500), areaFill("TRIANGLE", 1.0, 500),
       "parameter 'lights_before'.fill.blender.shape: expected one of SQUARE, RECTANGLE, DISK, ELLIPSE"},
      {areaFill("SQUARE", 1.0, 500), moved, "parameter 'lights_after': light 'fill' moved or changed its shape"},
  };
  for (const auto& [before, after, message] : cases) {
    json g = graph;
    g["nodes"]["mix"]["lights_before"]["fill"] = {{"blender", before}};
    g["nodes"]["mix"]["lights_after"]["fill"] = {{"blender", after}};
    writeText(dir + "/graph.json", g.dump());
    const auto r = runPrism("run " + dir + "/graph.json --out-dir " + dir + "/out");
    EXPECT_EQ(r.status, 2) << r.output;
    EXPECT_NE(r.output.find("node 'mix': " + message), std::string::npos) << r.output;
    EXPECT_FALSE(fs::exists(dir + "/out"));
  }
}

// A light group scales with its light's power and colour; a light that moved is a relight.
TEST(BlenderLights, LightMixRefusesALightThatMoved) {
  const std::string dir = scratchDir();
  json graph = json::parse(std::ifstream(sourcePath("graphs/cycles_lightmix.json")));
  graph["nodes"]["passes"]["file"] = sourcePath("tests/data/cycles-set/passes.exr");
  graph["nodes"]["mix"]["lights_after"] = graph["nodes"]["mix"]["lights_before"];
  graph["nodes"]["mix"]["lights_after"]["key"] = {{"blender", cyclesSetJson()["lights_relit_move"]["key"]}};
  writeText(dir + "/graph.json", graph.dump());
  const auto r = runPrism("run " + dir + "/graph.json --out-dir " + dir + "/out");
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("node 'mix': parameter 'lights_after': light 'key' changed its position"), std::string::npos)
      << r.output;
  EXPECT_FALSE(fs::exists(dir + "/out"));
  // A light of a size that turns from Blender's disc into prism's sphere changes how much light
  // it gives each point, not by one gain: a relight too.
  json fill = cyclesSetJson()["lights_passes"]["fill"];
  fill["shadow_soft_size"] = 0.2;
  graph["nodes"]["mix"]["lights_before"]["fill"] = {{"blender", fill}};
  graph["nodes"]["mix"]["lights_after"] = graph["nodes"]["mix"]["lights_before"];
  graph["nodes"]["mix"]["lights_after"]["fill"] = {{"type", "point"}, {"from", fill["location"]},
                                                   {"intensity", 500.0 / (4 * kPi * kPi)}, {"radius", 0.2},
                                                   {"falloff", "inverse_square"}};
  writeText(dir + "/graph.json", graph.dump());
  const auto s = runPrism("run " + dir + "/graph.json --out-dir " + dir + "/out");
  EXPECT_EQ(s.status, 2) << s.output;
  EXPECT_NE(s.output.find("light 'fill' changed its shape"), std::string::npos) << s.output;
}

// Nuke's rule for channels one input lacks: subtract(Combined, Combined_key), RGBA minus RGB,
// subtracts R G B and passes A through from the first input; add does the same.
TEST(ChannelRule, CommonChannelsAreComputedAndTheFirstInputsRestPassesThrough) {
  const std::string dir = scratchDir();
  const json graph = {
      {"prism_graph", 1},
      {"nodes",
       {{"passes", {{"op", "read"}, {"file", sourcePath("tests/data/cycles-set/passes.exr")}}},
        {"rest", {{"op", "subtract"}, {"a", "passes.ViewLayer.Combined"}, {"b", "passes.ViewLayer.Combined_key"}}},
        {"back", {{"op", "add"}, {"inputs", {"rest", "passes.ViewLayer.Combined_key"}}}},
        {"w1", {{"op", "write"}, {"input", "rest"}, {"file", "rest.exr"}}},
        {"w2", {{"op", "write"}, {"input", "back"}, {"file", "back.exr"}}}}}};
  writeText(dir + "/graph.json", graph.dump());
  const auto r = runPrism("run " + dir + "/graph.json --out-dir " + dir + " -q");
  ASSERT_EQ(r.status, 0) << r.output;
  const Image passes = readExr(sourcePath("tests/data/cycles-set/passes.exr"));
  const Image rest = readExr(dir + "/rest.exr"), back = readExr(dir + "/back.exr");
  EXPECT_EQ(rest.channelNames(), (std::vector<std::string>{"R", "G", "B", "A"}));
  for (const char* c : {"R", "G", "B", "A"}) {
    const auto& combined = *passes.channel(std::string("ViewLayer.Combined.") + c).data;
    const bool colour = std::string(c) != "A";
    const auto* key = colour ? passes.channel(std::string("ViewLayer.Combined_key.") + c).data.get() : nullptr;
    for (size_t i = 0; i < combined.size(); ++i) {
      ASSERT_EQ((*rest.channel(c).data)[i], colour ? combined[i] - (*key)[i] : combined[i]) << c << " " << i;
      ASSERT_EQ((*back.channel(c).data)[i], colour ? (combined[i] - (*key)[i]) + (*key)[i] : combined[i]) << c;
    }
  }
}

namespace {

// A relight of the Cycles set with `camera`, returning what prism printed.
CommandResult relightCyclesSet(const std::string& dir, const json& camera) {
  const json graph = {
      {"prism_graph", 1},
      {"nodes",
       {{"passes", {{"op", "read"}, {"file", sourcePath("tests/data/cycles-set/passes.exr")}}},
        {"relit",
         {{"op", "relight"}, {"N", "passes.ViewLayer.Normal"}, {"P", "passes.ViewLayer.Position"},
          {"albedo", "passes.ViewLayer.DiffCol"}, {"material", {{"model", "lambert"}}},
          {"lights", {{{"type", "point"}, {"name", "key"}, {"from", {3, -3, 5}}, {"intensity", 20}}}},
          {"camera", camera}}},
        {"w", {{"op", "write"}, {"input", "relit"}, {"file", "relit.exr"}}}}}};
  writeText(dir + "/graph.json", graph.dump());
  return runPrism("run " + dir + "/graph.json --out-dir " + dir + "/out");
}

}  // namespace

// A camera typed by hand that is not the render's: relight warns, with the median error and the
// likely cause, where it used to light silently in the wrong places.
TEST(BlenderCamera, RelightWarnsWhereTheCameraIsNotTheRenders) {
  const std::string dir = scratchDir();
  const json& b = cyclesSetJson()["camera"];
  const auto r0 = relightCyclesSet(dir, {{"blender", b}});
  ASSERT_EQ(r0.status, 0) << r0.output;
  EXPECT_EQ(r0.output.find("does not put P on its own pixels"), std::string::npos) << r0.output;
  // The same camera in prism's terms, with the fov of a 24 mm film back on the 45 mm lens: right.
  const auto& m = b["camera_to_world"];
  const glm::vec3 from(m[0][3], m[1][3], m[2][3]), back(m[0][2], m[1][2], m[2][2]), up(m[0][1], m[1][1], m[2][1]);
  const glm::vec3 to = from - back;
  const double fov = 2 * std::atan(12.0 / 45.0) * 180 / kPi;
  json typed = {{"from", {from.x, from.y, from.z}}, {"to", {to.x, to.y, to.z}}, {"up", {up.x, up.y, up.z}}, {"fov", fov}};
  const auto r1 = relightCyclesSet(dir, typed);
  ASSERT_EQ(r1.status, 0) << r1.output;
  EXPECT_EQ(r1.output.find("does not put P on its own pixels"), std::string::npos) << r1.output;
  // The fov Blender's 36 mm width would give across the height by mistake: 12.5% wide, as issue 11 met.
  typed["fov"] = 2 * std::atan(18.0 / 45.0 * 128 / 192 * 1.125) * 180 / kPi;
  const auto r2 = relightCyclesSet(dir, typed);
  ASSERT_EQ(r2.status, 0) << r2.output;
  EXPECT_NE(r2.output.find("check the field of view or the sensor fit: P lands as if the vertical fov were 29.9"),
            std::string::npos)
      << r2.output;
  // Rolled by 10 degrees.
  const glm::vec3 right = glm::normalize(glm::cross(-back, up));
  const glm::vec3 rolled = std::cos(0.1745f) * up + std::sin(0.1745f) * right;
  typed["fov"] = fov;
  typed["up"] = {rolled.x, rolled.y, rolled.z};
  const auto r3 = relightCyclesSet(dir, typed);
  ASSERT_EQ(r3.status, 0) << r3.output;
  EXPECT_NE(r3.output.find("check the camera's up: the frame is rolled by"), std::string::npos) << r3.output;
}

namespace {

// RGB RMSE over the pixels of one material (IndexMA) of the Cycles set.
double materialRmse(const Image& a, const std::string& layerA, const Image& b, const std::string& layerB, float index) {
  static const Image passes = cyclesSet("passes.exr");
  const auto& ids = *passes.channel("ViewLayer.IndexMA.X").data;
  double sum = 0;
  size_t n = 0;
  for (const char* c : {"R", "G", "B"}) {
    const auto& x = *a.channel(joinChannelName(layerA, c)).data;
    const auto& y = *b.channel(joinChannelName(layerB, c)).data;
    for (size_t i = 0; i < x.size(); ++i)
      if (std::fabs(ids[i] - index) < 0.5f) {
        sum += double(x[i] - y[i]) * double(x[i] - y[i]);
        ++n;
      }
  }
  return std::sqrt(sum / double(n));
}

}  // namespace

// graphs/cycles_relight.json: the key light group removed and the moved key added from Normal,
// Position, Depth and DiffCol, Principled materials by Cryptomatte, against Cycles' render of the
// moved key (relit_move.exr). Issue 11 asks 0.08 of the do-nothing error; this reaches 0.0759
// (docs/relight.md gives each part's share). What is left is light a pass cannot show: shadows of
// surfaces the camera does not see, the ring's light onto itself, and the truth's own noise, which
// alone would leave a perfect relight at about 0.040.
TEST(BlenderLights, CyclesRelightRecipeApproachesCyclesMovedLight) {
  const Image relit = runRecipe("cycles_relight"), truth = cyclesSet("relit_move.exr"), passes = cyclesSet("passes.exr");
  const double nothing = rgbRmse(passes, "ViewLayer.Combined", truth, "ViewLayer.Combined", false);
  const double error = rgbRmse(relit, "", truth, "ViewLayer.Combined", false);
  std::printf("[ figure ] cycles_relight against relit_move.exr: %.4f of do-nothing (%.5f against %.5f)\n",
              error / nothing, error, nothing);
  EXPECT_LT(error / nothing, 0.08) << error << " against " << nothing << " for doing nothing";
  // Every material is relit closer than doing nothing leaves it.
  const char* names[] = {"", "concrete", "red_plastic", "copper", "blue_gloss", "chalk"};
  for (int m = 1; m <= 5; ++m) {
    const double before = materialRmse(passes, "ViewLayer.Combined", truth, "ViewLayer.Combined", float(m));
    const double after = materialRmse(relit, "", truth, "ViewLayer.Combined", float(m));
    EXPECT_LT(after, 0.25 * before) << names[m] << ": " << after << " against " << before;
    std::printf("%-12s %.4f of do-nothing %.4f (%.3f)\n", names[m], after, before, after / before);
  }
  // Against the same frame at 1024 spp (make_set.py, same seed; docs/relight.md), without most of
  // the truth's own noise: 0.0638.
  const Image clean = cyclesSet("relit_move_1024spp.exr");
  const double cleanNothing = rgbRmse(passes, "ViewLayer.Combined", clean, "ViewLayer.Combined", false);
  const double cleanError = rgbRmse(relit, "", clean, "ViewLayer.Combined", false);
  std::printf("[ figure ] cycles_relight against 1024 spp: %.4f of do-nothing (%.5f against %.5f)\n",
              cleanError / cleanNothing, cleanError, cleanNothing);
  EXPECT_LT(cleanError / cleanNothing, 0.07);
  for (int m = 1; m <= 5; ++m)
    std::printf("%-12s against 1024 spp: %.4f of do-nothing %.4f (%.3f)\n", names[m],
                materialRmse(relit, "", clean, "ViewLayer.Combined", float(m)),
                materialRmse(passes, "ViewLayer.Combined", clean, "ViewLayer.Combined", float(m)),
                materialRmse(relit, "", clean, "ViewLayer.Combined", float(m)) /
                    materialRmse(passes, "ViewLayer.Combined", clean, "ViewLayer.Combined", float(m)));
}

// graphs/cycles_relight_nogroups.json: the set as a render without light groups or Cryptomatte
// arrives, no material typed. The fit finds make_set.py's materials from the render's own three
// lights: each base colour from DiffCol, the copper as the one metal with its colour, every
// roughness within a factor of 1.6 (the worst, blue_gloss: 0.098 for 0.15). The key taken out by
// its relight and moved, the recipe reaches 0.093 of doing nothing against Cycles' render of the
// moved key (the recipe with the light group and typed materials: 0.076).
TEST(BlenderLights, CyclesNoGroupsRecipeFitsTheSetsMaterialsAndApproachesCyclesMovedLight) {
  const std::string out = scratchDir();
  const auto r = runPrism("run " + sourcePath("graphs/cycles_relight_nogroups.json") + " --out-dir " + out + " -q");
  ASSERT_EQ(r.status, 0) << r.output;
  const Image relit = readExr(out + "/cycles_relight_nogroups.exr"), truth = cyclesSet("relit_move.exr"),
              passes = cyclesSet("passes.exr");
  const double nothing = rgbRmse(passes, "ViewLayer.Combined", truth, "ViewLayer.Combined", false);
  const double error = rgbRmse(relit, "", truth, "ViewLayer.Combined", false);
  std::printf("[ figure ] cycles_relight_nogroups against relit_move.exr: %.4f of do-nothing\n", error / nothing);
  EXPECT_LT(error / nothing, 0.10);
  const json fit = json::parse(readText(out + "/cycles_relight_fit.json"));
  const json typed = json::parse(std::ifstream(sourcePath("graphs/cycles_relight.json")))["nodes"]["relit"]["materials"];
  const char* names[] = {"", "concrete", "red_plastic", "copper", "blue_gloss", "chalk"};  // IndexMA 1 to 5
  for (int id = 1; id <= 5; ++id) {
    SCOPED_TRACE(names[id]);
    const json& m = fit["materials"][size_t(id)];
    const json& t = typed[names[id]];
    const double ratio = m["roughness"].get<double>() / t["roughness"].get<double>();
    EXPECT_LT(std::fabs(std::log(ratio)), std::log(1.6)) << m["roughness"] << " for " << t["roughness"];
    const bool metal = t.value("metallic", 0.0) > 0.5;
    EXPECT_EQ(m["metallic"].get<double>(), metal ? 1.0 : 0.0);
    for (size_t c = 0; c < 3; ++c)
      EXPECT_NEAR(m["base_color"][c].get<double>(), t["base_color"][c].get<double>(), metal ? 0.06 : 0.01);
    EXPECT_TRUE(fit["fit"][std::to_string(id)]["constrained"].get<bool>());
  }
}

// A Cryptomatte name is the file's text: where the fit names a material in a warning, a name with
// a newline, a quote and a $(...) reaches the terminal as a JSON string, escaped, and runs nothing.
// The set's "chalk" renamed in the manifest (its id kept, so its pixels keep their material), the
// old lights three times as bright as rendered so that the fit warns of it.
TEST(BlenderLights, FitWarningsQuoteCryptomatteNames) {
  const std::string dir = scratchDir();
  Image passes = cyclesSet("passes.exr");
  const std::string hostile = "ch\\nalk'\\\"$(touch prism_pwned)";  // as JSON text: \n, \"
  size_t renamed = 0;
  for (auto& [key, value] : passes.attributes)
    if (key.find("manifest") != std::string::npos && value.find("\"chalk\"") != std::string::npos) {
      value.replace(value.find("\"chalk\""), 7, "\"" + hostile + "\"");
      ++renamed;
    }
  ASSERT_EQ(renamed, 1u);
  writeExr(passes, dir + "/passes.exr");
  json graph = json::parse(std::ifstream(sourcePath("graphs/cycles_relight_nogroups.json")));
  graph["nodes"]["passes"]["file"] = dir + "/passes.exr";
  json& relit = graph["nodes"]["relit"];
  relit.erase("id");
  relit["cryptomatte"] = "passes.ViewLayer.CryptoMaterial";
  for (auto& l : relit["old_lights"]) l["blender"]["energy"] = 3.0 * l["blender"]["energy"].get<double>();
  writeText(dir + "/graph.json", graph.dump());
  const auto r = runPrism("run " + dir + "/graph.json --out-dir " + dir + "/out");
  ASSERT_EQ(r.status, 0) << r.output;
  const json name = json::parse("\"" + hostile + "\"").get<std::string>();
  EXPECT_NE(r.output.find(json(name.get<std::string>()).dump()), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find(name.get<std::string>()), std::string::npos) << "the raw name, newline and all";
  EXPECT_FALSE(fs::exists("prism_pwned"));
  EXPECT_FALSE(fs::exists(dir + "/out/prism_pwned"));
}

// The bounce is what brings the light group's indirect share back: without it the same recipe
// is clearly further from Cycles.
TEST(BlenderLights, ScreenSpaceBounceBringsTheRelightCloser) {
  const std::string dir = scratchDir();
  json graph = json::parse(std::ifstream(sourcePath("graphs/cycles_relight.json")));
  graph["nodes"]["passes"]["file"] = sourcePath("tests/data/cycles-set/passes.exr");
  graph["nodes"]["relit"]["bounce"] = false;
  graph["nodes"]["relit"]["ground"] = false;
  graph["nodes"]["relit"]["bounce_specular"] = false;
  writeText(dir + "/graph.json", graph.dump());
  ASSERT_EQ(runPrism("run " + dir + "/graph.json --out-dir " + dir + " -q").status, 0);
  const Image truth = cyclesSet("relit_move.exr");
  const double without = rgbRmse(readExr(dir + "/cycles_relight.exr"), "", truth, "ViewLayer.Combined", false);
  const double with = rgbRmse(runRecipe("cycles_relight"), "", truth, "ViewLayer.Combined", false);
  EXPECT_LT(with, 0.75 * without) << with << " with the bounce, " << without << " without";
}

// Two parts of the recipe, each taken out: the bounce through the materials' specular lobes (the
// copper's only indirect light: it reflects the lit floor) and the shadow marches over each
// pixel's footprint (the floor's shadow edges round the ring and the crate).
TEST(BlenderLights, SpecularBounceAndShadowSamplesEachBringTheRelightCloser) {
  const std::string dir = scratchDir();
  const Image truth = cyclesSet("relit_move.exr");
  auto variant = [&](const std::string& name, const std::function<void(json&)>& edit) {
    json graph = json::parse(std::ifstream(sourcePath("graphs/cycles_relight.json")));
    graph["nodes"]["passes"]["file"] = sourcePath("tests/data/cycles-set/passes.exr");
    graph["nodes"]["exr"]["file"] = name + ".exr";
    edit(graph["nodes"]["relit"]);
    writeText(dir + "/" + name + ".json", graph.dump());
    const auto r = runPrism("run " + dir + "/" + name + ".json --out-dir " + dir + " -q");
    EXPECT_EQ(r.status, 0) << r.output;
    return readExr(dir + "/" + name + ".exr");
  };
  const Image recipe = runRecipe("cycles_relight");
  const Image noSpecular = variant("no_specular", [](json& n) { n["bounce_specular"] = false; });
  const Image oneMarch = variant("one_march", [](json& n) { n["lights"][0]["shadow_samples"] = 1; });
  auto all = [&](const Image& a) { return rgbRmse(a, "", truth, "ViewLayer.Combined", false); };
  auto copper = [&](const Image& a) { return materialRmse(a, "", truth, "ViewLayer.Combined", 3.0f); };
  auto concrete = [&](const Image& a) { return materialRmse(a, "", truth, "ViewLayer.Combined", 1.0f); };
  std::printf("[ figure ] copper %.4f with the specular bounce, %.4f without; concrete %.4f with 4 shadow marches "
              "per pixel, %.4f with 1\n", copper(recipe), copper(noSpecular), concrete(recipe), concrete(oneMarch));
  EXPECT_LT(copper(recipe), 0.5 * copper(noSpecular));
  EXPECT_LT(all(recipe), 0.97 * all(noSpecular));
  EXPECT_LT(concrete(recipe), 0.9 * concrete(oneMarch));
  EXPECT_LT(all(recipe), 0.97 * all(oneMarch));
}

// The floor beyond the frame's lower edge and behind the ring is lit by the moved key, and the
// ring and the crate take much of their bounce from it: the ground plane, fitted to the floor's
// visible pixels, stands in for it. The plane found is the floor (z = 0, normal up, concrete's
// albedo), and the recipe's error falls by a sixth with it; most of that is the ring's. Every
// emitter for every pixel (bounce_cut 0): a cluster of the tree that holds floor and ring sends the
// floor a little of its own plane's light from their centroid (5e-5 of the floor's RMSE), which
// is the tree's error, not the plane's.
TEST(BlenderLights, GroundPlaneStandsInForTheFloorTheFrameDoesNotShow) {
  const std::string dir = scratchDir();
  json graph = json::parse(std::ifstream(sourcePath("graphs/cycles_relight.json")));
  graph["nodes"]["passes"]["file"] = sourcePath("tests/data/cycles-set/passes.exr");
  graph["nodes"]["relit"]["bounce_cut"] = 0;
  graph["nodes"]["exr"]["file"] = "with.exr";
  writeText(dir + "/with.json", graph.dump());
  graph["nodes"]["relit"]["ground"] = false;
  graph["nodes"]["exr"]["file"] = "without.exr";
  writeText(dir + "/without.json", graph.dump());
  ASSERT_EQ(runPrism("run " + dir + "/without.json --out-dir " + dir + " -q").status, 0);
  const auto stats = runPrism("run " + dir + "/with.json --out-dir " + dir + " -q --stats");
  ASSERT_EQ(stats.status, 0) << stats.output;
  const Image truth = cyclesSet("relit_move.exr");
  const Image without = readExr(dir + "/without.exr"), with = readExr(dir + "/with.exr");
  const double errorWithout = rgbRmse(without, "", truth, "ViewLayer.Combined", false);
  const double errorWith = rgbRmse(with, "", truth, "ViewLayer.Combined", false);
  EXPECT_LT(errorWith, 0.88 * errorWithout) << errorWith << " with the ground plane, " << errorWithout << " without";
  const double chalkWithout = materialRmse(without, "", truth, "ViewLayer.Combined", 5.0f);
  const double chalkWith = materialRmse(with, "", truth, "ViewLayer.Combined", 5.0f);
  EXPECT_LT(chalkWith, 0.75 * chalkWithout) << "the chalk ring lies on the floor: " << chalkWith << " against " << chalkWithout;
  // The floor gets nothing from its own plane (cos = 0 at the receiver).
  EXPECT_NEAR(materialRmse(with, "", truth, "ViewLayer.Combined", 1.0f),
              materialRmse(without, "", truth, "ViewLayer.Combined", 1.0f), 1e-5);
  // The plane found holds the floor's pixels (IndexMA 1), and nothing else of size.
  const auto counterOf = [&](const std::string& name) {
    std::smatch m;
    return std::regex_search(stats.output, m, std::regex("(^|[^a-z_])" + name + "=([0-9.e+]+)")) ? std::stod(m[2]) : -1.0;
  };
  const Image passes = cyclesSet("passes.exr");
  size_t floor = 0;
  for (float id : *passes.channel("ViewLayer.IndexMA.X").data) floor += std::lround(id) == 1;
  EXPECT_NEAR(counterOf("ground_pixels"), double(floor), 0.05 * double(floor));
  EXPECT_GT(counterOf("ground_emitters"), 100.0);
}

// The ground plane is a source of the bounce and the specular lobes reflect it: asked for without
// one, the graph stops by name.
TEST(BlenderLights, GroundOrSpecularWithoutTheBounceIsRefusedByName) {
  const std::string dir = scratchDir();
  json graph = json::parse(std::ifstream(sourcePath("graphs/cycles_relight.json")));
  graph["nodes"]["passes"]["file"] = sourcePath("tests/data/cycles-set/passes.exr");
  graph["nodes"]["relit"]["bounce"] = false;
  // The ground first; without it, the bounce's specular part.
  for (const char* parameter : {"ground", "bounce_specular"}) {
    writeText(dir + "/graph.json", graph.dump());
    const auto r = runPrism("run " + dir + "/graph.json --out-dir " + dir + "/out");
    EXPECT_EQ(r.status, 2) << r.output;
    EXPECT_NE(r.output.find("node 'relit'"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find(std::string("parameter '") + parameter + "'"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("'bounce': true"), std::string::npos) << r.output;
    EXPECT_FALSE(fs::exists(dir + "/out/cycles_relight.exr"));
    graph["nodes"]["relit"]["ground"] = false;
  }
}

// prism diff compares one layer of A with another of B, on chosen channels: how the docs' and the
// bench's figures against Cycles' truths are taken (docs/relight.md).
TEST(BlenderLights, DiffComparesALayerWithAnotherOnChosenChannels) {
  const std::string a = sourcePath("tests/data/cycles-set/relit_move.exr"), b = sourcePath("tests/data/cycles-set/passes.exr");
  const auto r = runPrism("diff " + a + " " + b + " --layer ViewLayer.Combined --layer-b ViewLayer.Combined_key --channels R,G,B");
  ASSERT_EQ(r.status, 0) << r.output;
  // The same figure computed here: RMSE over R G B of relit_move's Combined against passes' Combined_key.
  const Image ia = readExr(a), ib = readExr(b);
  double sum = 0;
  for (const char* c : {"R", "G", "B"}) {
    const auto& x = *ia.channel(std::string("ViewLayer.Combined.") + c).data;
    const auto& y = *ib.channel(std::string("ViewLayer.Combined_key.") + c).data;
    for (size_t i = 0; i < x.size(); ++i) sum += double(x[i] - y[i]) * double(x[i] - y[i]);
  }
  const double rmse = std::sqrt(sum / (3.0 * ia.pixelCount()));
  char expected[32];
  std::snprintf(expected, sizeof expected, "%12.6g", rmse);
  EXPECT_NE(r.output.find(expected), std::string::npos) << r.output << " expected RMSE " << expected;
  EXPECT_EQ(runPrism("diff " + a + " " + b + " --layer-b beauty").status, 2);
}

// Issue 27: Blender's transform panel gives location and XYZ Euler angles; a camera typed from it
// has no matrix, and is the camera the matrix gives (to Blender's float rounding, 1e-6 here).
TEST(BlenderCamera, LocationAndEulerAnglesWithoutAMatrix) {
  const json full = cyclesSetJson()["camera"];
  json typed = full;
  typed.erase("camera_to_world");
  const Camera a = blenderCamera(full, 192, 128), b = blenderCamera(typed, 192, 128);
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(b.position[k], a.position[k], 1e-6);
    EXPECT_NEAR(b.forward()[k], a.forward()[k], 1e-6);
    EXPECT_NEAR(b.trueUp()[k], a.trueUp()[k], 1e-6);
  }
  EXPECT_EQ(b.fovY, a.fovY);
  // Placed by neither, or by half of the pair: refused, naming what is missing.
  json noAngles = typed;
  noAngles.erase("rotation_euler_deg");
  EXPECT_NE(errorOf([&] { blenderCamera(noAngles, 192, 128); })
                .find("camera.blender.rotation_euler_deg: expected the camera's placement: 'camera_to_world'"),
            std::string::npos);
  json nothing = noAngles;
  nothing.erase("location");
  EXPECT_NE(errorOf([&] { blenderCamera(nothing, 192, 128); }).find("camera.blender.location: expected the camera's"),
            std::string::npos);
}

namespace {

// A recipe run from a folder holding it and camera.json, so that parameters may point into it.
Image runEdited(const std::string& dir, const std::string& recipe, const std::function<void(json&)>& edit,
                CommandResult* result = nullptr) {
  json graph = json::parse(std::ifstream(sourcePath("graphs/" + recipe + ".json")));
  graph["nodes"]["passes"]["file"] = sourcePath("tests/data/cycles-set/passes.exr");
  edit(graph);
  fs::copy_file(sourcePath("tests/data/cycles-set/camera.json"), dir + "/camera.json",
                fs::copy_options::overwrite_existing);
  writeText(dir + "/graph.json", graph.dump());
  const auto r = runPrism("run " + dir + "/graph.json --out-dir " + dir + "/out");
  if (result) *result = r;
  EXPECT_EQ(r.status, 0) << r.output;
  return r.status == 0 ? readExr(dir + "/out/" + recipe + ".exr") : Image();
}

json pointer(const std::string& p) { return {{"file", "camera.json"}, {"pointer", p}}; }

}  // namespace

// One light format for every op, and camera.json used as it comes: light_mix's lights by name
// given as relight's array, relight's given by name, and both pointing into camera.json (its
// lights are Blender's own keys, not wrapped in "blender"). Each equals its recipe to the bit.
TEST(BlenderLights, EveryOpTakesEitherLightFormAndPointersIntoCameraJson) {
  const std::string dir = scratchDir();
  const Image mix = runRecipe("cycles_lightmix");
  const Image asArray = runEdited(dir, "cycles_lightmix", [](json& g) {
    json list = json::array();
    for (auto& [name, light] : g["nodes"]["mix"]["lights_before"].items()) {
      json l = light;
      l["name"] = name;
      list.push_back(l);
    }
    g["nodes"]["mix"]["lights_before"] = list;
  });
  const Image pointed = runEdited(dir, "cycles_lightmix", [](json& g) {
    g["nodes"]["mix"]["lights_before"] = pointer("/lights_passes");
    g["nodes"]["mix"]["lights_after"] = pointer("/lights_relit_mix");
  });
  for (const Image* im : {&asArray, &pointed}) {
    const LayerError e = compareLayers(*im, "ViewLayer.Combined", mix, "ViewLayer.Combined");
    EXPECT_GT(e.peak, 0.5);
    EXPECT_EQ(e.maxAbs, 0.0);
  }
  const Image relit = runRecipe("cycles_relight");
  CommandResult r;
  const Image byName = runEdited(dir, "cycles_relight", [](json& g) {
    json light = g["nodes"]["relit"]["lights"][0];
    light.erase("name");
    light["blender"] = pointer("/lights_relit_move/key");
    g["nodes"]["relit"]["lights"] = {{"key", light}};
    g["nodes"]["relit"]["camera"] = {{"blender", pointer("/camera")}};
  }, &r);
  const LayerError e = compareLayers(byName, "", relit, "");
  EXPECT_GT(e.peak, 0.5);
  EXPECT_EQ(e.maxAbs, 0.0);
  // Where the files went: the message names them.
  EXPECT_NE(r.output.find("2 files written in "), std::string::npos) << r.output;
  EXPECT_NE(r.output.find(": " + dir + "/out/cycles_relight.exr"), std::string::npos) << r.output;
}

// Bad lights in either form stop the graph before anything runs, naming node and parameter.
TEST(BlenderLights, BadLightFormsAreRefusedByNodeAndParameter) {
  struct Case {
    const char* recipe;
    std::function<void(json&)> edit;
    const char* expected;
  };
  const Case cases[] = {
      {"cycles_lightmix",
       [](json& g) { g["nodes"]["mix"]["lights_before"]["fill"]["name"] = "key"; },
       "node 'mix': parameter 'lights_before'.fill.name: is \"key\" under the key \"fill\""},
      {"cycles_lightmix",
       [](json& g) { g["nodes"]["mix"]["lights_after"] = json::array({{{"blender", cyclesSetJson()["lights_passes"]["fill"]}}}); },
       "node 'mix': parameter 'lights_after': [0]: expected a \"name\" (the light group's), got none"},
      {"cycles_relight", [](json& g) { g["nodes"]["relit"]["lights"] = json::array({"key"}); },
       "node 'relit': parameter 'lights'[0]: expected a light (an object), got \"key\""},
      {"cycles_relight", [](json& g) { g["nodes"]["relit"]["lights"] = 3; },
       "node 'relit': parameter 'lights': expected lights as an array"},
      // Blender's own keys, as camera.json has them: a bad one is named where it was written.
      {"cycles_lightmix",
       [](json& g) {
         json fill = cyclesSetJson()["lights_passes"]["fill"];
         fill["energy"] = -5;
         g["nodes"]["mix"]["lights_before"]["fill"] = fill;
       },
       "node 'mix': parameter 'lights_before'.fill.energy: expected"},
  };
  for (const Case& c : cases) {
    const std::string dir = scratchDir() + "/" + std::to_string(&c - cases);
    fs::create_directories(dir);
    json graph = json::parse(std::ifstream(sourcePath(std::string("graphs/") + c.recipe + ".json")));
    graph["nodes"]["passes"]["file"] = sourcePath("tests/data/cycles-set/passes.exr");
    c.edit(graph);
    writeText(dir + "/graph.json", graph.dump());
    const auto r = runPrism("run " + dir + "/graph.json --out-dir " + dir + "/out");
    EXPECT_EQ(r.status, 2) << r.output;
    EXPECT_NE(r.output.find(c.expected), std::string::npos) << c.expected << "\n" << r.output;
    EXPECT_FALSE(fs::exists(dir + "/out")) << r.output;
  }
}

// Ray-traced motion blur (settings.shutter, renderer/shutter.h; issue 31, item 1): each camera
// sample at its own time of the shutter, the objects and the camera where the curves put them
// then. The expected values come from the curves and the camera's projection, computed here.
#include "core/error.h"
#include "core/image_io.h"
#include "renderer/render.h"
#include "renderer/scene.h"
#include "tests/support.h"

#include <glm/gtc/matrix_transform.hpp>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>

using namespace prism;
using nlohmann::json;

namespace {

constexpr int kW = 160, kH = 40;
constexpr double kFovY = 20.0;
constexpr double kDistance = 10.0;  // camera on +z looking at the origin

json linearCurve(double f0, const json& v0, double f1, const json& v1) {
  return {{"keys", {{f0, v0}, {f1, v1}}}, {"interp", "linear"}};
}

json cameraJson(const json& from, const json& to) {
  return {{"from", from}, {"to", to}, {"fov", kFovY}, {"resolution", {kW, kH}}};
}

// A panel 1.5 wide, taller than the frame, facing the camera at the origin: every row of the
// frame sees the same thing, so rows can be averaged.
json panel(const json& translate) {
  return {{"type", "box"}, {"material", "m"}, {"size", {1.5, 20, 0.01}}, {"transform", {{"translate", translate}}}};
}

json sceneWith(const json& camera, const json& objects, const json& settings) {
  return {{"prism_scene", 1},
          {"camera", camera},
          {"settings", settings},
          {"materials", {{"m", {{"model", "lambert"}}}}},
          {"lights", json::array({{{"type", "distant"}, {"name", "sun"}, {"to", {0, 0, -1}}, {"intensity", 1}}})},
          {"objects", objects}};
}

Image renderAt(const json& s, int frame, std::vector<std::string> passes, const std::string& file = "shutter.json") {
  RenderOptions o;
  o.passes = std::move(passes);
  return render(parseScene(s, file, frame), o).image;
}

// Per column, the mean over the rows of a channel.
std::vector<double> columnMeans(const Image& img, const std::string& channel) {
  std::vector<double> m(kW, 0.0);
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) m[size_t(x)] += test::at(img, channel, x, y) / kH;
  return m;
}

// The share of pixel column x's film interval and of the shutter [open, close] in which a panel
// whose centre moves from c0 (open) to c1 (close), at depth z, covers the film: a midpoint rule
// over 400 x 400 points of the two, from the pinhole's projection alone.
double coveredShare(int x, double c0, double c1, double half, double z) {
  const double tanHalfW = std::tan(kFovY * M_PI / 360.0) * double(kW) / double(kH);
  constexpr int n = 400;
  int covered = 0;
  for (int i = 0; i < n; ++i) {
    const double fx = x + (i + 0.5) / n;
    const double world = (2.0 * fx / kW - 1.0) * tanHalfW * z;
    for (int j = 0; j < n; ++j) {
      const double c = c0 + (c1 - c0) * (j + 0.5) / n;
      covered += std::fabs(world - c) < half;
    }
  }
  return double(covered) / (double(n) * n);
}

}  // namespace

// A panel crossing the frame at 2 units a frame, under a 180-degree shutter centred on frame 2:
// its centre runs from -0.5 to +0.5, and each column's coverage (the beauty's alpha, averaged down
// the rows) is the share of its pixel and of the shutter that the panel covers, a ramp each side
// as wide as the motion. Without the shutter the same render has a one-pixel edge.
TEST(ShutterBlur, APanelMovingAtConstantSpeedCoversEachPixelForItsShareOfTheShutter) {
  const json objects = json::array({panel(linearCurve(1, {-2, 0, 0}, 3, {2, 0, 0}))});
  const json camera = cameraJson({0, 0, kDistance}, {0, 0, 0});
  const Image blurred = renderAt(sceneWith(camera, objects, {{"spp", 256}, {"shutter", {-0.25, 0.25}}}), 2, {"beauty"});
  const Image sharp = renderAt(sceneWith(camera, objects, {{"spp", 256}}), 2, {"beauty"});
  const auto a = columnMeans(blurred, "A"), s = columnMeans(sharp, "A");
  const double z = kDistance - 0.005;  // the panel's front face
  double worst = 0, worstSharp = 0;
  int ramp = 0;
  for (int x = 0; x < kW; ++x) {
    const double expected = coveredShare(x, -0.5, 0.5, 0.75, z);
    worst = std::max(worst, std::fabs(a[size_t(x)] - expected));
    worstSharp = std::max(worstSharp, std::fabs(s[size_t(x)] - expected));
    ramp += expected > 0.02 && expected < 0.98;
  }
  std::printf("[ figure ] coverage against the closed form: worst %.4f blurred (%d ramp columns), %.3f sharp\n", worst,
              ramp, worstSharp);
  EXPECT_GT(ramp, 20);         // a unit of motion is ~27 px at this distance: two ramps of it
  EXPECT_LT(worst, 0.006);     // 256 samples a pixel, 40 rows: measured 0.002
  EXPECT_GT(worstSharp, 0.3);  // the sharp render is far from it
}

// Where nothing moves within the shutter (a still scene, or one whose curves move things only
// later in the shot), a render with a shutter is the render without one, to the bit.
TEST(ShutterBlur, WhereNothingMovesWithinTheShutterEveryBitIsTheSame) {
  const json camera = cameraJson({0, 0, kDistance}, {0, 0, 0});
  for (const json& objects :
       {json::array({panel({0.3, 0, 0})}), json::array({panel(linearCurve(5, {0, 0, 0}, 6, {2, 0, 0}))})}) {
    const Image with = renderAt(sceneWith(camera, objects, {{"spp", 4}, {"shutter", {-0.5, 0.5}}}), 2, {});
    const Image without = renderAt(sceneWith(camera, objects, {{"spp", 4}}), 2, {});
    ASSERT_EQ(with.channelNames(), without.channelNames());
    for (const auto& c : with.channelNames()) EXPECT_EQ(*with.channel(c).data, *without.channel(c).data) << c;
  }
}

// The camera trucking left blurs a still panel as the panel moving right blurs under a still
// camera: the same samples at the same times see the same relative geometry.
TEST(ShutterBlur, ACameraTruckingLeftBlursAsAPanelMovingRightDoes) {
  const json settings = {{"spp", 64}, {"shutter", {-0.25, 0.25}}};
  const Image moving = renderAt(sceneWith(cameraJson({0, 0, kDistance}, {0, 0, 0}),
                                          json::array({panel(linearCurve(1, {-2, 0, 0}, 3, {2, 0, 0}))}), settings),
                                2, {"beauty"});
  const Image trucking = renderAt(sceneWith(cameraJson(linearCurve(1, {2, 0, kDistance}, 3, {-2, 0, kDistance}),
                                                       linearCurve(1, {2, 0, 0}, 3, {-2, 0, 0})),
                                            json::array({panel({0, 0, 0})}), settings),
                                  2, {"beauty"});
  double worst = 0, blurred = 0;
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) {
      const float a = test::at(moving, "A", x, y);
      worst = std::max(worst, double(std::fabs(a - test::at(trucking, "A", x, y))));
      blurred += a > 0.05f && a < 0.95f;
    }
  EXPECT_GT(blurred, 20 * kH);   // both are blurred
  EXPECT_LE(worst, 2.0 / 64.0);  // a sample exactly on the edge may round either way
}

// A smooth-shaded panel (an OBJ with vertex normals, all +z) turning about its vertical axis from
// 0 to 20 degrees within the shutter [0, 0.5]: the N pass of its middle, which it covers all the
// while, is the normal's mean over the turn, ((1 - cos A) / A, 0, sin A / A). A shading normal
// left at the frame's would read (0, 0, 1).
TEST(ShutterBlur, ATurningSmoothPanelAveragesItsNormalOverTheTurn) {
  const std::string dir = test::scratchDir() + "/shutter_turn";
  std::filesystem::create_directories(dir);
  test::writeText(dir + "/quad.obj",
                  "v -2 -2 0\nv 2 -2 0\nv 2 2 0\nv -2 2 0\nvn 0 0 1\nf 1//1 2//1 3//1\nf 1//1 3//1 4//1\n");
  const json objects = {{{"type", "mesh"},
                         {"file", "quad.obj"},
                         {"material", "m"},
                         {"transform", {{"rotate", linearCurve(2, {0, 0, 0}, 3, {0, 40, 0})}}}}};
  const Image img =
      renderAt(sceneWith(cameraJson({0, 0, kDistance}, {0, 0, 0}), objects, {{"spp", 64}, {"shutter", {0.0, 0.5}}}), 2,
               {"N"}, dir + "/scene.json");
  const double A = 20.0 * M_PI / 180.0;
  const double ex = (1.0 - std::cos(A)) / A, ez = std::sin(A) / A;
  double worst = 0;
  for (int y = kH / 2 - 5; y < kH / 2 + 5; ++y)
    for (int x = kW / 2 - 10; x < kW / 2 + 10; ++x)
      worst = std::max({worst, std::fabs(test::at(img, "N.X", x, y) - ex),
                        std::fabs(double(test::at(img, "N.Y", x, y))), std::fabs(test::at(img, "N.Z", x, y) - ez)});
  std::printf("[ figure ] turning panel's mean normal: worst %.2g from (%.4f, 0, %.4f)\n", worst, ex, ez);
  EXPECT_LT(worst, 1e-3);  // measured 3e-4
}

// A sphere crossing the frame: at one sample a pixel, each pixel's normal is the sphere's at the
// time its sample was taken, (P - c(t)) / r for a t of the shutter at which P is on the sphere
// (found here from the path), not the normal about the frame's centre.
TEST(ShutterBlur, AMovingSpheresNormalIsAboutItsCentreAtTheSamplesTime) {
  const double r = 0.8;
  const json objects = json::array(
      {{{"type", "sphere"}, {"material", "m"}, {"radius", r}, {"center", linearCurve(1, {-2, 0, 0}, 3, {2, 0, 0})}}});
  const Image img =
      renderAt(sceneWith(cameraJson({0, 0, kDistance}, {0, 0, 0}), objects, {{"spp", 1}, {"shutter", {-0.25, 0.25}}}),
               2, {"N", "P", "material"});
  int checked = 0, offFrameCentre = 0;
  double worst = 0;
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) {
      if (test::at(img, "material.id", x, y) < 0) continue;
      const glm::dvec3 P(test::at(img, "P.X", x, y), test::at(img, "P.Y", x, y), test::at(img, "P.Z", x, y));
      const glm::dvec3 N(test::at(img, "N.X", x, y), test::at(img, "N.Y", x, y), test::at(img, "N.Z", x, y));
      // |P - (cx, 0, 0)| = r: cx = P.x -+ sqrt(r^2 - P.y^2 - P.z^2), within the shutter's [-0.5, 0.5].
      const double q = std::sqrt(std::max(0.0, r * r - P.y * P.y - P.z * P.z));
      double best = HUGE_VAL;
      for (double cx : {P.x - q, P.x + q})
        if (cx >= -0.5 - 1e-4 && cx <= 0.5 + 1e-4)
          best = std::min(best, glm::length(N - (P - glm::dvec3(cx, 0, 0)) / r));
      worst = std::max(worst, best);
      offFrameCentre += glm::length(N - P / r) > 0.05;
      ++checked;
    }
  std::printf("[ figure ] %d sphere pixels, normal against the centre at its time: worst %.2g\n", checked, worst);
  EXPECT_GT(checked, 200);                 // the sphere is 18 px across, and moves 11 px within the shutter
  EXPECT_GT(offFrameCentre, checked / 4);  // the frame's centre would not do
  EXPECT_LT(worst, 1e-3);
}

// The sun straight down the camera's axis: a panel's shadow on the wall behind it lies within the
// wall the panel hides from the camera, at every time of the shutter, so nothing the camera sees
// is in shadow and diffuse equals diffuse_unshadowed at every pixel. Shadow rays at the frame's
// time instead of their sample's would leave the frame's shadow where the panel has moved on.
TEST(ShutterBlur, ShadowRaysAreTracedAtTheirSamplesTime) {
  json s = sceneWith(cameraJson({0, 0, kDistance}, {0, 0, 0}),
                     json::array({panel(linearCurve(1, {-2, 0, 0}, 3, {2, 0, 0})),
                                  json{{"type", "plane"},
                                       {"material", "m"},
                                       {"size", 40},
                                       {"transform", {{"rotate", {90, 0, 0}}, {"translate", {0, 0, -1}}}}}}),
                     {{"spp", 16}, {"shutter", {-0.25, 0.25}}});
  const Image img = renderAt(s, 2, {"diffuse", "diffuse_unshadowed"});
  double worst = 0;
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) {
      const double u = test::at(img, "diffuse_unshadowed.R", x, y);
      ASSERT_GT(u, 0.1) << x << "," << y;  // everything is lit head on: the wall is everywhere behind
      worst = std::max(worst, (u - test::at(img, "diffuse.R", x, y)) / u);
    }
  EXPECT_LT(worst, 1e-6);
}

// With the scene's lights, shadows and reflections all at the samples' times, the passes still
// sum to the beauty.
TEST(ShutterBlur, TheBlurredPassesStillSumToTheBeauty) {
  json s = sceneWith(
      cameraJson({0, 1, kDistance}, {0, 0, 0}),
      json::array(
          {panel(linearCurve(1, {-2, 0, 0}, 3, {2, 0, 0})),
           json{{"type", "plane"}, {"material", "m"}, {"size", 30}, {"transform", {{"translate", {0, -1, 0}}}}}}),
      {{"spp", 16}, {"shutter", {-0.25, 0.25}}});
  s["lights"].push_back({{"type", "point"}, {"name", "key"}, {"from", {2, 4, 4}}, {"intensity", 30}});
  s["lights"].push_back({{"type", "ambient"}, {"name", "fill"}, {"intensity", 0.1}});
  const Image img = renderAt(s, 2, {});
  EXPECT_LE(test::passIdentityError(img), 1e-5);
}

// A shutter the scene cannot have is refused naming the field, before anything is traced.
TEST(ShutterBlur, AShutterThatIsNoIntervalOfAtMostAFrameEachSideIsRefused) {
  const json objects = json::array({panel({0, 0, 0})});
  const json camera = cameraJson({0, 0, kDistance}, {0, 0, 0});
  for (const auto& [shutter, message] : std::vector<std::pair<json, std::string>>{
           {{0.25, -0.25}, "$.settings.shutter: expected close after open, got [0.25,-0.25]"},
           {{0.25, 0.25}, "$.settings.shutter: expected close after open"},
           {{-1.5, 0}, "each within [-1, 1]"},
           {{0}, "expected [open, close]"},
           {"open", "expected [open, close]"}}) {
    const std::string error = test::errorOf([&] {
      parseScene(sceneWith(camera, objects, {{"shutter", shutter}}), "s.json");
    });
    EXPECT_NE(error.find(message), std::string::npos) << error;
  }
  const std::string steps = test::errorOf([&] {
    parseScene(sceneWith(camera, objects, {{"shutter", {0, 0.5}}, {"shutter_steps", 1}}), "s.json");
  });
  EXPECT_NE(steps.find("$.settings.shutter_steps"), std::string::npos) << steps;
}

// The render node's shutter renders a scene written without one blurred, and a bad one exits 2
// naming the node and the parameter.
TEST(ShutterBlur, TheRenderNodesShutterBlursAndABadOneIsRefusedByName) {
  const std::string dir = test::scratchDir() + "/shutter_node";
  std::filesystem::create_directories(dir);
  test::writeText(dir + "/scene.json",
                  sceneWith(cameraJson({0, 0, kDistance}, {0, 0, 0}),
                            json::array({panel(linearCurve(1, {-2, 0, 0}, 3, {2, 0, 0}))}), {{"frames", {2, 2}}, {"spp", 16}})
                      .dump());
  auto graph = [&](const json& shutter) {
    const json g = {{"prism_graph", 1},
                    {"nodes",
                     {{"r", {{"op", "render"}, {"scene", "scene.json"}, {"shutter", shutter}}},
                      {"w", {{"op", "write"}, {"input", "r.beauty"}, {"file", "out.exr"}}}}}};
    test::writeText(dir + "/graph.json", g.dump());
    return test::runPrism("run " + dir + "/graph.json --out-dir " + dir + "/out -q");
  };
  ASSERT_EQ(graph("scene").status, 0);
  const Image sharp = readExr(dir + "/out/out.exr");
  ASSERT_EQ(graph({-0.25, 0.25}).status, 0);
  const Image blurred = readExr(dir + "/out/out.exr");
  int partial = 0, partialSharp = 0;
  for (float a : *blurred.channel("A").data) partial += a > 0.05f && a < 0.95f;
  for (float a : *sharp.channel("A").data) partialSharp += a > 0.05f && a < 0.95f;
  EXPECT_GT(partial, 20 * kH);
  EXPECT_LE(partialSharp, 2 * kH);  // the two edges, a pixel each per row
  // The blurred file says it is: its header carries the shutter; the sharp one's has none.
  EXPECT_EQ(blurred.attributes.at("prism:shutter"), "[-0.25,0.25]");
  EXPECT_EQ(sharp.attributes.count("prism:shutter"), 0u);
  for (const json& bad : {json{0.25, -0.25}, json{-2, 0}, json("open"), json{0.1, 0.1000000001}}) {
    const auto r = graph(bad);
    EXPECT_EQ(r.status, 2) << r.output;
    EXPECT_NE(r.output.find("node 'r': parameter 'shutter': expected [open, close]"), std::string::npos) << r.output;
  }
  // "none" takes a scene's own shutter away: the sharp passes vectorblur wants, from one file.
  json withShutter = json::parse(test::readText(dir + "/scene.json"));
  withShutter["settings"]["shutter"] = {-0.25, 0.25};
  test::writeText(dir + "/scene.json", withShutter.dump());
  ASSERT_EQ(graph("none").status, 0);
  EXPECT_EQ(*readExr(dir + "/out/out.exr").channel("A").data, *sharp.channel("A").data);
  // A value the curves take within the node's shutter that their field refuses is named by it.
  withShutter["settings"].erase("shutter");
  withShutter["objects"][0]["size"] = linearCurve(2, json{0.75, 20, 0.01}, 2.5, json{-0.75, 20, 0.01});  // 0 at 2.25
  test::writeText(dir + "/scene.json", withShutter.dump());
  const auto refused = graph({0.0, 0.5});
  EXPECT_EQ(refused.status, 2);
  EXPECT_NE(refused.output.find("node 'r': parameter 'shutter': "), std::string::npos) << refused.output;
  EXPECT_NE(refused.output.find("which the shutter reads"), std::string::npos) << refused.output;
}

// A camera that passes through its target, or over it, between two of the shutter's steps has no
// axis there if its placement's fields are blended: its frames are blended instead, and the
// render is whole and finite (it aborted inside Embree on a ray of NaNs).
TEST(ShutterBlur, ACameraPassingThroughItsTargetWithinTheShutterRendersFinite) {
  for (const json& from :
       {linearCurve(0, {0, 1, 4.2}, 2, {0, 1, 2.2}), linearCurve(0, {-0.5, 3, 0}, 2, {0.5, 3, 0})}) {
    const json s = {{"prism_scene", 1},
                    {"camera", {{"from", from}, {"to", {0, 1, 3}}, {"resolution", {40, 30}}}},
                    {"settings", {{"spp", 32}, {"shutter", {0, 0.5}}}},
                    {"materials", {{"m", {{"model", "lambert"}}}}},
                    {"lights", json::array({{{"type", "ambient"}}})},
                    {"objects", json::array({{{"type", "plane"}, {"material", "m"}}})}};
    const Image img = renderAt(s, 1, {"beauty"});
    size_t nonFinite = 0;
    for (const auto& c : img.channelNames())
      for (float v : *img.channel(c).data) nonFinite += !std::isfinite(v);
    EXPECT_EQ(nonFinite, 0u);
  }
}

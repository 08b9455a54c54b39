// The motion pass (issue 13, item 3): Nuke's forward motion vectors to the next frame, in pixels,
// +u right and +v up, from the scene's curves. The expected values are computed here from the
// curves' keys and the camera's header matrix (worldToNDC), not from the renderer's own projection.
#include "core/camera.h"
#include "core/error.h"
#include "core/image_io.h"
#include "renderer/render.h"
#include "renderer/scene.h"
#include "tests/support.h"

#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtx/transform.hpp>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

using namespace prism;
using nlohmann::json;

namespace {

constexpr int kW = 160, kH = 120;
// Film positions of a few hundred pixels in float (the P pass, the pixel centre) carry ~1e-5 px of
// rounding each; the renderer's motion is computed in double.
constexpr double kTolerancePx = 1e-3;

json lambert() {
  return {{"m", {{"model", "lambert"}}}};
}
json keyLight() {
  return json::array({{{"type", "point"}, {"name", "key"}, {"from", {2, 4, 6}}, {"intensity", 20}}});
}

json linearCurve(double f0, const json& v0, double f1, const json& v1) {
  return {{"keys", {{f0, v0}, {f1, v1}}}, {"interp", "linear"}};
}

// A linear curve's value at `frame`, keys (f0, a) and (f1, b), held outside them.
glm::dvec3 lerpKeys(double f0, glm::dvec3 a, double f1, glm::dvec3 b, double frame) {
  const double t = std::clamp((frame - f0) / (f1 - f0), 0.0, 1.0);
  return a + (b - a) * t;
}

Image renderScene(const json& s, int frame, std::vector<std::string> passes, int spp = 1) {
  RenderOptions o;
  o.passes = std::move(passes);
  o.spp = spp;
  return render(parseScene(s, "motion.json", frame), o).image;
}

// Film position in pixels (y down) through the camera's header matrix.
glm::dvec2 filmPosition(const Camera& cam, const glm::dvec3& p) {
  const glm::dvec4 ndc = glm::dmat4(cam.worldToNDC()) * glm::dvec4(p, 1.0);
  return {ndc.x / ndc.w * cam.width, ndc.y / ndc.w * cam.height};
}

Camera cameraAt(glm::dvec3 from, glm::dvec3 to, float fov) {
  Camera c;
  c.position = glm::vec3(from);
  c.target = glm::vec3(to);
  c.fovY = fov;
  c.width = kW;
  c.height = kH;
  return c;
}

// The scene's rotate-then-translate transform (docs/scene-format.md: X, then Y, then Z).
glm::dmat4 placed(glm::dvec3 translate, glm::dvec3 rotateDegrees) {
  const glm::dvec3 r = glm::radians(rotateDegrees);
  return glm::translate(glm::dmat4(1.0), translate) * glm::rotate(glm::dmat4(1.0), r.z, glm::dvec3(0, 0, 1)) *
         glm::rotate(glm::dmat4(1.0), r.y, glm::dvec3(0, 1, 0)) *
         glm::rotate(glm::dmat4(1.0), r.x, glm::dvec3(1, 0, 0));
}

float value(const Image& img, const std::string& channel, int x, int y) {
  return test::at(img, channel, x, y);
}

}  // namespace

// A box that slides and turns, a sphere that moves and grows, and a camera that trucks: each hit
// pixel's motion is where its surface point is on the next frame, projected with the next camera,
// and its backward motion (bu bv) where it was on the previous frame, with that frame's camera.
TEST(MotionPass, EveryHitPixelMovesToItsPointsProjectionOnTheNextFrame) {
  const glm::dvec3 boxT0(-0.8, 0.5, 0), boxT1(0.4, 1.1, -0.6), boxR0(0, 0, 0), boxR1(20, 90, 10);
  const glm::dvec3 c0(1.0, 0.6, 0.5), c1(0.2, 0.9, 1.5);
  const double r0 = 0.5, r1 = 0.9;
  const glm::dvec3 from0(0, 1.5, 6), from1(1.5, 2.0, 5.5), to(0, 0.6, 0);
  const double f0 = 1, f1 = 11;
  const json s = {{"prism_scene", 1},
                  {"camera",
                   {{"from", linearCurve(f0, {from0.x, from0.y, from0.z}, f1, {from1.x, from1.y, from1.z})},
                    {"to", {to.x, to.y, to.z}},
                    {"fov", 40},
                    {"resolution", {kW, kH}}}},
                  {"materials", lambert()},
                  {"lights", keyLight()},
                  {"objects",
                   {{{"type", "box"},
                     {"material", "m"},
                     {"size", 0.8},
                     {"transform",
                      {{"translate", linearCurve(f0, {boxT0.x, boxT0.y, boxT0.z}, f1, {boxT1.x, boxT1.y, boxT1.z})},
                       {"rotate", linearCurve(f0, {boxR0.x, boxR0.y, boxR0.z}, f1, {boxR1.x, boxR1.y, boxR1.z})}}}},
                    {{"type", "sphere"},
                     {"material", "m"},
                     {"center", linearCurve(f0, {c0.x, c0.y, c0.z}, f1, {c1.x, c1.y, c1.z})},
                     {"radius", linearCurve(f0, r0, f1, r1)}}}}};

  for (int frame : {3, 7}) {
    SCOPED_TRACE("frame " + std::to_string(frame));
    const Image img = renderScene(s, frame, {"P", "motion", "material"});
    // The object a pixel sees: the material is one for both, so tell them apart by the sphere's
    // surface equation at this frame.
    const double fNow = frame, fNext = frame + 1;
    const glm::dvec3 cNow = lerpKeys(f0, c0, f1, c1, fNow), cNext = lerpKeys(f0, c0, f1, c1, fNext);
    const double rNow = r0 + (r1 - r0) * (fNow - f0) / (f1 - f0), rNext = r0 + (r1 - r0) * (fNext - f0) / (f1 - f0);
    const glm::dmat4 boxNow = placed(lerpKeys(f0, boxT0, f1, boxT1, fNow), lerpKeys(f0, boxR0, f1, boxR1, fNow));
    const glm::dmat4 boxNext = placed(lerpKeys(f0, boxT0, f1, boxT1, fNext), lerpKeys(f0, boxR0, f1, boxR1, fNext));
    const Camera camNext = cameraAt(lerpKeys(f0, from0, f1, from1, fNext), to, 40);
    const double fPrev = frame - 1;
    const glm::dvec3 cPrev = lerpKeys(f0, c0, f1, c1, fPrev);
    const double rPrev = r0 + (r1 - r0) * (fPrev - f0) / (f1 - f0);
    const glm::dmat4 boxPrev = placed(lerpKeys(f0, boxT0, f1, boxT1, fPrev), lerpKeys(f0, boxR0, f1, boxR1, fPrev));
    const Camera camPrev = cameraAt(lerpKeys(f0, from0, f1, from1, fPrev), to, 40);

    int boxPixels = 0, spherePixels = 0;
    double worst = 0, largest = 0, largestBack = 0;
    for (int y = 0; y < kH; ++y)
      for (int x = 0; x < kW; ++x) {
        if (value(img, "material.id", x, y) < 0) continue;
        const glm::dvec3 P(value(img, "P.X", x, y), value(img, "P.Y", x, y), value(img, "P.Z", x, y));
        glm::dvec3 next, prev;
        if (std::fabs(glm::length(P - cNow) - rNow) < 1e-4) {
          next = cNext + (P - cNow) * (rNext / rNow);
          prev = cPrev + (P - cNow) * (rPrev / rNow);
          ++spherePixels;
        } else {
          const glm::dvec3 local = glm::dvec3(glm::inverse(boxNow) * glm::dvec4(P, 1.0));
          ASSERT_LT(std::max({std::fabs(local.x), std::fabs(local.y), std::fabs(local.z)}), 0.4 + 1e-4)
              << "pixel " << x << "," << y << " is on neither object";
          next = glm::dvec3(boxNext * glm::dvec4(local, 1.0));
          prev = glm::dvec3(boxPrev * glm::dvec4(local, 1.0));
          ++boxPixels;
        }
        const glm::dvec2 there = filmPosition(camNext, next), before = filmPosition(camPrev, prev);
        // Nuke's convention: +u right, +v up (the image's y runs down).
        const double u = there.x - (x + 0.5), v = -(there.y - (y + 0.5));
        const double bu = before.x - (x + 0.5), bv = -(before.y - (y + 0.5));
        const double du = value(img, "motion.u", x, y) - u, dv = value(img, "motion.v", x, y) - v;
        const double dbu = value(img, "motion.bu", x, y) - bu, dbv = value(img, "motion.bv", x, y) - bv;
        worst = std::max({worst, std::fabs(du), std::fabs(dv), std::fabs(dbu), std::fabs(dbv)});
        largest = std::max({largest, std::fabs(u), std::fabs(v)});
        largestBack = std::max({largestBack, std::fabs(bu), std::fabs(bv)});
      }
    EXPECT_GT(boxPixels, 100);
    EXPECT_GT(spherePixels, 100);
    EXPECT_GT(largest, 5.0);  // the scene does move: an all-zero pass fails above
    EXPECT_GT(largestBack, 5.0);
    EXPECT_LT(worst, kTolerancePx);
    // Background: 0.
    for (const char* c : {"motion.u", "motion.v", "motion.bu", "motion.bv"}) EXPECT_EQ(value(img, c, 0, 0), 0.0f) << c;
  }
}

// The same scene checked against the renderer's own frame F + 1 instead of projection math: where
// a pixel's motion says its point lands, frame F + 1's P pass, interpolated between the four pixel
// centres around that spot, finds the same point of the box. Only spots whose four pixels see one
// face of the box are taken, where P is nearly linear across a pixel. The error is a world distance
// in pixels at the point's depth.
TEST(MotionPass, WhereTheMotionPointsFrameFPlusOneSeesTheSamePoint) {
  const glm::dvec3 t0(-0.8, 0.5, 0), t1(0.4, 1.1, -0.6), r0(0, 0, 0), r1(20, 90, 10);
  const glm::dvec3 from0(0, 1.5, 6), from1(1.5, 2.0, 5.5), to(0, 0.6, 0);
  const json s = {{"prism_scene", 1},
                  {"camera",
                   {{"from", linearCurve(1, {from0.x, from0.y, from0.z}, 11, {from1.x, from1.y, from1.z})},
                    {"to", {to.x, to.y, to.z}},
                    {"resolution", {kW, kH}}}},
                  {"materials", lambert()},
                  {"lights", keyLight()},
                  {"objects",
                   {{{"type", "box"},
                     {"material", "m"},
                     {"size", 1.2},
                     {"transform",
                      {{"translate", linearCurve(1, {t0.x, t0.y, t0.z}, 11, {t1.x, t1.y, t1.z})},
                       {"rotate", linearCurve(1, {r0.x, r0.y, r0.z}, 11, {r1.x, r1.y, r1.z})}}}}}}};
  const int frame = 5;
  const Image now = renderScene(s, frame, {"P", "motion", "material"});
  const Image next = renderScene(s, frame + 1, {"P", "N", "material"});
  const glm::dmat4 boxNow = placed(lerpKeys(1, t0, 11, t1, frame), lerpKeys(1, r0, 11, r1, frame));
  const glm::dmat4 boxNext = placed(lerpKeys(1, t0, 11, t1, frame + 1), lerpKeys(1, r0, 11, r1, frame + 1));
  const glm::dvec3 camNext = lerpKeys(1, from0, 11, from1, frame + 1);
  const double focalPx = 0.5 * kH / std::tan(glm::radians(40.0) * 0.5);
  const auto P = [](const Image& img, int x, int y) {
    return glm::dvec3(value(img, "P.X", x, y), value(img, "P.Y", x, y), value(img, "P.Z", x, y));
  };
  const auto N = [](const Image& img, int x, int y) {
    return glm::dvec3(value(img, "N.X", x, y), value(img, "N.Y", x, y), value(img, "N.Z", x, y));
  };
  int checked = 0;
  double worst = 0;
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) {
      if (value(now, "material.id", x, y) < 0) continue;
      // Where the point is on frame F + 1, in pixel coordinates (y down): v is up.
      const double lx = x + 0.5 + value(now, "motion.u", x, y), ly = y + 0.5 - value(now, "motion.v", x, y);
      const int x0 = int(std::floor(lx - 0.5)), y0 = int(std::floor(ly - 0.5));
      if (x0 < 0 || y0 < 0 || x0 + 1 >= kW || y0 + 1 >= kH) continue;
      bool oneFace = true;
      for (int k = 0; k < 4; ++k) {
        const int xi = x0 + (k & 1), yi = y0 + (k >> 1);
        oneFace =
            oneFace && value(next, "material.id", xi, yi) >= 0 && glm::length(N(next, xi, yi) - N(next, x0, y0)) < 1e-4;
      }
      if (!oneFace) continue;
      const double fx = lx - 0.5 - x0, fy = ly - 0.5 - y0;
      const glm::dvec3 seen = (1 - fy) * ((1 - fx) * P(next, x0, y0) + fx * P(next, x0 + 1, y0)) +
                              fy * ((1 - fx) * P(next, x0, y0 + 1) + fx * P(next, x0 + 1, y0 + 1));
      // The point of frame F carried by the box to frame F + 1 (the box's own motion, not the camera's).
      const glm::dvec3 carried = glm::dvec3(boxNext * glm::inverse(boxNow) * glm::dvec4(P(now, x, y), 1.0));
      // In pixels: a world distance at depth d spans focalPx / d pixels.
      const double err = glm::length(seen - carried) * focalPx / glm::length(carried - camNext);
      // Seen at a grazing angle a face's P bends across a pixel more than the interpolation follows
      // (0.03 px at cos 0.2 here): only faces within 60 degrees of the view are held to it.
      if (std::fabs(glm::dot(N(next, x0, y0), glm::normalize(carried - camNext))) < 0.5) continue;
      worst = std::max(worst, err);
      ++checked;
    }
  EXPECT_GT(checked, 300);
  EXPECT_LT(worst, 0.01);  // 0.005 px measured: the interpolation's, not the motion's
}

// No curves, or curves that move neither camera nor objects: the motion is 0, exactly.
TEST(MotionPass, IsExactlyZeroWhereNothingMoves) {
  json s = {{"prism_scene", 1},
            {"camera", {{"from", {0, 1.5, 6}}, {"to", {0, 0.5, 0}}, {"resolution", {kW, kH}}}},
            {"materials", lambert()},
            {"lights", keyLight()},
            {"objects",
             {{{"type", "sphere"}, {"center", {0, 0.5, 0}}, {"radius", 0.5}, {"material", "m"}},
              {{"type", "plane"}, {"material", "m"}, {"transform", {{"rotate", {0, 30, 0}}}}}}}};
  const auto expectZero = [](const Image& img) {
    int hits = 0;
    for (int y = 0; y < kH; ++y)
      for (int x = 0; x < kW; ++x) {
        ASSERT_EQ(value(img, "motion.u", x, y), 0.0f) << x << "," << y;
        ASSERT_EQ(value(img, "motion.v", x, y), 0.0f) << x << "," << y;
        hits += value(img, "material.id", x, y) >= 0.0f;
      }
    EXPECT_GT(hits, kW * kH / 2);
  };
  expectZero(renderScene(s, 1, {"motion", "material"}, 4));
  // The light moves, the surface and the camera do not (the plane's rotation is written as a
  // curve that holds its value).
  s["lights"][0]["from"] = linearCurve(1, {2, 4, 6}, 10, {-2, 4, 6});
  s["objects"][1]["transform"]["rotate"] = linearCurve(1, {0, 30, 0}, 10, {0, 30, 0});
  expectZero(renderScene(s, 4, {"motion", "material"}, 4));
  // Past the last key everything holds: the last frame's motion is 0 too.
  s["camera"]["from"] = linearCurve(1, {0, 1.5, 6}, 10, {1, 1.5, 6});
  expectZero(renderScene(s, 10, {"motion", "material"}, 4));
}

// A camera that trucks right or cranes up over a wall facing it: the wall slides left (u < 0) or
// down (v < 0, Nuke's y up) by the same number of pixels everywhere, and a pan (the target moving
// right) slides it left as well.
TEST(MotionPass, CameraMovesGiveUniformMotionWithNukesSigns) {
  const double D = 20, step = 0.1;  // the wall's distance, the camera's move per frame
  // An odd size puts the axis on a pixel's centre.
  const int w = kW + 1, h = kH + 1;
  const double fov = 40, focalPx = 0.5 * h / std::tan(glm::radians(fov) * 0.5);
  const auto wallScene = [&](const json& from, const json& toPoint) {
    return json{
        {"prism_scene", 1},
        {"camera", {{"from", from}, {"to", toPoint}, {"fov", fov}, {"resolution", {w, h}}}},
        {"materials", lambert()},
        {"lights", keyLight()},
        {"objects", {{{"type", "plane"}, {"material", "m"}, {"size", 200}, {"transform", {{"rotate", {90, 0, 0}}}}}}}};
  };
  struct Move {
    const char* name;
    json from, toPoint;
    double u, v;
  };
  const std::vector<Move> moves = {
      {"truck right", linearCurve(1, {0, 0, D}, 11, {10 * step, 0, D}),
       linearCurve(1, {0, 0, 0}, 11, {10 * step, 0, 0}), -step * focalPx / D, 0},
      {"crane up", linearCurve(1, {0, 0, D}, 11, {0, 10 * step, D}), linearCurve(1, {0, 0, 0}, 11, {0, 10 * step, 0}),
       0, -step * focalPx / D},
  };
  for (const Move& m : moves) {
    SCOPED_TRACE(m.name);
    const Image img = renderScene(wallScene(m.from, m.toPoint), 4, {"motion"});
    for (int y = 0; y < h; y += 10)
      for (int x = 0; x < w; x += 10) {
        EXPECT_NEAR(value(img, "motion.u", x, y), m.u, kTolerancePx) << x << "," << y;
        EXPECT_NEAR(value(img, "motion.v", x, y), m.v, kTolerancePx) << x << "," << y;
      }
  }
  // A pan right: the target is 3 steps right on frame 4 and 4 on frame 5. The centre pixel's point
  // is on the old axis, which the new one has turned away from by a: it lands tan(a) left.
  const double a = std::atan(4 * step / D) - std::atan(3 * step / D);
  const Image pan = renderScene(wallScene({0, 0, D}, linearCurve(1, {0, 0, 0}, 11, {10 * step, 0, 0})), 4, {"motion"});
  EXPECT_NEAR(value(pan, "motion.u", w / 2, h / 2), -focalPx * std::tan(a), kTolerancePx);
  EXPECT_NEAR(value(pan, "motion.v", w / 2, h / 2), 0.0, kTolerancePx);
  EXPECT_LT(value(pan, "motion.u", 10, 10), 0.0f);
}

// The pass as a file and in graphs: motion.u and motion.v in the render's EXR, read back by a read
// node, and a render node asked for it alone traces primary rays and shades nothing.
TEST(MotionPass, InTheExrAndInGraphs) {
  const std::string dir = test::scratchDir();
  const json s = {{"prism_scene", 1},
                  {"camera", {{"from", {0, 1.5, 6}}, {"to", {0, 0.5, 0}}, {"resolution", {kW, kH}}}},
                  {"materials", lambert()},
                  {"lights", keyLight()},
                  {"objects",
                   {{{"type", "sphere"},
                     {"center", linearCurve(1, {-1, 0.5, 0}, 5, {1, 0.5, 0})},
                     {"radius", 0.5},
                     {"material", "m"}}}}};
  test::writeText(dir + "/scene.json", s.dump());
  const Image expected = renderScene(s, 2, {"motion"});
  auto r = test::runPrism("render " + dir + "/scene.json -o " + dir + "/full.exr --frame 2 -q");
  ASSERT_EQ(r.status, 0) << r.output;
  const Image full = readExr(dir + "/full.exr");
  const auto names = full.channelNames();
  ASSERT_NE(std::find(names.begin(), names.end(), "motion.u"), names.end());
  ASSERT_NE(std::find(names.begin(), names.end(), "motion.v"), names.end());
  EXPECT_EQ(*full.channel("motion.u").data, *expected.channel("motion.u").data);
  EXPECT_EQ(*full.channel("motion.v").data, *expected.channel("motion.v").data);
  const auto u = *expected.channel("motion.u").data;
  EXPECT_GT(*std::max_element(u.begin(), u.end()), 10.0f);  // the sphere moves right half a unit a frame

  const std::string graph = dir + "/g.json";
  test::writeText(graph,
                  json{{"prism_graph", 1},
                       {"nodes",
                        {{"r", {{"op", "read"}, {"file", dir + "/full.exr"}}},
                         {"w", {{"op", "write"}, {"input", "r"}, {"layers", {"motion"}}, {"file", "m.####.exr"}}},
                         {"passes", {{"op", "render"}, {"scene", dir + "/scene.json"}}},
                         {"v", {{"op", "write"}, {"input", "passes.motion"}, {"file", "v.####.exr"}}}}}}
                      .dump());
  r = test::runPrism("run " + graph + " --out-dir " + dir + "/out --frames 2 -q");
  ASSERT_EQ(r.status, 0) << r.output;
  const Image m = readExr(dir + "/out/m.0002.exr");
  // EXR keeps its channels sorted by name: the backward pair comes first in the file.
  EXPECT_EQ(m.channelNames(), (std::vector<std::string>{"motion.bu", "motion.bv", "motion.u", "motion.v"}));
  EXPECT_EQ(*m.channel("motion.v").data, *expected.channel("motion.v").data);
  const Image v = readExr(dir + "/out/v.0002.exr");
  EXPECT_EQ(v.channelNames(), (std::vector<std::string>{"bu", "bv", "u", "v"}));
  EXPECT_EQ(*v.channel("u").data, *expected.channel("motion.u").data);

  RenderOptions o;
  o.passes = {"motion"};
  const RenderResult alone = render(parseScene(s, "motion.json", 2), o);
  EXPECT_EQ(alone.stats.shaderCalls, 0u);
  EXPECT_EQ(alone.stats.shadowRays, 0u);
}

// A next frame whose curves take a value the field refuses is refused by name and frame.
TEST(MotionPass, ABadValueOnTheNextFrameIsNamed) {
  const json s = {{"prism_scene", 1},
                  {"camera", {{"from", {0, 1.5, 6}}, {"to", {0, 0.5, 0}}, {"resolution", {kW, kH}}}},
                  {"materials", lambert()},
                  {"lights", keyLight()},
                  {"objects", {{{"type", "sphere"}, {"radius", linearCurve(1, 1.0, 3, -1.0)}, {"material", "m"}}}}};
  std::string error = "(no error)";
  try {
    renderScene(s, 1, {"motion"});  // radius 0 at frame 2
  } catch (const Error& e) {
    error = e.what();
  }
  EXPECT_NE(error.find("motion.json: $.objects[0].radius: expected a positive number"), std::string::npos) << error;
  EXPECT_NE(error.find("at frame 2, which the motion pass reads"), std::string::npos) << error;
  // Without the motion pass the frame renders.
  EXPECT_NO_THROW(renderScene(s, 1, {"P"}));
}

// prism view's server-side pieces: the session's cache by node hash (an edit recomputes only the
// nodes downstream of it), validation that keeps the last good graph, saving, and the token
// check of a real server on loopback. The page itself is tested in a browser (tests/browser).
#include "core/camera.h"
#include "core/error.h"
#include "core/image_io.h"
#include "nodes/nodes.h"
#include "tests/support.h"
#include "viewer/display.h"
#include "viewer/server.h"
#include "viewer/session.h"

#include <gtest/gtest.h>
#include <httplib.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <thread>

namespace fs = std::filesystem;
using prism::test::errorOf;
using prism::test::scratchDir;
using prism::test::writeText;

namespace {

// plate -> a -> b, and plate -> c: an edit of a must recompute a and b, never plate or c.
std::string makeGraph(const std::string& dir) {
  prism::Image plate(8, 4);
  std::vector<float> r(32), g(32), b(32);
  for (int i = 0; i < 32; ++i) r[i] = 0.01f * float(i), g[i] = 0.5f, b[i] = 1.0f - 0.02f * float(i);
  plate.addChannel("R", r);
  plate.addChannel("G", g);
  plate.addChannel("B", b);
  prism::writeExr(plate, dir + "/plate.exr");
  writeText(dir + "/graph.json", R"({"prism_graph": 1, "nodes": {
    "plate": {"op": "read", "file": "plate.exr"},
    "a": {"op": "grade", "input": "plate", "gain": 2},
    "b": {"op": "grade", "input": "a", "offset": 0.5},
    "c": {"op": "grade", "input": "plate", "gain": 3},
    "out": {"op": "write", "input": "b", "file": "b.exr"}}})");
  return dir + "/graph.json";
}

// Every pixel of `channel` in `a` is `b`'s, exactly.
void expectSamePixels(const prism::Image& a, const prism::Image& b, const char* channel) {
  ASSERT_EQ(a.width(), b.width());
  ASSERT_EQ(a.height(), b.height());
  for (int y = 0; y < a.height(); ++y)
    for (int x = 0; x < a.width(); ++x)
      EXPECT_EQ(prism::test::at(a, channel, x, y), prism::test::at(b, channel, x, y)) << channel << " at " << x << "," << y;
}

int count(const prism::view::Session& s, const std::string& node) {
  const auto counts = s.computeCounts();
  auto it = counts.find(node);
  return it == counts.end() ? 0 : it->second;
}

}  // namespace

TEST(ViewSession, AnEditRecomputesOnlyTheNodesWhoseHashChanged) {
  const std::string dir = scratchDir();
  prism::view::Session s(makeGraph(dir), prism::nodes::builtinOps(), {}, dir);
  const float before = prism::test::at(*s.image("b"), "R", 5, 1);
  EXPECT_FLOAT_EQ(before, 0.01f * 13 * 2 + 0.5f);
  EXPECT_EQ(count(s, "plate"), 1);
  EXPECT_EQ(count(s, "a"), 1);
  EXPECT_EQ(count(s, "b"), 1);
  s.image("b");
  s.image("out");  // a write shows its input's picture, computing nothing more and writing nothing
  EXPECT_EQ(count(s, "b"), 1);
  EXPECT_FALSE(fs::exists(dir + "/b.exr"));

  s.setParam("b", "offset", 0.25);
  EXPECT_FLOAT_EQ(prism::test::at(*s.image("b"), "R", 5, 1), 0.01f * 13 * 2 + 0.25f);
  EXPECT_EQ(count(s, "plate"), 1);
  EXPECT_EQ(count(s, "a"), 1);
  EXPECT_EQ(count(s, "b"), 2);

  s.image("c");
  s.setParam("a", "gain", 4);
  EXPECT_FLOAT_EQ(prism::test::at(*s.image("b"), "R", 5, 1), 0.01f * 13 * 4 + 0.25f);
  s.image("c");
  EXPECT_EQ(count(s, "plate"), 1);
  EXPECT_EQ(count(s, "a"), 2);
  EXPECT_EQ(count(s, "b"), 3);
  EXPECT_EQ(count(s, "c"), 1);

  // Setting a value back to one cached under the current graph's hashes computes nothing.
  s.setParam("c", "gain", 3);
  s.image("c");
  EXPECT_EQ(count(s, "c"), 1);
}

TEST(ViewSession, OnlyTheChannelsAskedForAreComputedAndAWiderAskRecomputesTheUnion) {
  const std::string dir = scratchDir();
  prism::view::Session s(makeGraph(dir), prism::nodes::builtinOps(), {}, dir);
  const auto r = s.image("b", {"R"});
  EXPECT_NE(r->find("R"), nullptr);
  EXPECT_EQ(r->find("G"), nullptr);  // a grade's G is not needed for its R
  EXPECT_EQ(s.image("b", {"R"}), r);  // served from the cache
  EXPECT_EQ(count(s, "b"), 1);
  const auto rg = s.image("b", {"G"});
  EXPECT_EQ(count(s, "b"), 2);
  EXPECT_NE(rg->find("R"), nullptr);  // the entry grows: R is kept beside G
  EXPECT_NE(rg->find("G"), nullptr);
  EXPECT_EQ(count(s, "plate"), 1);    // a source reads every channel the first time
  EXPECT_NE(errorOf([&] { s.image("b", {"Z"}); }).find("no channel 'Z'"), std::string::npos);
}

// A proxy pixel is the full frame's pixel under its centre: x = floor((i + 0.5) * W / w).
TEST(ViewProxy, SampleFrameTakesThePixelUnderEachCentre) {
  prism::Image full(8, 4);
  std::vector<float> index(32);
  for (int i = 0; i < 32; ++i) index[size_t(i)] = float(i);
  full.addChannel("R", index);
  prism::Camera cam;
  cam.width = 8;
  cam.height = 4;
  full.camera = cam;
  const prism::Image p = prism::view::sampleFrame(full, {3, 2});
  ASSERT_EQ(p.width(), 3);
  ASSERT_EQ(p.height(), 2);
  const int xs[3] = {1, 4, 6}, ys[2] = {1, 3};
  for (int y = 0; y < 2; ++y)
    for (int x = 0; x < 3; ++x) EXPECT_EQ(prism::test::at(p, "R", x, y), float(ys[y] * 8 + xs[x])) << x << "," << y;
  ASSERT_TRUE(p.camera);
  EXPECT_EQ(p.camera->width, 3);  // the same view over fewer pixels
  EXPECT_EQ(p.camera->height, 2);
  EXPECT_EQ(p.camera->fovY, cam.fovY);
}

// Per-pixel nodes downstream of an edit compute at the proxy's size from their inputs' samples,
// which for them is the sampled full result exactly, and the full cache is left alone.
TEST(ViewProxy, PointwiseNodesComputeAtTheProxyAndMatchTheSampledFullResult) {
  const std::string dir = scratchDir();
  prism::view::Session s(makeGraph(dir), prism::nodes::builtinOps(), {}, dir);
  s.image("b");
  s.setParam("a", "gain", 4);
  const auto proxy = s.image("b", {}, prism::view::Frame{3, 2});
  EXPECT_EQ(count(s, "a"), 1);  // nothing computed at full size for the proxy
  EXPECT_EQ(count(s, "b"), 1);
  ASSERT_EQ(proxy->width(), 3);
  ASSERT_EQ(proxy->height(), 2);
  EXPECT_FLOAT_EQ(prism::test::at(*proxy, "R", 1, 0), 0.01f * (1 * 8 + 4) * 4 + 0.5f);
  const prism::Image sampled = prism::view::sampleFrame(*s.image("b"), {3, 2});
  EXPECT_EQ(count(s, "b"), 2);
  for (const char* c : {"R", "G", "B"}) expectSamePixels(*proxy, sampled, c);
  EXPECT_THROW(s.image("b", {}, prism::view::Frame{0, 2}), prism::Error);
}

// Before a drag the page asks for the picture at its zoom; the node is then sampled from the full
// result and its inputs are sampled too, so the drag's first edit finds them and computes the
// node alone. Only the node asked for: what feeds its inputs is not prepared.
TEST(ViewProxy, AProxyOfAnUnchangedNodePreparesItsInputsForTheDragsFirstEdit) {
  const std::string dir = scratchDir();
  prism::view::Session s(makeGraph(dir), prism::nodes::builtinOps(), {}, dir);
  s.image("b");
  const auto still = s.image("b", {}, prism::view::Frame{3, 2});
  EXPECT_EQ(s.proxyResults(), 2u);  // b and its input a, not the plate behind a
  const prism::Image sampled = prism::view::sampleFrame(*s.image("b"), {3, 2});
  EXPECT_EQ(prism::test::at(*still, "R", 2, 1), prism::test::at(sampled, "R", 2, 1));
  s.setParam("b", "gain", 3);
  const int before = count(s, "a");
  const auto edited = s.image("b", {}, prism::view::Frame{3, 2});
  EXPECT_EQ(s.proxyResults(), 2u);  // the new b from the a prepared before; nothing sampled anew
  EXPECT_EQ(count(s, "a"), before);
  const prism::Image full = prism::view::sampleFrame(*s.image("b"), {3, 2});
  expectSamePixels(*edited, full, "G");
}

// A node that is not pointwise (a crop: its box is in the full frame's pixels) is computed in full
// and sampled, and the pointwise node after it computes at the proxy from that sample.
TEST(ViewProxy, ANodeThatIsNotPointwiseIsSampledAndWhatFollowsItComputesAtTheProxy) {
  const std::string dir = scratchDir();
  makeGraph(dir);
  writeText(dir + "/crop.json", R"({"prism_graph": 1, "nodes": {
    "plate": {"op": "read", "file": "plate.exr"},
    "box": {"op": "crop", "input": "plate", "x": 4, "y": 2, "width": 4, "height": 2},
    "lift": {"op": "grade", "input": "box", "gain": 2}}})");
  prism::view::Session s(dir + "/crop.json", prism::nodes::builtinOps(), {}, dir);
  s.image("lift");
  s.setParam("lift", "gain", 3);
  const auto proxy = s.image("lift", {}, prism::view::Frame{4, 2});
  EXPECT_EQ(count(s, "lift"), 1);
  const prism::Image sampled = prism::view::sampleFrame(*s.image("lift"), {4, 2});
  ASSERT_EQ(proxy->width(), 4);
  expectSamePixels(*proxy, sampled, "R");
  EXPECT_FLOAT_EQ(prism::test::at(*proxy, "R", 3, 1), 0.01f * (3 * 8 + 7) * 3);  // inside the box: plate (7, 3)
  EXPECT_FLOAT_EQ(prism::test::at(*proxy, "R", 0, 0), 0.0f);                     // outside it
}

// A dragged relight (no screen-space shadows) relights only the proxy's pixels; its view rays go
// through the proxy's pixel centres, up to half a full pixel from the sampled pixel's, so it is
// near the sampled full result, not equal. A relight with screen-space shadows or a bounce looks
// across the frame: it computes at full size and is sampled, exactly.
TEST(ViewProxy, ARelightDragComputesTheProxyAndShadowsOrBounceComputeInFull) {
  const std::string dir = scratchDir();
  prism::view::Session s(prism::test::sourcePath("graphs/relight.json"), prism::nodes::builtinOps(),
                         {"passes.width=80", "passes.height=60", "passes.spp=1"}, dir);
  const std::vector<std::string> beauty = {"R", "G", "B", "A"};
  s.image("relit", beauty);
  const nlohmann::json moved = nlohmann::json::parse(R"([{"type": "point", "name": "key", "from": [1, 4, 5],
                                                          "intensity": 40, "color": [1, 0.8, 0.6]}])");
  s.setParam("relit", "lights", moved);
  const prism::view::Frame frame{40, 30};
  const auto proxy = s.image("relit", beauty, frame);
  EXPECT_EQ(count(s, "relit"), 1);
  EXPECT_EQ(count(s, "passes"), 1);
  const prism::Image sampled = prism::view::sampleFrame(*s.image("relit", beauty), frame);
  double se = 0, sum = 0, moving = 0;
  const auto before = prism::view::sampleFrame(*s.image("passes", beauty), frame);
  for (const char* c : {"R", "G", "B"})
    for (int y = 0; y < 30; ++y)
      for (int x = 0; x < 40; ++x) {
        const double d = prism::test::at(*proxy, c, x, y) - prism::test::at(sampled, c, x, y);
        se += d * d;
        sum += prism::test::at(sampled, c, x, y);
        moving += std::abs(prism::test::at(sampled, c, x, y) - prism::test::at(before, c, x, y));
      }
  const double n = 3.0 * 40 * 30, rmse = std::sqrt(se / n), mean = sum / n;
  std::printf("[ figure ] relight proxy 40x30 of 80x60: RMSE %.5f against the sampled full result (mean %.4f, "
              "the edit's own mean change %.4f)\n", rmse, mean, moving / n);
  EXPECT_GT(moving / n, 0.01);       // the edit changed the picture...
  EXPECT_LT(rmse, 0.05 * mean);      // ...and the proxy follows it

  // The proxy of `node` is its full result, computed once at full size, and sampled.
  auto expectComputedInFull = [&](const std::string& node) {
    const int before = count(s, node);
    const auto proxy = s.image(node, beauty, frame);
    EXPECT_EQ(count(s, node), before + 1) << node;
    expectSamePixels(*proxy, prism::view::sampleFrame(*s.image(node, beauty), frame), "R");
  };
  nlohmann::json shadowedLights = moved;
  shadowedLights[0]["screen_space_shadows"] = true;
  s.setParam("relit_sss", "lights", shadowedLights);
  expectComputedInFull("relit_sss");
  // The bounce gathers from the whole frame too.
  s.setParam("relit", "bounce", true);
  expectComputedInFull("relit");
}

TEST(ViewSession, AnInvalidValueIsRefusedNamingNodeAndParameterAndKeepsTheGraph) {
  const std::string dir = scratchDir();
  prism::view::Session s(makeGraph(dir), prism::nodes::builtinOps(), {}, dir);
  const auto image = s.image("b");
  const auto version = s.version();
  const std::string message = errorOf([&] { s.setParam("a", "gamma", -1); });
  EXPECT_NE(message.find("node 'a'"), std::string::npos) << message;
  EXPECT_NE(message.find("gamma"), std::string::npos) << message;
  EXPECT_NE(errorOf([&] { s.setParam("nope", "gain", 1); }).find("no node 'nope'"), std::string::npos);
  EXPECT_EQ(s.version(), version);
  EXPECT_EQ(s.image("b"), image);  // the same result object: nothing recomputed
  EXPECT_EQ(s.document()["nodes"]["a"]["gain"], 2);
}

TEST(ViewSession, SaveIsAtomicRewritesInputPathsAndRefusesInputsAndImages) {
  const std::string dir = scratchDir();
  prism::view::Session s(makeGraph(dir), prism::nodes::builtinOps(), {"c.gain=5"}, dir);
  s.setParam("a", "gain", 7);
  EXPECT_NE(errorOf([&] { s.save(dir + "/plate.exr"); }).find("not over an image"), std::string::npos);
  EXPECT_NE(errorOf([&] { s.save(dir + "/other.png"); }).find("not over an image"), std::string::npos);
  fs::create_directories(dir + "/elsewhere");
  const std::string saved = s.save(dir + "/elsewhere/edited.json");
  const nlohmann::json j = nlohmann::json::parse(prism::test::readText(saved));
  EXPECT_EQ(j["nodes"]["a"]["gain"], 7);
  EXPECT_EQ(j["nodes"]["c"]["gain"], 5);  // --set values are part of what is saved
  EXPECT_EQ(j["nodes"]["plate"]["file"], "../plate.exr");
  for (const auto& e : fs::directory_iterator(dir + "/elsewhere"))
    EXPECT_EQ(e.path().filename(), "edited.json");  // no temporary left behind
  prism::view::Session reloaded(saved, prism::nodes::builtinOps(), {}, dir);
  EXPECT_FLOAT_EQ(prism::test::at(*reloaded.image("a"), "R", 5, 1), 0.01f * 13 * 7);
}

TEST(ViewToken, MatchesOnlyTheWholeToken) {
  const std::string t = prism::view::newToken();
  EXPECT_EQ(t.size(), 32u);
  EXPECT_EQ(t.find_first_not_of("0123456789abcdef"), std::string::npos);
  EXPECT_NE(t, prism::view::newToken());
  EXPECT_TRUE(prism::view::tokenMatches(t, t));
  EXPECT_FALSE(prism::view::tokenMatches(t, t.substr(0, 31)));
  EXPECT_FALSE(prism::view::tokenMatches(t, t + "0"));
  EXPECT_FALSE(prism::view::tokenMatches(t, ""));
  EXPECT_FALSE(prism::view::tokenMatches("", ""));
  std::string flipped = t;
  flipped[31] = flipped[31] == '0' ? '1' : '0';
  EXPECT_FALSE(prism::view::tokenMatches(t, flipped));
}

TEST(ViewServer, EveryRequestNeedsTheToken) {
  const std::string dir = scratchDir();
  prism::view::Session s(makeGraph(dir), prism::nodes::builtinOps(), {}, dir);
  prism::view::Server server(s, PRISM_VIEWER_WEB_DIR);
  const int port = server.bind(0);
  std::thread serving([&] { server.run(); });
  httplib::Client client("127.0.0.1", port);
  const std::string token = server.token();
  for (const char* path : {"/", "/app.js", "/api/graph", "/api/nodes", "/api/image?node=b", "/api/probe?node=b&x=0&y=0"}) {
    auto res = client.Get(path);
    ASSERT_TRUE(res) << path;
    EXPECT_EQ(res->status, 403) << path;
  }
  EXPECT_EQ(client.Post("/api/param", R"({"node": "a", "param": "gain", "value": 9})", "application/json")->status, 403);
  EXPECT_EQ(s.document()["nodes"]["a"]["gain"], 2);  // refused before anything changed
  EXPECT_EQ(client.Get(("/api/graph?token=" + token.substr(1)).c_str())->status, 403);
  EXPECT_EQ(client.Get(("/api/graph?token=" + token).c_str())->status, 200);
  EXPECT_EQ(client.Get("/api/graph", {{"X-Prism-Token", token}})->status, 200);
  auto image = client.Get(("/api/image?node=b&token=" + token).c_str());
  ASSERT_EQ(image->status, 200);
  EXPECT_EQ(image->body.size(), 8u * 4u * 4u);
  EXPECT_EQ(client.Get(("/api/image?node=b&gamma=0&token=" + token).c_str())->status, 400);
  server.stop();
  serving.join();
}

TEST(ViewDisplay, PngRoundTripsThroughOpenImageIO) {
  // The PNG transport is written by hand on libdeflate; OpenImageIO must read back its pixels.
  prism::view::Picture p;
  p.width = 5;
  p.height = 3;
  for (int i = 0; i < 15; ++i) p.rgba.insert(p.rgba.end(), {uint8_t(i * 17), uint8_t(255 - i), uint8_t(i * 3), 255});
  const std::string file = scratchDir() + "/p.png";
  const auto png = prism::view::encodePng(p);
  writeText(file, std::string(png.begin(), png.end()));
  const prism::Image back = prism::readImage(file);
  ASSERT_EQ(back.width(), 5);
  for (int i = 0; i < 15; ++i) {
    EXPECT_NEAR(prism::test::at(back, "R", i % 5, i / 5), float(i * 17) / 255.0f, 1e-6) << i;
    EXPECT_NEAR(prism::test::at(back, "G", i % 5, i / 5), float(255 - i) / 255.0f, 1e-6) << i;
  }
}

TEST(ViewDisplay, ThresholdsGiveTheBytesOfTheTransformItself) {
  // Every float class a picture may hold: tiny, negative, over 1, huge, the infinities and NaN,
  // and a dense ramp where the 8-bit levels change.
  std::vector<float> v = {0.0f, -0.0f, 1e-30f, -1e-30f, -2.0f, 0.0031308f, 0.5f, 1.0f, 1.0000001f, 7.5f, 3e38f,
                          HUGE_VALF, -HUGE_VALF, std::numeric_limits<float>::quiet_NaN()};
  for (int i = 0; i < 20000; ++i) v.push_back(-0.1f + 1.3f * float(i) / 19999.0f);
  prism::Image image(int(v.size()), 1);
  std::vector<float> g(v.rbegin(), v.rend()), b(v.size(), 0.18f);
  image.addChannel("R", v);
  image.addChannel("G", g);
  image.addChannel("B", b);
  for (float exposure : {0.0f, 1.5f, -3.0f})
    for (float gamma : {1.0f, 2.2f}) {
      prism::view::DisplayOptions o;
      o.exposure = exposure;
      o.gamma = gamma;
      for (const std::string view : {"", "Raw"}) {
        o.displayView.view = view;
        EXPECT_TRUE(prism::view::usesThresholds(o)) << "the shipped config's sRGB and Raw views are per channel";
        const auto fast = prism::view::renderPicture(image, o), exact = prism::view::renderPictureExactly(image, o);
        ASSERT_EQ(fast.rgba.size(), exact.rgba.size());
        size_t differ = 0;
        for (size_t i = 0; i < fast.rgba.size(); ++i) differ += fast.rgba[i] != exact.rgba[i];
        EXPECT_EQ(differ, 0u) << "exposure " << exposure << " gamma " << gamma << " view '" << view << "'";
      }
    }
}

// A look of the config (a CDL slope of 2 in the linear space) is applied before the display's
// transform: the picture of x through it is the picture of 2x without it, by the threshold path
// and pixel by pixel; an unknown look is refused with the config's list.
TEST(ViewDisplay, ALookOfTheConfigIsAppliedBeforeTheDisplay) {
  const std::string dir = scratchDir();
  std::ifstream shipped(prism::test::sourcePath("data/ocio/config.ocio"));
  std::stringstream config;
  config << shipped.rdbuf()
         << "\nlooks:\n  - !<Look>\n    name: twice\n    process_space: linear\n"
            "    transform: !<CDLTransform> {slope: [2, 2, 2]}\n";
  writeText(dir + "/config.ocio", config.str());
  setenv("OCIO", (dir + "/config.ocio").c_str(), 1);  // this test's process alone (ctest runs each apart)
  std::vector<float> v, doubled;
  for (int i = 0; i < 4096; ++i) v.push_back(-0.05f + 0.6f * float(i) / 4095.0f);
  for (float x : v) doubled.push_back(2.0f * x);
  prism::Image image(int(v.size()), 1), twice(int(v.size()), 1);
  for (const char* c : {"R", "G", "B"}) {
    image.addChannel(c, v);
    twice.addChannel(c, doubled);
  }
  prism::view::DisplayOptions withLook, without;
  withLook.displayView.look = "twice";
  const auto looked = prism::view::renderPicture(image, withLook), exact = prism::view::renderPictureExactly(image, withLook);
  const auto reference = prism::view::renderPicture(twice, without), plain = prism::view::renderPicture(image, without);
  ASSERT_EQ(looked.rgba.size(), reference.rgba.size());
  size_t differ = 0, differExact = 0, changed = 0;
  for (size_t i = 0; i < looked.rgba.size(); ++i) {
    differ += std::abs(int(looked.rgba[i]) - int(reference.rgba[i])) > 1;
    differExact += std::abs(int(exact.rgba[i]) - int(reference.rgba[i])) > 1;
    changed += looked.rgba[i] != plain.rgba[i];
  }
  EXPECT_EQ(differ, 0u);
  EXPECT_EQ(differExact, 0u);
  EXPECT_GT(changed, looked.rgba.size() / 2) << "the look changed the picture";
  prism::view::DisplayOptions unknown;
  unknown.displayView.look = "thrice";
  const std::string e = errorOf([&] { prism::view::renderPicture(image, unknown); });
  EXPECT_NE(e.find("thrice"), std::string::npos) << e;
  EXPECT_NE(e.find("twice"), std::string::npos) << e;
}

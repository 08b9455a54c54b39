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

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>
#include <algorithm>
#include <array>
#include <set>
#include <chrono>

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

// How far a proxy's R G B lie from the full result sampled to its frame: RMSE and the sampled
// mean, and (given the picture before an edit, sampled) the edit's own mean change.
struct ProxyGap {
  double rmse = 0, mean = 0, moving = 0;
};
ProxyGap proxyGap(const prism::Image& proxy, const prism::Image& sampled, const prism::Image* before = nullptr) {
  double se = 0, sum = 0, moving = 0;
  const int w = sampled.width(), h = sampled.height();
  for (const char* c : {"R", "G", "B"})
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        const double d = prism::test::at(proxy, c, x, y) - prism::test::at(sampled, c, x, y);
        se += d * d;
        sum += prism::test::at(sampled, c, x, y);
        if (before) moving += std::abs(prism::test::at(sampled, c, x, y) - prism::test::at(*before, c, x, y));
      }
  const double n = 3.0 * w * h;
  return {std::sqrt(se / n), sum / n, moving / n};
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
  const auto before = prism::view::sampleFrame(*s.image("passes", beauty), frame);
  const ProxyGap gap = proxyGap(*proxy, sampled, &before);
  std::printf("[ figure ] relight proxy 40x30 of 80x60: RMSE %.5f against the sampled full result (mean %.4f, "
              "the edit's own mean change %.4f)\n", gap.rmse, gap.mean, gap.moving);
  EXPECT_GT(gap.moving, 0.01);           // the edit changed the picture...
  EXPECT_LT(gap.rmse, 0.05 * gap.mean);  // ...and the proxy follows it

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

// A drag's preview of a relight that marches shadows and gathers a bounce computes at the size
// drawn (Op::previewsAtAnyFrame): it marches over the proxy's pixels, with the last full bounce
// sampled to them, so it is near the full-size preview sampled, not equal to it (that one is
// what a node computed in full and sampled gives, exactly). The planes it keeps are the proxy
// frame's apart from the full frame's: the full picture after it is a fresh session's.
TEST(ViewProxy, ARelightsDragPreviewWithShadowsAndBounceComputesAtTheSizeDrawn) {
  const std::string dir = scratchDir();
  const std::vector<std::string> sets = {"passes.width=80", "passes.height=60", "passes.spp=1", "relit_sss.bounce=true"};
  prism::view::Session s(prism::test::sourcePath("graphs/relight.json"), prism::nodes::builtinOps(), sets, dir);
  const std::vector<std::string> beauty = {"R", "G", "B", "A"};
  s.image("relit_sss", beauty);  // the whole recipe once: its bounce is the one a preview shows
  nlohmann::json moved = s.document()["nodes"]["relit_sss"]["lights"];
  moved[0]["from"] = {1, 4, 5};
  s.setParam("relit_sss", "lights", moved);
  const int computedInFull = count(s, "relit_sss");
  const prism::view::Frame frame{40, 30};
  const auto proxy = s.image("relit_sss", beauty, frame, /*preview=*/true);
  EXPECT_EQ(count(s, "relit_sss"), computedInFull);  // nothing at full size for it
  EXPECT_EQ(s.proxyCounters("relit_sss")["preview_bounce_kept"], 1.0);  // a preview: the last bounce, sampled
  ASSERT_EQ(proxy->width(), 40);
  ASSERT_EQ(proxy->height(), 30);
  const prism::Image sampled = prism::view::sampleFrame(*s.image("relit_sss", beauty, std::nullopt, true), frame);
  const auto before = prism::view::sampleFrame(*s.image("passes", beauty), frame);
  const ProxyGap gap = proxyGap(*proxy, sampled, &before);
  std::printf("[ figure ] shadowed, bounced relight's preview at 40x30 of 80x60: RMSE %.5f against the full-size "
              "preview sampled (mean %.4f, the edit's own mean change %.4f)\n", gap.rmse, gap.mean, gap.moving);
  EXPECT_GT(gap.moving, 0.01);           // the edit changed the picture...
  EXPECT_GT(gap.rmse, 0.0);              // ...the preview was computed at 40x30, not sampled...
  EXPECT_LT(gap.rmse, 0.06 * gap.mean);  // ...and follows the full-size one

  // The whole recipe after the proxy's preview is what a session that never drew one computes.
  prism::view::Session fresh(prism::test::sourcePath("graphs/relight.json"), prism::nodes::builtinOps(), sets, dir);
  fresh.setParam("relit_sss", "lights", moved);
  const auto full = s.image("relit_sss", beauty);
  for (const char* c : {"R", "G", "B"}) expectSamePixels(*full, *fresh.image("relit_sss", beauty), c);
}

// The Cycles recipe dragged at half size: its preview at the proxy decodes the Cryptomatte, fits
// the ground plane and marches at the proxy's size, and what it keeps of them (keyed on the
// inputs' hashes, which the proxy shares with the full graph) must be the proxy's own planes, not
// the full frame's read at the proxy's indices: the preview follows the full-size one sampled, but
// for the contact shadows a proxy pixel is too coarse for.
TEST(ViewProxy, TheCyclesRecipesDragPreviewAtHalfSizeFollowsTheFullSizePreview) {
  const std::string dir = scratchDir();
  prism::view::Session s(prism::test::sourcePath("graphs/cycles_relight.json"), prism::nodes::builtinOps(), {}, dir);
  const std::vector<std::string> beauty = {"R", "G", "B"};
  const auto before = s.image("relit", beauty);
  nlohmann::json moved = s.document()["nodes"]["relit"]["lights"];
  moved[0]["blender"]["location"][0] = moved[0]["blender"]["location"][0].get<double>() + 0.5;
  s.setParam("relit", "lights", moved);
  const prism::view::Frame frame{before->width() / 2, before->height() / 2};
  const auto proxy = s.image("relit", beauty, frame, /*preview=*/true);
  const ProxyGap gap =
      proxyGap(*proxy, prism::view::sampleFrame(*s.image("relit", beauty, std::nullopt, true), frame));
  std::printf("[ figure ] the Cycles recipe's preview at %dx%d: RMSE %.5f against the full-size preview sampled "
              "(mean %.4f)\n", frame.width, frame.height, gap.rmse, gap.mean);
  EXPECT_GT(gap.rmse, 0.0);  // computed at the proxy, not sampled
  // Measured 0.14 of the mean, 0.78 of its square in 10 pixels: contact shadows under two proxy
  // pixels, which a march at that size starts past. The full frame's decode read at the proxy's
  // indices: 1.5.
  EXPECT_LT(gap.rmse, 0.2 * gap.mean);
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
  for (const char* path : {"/", "/api/graph", "/api/nodes", "/api/image?node=b", "/api/probe?node=b&x=0&y=0"}) {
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
  // The page's script and style hold nothing of the session and load without it.
  EXPECT_EQ(client.Get("/app.js")->status, 200);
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

namespace {

// A real server on loopback for one test, stopped at the end of its scope.
struct RunningServer {
  explicit RunningServer(prism::view::Session& s, std::chrono::milliseconds deadline = std::chrono::seconds(5))
      : server(s, PRISM_VIEWER_WEB_DIR, prism::view::newToken(), deadline), port(server.bind(0)) {
    serving = std::thread([this] { server.run(); });
  }
  ~RunningServer() {
    server.stop();
    serving.join();
  }
  std::string self() const { return "127.0.0.1:" + std::to_string(port); }
  prism::view::Server server;
  int port;
  std::thread serving;
};

const char* kEdit = R"({"node": "a", "param": "gain", "value": 9})";

}  // namespace

// Issue 32, case 1: a page of another local port could POST with the cookie, which a browser sends
// to every port of 127.0.0.1. A request that changes something needs the token in its header, and
// Host, Origin and Sec-Fetch-Site must be the page's own.
TEST(ViewServer, AChangeNeedsTheTokenInItsHeaderFromThePagesOwnOrigin) {
  const std::string dir = scratchDir();
  prism::view::Session s(makeGraph(dir), prism::nodes::builtinOps(), {}, dir);
  RunningServer r(s);
  httplib::Client client("127.0.0.1", r.port);
  const std::string token = r.server.token();
  const std::string cookie = "prism_token_" + std::to_string(r.port) + "=" + token;
  // What a no-cors form POST of another port can send: the cookie, the token nowhere else.
  EXPECT_EQ(client.Post("/api/param", {{"Cookie", cookie}}, kEdit, "text/plain")->status, 403);
  EXPECT_EQ(client.Post("/api/save", {{"Cookie", cookie}}, "{}", "text/plain")->status, 403);
  // A token in the query is not enough to change anything (it leaks through Referer and history).
  EXPECT_EQ(client.Post(("/api/param?token=" + token).c_str(), kEdit, "application/json")->status, 403);
  // The header, but from a page of another port, another site, or a rebound name.
  const httplib::Headers header = {{"X-Prism-Token", token}};
  auto with = [&](httplib::Headers h, const std::string& k, const std::string& v) {
    h.emplace(k, v);
    return h;
  };
  EXPECT_EQ(client.Post("/api/param", with(header, "Origin", "http://127.0.0.1:" + std::to_string(r.port + 1)), kEdit,
                        "application/json")->status, 403);
  EXPECT_EQ(client.Post("/api/param", with(header, "Origin", "null"), kEdit, "application/json")->status, 403);
  EXPECT_EQ(client.Post("/api/param", with(header, "Sec-Fetch-Site", "same-site"), kEdit, "application/json")->status, 403);
  EXPECT_EQ(client.Get(("/api/graph?token=" + token).c_str(), {{"Host", "rebound.example:" + std::to_string(r.port)}})->status,
            403);
  EXPECT_EQ(client.Post("/api/param", with(header, "Host", "rebound.example:" + std::to_string(r.port)), kEdit,
                        "application/json")->status, 403);
  EXPECT_EQ(s.document()["nodes"]["a"]["gain"], 2);  // nothing above changed it
  // The page's own request: the header, its own origin.
  auto ok = client.Post("/api/param", with(with(header, "Origin", "http://" + r.self()), "Sec-Fetch-Site", "same-origin"),
                        kEdit, "application/json");
  ASSERT_EQ(ok->status, 200) << ok->body;
  EXPECT_EQ(s.document()["nodes"]["a"]["gain"], 9);
  EXPECT_EQ(ok->get_header_value("Set-Cookie"), "");  // the server hands out no token to be sent back
  EXPECT_NE(ok->get_header_value("Content-Security-Policy").find("script-src 'self'"), std::string::npos);
}

// Issue 32, case 4: eight connections trickling a byte a second held every worker thread. 32 of
// them now leave the page served at once, and each is cut at the deadline for a first request
// (2 s here; 5 s in prism view).
TEST(ViewServer, SlowConnectionsWithoutTheTokenNeitherLockThePageOutNorStay) {
  const std::string dir = scratchDir();
  prism::view::Session s(makeGraph(dir), prism::nodes::builtinOps(), {}, dir);
  RunningServer r(s, std::chrono::seconds(2));
  std::vector<int> slow;
  for (int i = 0; i < 32; ++i) {
    const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(uint16_t(r.port));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    ASSERT_EQ(::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
    slow.push_back(fd);
  }
  const std::string trickle = "GET /api/graph HTTP/1.1\r\nHost: " + r.self() + "\r\nX-Padding: ";
  const auto start = std::chrono::steady_clock::now();
  std::vector<bool> closed(slow.size(), false);
  double authorisedMs = -1, lastClosedS = 0;
  for (size_t k = 0; k < 10 && std::count(closed.begin(), closed.end(), false) > 0; ++k) {
    for (size_t i = 0; i < slow.size(); ++i) {
      if (closed[i]) continue;
      // A peer's close shows as a failed send (EPIPE) or an end of stream on read.
      const char c = trickle[std::min(k, trickle.size() - 1)];
      char buf[64];
      const bool ended = ::send(slow[i], &c, 1, MSG_NOSIGNAL) < 0 || ::recv(slow[i], buf, sizeof buf, MSG_DONTWAIT) == 0;
      if (ended) {
        closed[i] = true;
        lastClosedS = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      }
    }
    if (k == 2) {
      // With all 32 trickling: the page's request is answered at once.
      httplib::Client client("127.0.0.1", r.port);
      const auto t0 = std::chrono::steady_clock::now();
      auto res = client.Get("/api/graph", {{"X-Prism-Token", r.server.token()}});
      authorisedMs = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      ASSERT_TRUE(res);
      EXPECT_EQ(res->status, 200);
    }
    std::this_thread::sleep_for(std::chrono::seconds(1));
  }
  for (int fd : slow) ::close(fd);
  std::printf("the page's request answered in %.1f ms; the last slow connection closed at %.1f s\n", authorisedMs, lastClosedS);
  // Measured 1-3 ms on an idle machine; a second allows for a loaded CI machine, still far from
  // the 20 s time-out it was.
  EXPECT_LT(authorisedMs, 1000);
  EXPECT_EQ(std::count(closed.begin(), closed.end(), true), 32) << "connections left open after 10 s";
  // The deadline is 2 s from when the guard saw the connection (within 0.25 s of its accept); the
  // trickle notices the close at its next byte, a second later at most.
  EXPECT_GE(lastClosedS, 1.5);
  EXPECT_LE(lastClosedS, 4.5);
}

// The deadline is for a connection's first request with the token: one whose request carried it is
// the user's, and is not cut while its answer computes for longer than the deadline.
TEST(ViewServer, ARequestWithTheTokenIsNotCutWhileItComputes) {
  const std::string dir = scratchDir();
  writeText(dir + "/slow.json", nlohmann::json{{"prism_graph", 1},
                                               {"nodes",
                                                {{"r", {{"op", "render"},
                                                        {"scene", prism::test::sourcePath("graphs/scenes/lecture.json")},
                                                        {"width", 320}, {"height", 240}, {"spp", 128}}}}}}
                                    .dump());
  prism::view::Session s(dir + "/slow.json", prism::nodes::builtinOps(), {}, dir);
  RunningServer r(s, std::chrono::milliseconds(300));
  httplib::Client client("127.0.0.1", r.port);
  client.set_read_timeout(120, 0);
  const auto t0 = std::chrono::steady_clock::now();
  auto res = client.Get("/api/image?node=r", {{"X-Prism-Token", r.server.token()}});
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_TRUE(res) << "the connection was cut after " << seconds << " s";
  EXPECT_EQ(res->status, 200);
  EXPECT_EQ(res->body.size(), 320u * 240u * 4u);
  // The render must outlast the latest an untrusted connection is cut, the deadline plus two of
  // the guard's 0.25 s scans, for the test to mean anything (measured 1.3-2.6 s).
  EXPECT_GT(seconds, 0.8);
}

// Issue 32, case 5: a body nested a million deep crashed the server; it is refused with the graph
// loader's depth limit and the server goes on.
TEST(ViewServer, DeeplyNestedJsonIsRefusedAndTheServerGoesOn) {
  const std::string dir = scratchDir();
  prism::view::Session s(makeGraph(dir), prism::nodes::builtinOps(), {}, dir);
  RunningServer r(s);
  httplib::Client client("127.0.0.1", r.port);
  const httplib::Headers header = {{"X-Prism-Token", r.server.token()}};
  const std::string deep = std::string(1000000, '[') + std::string(1000000, ']');
  auto res = client.Post("/api/param", header, deep, "application/json");
  ASSERT_TRUE(res);
  EXPECT_EQ(res->status, 400);
  EXPECT_NE(res->body.find("nested at most"), std::string::npos) << res->body.substr(0, 300);
  const std::string deepValue = R"({"node": "a", "param": "gain", "value": )" + std::string(100000, '[') + std::string(100000, ']') + "}";
  res = client.Post("/api/param", header, deepValue, "application/json");
  ASSERT_TRUE(res);
  EXPECT_EQ(res->status, 400);
  res = client.Post("/api/save", header, deep, "application/json");
  ASSERT_TRUE(res);
  EXPECT_EQ(res->status, 400);
  EXPECT_EQ(client.Get("/api/graph", header)->status, 200);
}

// Issue 32, case 11: x = 1e10 answered pixel -2147483648 and x = -0.5 pixel 0.
TEST(ViewServer, AProbeTakesWholePixelsInsideTheFrame) {
  const std::string dir = scratchDir();
  prism::view::Session s(makeGraph(dir), prism::nodes::builtinOps(), {}, dir);
  RunningServer r(s);
  httplib::Client client("127.0.0.1", r.port);
  const httplib::Headers header = {{"X-Prism-Token", r.server.token()}};
  for (const char* xy : {"x=1e10&y=0", "x=-0.5&y=0", "x=0.5&y=0", "x=8&y=0", "x=0&y=4", "x=-1&y=0", "x=nan&y=0"}) {
    auto res = client.Get(("/api/probe?node=b&" + std::string(xy)).c_str(), header);
    ASSERT_TRUE(res) << xy;
    EXPECT_EQ(res->status, 400) << xy << ": " << res->body;
    EXPECT_NE(res->body.find("expected"), std::string::npos) << xy << ": " << res->body;
  }
  auto res = client.Get("/api/probe?node=b&x=7&y=3", header);
  ASSERT_EQ(res->status, 200) << res->body;
  // b = plate * 2 + 0.5, and plate's R at (7, 3) is 0.01 * 31.
  EXPECT_FLOAT_EQ(float(nlohmann::json::parse(res->body)["values"]["R"].get<double>()), 0.01f * 31 * 2 + 0.5f);
}

// Issue 32, case 13: a save wrote through a symbolic link and made missing folders.
TEST(ViewSession, SaveFollowsNoLinkMakesNoFolderAndWritesJsonOnly) {
  const std::string dir = scratchDir();
  prism::view::Session s(makeGraph(dir), prism::nodes::builtinOps(), {}, dir);
  writeText(dir + "/victim.txt", "keep me\n");
  fs::create_symlink(dir + "/victim.txt", dir + "/link.json");
  EXPECT_NE(errorOf([&] { s.save(dir + "/link.json"); }).find("is a symbolic link"), std::string::npos);
  EXPECT_EQ(prism::test::readText(dir + "/victim.txt"), "keep me\n");
  EXPECT_NE(errorOf([&] { s.save(dir + "/new/folder/g.json"); }).find("does not exist"), std::string::npos);
  EXPECT_FALSE(fs::exists(dir + "/new"));
  EXPECT_NE(errorOf([&] { s.save(dir + "/fake_bashrc"); }).find("saved as a .json file"), std::string::npos);
  EXPECT_FALSE(fs::exists(dir + "/fake_bashrc"));
  fs::create_directories(dir + "/folder.json");
  EXPECT_NE(errorOf([&] { s.save(dir + "/folder.json"); }).find("not a regular file"), std::string::npos);
  EXPECT_EQ(errorOf([&] { s.save(dir + "/fresh.json"); }), "(no error)");
  EXPECT_TRUE(fs::is_regular_file(dir + "/fresh.json"));
}

// Issue 32, case 2: a layer name (from an EXR's channels) and the graph's file name went into DOT
// unescaped, so a channel could add a node with a javascript: URL that the viewer's SVG linked.
TEST(ViewGraph, NamesFromFilesStayInsideTheirDotStrings) {
  const std::string dir = scratchDir();
  const std::string layer = R"(x"]; "s" [URL="javascript:document.title='XSS '+location.search"]; "zz" [label="y)";
  prism::Image plate(2, 2);
  plate.addChannel(layer + ".R", std::vector<float>(4, 0.5f));
  prism::writeExr(plate, dir + "/plate.exr");
  const std::string graph = dir + "/a\"b\\\\n.json";
  writeText(graph, nlohmann::json{{"prism_graph", 1},
                                  {"nodes",
                                   {{"plate", {{"op", "read"}, {"file", "plate.exr"}}},
                                    {"g", {{"op", "grade"}, {"input", "plate." + layer}, {"gain", 2}}}}}}
                       .dump());
  const auto shown = prism::test::runPrism("graph '" + graph + "' --dot", 60);
  ASSERT_EQ(shown.status, 0) << shown.output;
  writeText(dir + "/g.dot", shown.output);
  // Graphviz reads it as two nodes and one edge, with no attribute but those prism writes.
  ASSERT_EQ(std::system(("dot -Tsvg " + dir + "/g.dot -o " + dir + "/g.svg 2> " + dir + "/dot.log").c_str()), 0)
      << prism::test::readText(dir + "/dot.log");
  const std::string svg = prism::test::readText(dir + "/g.svg");
  size_t nodes = 0;
  for (size_t at = 0; (at = svg.find("class=\"node\"", at)) != std::string::npos; ++at) ++nodes;
  EXPECT_EQ(nodes, 2u) << svg;
  EXPECT_EQ(svg.find("<a "), std::string::npos) << svg;
  EXPECT_EQ(svg.find("href"), std::string::npos) << svg;
  // The name is shown whole, as the edge's label.
  EXPECT_NE(svg.find("javascript:document.title"), std::string::npos) << svg;
  // The session's drawing is the same text.
  prism::view::Session s(graph, prism::nodes::builtinOps(), {}, dir);
  EXPECT_EQ(s.dot(), shown.output);
}

// Issue 29, item 7: false colour spanned the whole finite range, so Cycles' depth (6 to 1e10 where
// the sky is) showed flat. The ramp spans the 1st to 99th percentile unless a range is given.
TEST(ViewDisplay, FalseColourSpansThePercentilesOrTheRangeGiven) {
  const int n = 1000;
  std::vector<float> depth(n);
  for (int i = 0; i < n; ++i) depth[size_t(i)] = 6.0f + 14.0f * float(i) / float(n - 1);
  for (int i = 0; i < n; i += 50) depth[size_t(i)] = 1e10f;  // 2% sky
  prism::Image image(n, 1);
  image.addChannel("depth.Z", depth);
  prism::view::DisplayOptions o;
  o.layer = "depth";
  const auto automatic = prism::view::renderPicture(image, o);
  EXPECT_EQ(automatic.mode, "false");
  // The 1st and 99th percentiles of the depths 6..20, the sky's 1e10 (2% of the pixels) left out.
  EXPECT_NEAR(automatic.low, 6.0 + 14.0 * 0.01, 0.05);
  EXPECT_NEAR(automatic.high, 6.0 + 14.0 * 0.99, 0.05);
  // Pixels across the depths get distinct colours, as they did not with the sky in the range.
  std::set<std::array<uint8_t, 3>> colours;
  for (int i = 1; i < n; i += 50) colours.insert({automatic.rgba[size_t(i) * 4], automatic.rgba[size_t(i) * 4 + 1],
                                                  automatic.rgba[size_t(i) * 4 + 2]});
  EXPECT_GE(colours.size(), 15u);
  o.low = 10;
  o.high = 12;
  const auto given = prism::view::renderPicture(image, o);
  EXPECT_EQ(given.low, 10);
  EXPECT_EQ(given.high, 12);
  // Below the range: the ramp's first colour; above: its last.
  EXPECT_EQ(given.rgba[1 * 4 + 2], given.rgba[2 * 4 + 2]);
  const auto& top = given.rgba;
  EXPECT_EQ(top[size_t(n - 2) * 4], top[size_t(n - 3) * 4]);
}

// Issue 29, item 9: a warning printed on every evaluation (a relight's "pixels left unlit" on every
// move of a drag) is printed once: an edit that leaves it word for word the same prints nothing.
TEST(ViewSession, AWarningRepeatedWordForWordIsPrintedOnce) {
  const std::string dir = scratchDir();
  writeText(dir + "/g.json", nlohmann::json{{"prism_graph", 1},
                                            {"nodes",
                                             {{"r", {{"op", "render"},
                                                     {"scene", prism::test::sourcePath("graphs/scenes/lecture.json")},
                                                     {"width", 16}, {"height", 12}, {"spp", 1}}},
                                              {"dof", {{"op", "zdefocus"}, {"image", "r.beauty"}, {"depth", "r.depth"},
                                                       {"aperture", 0}}}}}}
                                 .dump());
  prism::view::Session s(dir + "/g.json", prism::nodes::builtinOps(), {}, dir);
  testing::internal::CaptureStderr();
  s.image("dof");
  s.setParam("dof", "max_radius", 20);
  s.image("dof");
  s.setParam("dof", "max_radius", 24);
  s.image("dof");
  const std::string err = testing::internal::GetCapturedStderr();
  size_t count = 0;
  for (size_t at = 0; (at = err.find("the lens has no aperture", at)) != std::string::npos; ++at) ++count;
  EXPECT_EQ(s.computeCounts().at("dof"), 3);  // evaluated three times
  EXPECT_EQ(count, 1u) << err;
}

// A hover's probe with the page's layer computes that layer and reads what the session holds
// besides; it does not compute every channel of the node (a relight's every light's passes, 3 s
// at 1080p, before a drag's first edit could run). Without `layer`, every channel, as before.
TEST(ViewServer, AProbeOfALayerComputesThatLayerAndReadsWhatIsHeld) {
  const std::string dir = scratchDir();
  prism::Image passes(4, 2);
  for (const char* c : {"diffuse.R", "diffuse.G", "diffuse.B", "specular.R", "specular.G", "specular.B"})
    passes.addChannel(c, std::vector<float>(8, 0.25f));
  prism::writeExr(passes, dir + "/passes.exr");
  writeText(dir + "/graph.json", R"({"prism_graph": 1, "nodes": {
    "passes": {"op": "read", "file": "passes.exr"},
    "lit": {"op": "grade", "input": "passes", "gain": 2}}})");
  prism::view::Session s(dir + "/graph.json", prism::nodes::builtinOps(), {}, dir);
  RunningServer r(s);
  httplib::Client client("127.0.0.1", r.port);
  const httplib::Headers header = {{"X-Prism-Token", r.server.token()}};
  auto channelsOf = [&](const std::string& query) {
    auto res = client.Get(("/api/probe?node=lit&x=1&y=1" + query).c_str(), header);
    EXPECT_EQ(res->status, 200) << res->body;
    const auto j = nlohmann::json::parse(res->body);
    EXPECT_EQ(j["values"].begin()->get<double>(), 0.5);
    return j["channels"].get<std::vector<std::string>>();
  };
  EXPECT_EQ(channelsOf("&layer=diffuse"), (std::vector<std::string>{"diffuse.R", "diffuse.G", "diffuse.B"}));
  EXPECT_EQ(s.heldChannels("lit"), (std::vector<std::string>{"diffuse.R", "diffuse.G", "diffuse.B"}));
  // The specular layer shown once: held from then on, so the diffuse probe reads it too.
  s.image("lit", s.layerChannels("lit", "specular"));
  EXPECT_EQ(channelsOf("&layer=diffuse").size(), 6u);
  EXPECT_EQ(channelsOf("").size(), 6u);
}

// prism view's undo and redo (issue 29, item 1): the session keeps the history, so every page of a
// server walks one; a drag is one step; undo brings back the document and the picture of before.
#include "core/error.h"
#include "core/image_io.h"
#include "nodes/nodes.h"
#include "tests/support.h"
#include "viewer/server.h"
#include "viewer/session.h"

#include <gtest/gtest.h>
#include <httplib.h>

#include <thread>

using prism::test::errorOf;
using prism::test::scratchDir;
using prism::test::writeText;

namespace {

// plate -> a (a grade whose gain the tests edit).
std::string makeGraph(const std::string& dir) {
  prism::Image plate(4, 2);
  plate.addChannel("R", std::vector<float>{0.1f, 0.2f, 0.3f, 0.4f, 0.5f, 0.6f, 0.7f, 0.8f});
  prism::writeExr(plate, dir + "/plate.exr");
  writeText(dir + "/graph.json", R"({"prism_graph": 1, "nodes": {
    "plate": {"op": "read", "file": "plate.exr"},
    "a": {"op": "grade", "input": "plate", "gain": 2}}})");
  return dir + "/graph.json";
}

nlohmann::json gainOf(const prism::view::Session& s) { return s.document()["nodes"]["a"].value("gain", nlohmann::json()); }

void expectSamePixels(const prism::Image& a, const prism::Image& b) {
  ASSERT_EQ(a.width(), b.width());
  ASSERT_EQ(a.height(), b.height());
  ASSERT_EQ(a.channelNames(), b.channelNames());
  for (const auto& c : a.channels()) {
    const auto& pa = *c.data;
    const auto& pb = *b.channel(c.name).data;
    size_t differ = 0;
    for (size_t i = 0; i < pa.size(); ++i) differ += pa[i] != pb[i];
    EXPECT_EQ(differ, 0u) << c.name << ": pixels that differ";
  }
}

bool samePixels(const prism::Image& a, const prism::Image& b, const char* channel) {
  return *a.channel(channel).data == *b.channel(channel).data;
}

const std::vector<std::string> kBeauty = {"R", "G", "B", "A"};

}  // namespace

// On a relight (its geometry kept across edits by the op), undo must not keep the moved light's
// picture: it brings back the document and the very pixels of before, and redo those of after.
TEST(ViewHistory, UndoReturnsTheDocumentAndThePictureOfBeforeAndRedoThoseOfAfter) {
  const std::string dir = scratchDir();
  prism::view::Session s(prism::test::sourcePath("graphs/relight.json"), prism::nodes::builtinOps(),
                         {"passes.width=80", "passes.height=60", "passes.spp=1"}, dir);
  const nlohmann::json before = s.document();
  const prism::Image pictureBefore = *s.image("relit", kBeauty);
  nlohmann::json lights = before["nodes"]["relit"]["lights"];
  lights[0]["from"] = {1, 4, 5};
  lights[0]["color"] = {1, 0.5, 0.25};
  s.setParam("relit", "lights", lights);
  const nlohmann::json after = s.document();
  const prism::Image pictureAfter = *s.image("relit", kBeauty);
  ASSERT_FALSE(samePixels(pictureBefore, pictureAfter, "R")) << "the edit changed the picture";

  s.undo();
  EXPECT_EQ(s.document(), before);
  expectSamePixels(*s.image("relit", kBeauty), pictureBefore);
  s.redo();
  EXPECT_EQ(s.document(), after);
  expectSamePixels(*s.image("relit", kBeauty), pictureAfter);
  s.undo();
  expectSamePixels(*s.image("relit", kBeauty), pictureBefore);
  EXPECT_EQ(errorOf([&] { s.undo(); }).find("nothing to undo") != std::string::npos, true);
}

TEST(ViewHistory, ANewEditAfterUndoDropsTheRedoBranch) {
  const std::string dir = scratchDir();
  prism::view::Session s(makeGraph(dir), prism::nodes::builtinOps(), {}, dir);
  s.setParam("a", "gain", 3);
  s.setParam("a", "gain", 4);
  s.undo();
  EXPECT_EQ(gainOf(s), 3);
  EXPECT_EQ(s.historyState()["redo"], 1);
  s.setParam("a", "offset", 0.5);
  EXPECT_EQ(s.historyState()["redo"], 0);
  const std::string e = errorOf([&] { s.redo(); });
  EXPECT_NE(e.find("nothing to redo"), std::string::npos) << e;
  EXPECT_EQ(gainOf(s), 3);  // the failed redo changed nothing
  s.undo();
  EXPECT_EQ(gainOf(s), 3);
  EXPECT_FALSE(s.document()["nodes"]["a"].contains("offset"));
  s.undo();
  EXPECT_EQ(gainOf(s), 2);
  EXPECT_FLOAT_EQ(prism::test::at(*s.image("a"), "R", 1, 0), 0.4f);
}

TEST(ViewHistory, AFailedEditMakesNoStepAndTheSameValueAgainNone) {
  const std::string dir = scratchDir();
  prism::view::Session s(makeGraph(dir), prism::nodes::builtinOps(), {}, dir);
  s.setParam("a", "gain", 3);
  const uint64_t version = s.version();
  const std::string e = errorOf([&] { s.setParam("a", "gamma", -1); });
  EXPECT_NE(e.find("gamma"), std::string::npos) << e;
  EXPECT_THROW(s.setParam("nope", "gain", 1), prism::Error);
  s.setParam("a", "gain", 3);  // what it is already
  EXPECT_EQ(s.version(), version);
  EXPECT_EQ(s.historyState()["undo"], 1);
  s.undo();
  EXPECT_EQ(gainOf(s), 2);
  EXPECT_THROW(s.undo(), prism::Error);
}

// A drag's moves share a step id: one undo takes back all of them. A move that arrives after a
// later one of its drag (two sockets) is not applied. The same id after another edit is a new step.
TEST(ViewHistory, ADragIsOneStepAndALateMoveIsNotApplied) {
  const std::string dir = scratchDir();
  prism::view::Session s(makeGraph(dir), prism::nodes::builtinOps(), {}, dir);
  for (int k = 0; k < 5; ++k) EXPECT_TRUE(s.setParam("a", "gain", 3 + k, {"drag-1", k}));
  EXPECT_FALSE(s.setParam("a", "gain", 100, {"drag-1", 2}));
  EXPECT_EQ(gainOf(s), 7);
  EXPECT_EQ(s.historyState()["undo"], 1);
  EXPECT_EQ(s.historyState()["undo_label"], "a.gain");
  s.undo();
  EXPECT_EQ(gainOf(s), 2);
  s.redo();
  EXPECT_EQ(gainOf(s), 7);

  s.setParam("a", "gain", 8, {"drag-2", 0});
  s.setParam("a", "offset", 0.25);
  s.setParam("a", "gain", 9, {"drag-2", 1});  // not joined across the offset's step
  EXPECT_EQ(s.historyState()["undo"], 4);
  s.undo();
  EXPECT_EQ(gainOf(s), 8);
  // A move of the drag after the undo is a step of its own, not part of the one undone.
  s.setParam("a", "gain", 10, {"drag-2", 2});
  s.undo();
  EXPECT_EQ(gainOf(s), 8);
  EXPECT_EQ(s.document()["nodes"]["a"]["offset"], 0.25);
}

TEST(ViewHistory, KeepsTheLatestStepsUpToItsLimit) {
  const std::string dir = scratchDir();
  prism::view::Session s(makeGraph(dir), prism::nodes::builtinOps(), {}, dir);
  const int edits = int(prism::view::History::kMaxSteps) + 20;
  for (int k = 1; k <= edits; ++k) s.setParam("a", "gain", 2 + k);
  for (size_t k = 0; k < prism::view::History::kMaxSteps; ++k) s.undo();
  EXPECT_EQ(gainOf(s), 2 + 20);
  EXPECT_THROW(s.undo(), prism::Error);
}

TEST(ViewHistory, UnsavedFollowsEditsUndoAndSave) {
  const std::string dir = scratchDir();
  prism::view::Session s(makeGraph(dir), prism::nodes::builtinOps(), {}, dir);
  EXPECT_FALSE(s.unsaved());
  s.setParam("a", "gain", 3);
  EXPECT_TRUE(s.unsaved());
  s.undo();
  EXPECT_FALSE(s.unsaved()) << "back to the file's document";
  s.redo();
  EXPECT_TRUE(s.unsaved());
  s.save();
  EXPECT_FALSE(s.unsaved());
  EXPECT_FALSE(s.historyState()["unsaved"].get<bool>());
  s.undo();
  EXPECT_TRUE(s.unsaved()) << "the file holds gain 3 now";
}

// /api/undo and /api/redo change the graph, so they are guarded as /api/param is: the token in
// the X-Prism-Token header, never the query.
TEST(ViewServer, UndoAndRedoNeedTheTokenInTheirHeaderAndAnswerTheHistory) {
  const std::string dir = scratchDir();
  prism::view::Session s(makeGraph(dir), prism::nodes::builtinOps(), {}, dir);
  prism::view::Server server(s, PRISM_VIEWER_WEB_DIR);
  const int port = server.bind(0);
  std::thread serving([&] { server.run(); });
  httplib::Client client("127.0.0.1", port);
  const httplib::Headers header = {{"X-Prism-Token", server.token()}};
  const char* edit = R"({"node": "a", "param": "gain", "value": 5, "step": "drag-7", "seq": 0})";
  auto r = client.Post("/api/param", header, edit, "application/json");
  ASSERT_EQ(r->status, 200) << r->body;
  EXPECT_EQ(nlohmann::json::parse(r->body)["history"]["undo"], 1);
  EXPECT_TRUE(nlohmann::json::parse(r->body)["history"]["unsaved"].get<bool>());
  EXPECT_EQ(client.Post("/api/undo", "", "application/json")->status, 403);
  EXPECT_EQ(client.Post(("/api/undo?token=" + server.token()).c_str(), "", "application/json")->status, 403);
  EXPECT_EQ(client.Get(("/api/undo?token=" + server.token()).c_str())->status, 404);
  EXPECT_EQ(gainOf(s), 5);
  r = client.Post("/api/undo", header, "", "application/json");
  ASSERT_EQ(r->status, 200) << r->body;
  EXPECT_EQ(gainOf(s), 2);
  const auto answer = nlohmann::json::parse(r->body);
  EXPECT_EQ(answer["version"], s.version());
  EXPECT_EQ(answer["history"]["redo"], 1);
  EXPECT_EQ(answer["history"]["redo_label"], "a.gain");
  EXPECT_FALSE(answer["history"]["unsaved"].get<bool>());
  EXPECT_EQ(client.Post("/api/redo", header, "", "application/json")->status, 200);
  EXPECT_EQ(gainOf(s), 5);
  r = client.Post("/api/redo", header, "", "application/json");
  EXPECT_EQ(r->status, 400);
  EXPECT_NE(r->body.find("nothing to redo"), std::string::npos) << r->body;
  // The poll carries the history, so another page's title follows.
  r = client.Get(("/api/version?token=" + server.token()).c_str());
  EXPECT_EQ(nlohmann::json::parse(r->body)["history"]["undo"], 1);
  // A step that is not a string, or an order without a step, is refused by name and changes nothing.
  for (const char* bad : {R"({"node": "a", "param": "gain", "value": 6, "step": 3})",
                          R"({"node": "a", "param": "gain", "value": 6, "seq": 1})",
                          R"({"node": "a", "param": "gain", "value": 6, "step": "d", "seq": -1})"}) {
    r = client.Post("/api/param", header, bad, "application/json");
    EXPECT_EQ(r->status, 400) << bad;
    EXPECT_TRUE(r->body.find("'step'") != std::string::npos || r->body.find("'seq'") != std::string::npos) << r->body;
  }
  EXPECT_EQ(gainOf(s), 5);
  server.stop();
  serving.join();
}

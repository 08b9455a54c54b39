// What ops keep across evaluations (core/graph/kept.h): the store itself, and the relight's kept
// geometry in a viewer session, which a light edit reuses and a changed input does not.
#include "core/graph/kept.h"
#include "core/image.h"
#include "nodes/nodes.h"
#include "tests/support.h"
#include "viewer/session.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>

using namespace prism;

namespace {

struct Blob {
  std::vector<char> data;
};
size_t blobBytes(const Blob& b) { return b.data.size(); }

std::shared_ptr<const Blob> get(graph::KeptState& kept, const std::string& what, uint64_t key, size_t size,
                                int& makes) {
  return kept.get<Blob>(
      what, key,
      [&] {
        ++makes;
        return Blob{std::vector<char>(size, char(key))};
      },
      blobBytes);
}

}  // namespace

TEST(KeptState, AKeyIsMadeOnceAndEachKindAndKeyApart) {
  graph::KeptState kept;
  int makes = 0;
  const auto a = get(kept, "a", 1, 10, makes);
  EXPECT_EQ(get(kept, "a", 1, 10, makes), a) << "the same value, not a copy";
  EXPECT_EQ(makes, 1);
  get(kept, "a", 2, 10, makes);
  get(kept, "b", 1, 10, makes);
  EXPECT_EQ(makes, 3) << "another key, another kind: made apart";
  EXPECT_EQ(kept.entries(), 3u);
  EXPECT_EQ(kept.bytes(), 30u);
  EXPECT_EQ(kept.hits(), 1u);
  EXPECT_EQ(kept.misses(), 3u);
}

TEST(KeptState, PastItsBudgetTheLeastRecentlyUsedGoesAndAHeldValueLives) {
  graph::KeptState kept(100);
  int makes = 0;
  const auto first = get(kept, "v", 1, 40, makes);
  get(kept, "v", 2, 40, makes);
  get(kept, "v", 1, 40, makes);  // used again: 2 is now the oldest
  get(kept, "v", 3, 40, makes);  // 120 bytes: one goes
  EXPECT_EQ(makes, 3);
  EXPECT_EQ(kept.entries(), 2u);
  EXPECT_EQ(kept.bytes(), 80u);
  get(kept, "v", 1, 40, makes);
  EXPECT_EQ(makes, 3) << "1 was used last but one, so it stayed";
  get(kept, "v", 2, 40, makes);
  EXPECT_EQ(makes, 4) << "2 went";
  // Dropped or not, what a caller holds is whole.
  EXPECT_EQ(first->data.size(), 40u);
  EXPECT_EQ(first->data[0], char(1));
  // One value over the whole budget is kept alone rather than made on every call.
  get(kept, "big", 9, 500, makes);
  EXPECT_EQ(kept.entries(), 1u);
  get(kept, "big", 9, 500, makes);
  EXPECT_EQ(makes, 5);
}

namespace {

// The Cycles set's relight recipe as a session holds it.
std::unique_ptr<view::Session> cyclesSession(const std::string& dir) {
  std::ifstream in(test::sourcePath("graphs/cycles_relight.json"));
  nlohmann::json doc = nlohmann::json::parse(in);
  return std::make_unique<view::Session>(doc, test::sourcePath("graphs/cycles_relight.json"),
                                         nodes::builtinOps(), std::vector<std::string>{}, dir);
}

nlohmann::json movedLights(const view::Session& s, double dx) {
  nlohmann::json lights = s.document()["nodes"]["relit"]["lights"];
  lights[0]["blender"]["location"][0] = lights[0]["blender"]["location"][0].get<double>() + dx;
  return lights;
}

void expectSameBeauty(const Image& a, const Image& b) {
  for (const char* c : {"R", "G", "B"}) {
    ASSERT_TRUE(a.find(c) && b.find(c)) << c;
    EXPECT_EQ(*a.channel(c).data, *b.channel(c).data) << c;
  }
}

}  // namespace

// A light edit keeps the bounce's geometry (the ground plane, the emitters and their tree) and the
// shadows' planes and chords, and gives the bits a fresh session gives; a changed input makes them again, and
// again the bits are a fresh session's.
TEST(KeptState, ARelightsLightEditReusesItsGeometryAndAnInputEditDoesNot) {
  const std::string dir = test::scratchDir();
  auto s = cyclesSession(dir);
  const std::vector<std::string> rgb = {"R", "G", "B"};
  s->image("relit", rgb);
  EXPECT_EQ(s->counters("relit").at("kept_geometry_reused"), 0.0);
  EXPECT_EQ(s->counters("relit").at("shadow_planes_kept"), 0.0);
  EXPECT_EQ(s->counters("relit").at("shadow_chords_kept"), 0.0);
  EXPECT_EQ(s->counters("relit").at("shadow_planes"), 2.0) << "the set's floor and its box's front face";
  const size_t kept = s->keptBytes();
  EXPECT_GT(kept, 0u);

  s->setParam("relit", "lights", movedLights(*s, 0.5));
  const auto moved = s->image("relit", rgb);
  EXPECT_EQ(s->counters("relit").at("kept_geometry_reused"), 1.0);
  EXPECT_EQ(s->counters("relit").at("shadow_planes_kept"), 1.0);
  EXPECT_EQ(s->counters("relit").at("shadow_chords_kept"), 1.0);
  EXPECT_EQ(s->keptBytes(), kept) << "nothing new kept";
  auto fresh = cyclesSession(dir);
  fresh->setParam("relit", "lights", movedLights(*fresh, 0.5));
  expectSameBeauty(*moved, *fresh->image("relit", rgb));

  // Another input where the positions were: not the geometry kept for the old one.
  s->setParam("relit", "depth", "passes.ViewLayer.IndexOB");
  const auto other = s->image("relit", rgb);
  EXPECT_EQ(s->counters("relit").at("kept_geometry_reused"), 0.0);
  EXPECT_EQ(s->counters("relit").at("shadow_planes_kept"), 1.0) << "the planes are fitted from N and P alone";
  EXPECT_EQ(s->counters("relit").at("shadow_chords_kept"), 1.0) << "so are the chords";
  fresh->setParam("relit", "depth", "passes.ViewLayer.IndexOB");
  expectSameBeauty(*other, *fresh->image("relit", rgb));
  // Another normal: other planes.
  s->setParam("relit", "N", "passes.ViewLayer.DiffCol");
  s->image("relit", rgb);
  EXPECT_EQ(s->counters("relit").at("shadow_planes_kept"), 0.0);
  EXPECT_EQ(s->counters("relit").at("shadow_chords_kept"), 0.0);
}

// The residual (the render's own lights relit, less its direct light) does not depend on the new
// lights: a light edit serves it kept, the same bits; another old_direct makes it again, as a fresh
// session makes it.
TEST(KeptState, ARelightsResidualIsKeptAcrossLightEditsAndMadeAgainForAnotherInput) {
  const std::string dir = test::scratchDir();
  auto s = cyclesSession(dir);
  const std::vector<std::string> residual = {"residual.R", "residual.G", "residual.B"};
  const auto first = s->image("relit", residual);
  EXPECT_EQ(s->counters("relit").at("residual_kept"), 0.0);
  s->setParam("relit", "lights", movedLights(*s, 0.5));
  const auto moved = s->image("relit", residual);
  EXPECT_EQ(s->counters("relit").at("residual_kept"), 1.0);
  for (const auto& c : residual) EXPECT_EQ(*first->channel(c).data, *moved->channel(c).data) << c;

  s->setParam("relit", "old_direct", "direct_diffuse");
  const auto other = s->image("relit", residual);
  EXPECT_EQ(s->counters("relit").at("residual_kept"), 0.0);
  EXPECT_NE(*other->channel("residual.G").data, *first->channel("residual.G").data);
  auto fresh = cyclesSession(dir);
  fresh->setParam("relit", "old_direct", "direct_diffuse");
  const auto expected = fresh->image("relit", residual);
  for (const auto& c : residual) EXPECT_EQ(*other->channel(c).data, *expected->channel(c).data) << c;
}

// A drag's preview (one shadow march, the last full evaluation's bounce) is held apart: it is not
// the full result, and the full picture asked after it is a fresh session's, bit for bit.
TEST(KeptState, ARelightsPreviewShowsTheLastBounceAndNeverStandsForTheFullResult) {
  const std::string dir = test::scratchDir();
  auto s = cyclesSession(dir);
  const std::vector<std::string> rgb = {"R", "G", "B"};
  bool previewed = true;
  const auto before = s->image("relit", rgb, std::nullopt, false, &previewed);
  EXPECT_FALSE(previewed);
  s->setParam("relit", "lights", movedLights(*s, 0.5));
  const auto preview = s->image("relit", rgb, std::nullopt, true, &previewed);
  EXPECT_TRUE(previewed);
  const auto c = s->counters("relit");
  EXPECT_EQ(c.at("preview_bounce_kept"), 1.0);
  EXPECT_EQ(c.count("bounce_ms") ? c.at("bounce_ms") < 50.0 : false, true) << "the bounce is copied, not gathered";
  const auto full = s->image("relit", rgb, std::nullopt, false, &previewed);
  EXPECT_FALSE(previewed);
  EXPECT_NE(*preview->channel("R").data, *full->channel("R").data) << "a preview is an approximation";
  auto fresh = cyclesSession(dir);
  fresh->setParam("relit", "lights", movedLights(*fresh, 0.5));
  expectSameBeauty(*full, *fresh->image("relit", rgb));
  // Asked for a preview once the full result is there, the full result is what comes.
  EXPECT_EQ(s->image("relit", rgb, std::nullopt, true), full);
  // The preview is near the full picture: the moved key's new bounce against the old one's, and
  // one march against four. Measured on the set, the key moved 0.5 m: 0.035 of the picture's RMS.
  double e = 0, r = 0;
  for (const char* ch : {"R", "G", "B"}) {
    const auto& a = *preview->channel(ch).data;
    const auto& b = *full->channel(ch).data;
    for (size_t i = 0; i < a.size(); ++i) {
      e += (double(a[i]) - b[i]) * (double(a[i]) - b[i]);
      r += double(b[i]) * b[i];
    }
  }
  std::printf("[ figure ] the preview against the full picture: relative RMSE %.4f\n", std::sqrt(e / r));
  EXPECT_LT(std::sqrt(e / r), 0.05);

  // An edit of the bounce's own settings is not a light's: the last bounce, made with the old
  // ones, is not shown for it. The preview gathers its bounce, as a session that never had the
  // old settings does.
  s->setParam("relit", "bounce_specular", false);
  const nlohmann::json further = movedLights(*s, 0.25);
  s->setParam("relit", "lights", further);
  const auto afterSettings = s->image("relit", rgb, std::nullopt, true, &previewed);
  EXPECT_TRUE(previewed);
  EXPECT_EQ(s->counters("relit").count("preview_bounce_kept"), 0u);
  auto unspecular = cyclesSession(dir);
  unspecular->setParam("relit", "bounce_specular", false);
  unspecular->setParam("relit", "lights", further);
  expectSameBeauty(*afterSettings, *unspecular->image("relit", rgb, std::nullopt, true));
}

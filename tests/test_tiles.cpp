// prism render --tile I/N and prism merge-tiles (issue 13): the bands of a frame, rendered apart
// and on other thread counts, put back together are the whole render's file, byte for byte.
#include "core/header_keys.h"
#include "core/image_io.h"
#include "tests/support.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cstring>
#include <filesystem>

namespace fs = std::filesystem;
using namespace prism;
using nlohmann::json;

namespace {

// Several samples a pixel, soft shadows, a thin lens and an overscan border: every random draw the
// renderer makes, and border pixels (seeded apart from the frame's). 17 + 2 * 2 = 21 rows, so four
// bands are 5, 5, 5 and 6 rows, none on the renderer's 32-pixel grid.
json tileScene() {
  return {{"prism_scene", 1},
          {"camera", {{"from", {0, 1, 5}}, {"to", {0, 0.5, 0}}, {"resolution", {23, 17}}, {"aperture", 0.05}}},
          {"settings", {{"frames", {1, 3}}, {"spp", 5}, {"overscan", 2}}},
          {"materials", {{"m", {{"model", "plastic"}}}}},
          {"lights", {{{"type", "point"}, {"name", "key"}, {"from", {{"keys", {{1, {2, 3, 3}}, {3, {-2, 3, 1}}}}}},
                       {"intensity", 10}, {"radius", 0.4}}}},
          {"objects", {{{"type", "sphere"}, {"center", {0, 0.5, 0}}, {"radius", 0.5}, {"material", "m"}},
                       {{"type", "plane"}, {"material", "m"}}}}};
}

class Tiles : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = test::scratchDir();
    scene_ = dir_ + "/scene.json";
    test::writeText(scene_, tileScene().dump());
  }
  test::CommandResult render(const std::string& args) { return test::runPrism("render " + scene_ + " " + args, 120); }
  std::string tile(int i, int n, const std::string& extra = "") {
    const std::string file = dir_ + "/t" + std::to_string(i) + "of" + std::to_string(n) + ".exr";
    // Thread counts differ from tile to tile and from the whole render's.
    auto r = render("--frame 2 -q --tile " + std::to_string(i) + "/" + std::to_string(n) + " --threads " +
                    std::to_string(1 + i % 2) + " -o " + file + " " + extra);
    EXPECT_EQ(r.status, 0) << r.output;
    return file;
  }
  std::string dir_, scene_;
};

// Channel by channel, bit for bit (a NaN equals itself here, as in the file).
void expectSamePixels(const Image& a, const Image& b) {
  ASSERT_EQ(a.dataWindow(), b.dataWindow());
  ASSERT_EQ(a.channels().size(), b.channels().size());
  for (size_t c = 0; c < a.channels().size(); ++c) {
    ASSERT_EQ(a.channels()[c].name, b.channels()[c].name);
    const auto& x = *a.channels()[c].data;
    const auto& y = *b.channels()[c].data;
    ASSERT_EQ(x.size(), y.size());
    EXPECT_EQ(std::memcmp(x.data(), y.data(), x.size() * sizeof(float)), 0) << a.channels()[c].name;
  }
}

}  // namespace

TEST_F(Tiles, FourTilesMergedAreTheWholeRenderByteForByte) {
  auto whole = render("--frame 2 -q --threads 2 -o " + dir_ + "/whole.exr");
  ASSERT_EQ(whole.status, 0) << whole.output;
  std::vector<std::string> tiles;
  for (int i = 0; i < 4; ++i) tiles.push_back(tile(i, 4));
  // A tile holds its band: whole rows of the data window, and says which it is.
  const Image t1 = readExr(tiles[1]);
  EXPECT_EQ(t1.dataWindow(), (Box{-2, 3, 25, 8}));
  EXPECT_EQ(t1.displayWindow(), (Box{0, 0, 23, 17}));
  ASSERT_TRUE(t1.attributes.count(header::kTile));
  EXPECT_EQ(json::parse(t1.attributes.at(header::kTile))["tile"], 1);
  EXPECT_EQ(readExr(tiles[3]).dataWindow(), (Box{-2, 13, 25, 19}));

  // In any order.
  auto merge = test::runPrism("merge-tiles " + tiles[2] + " " + tiles[0] + " " + tiles[3] + " " + tiles[1] + " -o " +
                              dir_ + "/merged.exr");
  ASSERT_EQ(merge.status, 0) << merge.output;
  const Image a = readExr(dir_ + "/whole.exr"), b = readExr(dir_ + "/merged.exr");
  expectSamePixels(a, b);
  EXPECT_EQ(a.attributes, b.attributes);
  EXPECT_FALSE(b.attributes.count(header::kTile));
  EXPECT_EQ(b.attributes.at(header::kFrame), "2");
  EXPECT_EQ(test::readText(dir_ + "/whole.exr"), test::readText(dir_ + "/merged.exr"));
}

TEST_F(Tiles, HalfAndOtherCompressionsAreMergedAsTheTilesWereWritten) {
  auto whole = render("--frame 2 -q --half --compression piz -o " + dir_ + "/whole.exr");
  ASSERT_EQ(whole.status, 0) << whole.output;
  const std::string a = tile(0, 2, "--half --compression piz"), b = tile(1, 2, "--half --compression piz");
  auto merge = test::runPrism("merge-tiles " + a + " " + b + " -o " + dir_ + "/merged.exr -q");
  ASSERT_EQ(merge.status, 0) << merge.output;
  EXPECT_EQ(test::readText(dir_ + "/whole.exr"), test::readText(dir_ + "/merged.exr"));
  // A float tile beside half ones is another render's.
  const std::string f = tile(1, 2);
  auto mixed = test::runPrism("merge-tiles " + a + " " + f + " -o " + dir_ + "/mixed.exr");
  EXPECT_EQ(mixed.status, 2);
  EXPECT_NE(mixed.output.find(f + ": written as zip float"), std::string::npos) << mixed.output;
}

TEST_F(Tiles, BadTileSpecsAreRefusedNamingTheFlag) {
  // 21 rows: 21 bands of one row are fine, 22 are not.
  for (const char* bad : {"4/4", "0/0", "0/22", "-1/4", "1", "a/b", "1/4x", "2/-3"}) {
    auto r = render(std::string("-q --tile ") + bad + " -o " + dir_ + "/bad.exr");
    EXPECT_EQ(r.status, 2) << bad << ": " << r.output;
    EXPECT_NE(r.output.find("--tile"), std::string::npos) << bad << ": " << r.output;
  }
  EXPECT_FALSE(fs::exists(dir_ + "/bad.exr"));
  auto rows = render("-q --tile 0/22 -o " + dir_ + "/bad.exr");
  EXPECT_NE(rows.output.find("--tile: the tile count N must be 1 to 21"), std::string::npos) << rows.output;
  auto index = render("-q --tile 4/4 -o " + dir_ + "/bad.exr");
  EXPECT_NE(index.output.find("--tile: the tile index I must be 0 to 3 for 4 tiles, got 4"), std::string::npos)
      << index.output;
  auto last = render("-q --tile 20/21 -o " + dir_ + "/row.exr");
  ASSERT_EQ(last.status, 0) << last.output;
  EXPECT_EQ(readExr(dir_ + "/row.exr").dataWindow(), (Box{-2, 18, 25, 19}));
}

TEST_F(Tiles, MissingDuplicateAndOverlappingTilesAreRefusedNamingTheFile) {
  std::vector<std::string> t;
  for (int i = 0; i < 4; ++i) t.push_back(tile(i, 4));
  const std::string out = dir_ + "/merged.exr";
  auto missing = test::runPrism("merge-tiles " + t[0] + " " + t[1] + " " + t[3] + " -o " + out);
  EXPECT_EQ(missing.status, 2);
  EXPECT_NE(missing.output.find(out + ": tiles of 4 missing: 2 (rows 8-12)"), std::string::npos) << missing.output;
  auto twice = test::runPrism("merge-tiles " + t[0] + " " + t[1] + " " + t[2] + " " + t[3] + " " + t[1] + " -o " + out);
  EXPECT_EQ(twice.status, 2);
  EXPECT_NE(twice.output.find(t[1] + ": tile 1 of 4 is given twice"), std::string::npos) << twice.output;
  // A band of a split in two covers rows of two of the four.
  const std::string half = tile(1, 2);
  auto overlap = test::runPrism("merge-tiles " + t[0] + " " + t[1] + " " + half + " -o " + out);
  EXPECT_EQ(overlap.status, 2);
  EXPECT_NE(overlap.output.find(half + ": tile 1 of 2"), std::string::npos) << overlap.output;
  auto gone = test::runPrism("merge-tiles " + t[0] + " " + dir_ + "/nothere.exr -o " + out);
  EXPECT_EQ(gone.status, 2);
  EXPECT_NE(gone.output.find(dir_ + "/nothere.exr: no such tile file"), std::string::npos) << gone.output;
  // A whole render is no tile.
  ASSERT_EQ(render("--frame 2 -q -o " + dir_ + "/whole.exr").status, 0);
  auto notTile = test::runPrism("merge-tiles " + dir_ + "/whole.exr -o " + out);
  EXPECT_EQ(notTile.status, 2);
  EXPECT_NE(notTile.output.find(dir_ + "/whole.exr: not a tile"), std::string::npos) << notTile.output;
  // A band of another frame is another render's.
  auto other = render("--frame 3 -q --tile 3/4 -o " + dir_ + "/f3.exr");
  ASSERT_EQ(other.status, 0) << other.output;
  auto frames = test::runPrism("merge-tiles " + t[0] + " " + t[1] + " " + t[2] + " " + dir_ + "/f3.exr -o " + out);
  EXPECT_EQ(frames.status, 2);
  EXPECT_NE(frames.output.find(dir_ + "/f3.exr: render identity 'frame' (frame) is 3, but " + t[0] + "'s is 2"),
            std::string::npos)
      << frames.output;
  EXPECT_FALSE(fs::exists(out));
}

TEST_F(Tiles, FramePatternsMergeEachFrame) {
  for (int i = 0; i < 3; ++i) {
    auto r = render("-q --frames 1-2 --tile " + std::to_string(i) + "/3 -o " + dir_ + "/t" + std::to_string(i) +
                    ".####.exr");
    ASSERT_EQ(r.status, 0) << r.output;
  }
  auto merge = test::runPrism("merge-tiles -q --frames 1-2 -o " + dir_ + "/m.####.exr " + dir_ + "/t0.####.exr " +
                              dir_ + "/t1.####.exr " + dir_ + "/t2.####.exr");
  ASSERT_EQ(merge.status, 0) << merge.output;
  ASSERT_EQ(render("-q --frame 1 -o " + dir_ + "/whole1.exr").status, 0);
  EXPECT_EQ(test::readText(dir_ + "/whole1.exr"), test::readText(dir_ + "/m.0001.exr"));
  EXPECT_EQ(readExr(dir_ + "/m.0002.exr").attributes.at(header::kFrame), "2");
}

// Issue 32, case 8: a tile at --spp 2, or of the scene with its sphere moved, was merged with the
// others (exit 0, a frame of two renders). Each tile records the render's identity; a tile of
// another is refused naming the tile and the field, before a pixel is read.
TEST_F(Tiles, TilesOfAnotherRenderAreRefusedNamingTheTileAndTheField) {
  const std::string t0 = tile(0, 2), out = dir_ + "/merged.exr";
  const std::string spp2 = dir_ + "/spp2.exr";
  ASSERT_EQ(render("--frame 2 -q --tile 1/2 --spp 2 -o " + spp2).status, 0);
  auto r = test::runPrism("merge-tiles " + t0 + " " + spp2 + " -o " + out);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find(spp2 + ": render identity 'spp' (samples per pixel) is 2, but " + t0 + "'s is 5"),
            std::string::npos)
      << r.output;

  json moved = tileScene();
  moved["objects"][0]["center"] = {0.1, 0.5, 0};
  const std::string movedScene = dir_ + "/moved.json", movedTile = dir_ + "/moved.exr";
  test::writeText(movedScene, moved.dump());
  ASSERT_EQ(test::runPrism("render " + movedScene + " --frame 2 -q --tile 1/2 -o " + movedTile, 120).status, 0);
  r = test::runPrism("merge-tiles " + t0 + " " + movedTile + " -o " + out);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find(movedTile + ": render identity 'scene' (a hash of the scene file and every file it reads)"),
            std::string::npos)
      << r.output;

  // Other passes are another render too.
  const std::string beauty = dir_ + "/beauty.exr";
  ASSERT_EQ(render("--frame 2 -q --tile 1/2 --passes beauty -o " + beauty).status, 0);
  r = test::runPrism("merge-tiles " + t0 + " " + beauty + " -o " + out);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find(beauty + ": render identity 'passes'"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(out));

  // The same render's other band, on another thread count, still merges.
  r = test::runPrism("merge-tiles " + t0 + " " + tile(1, 2) + " -o " + out + " -q");
  EXPECT_EQ(r.status, 0) << r.output;
}

// Issue 32, case 12: `prism run --frames` with an output name that takes no frame wrote every
// frame over the same file ("3 files written", one file left); so did names with patterns prism
// does not know, and farm submit. Such a sequence is refused before any frame runs.
#include "core/image_io.h"
#include "tests/support.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <filesystem>

namespace fs = std::filesystem;
using namespace prism;

namespace {

std::string graphWriting(const std::string& dir, const std::string& file) {
  Image in(2, 2);
  in.addChannel("R", std::vector<float>(4, 1.0f));
  writeExr(in, dir + "/in.exr");
  const std::string g = dir + "/shot.json";
  test::writeText(g, nlohmann::json{{"prism_graph", 1},
                                    {"nodes",
                                     {{"r", {{"op", "read"}, {"file", "in.exr"}}},
                                      {"w", {{"op", "write"}, {"input", "r"}, {"file", file}}}}}}
                         .dump());
  return g;
}

size_t filesIn(const std::string& dir) {
  size_t n = 0;
  for (const auto& e : fs::directory_iterator(dir)) n += e.is_regular_file();
  return n;
}

}  // namespace

TEST(FramesApart, ASequenceWhoseFramesWouldWriteOneFileIsRefusedBeforeAnyRuns) {
  for (const std::string name : {"comp.exr", "comp.%s.exr", "comp.%-4d.exr", "comp.{frame}.exr"}) {
    const std::string dir = test::scratchDir() + "/" + std::to_string(std::hash<std::string>()(name));
    fs::create_directories(dir + "/out");
    const std::string g = graphWriting(dir, name);
    auto r = test::runPrism("run " + g + " --frames 1-3 --out-dir " + dir + "/out", 60);
    EXPECT_EQ(r.status, 2) << name << "\n" << r.output;
    EXPECT_NE(r.output.find("node 'w': --frames runs 3 frames, and each would write " + dir + "/out/" + name), std::string::npos)
        << r.output;
    EXPECT_NE(r.output.find("needs a frame number pattern (####, @@@@ or %04d)"), std::string::npos) << r.output;
    EXPECT_EQ(filesIn(dir + "/out"), 0u) << name;
    auto farm = test::runPrism("farm submit " + g + " --frames 1-3 --out-dir " + dir + "/out --dry-run", 60);
    EXPECT_EQ(farm.status, 2) << name << "\n" << farm.output;
    EXPECT_NE(farm.output.find("each would write"), std::string::npos) << farm.output;
  }
}

TEST(FramesApart, ANamedPatternOrASetWithTheFrameWritesOneFileAFrame) {
  const std::string dir = test::scratchDir();
  fs::create_directories(dir + "/out");
  const std::string g = graphWriting(dir, "comp.####.exr");
  auto r = test::runPrism("run " + g + " --frames 1-3 -q --out-dir " + dir + "/out", 60);
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_EQ(filesIn(dir + "/out"), 3u);
  // {frame} in a --set value is the frame too.
  auto set = test::runPrism("run " + g + " --frames 4-5 -q --out-dir " + dir + "/out --set 'w.file=take_{frame}.exr'", 60);
  ASSERT_EQ(set.status, 0) << set.output;
  EXPECT_TRUE(fs::exists(dir + "/out/take_4.exr"));
  EXPECT_TRUE(fs::exists(dir + "/out/take_5.exr"));
  // One frame may write any name.
  auto one = test::runPrism("run " + g + " --frames 7 -q --out-dir " + dir + "/out --set w.file=still.exr", 60);
  EXPECT_EQ(one.status, 0) << one.output;
}

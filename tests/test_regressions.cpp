// Every input that ever crashed a fuzzing harness (tests/data/regressions/<harness>/), replayed
// through the harness's own entry point in the ordinary build: the test passes when each returns,
// a prism::Error being a normal answer. A crash fails the whole program, which names the file.
#include "tests/fuzz/targets.h"
#include "tests/support.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <vector>

namespace fs = std::filesystem;

namespace {

std::vector<fs::path> filesIn(const std::string& folder) {
  std::vector<fs::path> files;
  const fs::path dir = prism::test::sourcePath(folder);
  if (fs::is_directory(dir))
    for (const auto& e : fs::directory_iterator(dir))
      if (e.is_regular_file()) files.push_back(e.path());
  std::sort(files.begin(), files.end());
  return files;
}

std::vector<uint8_t> bytesOf(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

class Regressions : public testing::TestWithParam<std::string> {};

TEST_P(Regressions, EveryInputReturns) {
  const prism::fuzz::Target target = prism::fuzz::target(GetParam());
  ASSERT_NE(target, nullptr);
  for (const fs::path& file : filesIn("tests/data/regressions/" + GetParam())) {
    const std::vector<uint8_t> bytes = bytesOf(file);
    // Printed first so that a crash, which ends the program, still says which input it was.
    std::fprintf(stderr, "replaying %s\n", file.c_str());
    target(bytes.data(), bytes.size());
  }
}

// The seeds are valid inputs, so that the fuzzer starts past the first error; a seed that prism
// rejects (the format moved on) starts it nowhere.
TEST_P(Regressions, EverySeedIsAccepted) {
  const prism::fuzz::Target target = prism::fuzz::target(GetParam());
  ASSERT_NE(target, nullptr);
  const std::vector<fs::path> seeds = filesIn("tests/fuzz/corpus/" + GetParam());
  EXPECT_FALSE(seeds.empty());
  for (const fs::path& file : seeds) {
    const std::vector<uint8_t> bytes = bytesOf(file);
    EXPECT_TRUE(target(bytes.data(), bytes.size())) << file;
  }
}

INSTANTIATE_TEST_SUITE_P(Harness, Regressions, testing::ValuesIn(prism::fuzz::targetNames()),
                         [](const testing::TestParamInfo<std::string>& p) { return p.param; });

// The folders hold only the harnesses' names, so that an input is not left out by a typo.
TEST(Regressions, FoldersAreHarnesses) {
  const fs::path root = prism::test::sourcePath("tests/data/regressions");
  if (!fs::is_directory(root)) return;
  for (const auto& e : fs::directory_iterator(root))
    if (e.is_directory()) {
      EXPECT_NE(prism::fuzz::target(e.path().filename().string()), nullptr) << e.path();
    }
}

}  // namespace

// Peak memory of a per-pixel chain: the engine decodes only the layers read and keeps fused
// intermediates in span-sized scratch, so a `prism run` stays within 2x of the decoded size of
// the layers it reads. Measured as the child process's peak RSS above that of a run of the same
// binary that validates the graph but computes nothing (`prism graph`): libraries, allocator and
// thread pools cancel out.
#include "core/image_io.h"
#include "tests/support.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

namespace fs = std::filesystem;
using namespace prism;
using namespace prism::test;

namespace {

// Peak resident set of `prism args...` in bytes, or -1.
long peakRss(const std::vector<std::string>& args) {
  const pid_t pid = fork();
  if (pid == 0) {
    std::vector<char*> argv{const_cast<char*>(PRISM_BINARY)};
    for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    freopen("/dev/null", "w", stdout);
    execv(PRISM_BINARY, argv.data());
    _exit(127);
  }
  int status = 0;
  rusage usage{};
  if (wait4(pid, &status, 0, &usage) != pid || !WIFEXITED(status) || WEXITSTATUS(status) != 0) return -1;
  return usage.ru_maxrss * 1024L;  // Linux reports kilobytes
}

}  // namespace

TEST(GraphMemory, PerPixelChainStaysWithinTwiceTheDecodedInputs) {
  const std::string dir = scratchDir();
  const int w = 1024, h = 768;
  const int layersInFile = 12, layersRead = 6;
  Image passes(w, h);
  for (int l = 0; l < layersInFile; ++l)
    for (const char* c : {"R", "G", "B"}) {
      std::vector<float> v(passes.pixelCount());
      for (size_t i = 0; i < v.size(); ++i) v[i] = float((i * 7 + size_t(l) * 13) % 101) / 100.0f;
      passes.addChannel("pass" + std::to_string(l) + "." + c, std::move(v));
    }
  ExrWriteOptions fast;
  fast.compression = "none";
  writeExr(passes, dir + "/passes.exr", fast);
  passes = Image();

  nlohmann::json inputs = nlohmann::json::array();
  for (int l = 0; l < layersRead; ++l) inputs.push_back("in.pass" + std::to_string(l));
  writeText(dir + "/sum.json",
            nlohmann::json{{"prism_graph", 1},
                           {"nodes", {{"in", {{"op", "read"}, {"file", "passes.exr"}}},
                                      {"sum", {{"op", "add"}, {"inputs", inputs}}},
                                      {"graded", {{"op", "grade"}, {"input", "sum"}, {"gain", 0.5}}},
                                      {"out", {{"op", "write"}, {"input", "graded"}, {"file", "sum.exr"},
                                               {"compression", "none"}}}}}}
                .dump());
  const long baseline = peakRss({"graph", dir + "/sum.json"});
  const long run = peakRss({"run", dir + "/sum.json", "--out-dir", dir + "/out", "-q"});
  ASSERT_GT(baseline, 0);
  ASSERT_GT(run, 0);
  ASSERT_TRUE(fs::is_regular_file(dir + "/out/sum.exr"));
  const double decoded = double(layersRead) * 3 * w * h * sizeof(float);
  const double used = double(run - baseline);
  std::printf("[ figure ] add+grade chain over %d of %d layers: %.1f MB above baseline, decoded inputs %.1f MB (%.2fx)\n",
              layersRead, layersInFile, used / 1e6, decoded / 1e6, used / decoded);
  EXPECT_LE(used, 2.0 * decoded);
  fs::remove(dir + "/passes.exr");
}

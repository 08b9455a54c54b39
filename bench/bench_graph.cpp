// Graph engine timings (docs/performance.md, "## Graph engine"):
//  1. End to end: a 1920x1080 EXR with 6 RGB float layers read from disk, the layers added and the
//     sum written as a float EXR, by `prism run` and by oiiotool doing the same work on the same
//     file, interleaved in one run; medians and their ratio.
//  2. In memory: the fused add of the 6 decoded layers against a plain parallel copy of the same
//     input bytes, the memory-bandwidth floor of any op that reads them.
// Usage: bench_graph [runs=7] [work folder=bench_graph_work]; the prism binary is $PRISM, else
// ../cli/prism beside this program's folder (the build tree's layout).
#include "core/graph/engine.h"
#include "core/image_io.h"
#include "nodes/nodes.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

namespace fs = std::filesystem;
using namespace prism;
using Clock = std::chrono::steady_clock;

namespace {

double seconds(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

double timeCommand(const std::string& cmd) {
  const auto t = Clock::now();
  if (std::system(cmd.c_str()) != 0) {
    std::fprintf(stderr, "bench_graph: failed: %s\n", cmd.c_str());
    std::exit(1);
  }
  return seconds(t);
}

}  // namespace

int main(int argc, char** argv) {
  const int runs = argc > 1 ? std::max(5, std::atoi(argv[1])) : 7;
  const fs::path work = fs::absolute(argc > 2 ? argv[2] : "bench_graph_work");
  fs::create_directories(work);
  const int w = 1920, h = 1080, layers = 6;
  const std::string passes = (work / "passes.exr").string();

  Image image(w, h);
  for (int l = 0; l < layers; ++l)
    for (const char* c : {"R", "G", "B"}) {
      std::vector<float> v(image.pixelCount());
      for (size_t i = 0; i < v.size(); ++i) v[i] = float((i * 2654435761u + size_t(l) * 977) % 65536) / 65536.0f;
      image.addChannel("pass" + std::to_string(l) + "." + c, std::move(v));
    }
  writeExr(image, passes);  // zip, float: writeExr's defaults, and the same for both tools
  image = Image();

  nlohmann::json inputs = nlohmann::json::array();
  std::string oiio = "oiiotool";
  for (int l = 0; l < layers; ++l) {
    const std::string p = "pass" + std::to_string(l);
    inputs.push_back("in." + p);
    oiio += " " + passes + " --ch R=" + p + ".R,G=" + p + ".G,B=" + p + ".B";
    if (l > 0) oiio += " --add";
  }
  oiio += " -d float --compression zip -o " + (work / "sum_oiio.exr").string();
  const std::string graphFile = (work / "sum.json").string();
  std::ofstream(graphFile) << nlohmann::json{
      {"prism_graph", 1},
      {"nodes", {{"in", {{"op", "read"}, {"file", "passes.exr"}}},
                 {"sum", {{"op", "add"}, {"inputs", inputs}}},
                 {"out", {{"op", "write"}, {"input", "sum"}, {"file", "sum_prism.exr"}}}}}}.dump(2);
  const char* env = std::getenv("PRISM");
  const std::string binary = env && *env ? env : (fs::absolute(argv[0]).parent_path().parent_path() / "cli/prism").string();
  const std::string prism = binary + " run " + graphFile + " -q --out-dir " + work.string();

  timeCommand(prism);  // warm the page cache for both
  timeCommand(oiio);
  std::vector<double> tp, to, ratios;
  for (int i = 0; i < runs; ++i) {
    tp.push_back(timeCommand(prism));
    to.push_back(timeCommand(oiio));
    ratios.push_back(tp.back() / to.back());
  }
  const Image a = readExr((work / "sum_prism.exr").string()), b = readExr((work / "sum_oiio.exr").string());
  double maxAbs = 0;
  for (const char* c : {"R", "G", "B"})
    for (size_t i = 0; i < a.pixelCount(); ++i)
      maxAbs = std::max(maxAbs, double(std::fabs((*a.channel(c).data)[i] - (*b.channel(c).data)[i])));

  // In memory: the engine's fused add (its node time, decoding excluded) against a plain copy.
  std::vector<double> tadd, tcopy;
  graph::LoadOptions lo;
  lo.outDir = work.string();
  for (int i = 0; i < runs; ++i) {
    graph::Graph g = graph::loadGraph(graphFile, nodes::builtinOps(), lo);
    const graph::RunResult r = graph::run(g);
    tadd.push_back(r.node("sum").seconds);
  }
  const size_t n = size_t(w) * h * 3 * layers;
  std::vector<float> src(n, 1.0f), dst(n, 0.0f);
  for (int i = 0; i < runs; ++i) {
    const auto t = Clock::now();
    const size_t chunk = 1 << 16;
    tbb::parallel_for(size_t(0), (n + chunk - 1) / chunk, [&](size_t k) {
      const size_t begin = k * chunk, count = std::min(chunk, n - begin);
      std::memcpy(dst.data() + begin, src.data() + begin, count * sizeof(float));
    });
    tcopy.push_back(seconds(t));
  }
  const double inBytes = double(n) * sizeof(float);

  std::printf("bench_graph: %dx%d, %d RGB float layers, zip EXR, %d runs, median\n", w, h, layers, runs);
  std::printf("end to end   prism run %.3f s   oiiotool %.3f s   ratio prism/oiiotool %.2f (median of per-run ratios)"
              "   max |prism - oiiotool| %.3g\n",
              median(tp), median(to), median(ratios), maxAbs);
  std::printf("in memory    fused add %.4f s (%.1f GB/s of input read)   plain copy of the input bytes %.4f s "
              "(%.1f GB/s)   ratio add/copy %.2f\n",
              median(tadd), inBytes / median(tadd) / 1e9, median(tcopy), inBytes / median(tcopy) / 1e9,
              median(tadd) / median(tcopy));
  return 0;
}

// Graph engine timings (docs/performance.md, "## Graph engine"):
//  1. End to end: a 1920x1080 EXR with 6 RGB float layers (zip) read from disk, the layers added
//     and the sum written as a float zip EXR, by `prism run` and by oiiotool doing the same work on
//     the same file, interleaved in one run; medians and the median of per-run ratios. Beside it,
//     the start-up of each process alone (`--help`), which both pay and neither can shorten.
//  2. Where prism's time goes: the same graph run in this process (engine node times: read, add,
//     write), so process start-up is excluded.
//  3. In memory: the fused add on layers already decoded (the engine's node time: allocating its 3
//     output planes, the add and the NaN/Inf count; a bench-only source op feeds it) against a
//     copy that moves the same bytes -- reads the 18 decoded input planes, writes 3 planes -- with
//     no arithmetic. The copy's destination is freshly allocated (as the engine's output is; once
//     as a plain std::vector, once through newPlanes as the engine allocates) or reused from the
//     previous run (no page faults: the bandwidth floor).
// Every plane allocation here is a fresh mapping (M_MMAP_THRESHOLD is fixed), as in a one-shot
// `prism run`; otherwise glibc recycles the previous run's planes and hides first-touch costs.
// Usage: bench_graph [runs=7] [work folder=bench_graph_work]; the prism binary is $PRISM, else
// ../cli/prism beside this program's folder (the build tree's layout).
#include "bench/bench_common.h"
#include "core/graph/engine.h"
#include "core/image_io.h"
#include "core/plane.h"
#include "nodes/nodes.h"

#include <tbb/enumerable_thread_specific.h>
#include <tbb/info.h>
#include <tbb/parallel_for.h>

#include <sys/resource.h>
#include <sys/utsname.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

namespace fs = std::filesystem;
using namespace prism;
using namespace prism::bench;
using Clock = std::chrono::steady_clock;

namespace {

double seconds(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

double childCpuSeconds() {
  rusage u{};
  getrusage(RUSAGE_CHILDREN, &u);
  return double(u.ru_utime.tv_sec + u.ru_stime.tv_sec) + 1e-6 * double(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

// Wall seconds; `cpu` (if given) receives the command's user + system CPU seconds, a figure that
// load from other work on a shared machine disturbs far less than wall time.
double timeCommand(const std::string& cmd, double* cpu = nullptr) {
  const double c = childCpuSeconds();
  const auto t = Clock::now();
  if (std::system(cmd.c_str()) != 0) {
    std::fprintf(stderr, "bench_graph: failed: %s\n", cmd.c_str());
    std::exit(1);
  }
  const double wall = seconds(t);
  if (cpu) *cpu = childCpuSeconds() - c;
  return wall;
}

// The bytes of the fused add without its arithmetic: per span, each output channel is copied
// from layer 0's plane into `out`, and the other layers' planes are copied into a span-sized
// per-thread buffer that stays in L1/L2, so memory sees 18 planes read and 3 written.
void copySameBytes(const std::vector<const float*>& in, const std::vector<float*>& out, size_t npix, int layers) {
  static tbb::enumerable_thread_specific<std::vector<float>> sink(
      [] { return std::vector<float>(graph::kSpanPixels); });
  const size_t spans = (npix + graph::kSpanPixels - 1) / graph::kSpanPixels;
  tbb::parallel_for(tbb::blocked_range<size_t>(0, spans), [&](const tbb::blocked_range<size_t>& r) {
    float* scratch = sink.local().data();
    for (size_t s = r.begin(); s != r.end(); ++s) {
      const size_t begin = s * graph::kSpanPixels, n = std::min(graph::kSpanPixels, npix - begin);
      for (size_t c = 0; c < out.size(); ++c) {
        std::memcpy(out[c] + begin, in[c] + begin, n * sizeof(float));
        for (int l = 1; l < layers; ++l) std::memcpy(scratch, in[l * out.size() + c] + begin, n * sizeof(float));
      }
    }
    asm volatile("" : : "r"(scratch) : "memory");  // the sink's contents are observable
  });
}

// For the in-memory figure the add must run on decoded layers without a file read before it or
// a write after it: a source op that hands the engine an image already in memory, and a sink
// that demands the sum's channels and drops them.
const Image* gMemoryImage = nullptr;

class MemorySource : public graph::Op {
 public:
  graph::Layout layout(graph::NodeContext&, const std::vector<graph::Layout>&) override {
    return {gMemoryImage->dataWindow(), gMemoryImage->displayWindow(), gMemoryImage->channelNames()};
  }
  Image compute(graph::ComputeContext&, const std::vector<Image>&, const graph::ChannelSet&) override {
    return *gMemoryImage;  // shares the planes
  }
};

class Discard : public graph::Op {
 public:
  graph::Layout layout(graph::NodeContext&, const std::vector<graph::Layout>& in) override {
    return {in[0].data, in[0].display, {}};
  }
  Image compute(graph::ComputeContext&, const std::vector<Image>&, const graph::ChannelSet&) override { return {}; }
  bool isSink() const override { return true; }
};

graph::OpRegistry benchOps() {
  graph::OpRegistry ops = nodes::builtinOps();
  ops.add({"memory", "the bench's decoded layers", {}, {}, [] { return std::make_unique<MemorySource>(); }});
  ops.add({"discard", "drops its input", {{"input", graph::InputArity::One, "the image"}}, {},
           [] { return std::make_unique<Discard>(); }});
  return ops;
}

std::string machine() {
  std::string cpu = "unknown CPU";
  std::ifstream info("/proc/cpuinfo");
  for (std::string line; std::getline(info, line);)
    if (line.rfind("model name", 0) == 0) {
      cpu = line.substr(line.find(':') + 2);
      break;
    }
  utsname u{};
  uname(&u);
  return cpu + ", " + std::to_string(tbb::info::default_concurrency()) + " threads, Linux " + u.release;
}

}  // namespace

int main(int argc, char** argv) {
  freshMappings();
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
    // -i reads each input in full, as issue 12's plain peer command does; the 4.1x this bench once
    // reported was measured without it (oiiotool then reads through its image cache).
    oiio += " -i " + passes + " --ch R=" + p + ".R,G=" + p + ".G,B=" + p + ".B";
    if (l > 0) oiio += " --add";
  }
  oiio += " -d float --compression zip -o " + (work / "sum_oiio.exr").string();
  const std::string graphFile = (work / "sum.json").string();
  std::ofstream(graphFile) << nlohmann::json{
      {"prism_graph", 1},
      {"nodes", {{"in", {{"op", "read"}, {"file", "passes.exr"}}},
                 {"sum", {{"op", "add"}, {"inputs", inputs}}},
                 {"out", {{"op", "write"}, {"input", "sum"}, {"file", "sum_prism.exr"}, {"compression", "zip"}}}}}}
                                  .dump(2);
  const char* env = std::getenv("PRISM");
  const std::string binary = env && *env ? env : (fs::absolute(argv[0]).parent_path().parent_path() / "cli/prism").string();
  const std::string prism = binary + " run " + graphFile + " -q --out-dir " + work.string();

  // 1. End to end, interleaved so load from other work hits both alike.
  timeCommand(prism);  // warm the page cache for both
  timeCommand(oiio);
  std::vector<double> tp, to, ratios, cp, co, cpuRatios, startPrism, startOiio, startCpuPrism, startCpuOiio;
  for (int i = 0; i < runs; ++i) {
    double c = 0;
    tp.push_back(timeCommand(prism, &c));
    cp.push_back(c);
    to.push_back(timeCommand(oiio, &c));
    co.push_back(c);
    ratios.push_back(to.back() / tp.back());
    cpuRatios.push_back(co.back() / cp.back());
    startPrism.push_back(timeCommand(binary + " --help >/dev/null", &c));
    startCpuPrism.push_back(c);
    startOiio.push_back(timeCommand("oiiotool --help >/dev/null", &c));
    startCpuOiio.push_back(c);
  }
  const Image a = readExr((work / "sum_prism.exr").string()), b = readExr((work / "sum_oiio.exr").string());
  double maxAbs = 0;
  for (const char* c : {"R", "G", "B"})
    for (size_t i = 0; i < a.pixelCount(); ++i)
      maxAbs = std::max(maxAbs, double(std::fabs((*a.channel(c).data)[i] - (*b.channel(c).data)[i])));

  // 2. In this process: where the time of the graph goes (engine node times).
  std::vector<double> tread, twrite, tengine, tfileAdd;
  graph::LoadOptions lo;
  lo.outDir = work.string();
  for (int i = 0; i < runs; ++i) {
    graph::Graph g = graph::loadGraph(graphFile, nodes::builtinOps(), lo);
    const graph::RunResult r = graph::run(g);
    tread.push_back(r.node("in").seconds);
    tfileAdd.push_back(r.node("sum").seconds);
    twrite.push_back(r.node("out").seconds);
    tengine.push_back(r.seconds);
  }

  // 3. In memory: the engine's fused add on decoded layers, each run followed by the copies of the
  // same bytes, so each ratio compares neighbours in time.
  const Image decoded = readExr(passes);
  gMemoryImage = &decoded;
  std::vector<const float*> in;
  for (int l = 0; l < layers; ++l)
    for (const char* c : {"R", "G", "B"})
      in.push_back(decoded.channel("pass" + std::to_string(l) + "." + c).data->data());
  const size_t npix = decoded.pixelCount();
  const graph::OpRegistry ops = benchOps();
  const std::string memoryGraph = (work / "sum_memory.json").string();
  std::ofstream(memoryGraph) << nlohmann::json{{"prism_graph", 1},
                                               {"nodes",
                                                {{"in", {{"op", "memory"}}},
                                                 {"sum", {{"op", "add"}, {"inputs", inputs}}},
                                                 {"out", {{"op", "discard"}, {"input", "sum"}}}}}}
                                    .dump(2);
  std::vector<std::vector<float>> reused(3, std::vector<float>(npix));
  std::vector<double> tadd, tcopyPlain, tcopyPlane, tcopyReused, rPlain, rPlane, rReused;
  const int memoryRuns = 3 * runs;  // each run is ~0.1 s; more of them steady the medians
  for (int i = 0; i < memoryRuns; ++i) {
    graph::Graph g = graph::loadGraph(memoryGraph, ops, lo);
    tadd.push_back(graph::run(g).node("sum").seconds);
    {
      const auto t = Clock::now();
      std::vector<std::vector<float>> out(3, std::vector<float>(npix));
      copySameBytes(in, {out[0].data(), out[1].data(), out[2].data()}, npix, layers);
      tcopyPlain.push_back(seconds(t));
    }
    {
      const auto t = Clock::now();
      const auto out = newPlanes(3, npix);
      copySameBytes(in, {out[0]->data(), out[1]->data(), out[2]->data()}, npix, layers);
      tcopyPlane.push_back(seconds(t));
    }
    {
      const auto t = Clock::now();
      copySameBytes(in, {reused[0].data(), reused[1].data(), reused[2].data()}, npix, layers);
      tcopyReused.push_back(seconds(t));
    }
    rPlain.push_back(tadd.back() / tcopyPlain.back());
    rPlane.push_back(tadd.back() / tcopyPlane.back());
    rReused.push_back(tadd.back() / tcopyReused.back());
  }
  const double bytes = double(npix) * sizeof(float) * (3 * layers + 3);

  std::printf("bench_graph: %dx%d, %d RGB float layers, zip EXR, %d runs, medians; %s\n", w, h, layers, runs,
              machine().c_str());
  std::printf("end to end   prism run %.3f s   oiiotool %.3f s   oiiotool/prism %.2fx (median of per-run ratios)"
              "   max |prism - oiiotool| %.3g\n",
              median(tp), median(to), median(ratios), maxAbs);
  std::printf("  CPU (user+sys)  prism run %.3f s   oiiotool %.3f s   oiiotool/prism %.2fx (median of per-run ratios)\n",
              median(cp), median(co), median(cpuRatios));
  std::printf("  start-up alone (--help)   prism %.3f s (CPU %.3f s)   oiiotool %.3f s (CPU %.3f s)\n", median(startPrism),
              median(startCpuPrism), median(startOiio), median(startCpuOiio));
  std::printf("in process   read %.3f s   add %.4f s   write %.3f s   engine total %.3f s\n", median(tread),
              median(tfileAdd), median(twrite), median(tengine));
  std::printf("in memory    fused add %.4f s (%.1f GB/s of %.0f MB moved), %d runs; add/copy is the median of "
              "per-run ratios\n",
              median(tadd), bytes / median(tadd) / 1e9, bytes / 1e6, memoryRuns);
  std::printf("  copy of the same bytes, fresh std::vector destination  %.4f s (%.1f GB/s)  add/copy %.2f\n",
              median(tcopyPlain), bytes / median(tcopyPlain) / 1e9, median(rPlain));
  std::printf("  copy of the same bytes, fresh newPlanes destination    %.4f s (%.1f GB/s)  add/copy %.2f\n",
              median(tcopyPlane), bytes / median(tcopyPlane) / 1e9, median(rPlane));
  std::printf("  copy of the same bytes, reused destination (no faults) %.4f s (%.1f GB/s)  add/copy %.2f\n",
              median(tcopyReused), bytes / median(tcopyReused) / 1e9, median(rReused));
  return 0;
}

// Renderer throughput and where the time goes, on the demo scene (docs/performance.md).
//
//   bench_render [--width 640 --height 480 --spp 16 --runs 5 --csv FILE]   throughput and breakdown
//   bench_render --memory [--width 1920 --height 1080]                      peak memory vs passes written
//
// Times are medians over --runs. The breakdown is by difference of variants run in the same
// process: primary rays alone (the P pass), all passes with shadows switched off, all passes.
#include "bench/bench_common.h"
#include "core/image_io.h"
#include "renderer/render.h"

#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

using namespace prism;
using namespace prism::bench;

namespace {

struct Variant {
  const char* name;
  std::vector<std::string> passes;
  bool shadows;
};

int memoryBench(int argc, char** argv) {
  Scene scene = loadScene(std::string(PRISM_SOURCE_DIR) + "/graphs/scenes/lecture.json");
  RenderOptions opt;
  opt.width = argInt(argc, argv, "--width", 1920);
  opt.height = argInt(argc, argv, "--height", 1080);
  opt.spp = 1;
  RenderResult r = render(scene, opt);
  const std::string file = (std::filesystem::temp_directory_path() / "prism_bench_memory.exr").string();
  writeExr(r.image, file);
  std::filesystem::remove(file);
  double passBytes = double(r.image.channels().size()) * double(r.image.pixelCount()) * sizeof(float);
  rusage usage;
  getrusage(RUSAGE_SELF, &usage);
  const double peak = double(usage.ru_maxrss) * 1024.0;
  std::printf("memory: %dx%d, %zu channels, passes %.1f MiB, peak RSS %.1f MiB, ratio %.2f\n", opt.width, opt.height,
              r.image.channels().size(), passBytes / 1048576.0, peak / 1048576.0, peak / passBytes);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (hasFlag(argc, argv, "--memory")) return memoryBench(argc, argv);
  const int width = argInt(argc, argv, "--width", 640), height = argInt(argc, argv, "--height", 480);
  const int spp = argInt(argc, argv, "--spp", 16), runs = argInt(argc, argv, "--runs", 5);
  const char* csvPath = argStr(argc, argv, "--csv", nullptr);
  const std::string sceneFile = std::string(PRISM_SOURCE_DIR) + "/graphs/scenes/lecture.json";
  Scene scene = loadScene(sceneFile);
  Scene unshadowed = loadScene(sceneFile);
  for (auto& l : unshadowed.lights) l.castShadows = false;

  const Variant variants[] = {{"primary rays only (P)", {"P"}, true},
                              {"all passes, no shadows", {}, false},
                              {"all passes", {}, true}};
  const int hw = int(std::thread::hardware_concurrency());
  std::FILE* csv = csvPath ? std::fopen(csvPath, "w") : nullptr;
  if (csv) std::fprintf(csv, "variant,threads,median_s,build_s,primary_rays,shadow_rays,rays_per_s_per_thread\n");
  std::printf("demo scene %dx%d, %d spp, median of %d runs, %d hardware threads\n", width, height, spp, runs, hw);
  double medians[3][2] = {};
  for (int threads : {1, hw}) {
    for (int v = 0; v < 3; ++v) {
      RenderOptions opt;
      opt.width = width;
      opt.height = height;
      opt.spp = spp;
      opt.threads = threads;
      opt.passes = variants[v].passes;
      std::vector<double> times, builds;
      RenderStats stats;
      for (int r = 0; r < runs; ++r) {
        RenderResult res = render(variants[v].shadows ? scene : unshadowed, opt);
        times.push_back(res.stats.renderSeconds);
        builds.push_back(res.stats.buildSeconds);
        stats = res.stats;
      }
      const double t = median(times);
      medians[v][threads == 1 ? 0 : 1] = t;
      const double perThread = double(stats.rays()) / t / threads;
      std::printf("  %-24s threads %d: %.3f s, build %.4f s, %.2fM primary + %.2fM shadow rays, %.2fM rays/s per thread\n",
                  variants[v].name, threads, t, median(builds), stats.primaryRays / 1e6, stats.shadowRays / 1e6,
                  perThread / 1e6);
      if (csv)
        std::fprintf(csv, "%s,%d,%.5f,%.5f,%llu,%llu,%.0f\n", variants[v].name, threads, t, median(builds),
                     (unsigned long long)stats.primaryRays, (unsigned long long)stats.shadowRays, perThread);
    }
    if (threads == hw && hw == 1) break;
  }
  // Breakdown at one thread, by difference.
  const double primary = medians[0][0], noShadow = medians[1][0], full = medians[2][0];
  std::printf("breakdown (1 thread): primary tracing %.3f s (%.0f%%), shading + pass writing %.3f s (%.0f%%), "
              "shadow tracing %.3f s (%.0f%%)\n",
              primary, 100 * primary / full, noShadow - primary, 100 * (noShadow - primary) / full, full - noShadow,
              100 * (full - noShadow) / full);
  // EXR write of the full pass set.
  RenderOptions opt;
  opt.width = width;
  opt.height = height;
  opt.spp = 1;
  RenderResult res = render(scene, opt);
  const std::string file = (std::filesystem::temp_directory_path() / "prism_bench_render.exr").string();
  std::vector<double> writes;
  for (int r = 0; r < runs; ++r) {
    auto t0 = std::chrono::steady_clock::now();
    writeExr(res.image, file);
    writes.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  std::filesystem::remove(file);
  std::printf("EXR write (%zu channels, zip, float): %.3f s; as a share of a %d-spp frame on %d threads: %.0f%%\n",
              res.image.channels().size(), median(writes), spp, hw, 100 * median(writes) / (medians[2][1] + median(writes)));
  if (csv) std::fclose(csv);
  return 0;
}

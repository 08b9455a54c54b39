// Issue 17: error against time for the three indirect methods on the Lambert Cornell box (the
// scene of the Cycles 3.4 comparison), charted by bench/indirect.gp with Cycles' figures.
//
//   bench_indirect [--size 128 --threads 2 --reference-spp 2048 --max-seconds 11 --out DIR]
//                  [--only NAME] [--scene ../shared/data/blender/cornell/cornell_lambert.json]
//
// --only: the configuration of that name, or those whose names hold it.
//
// The reference is the mean of two path-traced renders of --reference-spp each, of other seeds
// than the measured renders. Each RMSE printed is the beauty's against it, with the reference's
// own noise taken out: e² = e_measured² − σ_ref², σ_ref² = RMSE(A, B)² / 4 for the mean of two
// independent renders A and B. Each configuration doubles its spp from 1 until its render takes
// --max-seconds or its error is under 0.004. The time of a point is the render's CPU time divided
// by --threads (photon shooting and the kd-tree included), medians of 3 below 16 spp: the VM is
// shared, and CPU time is what an idle machine's wall clock would be, near enough; the wall clock
// is in the CSV beside it. Writes DIR/indirect.csv (id, config, spp,
// seconds, rmse, rmse_measured) and prints each configuration's time to RMSE 0.02 and 0.005
// (log-log interpolation between the points that bracket it).
#include "bench/bench_common.h"
#include "core/image_io.h"
#include "renderer/render.h"

#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

using namespace prism;
using namespace prism::bench;
using nlohmann::json;

namespace {

json readJson(const std::string& file) {
  std::ifstream in(file);
  return json::parse(in);
}

double meanSquare(const Image& a, const Image& b) {
  double sum = 0;
  size_t n = 0;
  for (const char* c : {"R", "G", "B"}) {
    const auto &x = *a.channel(c).data, &y = *b.channel(c).data;
    for (size_t i = 0; i < x.size(); ++i, ++n) sum += double(x[i] - y[i]) * double(x[i] - y[i]);
  }
  return sum / double(n);
}

// User and system time of the whole process so far: on a VM shared with other builds, the render's
// CPU time divided by its threads is nearer what an idle machine's wall clock would be.
double cpuSeconds() {
  rusage u;
  getrusage(RUSAGE_SELF, &u);
  return double(u.ru_utime.tv_sec + u.ru_stime.tv_sec) + 1e-6 * double(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

struct Config {
  std::string name;
  json settings;  // merged into the scene's settings
};

struct Point {
  int spp;
  double seconds, rmse;  // seconds: CPU time / threads
};

// Time to reach `target`, interpolated in log-log between the points bracketing it; < 0 if never.
double timeTo(const std::vector<Point>& pts, double target) {
  for (size_t i = 0; i < pts.size(); ++i) {
    if (pts[i].rmse > target) continue;
    if (i == 0) return pts[0].seconds;
    const Point &a = pts[i - 1], &b = pts[i];
    const double t = (std::log(target) - std::log(a.rmse)) / (std::log(b.rmse) - std::log(a.rmse));
    return std::exp(std::log(a.seconds) + t * (std::log(b.seconds) - std::log(a.seconds)));
  }
  return -1;
}

// The least-squares slope of log(rmse) against log(spp).
double slope(const std::vector<Point>& pts) {
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (const Point& p : pts) {
    const double x = std::log(double(p.spp)), y = std::log(p.rmse);
    sx += x, sy += y, sxx += x * x, sxy += x * y;
  }
  const double n = double(pts.size());
  return (n * sxy - sx * sy) / (n * sxx - sx * sx);
}

}  // namespace

int main(int argc, char** argv) {
  freshMappings();
  const int size = argInt(argc, argv, "--size", 128);
  const int threads = argInt(argc, argv, "--threads", 2);
  const int referenceSpp = argInt(argc, argv, "--reference-spp", 2048);
  const double maxSeconds = argDouble(argc, argv, "--max-seconds", 11);
  const std::string out = argStr(argc, argv, "--out", "bench-out");
  const std::string only = argStr(argc, argv, "--only", "");
  std::string sceneFile = argStr(argc, argv, "--scene", "");
  json base;
  if (!sceneFile.empty()) {
    base = readJson(sceneFile);
  } else {
    // graphs/scenes/cornell.json with the ball made Lambert: cornell_lambert.json's scene.
    sceneFile = std::string(PRISM_SOURCE_DIR) + "/graphs/scenes/cornell.json";
    base = readJson(sceneFile);
    base["materials"]["mirror"] = {{"model", "lambert"}, {"Cs", {0.9, 0.9, 0.9}}, {"Kd", 1.0}, {"Ka", 0}};
  }
  base["camera"]["resolution"] = {size, size};
  std::filesystem::create_directories(out);

  auto sceneWith = [&](const json& settings) {
    json s = base;
    for (auto it = settings.begin(); it != settings.end(); ++it) s["settings"][it.key()] = it.value();
    return parseScene(s, sceneFile);
  };
  RenderOptions opt;
  opt.passes = {"beauty"};
  opt.threads = threads;
  opt.progress = false;

  // The two references are kept in DIR (they take longest) and read back by a later run of the
  // same size and spp.
  const Scene refScene = sceneWith({{"indirect_method", "path"}});
  auto referenceRender = [&](uint32_t seed) {
    const std::string file = out + "/reference_" + std::to_string(size) + "_" + std::to_string(referenceSpp) + "_" +
                             std::to_string(seed) + ".exr";
    if (std::filesystem::exists(file)) return readExr(file);
    std::fprintf(stderr, "reference: %d spp, path, seed %u...\n", referenceSpp, seed);
    RenderOptions r = opt;
    r.spp = referenceSpp;
    r.seed = seed;
    Image image = render(refScene, r).image;
    writeExr(image, file);
    return image;
  };
  const Image refA = referenceRender(9001), refB = referenceRender(9002);
  Image reference(refA.dataWindow(), refA.displayWindow());
  for (const char* c : {"R", "G", "B"}) {
    std::vector<float> m(*refA.channel(c).data);
    const auto& b = *refB.channel(c).data;
    for (size_t i = 0; i < m.size(); ++i) m[i] = 0.5f * (m[i] + b[i]);
    reference.addChannel(c, std::move(m));
  }
  const double refVariance = meanSquare(refA, refB) / 4.0;
  std::printf("reference noise (RMSE of the mean of two): %.6f\n", std::sqrt(refVariance));

  const std::vector<Config> configs = {
      {"gather (indirect_samples 4)", {{"indirect_method", "gather"}, {"indirect_samples", 4}}},
      {"gather (indirect_samples 1)", {{"indirect_method", "gather"}, {"indirect_samples", 1}}},
      {"path", {{"indirect_method", "path"}}},
      {"gather (indirect_samples 2)", {{"indirect_method", "gather"}, {"indirect_samples", 2}}},
      {"path, roulette_depth 1", {{"indirect_method", "path"}, {"roulette_depth", 1}}},
      {"photon, final gather 1, 50k", {{"indirect_method", "photon"}, {"indirect_samples", 1}, {"photon_count", 50000}}},
      {"photon, final gather 1, 400k",
       {{"indirect_method", "photon"}, {"indirect_samples", 1}, {"photon_count", 400000}}},
      {"photon, direct estimate, 400k k=100",
       {{"indirect_method", "photon"}, {"photon_final_gather", false}, {"photon_count", 400000}, {"photon_nearest", 100}}},
      {"photon, direct estimate, 2M k=400",
       {{"indirect_method", "photon"}, {"photon_final_gather", false}, {"photon_count", 2000000}, {"photon_nearest", 400}}},
  };
  std::ofstream csv(out + "/indirect.csv");
  csv << "id,config,spp,seconds,rmse,rmse_measured,wall_seconds\n";
  std::printf("%-38s %8s %10s %10s %7s\n", "config", "->0.02 s", "->0.005 s", "min rmse", "slope");
  for (size_t id = 0; id < configs.size(); ++id) {
    const Config& c = configs[id];
    // --only NAME: that configuration, where one is named so; else those whose name holds NAME.
    const bool exact = std::any_of(configs.begin(), configs.end(), [&](const Config& k) { return k.name == only; });
    if (!only.empty() && (exact ? c.name != only : c.name.find(only) == std::string::npos)) continue;
    const Scene scene = sceneWith(c.settings);
    std::vector<Point> pts;
    for (int spp = 1;; spp *= 2) {
      opt.spp = spp;
      opt.seed = 7;
      std::vector<double> times, walls;
      Image image;
      for (int r = 0; r < (spp < 16 ? 3 : 1); ++r) {
        const auto t0 = std::chrono::steady_clock::now();
        const double c0 = cpuSeconds();
        image = render(scene, opt).image;
        times.push_back((cpuSeconds() - c0) / double(threads));
        walls.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
      }
      const double measured = meanSquare(image, reference);
      const double e = std::sqrt(std::max(measured - refVariance, 0.0));
      pts.push_back({spp, median(times), e});
      std::string csvName = c.name;  // gnuplot splits quoted fields at commas too
      std::replace(csvName.begin(), csvName.end(), ',', ';');
      csv << id << "," << csvName << "," << spp << "," << pts.back().seconds << "," << e << "," << std::sqrt(measured)
          << "," << median(walls) << "\n";
      csv.flush();
      std::fprintf(stderr, "  %-38s %6d spp %8.3f s cpu/thread %8.3f s wall  rmse %.5f\n", c.name.c_str(), spp,
                   pts.back().seconds, median(walls), e);
      if (pts.back().seconds > maxSeconds || e < 0.004 || spp >= 65536) break;
    }
    double minE = pts[0].rmse;
    for (const Point& p : pts) minE = std::min(minE, p.rmse);
    // The slope over the points above 0.005, where the reference's noise is small beside them.
    std::vector<Point> fit;
    for (const Point& p : pts)
      if (p.spp >= 4 && p.rmse > 0.005) fit.push_back(p);
    std::printf("%-38s %8.2f %10.2f %10.5f %7.3f\n", c.name.c_str(), timeTo(pts, 0.02), timeTo(pts, 0.005), minE,
                fit.size() >= 2 ? slope(fit) : 0.0);
    std::fflush(stdout);
  }
  std::fprintf(stderr, "wrote %s/indirect.csv\n", out.c_str());
  return 0;
}

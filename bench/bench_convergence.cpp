// Error against time for the renderer's Monte Carlo parts and its bounce limit (docs/performance.md,
// charts by bench/convergence.gp).
//
//   bench_convergence [--size 48 --reference-spp 4096 --max-spp 1024 --out DIR]
//
// Writes DIR/convergence.csv (method, spp, seconds, rmse) for
//   indirect: the Cornell box's indirect pass, one hemisphere sample per camera sample;
//   soft:     the diffuse pass under a point light of radius 0.5, one shadow ray per camera sample;
// each against a reference at --reference-spp with another seed, and DIR/bounces.csv (depth,
// seconds, rmse) for the beauty of two mirrors facing each other at reflection depths 1..6
// against depth 8 (one sample per pixel: mirror reflection is deterministic, so the error is the
// bounce limit's alone). Times are medians of 3 runs below 256 spp, single runs above.
#include "bench/bench_common.h"
#include "renderer/render.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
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

double rmse(const Image& a, const Image& b, const std::string& layer) {
  double sum = 0;
  size_t n = 0;
  for (const char* c : {"R", "G", "B"}) {
    const std::string name = layer.empty() ? c : layer + "." + c;
    const auto &x = *a.channel(name).data, &y = *b.channel(name).data;
    for (size_t i = 0; i < x.size(); ++i, ++n) sum += double(x[i] - y[i]) * double(x[i] - y[i]);
  }
  return std::sqrt(sum / double(n));
}

struct Timed {
  Image image;
  double seconds;
};

Timed timedRender(const Scene& scene, RenderOptions opt, int runs) {
  std::vector<double> times;
  Image image;
  for (int r = 0; r < runs; ++r) {
    auto t0 = std::chrono::steady_clock::now();
    image = render(scene, opt).image;
    times.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  std::sort(times.begin(), times.end());
  return {std::move(image), times[times.size() / 2]};
}

json cornell(int size) {
  json s = readJson(std::string(PRISM_SOURCE_DIR) + "/graphs/scenes/cornell.json");
  s["camera"]["resolution"] = {size, size};
  return s;
}

json softShadowScene(int size) {
  return {{"prism_scene", 1},
          {"camera", {{"from", {0, 4, 3}}, {"to", {0, 0, 0}}, {"fov", 45}, {"resolution", {size, size}}}},
          {"materials", {{"floor", {{"model", "lambert"}, {"Kd", 1.0}}}}},
          {"lights", {{{"type", "point"}, {"from", {0, 3, 0}}, {"intensity", 9}, {"radius", 0.5}, {"samples", 1}}}},
          {"objects",
           {{{"type", "plane"}, {"size", 20}, {"material", "floor"}},
            {{"type", "sphere"}, {"center", {0, 0.6, 0}}, {"radius", 0.4}, {"material", "floor"}}}}};
}

}  // namespace

int main(int argc, char** argv) {
  const int size = argInt(argc, argv, "--size", 48);
  const int referenceSpp = argInt(argc, argv, "--reference-spp", 4096);
  const int maxSpp = argInt(argc, argv, "--max-spp", 1024);
  const std::string out = argStr(argc, argv, "--out", "bench-out");
  std::filesystem::create_directories(out);

  std::ofstream csv(out + "/convergence.csv");
  csv << "method,spp,seconds,rmse\n";
  json indirectScene = cornell(size);
  indirectScene["settings"]["indirect_samples"] = 1;
  indirectScene["settings"]["indirect_depth"] = 1;
  indirectScene["settings"]["reflection_depth"] = 0;
  struct Case {
    const char* method;
    Scene scene;
    std::string pass;
  };
  std::vector<Case> cases;
  cases.push_back({"indirect", parseScene(indirectScene, "cornell.json"), "indirect"});
  cases.push_back({"soft", parseScene(softShadowScene(size), "soft.json"), "diffuse"});
  for (auto& c : cases) {
    RenderOptions opt;
    opt.passes = {c.pass};
    opt.spp = referenceSpp;
    opt.seed = 4242;
    std::fprintf(stderr, "%s: reference at %d spp...\n", c.method, referenceSpp);
    const Image reference = render(c.scene, opt).image;
    for (int spp = 1; spp <= maxSpp; spp *= 2) {
      opt.spp = spp;
      opt.seed = 7;
      Timed t = timedRender(c.scene, opt, spp < 256 ? 3 : 1);
      const double e = rmse(t.image, reference, c.pass);
      csv << c.method << "," << spp << "," << t.seconds << "," << e << "\n";
      std::printf("%-9s %5d spp  %9.4f s  rmse %.6f\n", c.method, spp, t.seconds, e);
    }
  }

  // Two mirrors facing each other across the Cornell box: the back wall and the ball.
  json mirrors = cornell(size * 2);
  mirrors["settings"]["indirect_samples"] = 0;
  mirrors["materials"]["white"]["reflection"] = {{"Kr", 0.7}};
  std::ofstream bounces(out + "/bounces.csv");
  bounces << "depth,seconds,rmse\n";
  RenderOptions opt;
  opt.passes = {"beauty"};
  opt.spp = 1;
  mirrors["settings"]["reflection_depth"] = 8;
  const Image reference = render(parseScene(mirrors, "mirrors.json"), opt).image;
  for (int depth = 0; depth <= 6; ++depth) {
    mirrors["settings"]["reflection_depth"] = depth;
    Timed t = timedRender(parseScene(mirrors, "mirrors.json"), opt, 5);
    const double e = rmse(t.image, reference, "");
    bounces << depth << "," << t.seconds << "," << e << "\n";
    std::printf("depth %d  %9.4f s  rmse %.6f\n", depth, t.seconds, e);
  }
  std::fprintf(stderr, "wrote %s/convergence.csv and %s/bounces.csv\n", out.c_str(), out.c_str());
  return 0;
}

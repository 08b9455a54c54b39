// Relighting from passes against re-rendering the same change (docs/performance.md, "Relight").
//
//   bench_relight [--scene FILE] [--threads 2] [--runs 5] [--csv DIR]
//
// 1. Time per frame at 1920x1080: relight::run for 1, 4 and 16 point lights, as the node runs it
//    (fresh output planes, mapped as a one-shot run maps them) and as an interactive loop would
//    (the kernel on reused buffers), against render() of the scene with those lights at
//    1 spp (diffuse and specular passes, shadows on), in the same process. Medians over --runs.
// 2. Error against time at 320x180: relight, relight with screen-space shadows, and a full
//    re-render at 1..64 spp, each against a 256-spp render with shadows. The relight's passes are
//    rendered at the same spp as its point; its time is the relight alone (the passes exist already).
//    Error: RMS of diffuse + specular over the frame, relative to the reference's peak.
//    CSV for bench/relight_error_time.gp.
#include "bench/bench_common.h"
#include "core/json_reader.h"
#include "core/plane.h"
#include "nodes/relight.h"
#include "renderer/render.h"

#include <algorithm>
#include <cstdlib>
#include <chrono>
#include <ctime>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

using namespace prism;
using namespace prism::bench;
using nlohmann::json;

namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }
// PRISM_BENCH_NO_SSS=1 skips the screen-space-shadow runs (whose march dominates a profile).
// CPU seconds of the whole process: on a machine shared with other jobs, wall time measures the
// neighbours too; CPU time divided by the thread count is what dedicated cores would take.
double cpuNow() {
  timespec t;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return double(t.tv_sec) + 1e-9 * double(t.tv_nsec);
}

// n point lights on a ring above the scene, warm to cool.
json ringLights(int n, bool sss) {
  json out = json::array();
  for (int i = 0; i < n; ++i) {
    const double a = 2 * M_PI * (i + 0.5) / n;
    json l = {{"type", "point"}, {"name", "l" + std::to_string(i)}, {"from", {5 * std::cos(a), 6.0, 5 * std::sin(a) + 2}},
              {"intensity", 32.0 / n}, {"color", {1.0, 0.7 + 0.3 * i / std::max(1, n - 1), 0.9}}};
    if (sss) {
      l["screen_space_shadows"] = true;
      l["steps"] = 48;
      l["thickness"] = 1.5;
    }
    out.push_back(l);
  }
  return out;
}

struct Passes {
  Image image;
  relight::Setup setup;
  relight::Inputs inputs;
};

// The geometry passes of `scene` and a relight setup from its own header, as the relight node builds it.
Passes geometry(const json& scene, int w, int h, int spp, int threads) {
  RenderOptions o;
  o.width = w;
  o.height = h;
  o.spp = spp;
  o.threads = threads;
  o.passes = {"beauty", "N", "P", "albedo", "material", "depth"};
  Passes p;
  p.image = render(parseScene(scene, "bench.json"), o).image;
  for (const auto& m : relight::parseHeaderMaterials(p.image.attributes.at("prism:materials"), "bench")) {
    p.setup.materials.push_back(m.model);
    p.setup.reflections.push_back(m.reflection);
  }
  p.setup.perId = true;
  p.setup.camera = *p.image.camera;
  auto planes = [&](const std::string& layer) {
    relight::Planes3 q;
    const char* xyz[] = {"X", "Y", "Z"};
    const char* rgb[] = {"R", "G", "B"};
    for (int c = 0; c < 3; ++c)
      q[size_t(c)] = p.image.channel(layer + "." + (layer == "albedo" ? rgb[c] : xyz[c])).data->data();
    return q;
  };
  p.inputs.width = w;
  p.inputs.height = h;
  p.inputs.N = planes("N");
  p.inputs.P = planes("P");
  p.inputs.albedo = planes("albedo");
  p.inputs.id = p.image.channel("material.id").data->data();
  p.inputs.depth = p.image.channel("depth.Z").data->data();
  p.inputs.coverage = p.image.channel("A").data->data();
  return p;
}

struct Relit {
  std::vector<std::vector<float>> planes;  // diffuse RGB, specular RGB
  double seconds, cpu;
};

// One relight as the node runs it: fresh output buffers, then the kernel. With `reuse`, the same
// buffers every frame (an interactive loop): the kernel alone.
Relit relightOnce(Passes& p, const json& lights, int threads, std::vector<std::vector<float>>* reuse = nullptr) {
  const auto t0 = Clock::now();
  const double c0 = cpuNow();
  p.setup.lights = relight::parseLights(lights, "bench", "$.lights");
  const size_t n = size_t(p.inputs.width) * size_t(p.inputs.height);
  Relit r;
  if (!reuse)
    for (int c = 0; c < 6; ++c) r.planes.push_back(std::move(*newPlane(n)));  // as the node allocates
  std::vector<std::vector<float>>& planes = reuse ? *reuse : r.planes;
  relight::Outputs out;
  for (int c = 0; c < 3; ++c) {
    out.diffuse[size_t(c)] = planes[size_t(c)].data();
    out.specular[size_t(c)] = planes[size_t(3 + c)].data();
  }
  relight::run(p.setup, p.inputs, out, threads);
  r.seconds = since(t0);
  r.cpu = cpuNow() - c0;
  return r;
}

double rmsError(const std::vector<std::vector<float>>& planes, const Image& ref) {
  const char* names[] = {"diffuse.R", "diffuse.G", "diffuse.B", "specular.R", "specular.G", "specular.B"};
  double sum = 0, peak = 0;
  size_t count = 0;
  for (int c = 0; c < 6; ++c) {
    const auto& want = *ref.channel(names[c]).data;
    for (size_t i = 0; i < want.size(); ++i) {
      const double d = double(planes[size_t(c)][i]) - want[i];
      sum += d * d;
      peak = std::max(peak, double(want[i]));
      ++count;
    }
  }
  return std::sqrt(sum / double(count)) / peak;
}

std::vector<std::vector<float>> planesOf(const Image& im) {
  std::vector<std::vector<float>> out;
  for (const char* n : {"diffuse.R", "diffuse.G", "diffuse.B", "specular.R", "specular.G", "specular.B"})
    out.push_back(*im.channel(n).data);
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  freshMappings();
  const std::string sceneFile = argStr(argc, argv, "--scene", PRISM_SOURCE_DIR "/graphs/scenes/lecture.json");
  const int threads = argInt(argc, argv, "--threads", 2);
  const int runs = argInt(argc, argv, "--runs", 5);
  const std::string csvDir = argStr(argc, argv, "--csv", "");
  const json scene = readJsonFile(sceneFile);

  std::printf("# relight vs re-render, %s, %d threads\n", sceneFile.c_str(), threads);
  auto t0 = Clock::now();
  Passes hd = geometry(scene, 1920, 1080, 1, threads);
  std::printf("geometry passes at 1920x1080, 1 spp: %.3f s (once)\n", since(t0));
  std::printf("%-7s %11s %11s %11s %11s %11s %11s %11s %14s\n", "lights", "relight_ms", "rel_cpu_ms", "kernel_ms",
              "kern_cpu_ms", "render_ms", "ren_cpu_ms", "ratio_cpu", "relight_sss_ms");
  FILE* speed = csvDir.empty() ? nullptr : std::fopen((csvDir + "/relight_speed.csv").c_str(), "w");
  if (speed) std::fprintf(speed, "lights,relight_s,relight_cpu_s,kernel_s,kernel_cpu_s,relight_sss_s,render_s,render_cpu_s\n");
  std::vector<std::vector<float>> reused(6, std::vector<float>(size_t(1920) * 1080));
  // One untimed relight first: the allocator's first 8 MB planes come from fresh pages (page
  // faults); later frames reuse freed memory, as an interactive relight loop would.
  relightOnce(hd, ringLights(1, false), threads);
  for (int n : {1, 4, 16}) {
    std::vector<double> rt, rc, kt, kc, st, rr, rrc;
    for (int k = 0; k < runs; ++k) {
      const Relit r = relightOnce(hd, ringLights(n, false), threads);
      rt.push_back(r.seconds);
      rc.push_back(r.cpu);
      const Relit q = relightOnce(hd, ringLights(n, false), threads, &reused);
      kt.push_back(q.seconds);
      kc.push_back(q.cpu);
    }
    if (!std::getenv("PRISM_BENCH_NO_SSS"))
      for (int k = 0; k < std::max(1, runs / 2); ++k) st.push_back(relightOnce(hd, ringLights(n, true), threads).seconds);
    if (st.empty()) st.push_back(0.0);
    json changed = scene;
    changed["lights"] = ringLights(n, false);
    const Scene s = parseScene(changed, "bench.json");
    RenderOptions o;
    o.width = 1920;
    o.height = 1080;
    o.spp = 1;
    o.threads = threads;
    o.passes = {"diffuse", "specular"};
    for (int k = 0; k < std::max(1, runs / 2); ++k) {
      const auto r0 = Clock::now();
      const double c0 = cpuNow();
      render(s, o);
      rr.push_back(since(r0));
      rrc.push_back(cpuNow() - c0);
    }
    const double a = median(rt), ac = median(rc), b = median(rr), bc = median(rrc), c = median(st);
    const double ka = median(kt), kca = median(kc);
    std::printf("%-7d %11.1f %11.1f %11.1f %11.1f %11.1f %11.1f %11.4f %14.1f\n", n, a * 1e3, ac * 1e3, ka * 1e3,
                kca * 1e3, b * 1e3, bc * 1e3, ac / bc, c * 1e3);
    if (speed) std::fprintf(speed, "%d,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f\n", n, a, ac, ka, kca, c, b, bc);
  }
  if (speed) std::fclose(speed);

  for (int i = 1; i < argc; ++i)
    if (!std::strcmp(argv[i], "--speed-only")) return 0;
  // Error against time at a small size: the change is two new lights with shadows.
  const int w = argInt(argc, argv, "--error-width", 320), h = argInt(argc, argv, "--error-height", 180);
  json change = scene;
  json lights = ringLights(2, false);
  for (const auto& l : scene["lights"])
    if (l["type"] == "ambient") lights.push_back(l);
  change["lights"] = lights;
  json sssLights = ringLights(2, true);
  json relightLights = ringLights(2, false);
  const Scene changed = parseScene(change, "bench.json");
  RenderOptions ro;
  ro.width = w;
  ro.height = h;
  ro.threads = threads;
  ro.passes = {"diffuse", "specular"};
  ro.spp = argInt(argc, argv, "--reference-spp", 256);
  t0 = Clock::now();
  const Image reference = render(changed, ro).image;
  std::printf("\n# error vs time at %dx%d against a %d-spp render with shadows (%.1f s)\n", w, h, ro.spp, since(t0));
  std::printf("%-16s %5s %12s %12s\n", "method", "spp", "seconds", "rms/peak");
  FILE* err = csvDir.empty() ? nullptr : std::fopen((csvDir + "/relight_error_time.csv").c_str(), "w");
  if (err) std::fprintf(err, "method,spp,seconds,rms\n");
  for (int spp : {1, 4, 16, 64}) {
    Passes p = geometry(scene, w, h, spp, threads);
    std::vector<double> tr, ts;
    double er = 0, es = 0;
    for (int k = 0; k < runs; ++k) {
      Relit a = relightOnce(p, relightLights, threads);
      Relit b = relightOnce(p, sssLights, threads);
      tr.push_back(a.seconds);
      ts.push_back(b.seconds);
      er = rmsError(a.planes, reference);
      es = rmsError(b.planes, reference);
    }
    ro.spp = spp;
    std::vector<double> tf;
    double ef = 0;
    for (int k = 0; k < std::max(1, runs / 2); ++k) {
      const auto r0 = Clock::now();
      const Image im = render(changed, ro).image;
      tf.push_back(since(r0));
      ef = rmsError(planesOf(im), reference);
    }
    const struct {
      const char* name;
      double t, e;
    } rows[] = {{"relight", median(tr), er}, {"relight+sss", median(ts), es}, {"render", median(tf), ef}};
    for (const auto& r : rows) {
      std::printf("%-16s %5d %12.5f %12.5f\n", r.name, spp, r.t, r.e);
      if (err) std::fprintf(err, "%s,%d,%.6f,%.6f\n", r.name, spp, r.t, r.e);
    }
  }
  if (err) std::fclose(err);
  return 0;
}

// vectorblur on make_motion.py's Cycles shots against Cycles' motion blur (docs/motion-blur.md).
//
//   bench_motion_blur SHOT_DIR... [--repeat N] [--csv FILE]
//   bench_motion_blur --hd SHOT_DIR [--repeat N]
//   bench_motion_blur --prism SCENE.json... [--truth-spp N] [--repeat N] [--csv FILE]
//
// With --prism, each scene (graphs/scenes/motion.json, motion_pan.json) is rendered at its frame
// under a 180-degree shutter centred on it, [-0.25, 0.25]: the truth with the renderer's own motion
// blur at --truth-spp (default 1024, seed 7); the passes without the shutter at the scene's spp,
// with the motion pass (u v bu bv) and depth, which vectorblur blurs at 1 to 64 samples; and the
// ray-traced blur at 1 to 256 spp, each timed whole (build and trace; median of N up to 16 spp,
// one run above). The band's edges are those between materials.
//
// Each SHOT_DIR holds make_motion.py's passes.exr, motion_blur.exr and motion_blur_clean.exr, and
// optionally bench/motion_blur.py's blender_vectorblur_*.exr and blender_vectorblur_times.json
// (Blender's Vector Blur node over a grid of its settings). Prints, per shot, the RGB RMSE against motion_blur_clean.exr over
// the frame and in the moving-edge band, each as a fraction of the unblurred image's, and the
// median time of vectorblur over N runs (default 5); --csv writes the rows as
// shot,method,frame,band,ms (fractions of the unblurred error) for bench/motion_blur.gp. With --hd, only times: the shot's passes
// enlarged 6x by pixel replication (vectors 6x, max_length 6 x 64) and cut to 1920x1080.
//
// The moving-edge band: every pair of 4-neighbours on different objects (IndexOB) whose vectors
// differ by more than half a pixel is an edge where one thing passes another; the band is every
// pixel within that pair's longest half-shutter motion + 2 px of it.
#include "core/image_io.h"
#include "nodes/motion/vectorblur.h"
#include "renderer/render.h"
#include "renderer/scene.h"

#include <nlohmann/json.hpp>
#include <tbb/global_control.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <string>
#include <vector>

using namespace prism;
using namespace prism::nodes::motion;

namespace {

const std::vector<float>& plane(const Image& im, const std::string& name) { return *im.channel(name).data; }

// Objects told apart by `id`, `X` `Y` a motion in pixels (its sign does not matter).
std::vector<uint8_t> movingEdgeBand(int w, int h, const std::vector<float>& id, const std::vector<float>& X,
                                    const std::vector<float>& Y, float shutter) {
  std::vector<uint8_t> band(size_t(w) * h, 0);
  auto mark = [&](int cx, int cy, float r) {
    const int R = int(std::ceil(r));
    for (int y = std::max(0, cy - R); y <= std::min(h - 1, cy + R); ++y)
      for (int x = std::max(0, cx - R); x <= std::min(w - 1, cx + R); ++x)
        if (float((x - cx) * (x - cx) + (y - cy) * (y - cy)) <= r * r) band[size_t(y) * w + x] = 1;
  };
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const size_t p = size_t(y) * w + x;
      for (const auto& [dx, dy] : {std::pair{1, 0}, std::pair{0, 1}}) {
        if (x + dx >= w || y + dy >= h) continue;
        const size_t q = size_t(y + dy) * w + x + dx;
        if (id[p] == id[q]) continue;
        const float rel = std::hypot(X[p] - X[q], Y[p] - Y[q]);
        if (rel <= 0.5f) continue;
        const float reach = 0.5f * shutter * std::max(std::hypot(X[p], Y[p]), std::hypot(X[q], Y[q])) + 2.0f;
        mark(x, y, reach);
      }
    }
  return band;
}

std::vector<uint8_t> movingEdgeBand(const Image& passes, float shutter) {
  return movingEdgeBand(passes.width(), passes.height(), plane(passes, "ViewLayer.IndexOB.X"),
                        plane(passes, "ViewLayer.Vector.X"), plane(passes, "ViewLayer.Vector.Y"), shutter);
}

struct Score {
  double frame = 0, band = 0;
};

Score rmse(const Image& a, const std::string& la, const Image& truth, const std::vector<uint8_t>& band,
           const std::string& truthLayer = "ViewLayer.Combined.") {
  double s = 0, sb = 0;
  size_t n = 0, nb = 0;
  for (const char* c : {"R", "G", "B"}) {
    const auto& pa = plane(a, la + c);
    const auto& pt = plane(truth, truthLayer + c);
    for (size_t i = 0; i < pa.size(); ++i) {
      const double d = double(pa[i]) - pt[i];
      s += d * d, ++n;
      if (band[i]) sb += d * d, ++nb;
    }
  }
  return {std::sqrt(s / double(n)), std::sqrt(sb / double(std::max<size_t>(nb, 1)))};
}

double medianMs(int repeat, const std::function<void()>& f) {
  std::vector<double> times;
  for (int r = 0; r < repeat; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    f();
    times.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  std::sort(times.begin(), times.end());
  return times[times.size() / 2];
}

int timeHd(const std::vector<std::string>& shots, int repeat) {
  if (shots.size() != 1) {
    std::fprintf(stderr, "usage: bench_motion_blur --hd SHOT_DIR [--repeat N]\n");
    return 2;
  }
  const Image passes = readImage(shots[0] + "/passes.exr");
  constexpr int k = 6, W = 1920, H = 1080;
  const int w = passes.width();
  auto enlarge = [&](const std::string& name, float scale) {
    const auto& src = plane(passes, name);
    std::vector<float> out(size_t(W) * H);
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) out[size_t(y) * W + x] = scale * src[size_t(y / k) * w + x / k];
    return out;
  };
  Image image(W, H);
  for (const char* c : {"R", "G", "B", "A"}) image.addChannel(c, enlarge(std::string("ViewLayer.Combined.") + c, 1));
  const auto X = enlarge("ViewLayer.Vector.X", k), Y = enlarge("ViewLayer.Vector.Y", k);
  const auto Z = enlarge("ViewLayer.Vector.Z", k), Wv = enlarge("ViewLayer.Vector.W", k);
  const auto depth = enlarge("ViewLayer.Depth.Z", 1);
  const MotionPlanes mv = fromCyclesVector(X.data(), Y.data(), Z.data(), Wv.data(), size_t(W) * H);
  std::printf("%s enlarged 6x to 1920x1080, R G B A, max_length 384 px:\n", shots[0].c_str());
  for (int samples : {8, 16, 32}) {
    VectorBlurSettings s;
    s.samples = samples;
    s.maxLength = 6 * 64;
    std::printf("  %2d samples: %8.0f ms (median of %d)\n", samples, medianMs(repeat, [&] { vectorBlur(image, mv, depth, s); }),
                repeat);
  }
  return 0;
}

// The renderer's own shots: vectorblur from its motion pass against its ray-traced motion blur.
int scorePrism(const std::vector<std::string>& scenes, int truthSpp, int repeat, std::FILE* csv) {
  constexpr float open = -0.25f, close = 0.25f;
  for (const auto& file : scenes) {
    const std::string shotName = std::filesystem::path(file).stem().string();
    Scene blurred = loadScene(file);
    blurred.settings.shutter = std::make_pair(open, close);
    Scene still = loadScene(file);
    still.settings.shutter.reset();

    RenderOptions truthOptions;
    truthOptions.spp = truthSpp;
    truthOptions.seed = 7;
    truthOptions.passes = {"beauty"};
    std::printf("%s: rendering the truth at %d spp...\n", file.c_str(), truthSpp);
    std::fflush(stdout);
    const Image truth = render(blurred, truthOptions).image;

    RenderOptions passOptions;
    passOptions.passes = {"beauty", "motion", "depth", "material"};
    const Image passes = render(still, passOptions).image;
    const int w = passes.width(), h = passes.height();
    const size_t n = passes.pixelCount();
    const MotionPlanes mv = fromPrismMotion(plane(passes, "motion.u").data(), plane(passes, "motion.v").data(),
                                            plane(passes, "motion.bu").data(), plane(passes, "motion.bv").data(), n);
    const auto band = movingEdgeBand(w, h, plane(passes, "material.id"), plane(passes, "motion.u"),
                                     plane(passes, "motion.v"), close - open);
    size_t inBand = 0;
    for (auto b : band) inBand += b;
    const Score base = rmse(passes, "", truth, band, "");
    std::printf("%s: %dx%d, shutter [%g, %g], passes at %d spp, truth at %d spp, band %zu px (%.1f%%)\n", file.c_str(), w,
                h, open, close, still.settings.spp, truthSpp, inBand, 100.0 * double(inBand) / double(n));
    std::printf("  %-44s %8s %8s %8s %8s %10s\n", "method", "frame", "/unblur", "band", "/unblur", "time ms");
    auto row = [&](const std::string& name, const Score& sc, double ms) {
      std::printf("  %-44s %8.5f %8.3f %8.5f %8.3f", name.c_str(), sc.frame, sc.frame / base.frame, sc.band,
                  sc.band / base.band);
      if (ms >= 0)
        std::printf(" %10.1f\n", ms);
      else
        std::printf(" %10s\n", "-");
      if (csv) {
        std::string field = name;
        std::replace(field.begin(), field.end(), ',', ';');
        std::fprintf(csv, "%s,%s,%.5f,%.5f,%.2f\n", shotName.c_str(), field.c_str(), sc.frame / base.frame,
                     sc.band / base.band, ms);
      }
      std::fflush(stdout);
    };
    row("unblurred (the passes' beauty)", base, -1);
    const Image beauty = passes.layer("");
    for (int samples : {1, 2, 4, 8, 16, 32, 64}) {
      VectorBlurSettings vs;
      vs.shutterOpen = open;
      vs.shutterClose = close;
      vs.samples = samples;
      Image out;
      const double ms = medianMs(repeat, [&] { out = vectorBlur(beauty, mv, plane(passes, "depth.Z"), vs); });
      row("vectorblur, " + std::to_string(samples) + " samples", rmse(out, "", truth, band, ""), ms);
    }
    for (int spp = 1; spp <= 256; spp *= 2) {
      RenderOptions o;
      o.spp = spp;
      o.passes = {"beauty"};
      Image out;
      const double ms = medianMs(spp <= 16 ? repeat : 1, [&] { out = render(blurred, o).image; });
      row("ray-traced motion blur, " + std::to_string(spp) + " spp", rmse(out, "", truth, band, ""), ms);
    }
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> shots;
  int repeat = 5;
  bool hd = false, prismScenes = false;
  int truthSpp = 1024;
  std::string csvFile;
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--hd") == 0)
      hd = true;
    else if (std::strcmp(argv[i], "--prism") == 0)
      prismScenes = true;
    else if (std::strcmp(argv[i], "--truth-spp") == 0 && i + 1 < argc)
      truthSpp = std::max(1, std::atoi(argv[++i]));
    else if (std::strcmp(argv[i], "--csv") == 0 && i + 1 < argc)
      csvFile = argv[++i];
    else if (std::strcmp(argv[i], "--repeat") == 0 && i + 1 < argc)
      repeat = std::max(1, std::atoi(argv[++i]));
    else
      shots.push_back(argv[i]);
  }
  if (hd) return timeHd(shots, repeat);
  if (shots.empty()) {
    std::fprintf(stderr, "usage: bench_motion_blur SHOT_DIR... [--repeat N]\n");
    return 2;
  }
  std::FILE* csv = csvFile.empty() ? nullptr : std::fopen(csvFile.c_str(), "w");
  if (!csvFile.empty() && !csv) {
    std::fprintf(stderr, "bench_motion_blur: cannot write %s\n", csvFile.c_str());
    return 2;
  }
  if (csv) std::fprintf(csv, "shot,method,frame,band,ms\n");
  if (prismScenes) {
    const int status = scorePrism(shots, truthSpp, repeat, csv);
    if (csv) std::fclose(csv);
    return status;
  }
  for (const auto& dir : shots) {
    const std::string shotName = std::filesystem::path(dir).filename().string();
    const Image passes = readImage(dir + "/passes.exr");
    const Image truth = readImage(dir + "/motion_blur_clean.exr");
    const Image combined = passes.layer("ViewLayer.Combined");
    const size_t n = passes.pixelCount();
    const auto& depth = plane(passes, "ViewLayer.Depth.Z");
    const MotionPlanes mv =
        fromCyclesVector(plane(passes, "ViewLayer.Vector.X").data(), plane(passes, "ViewLayer.Vector.Y").data(),
                         plane(passes, "ViewLayer.Vector.Z").data(), plane(passes, "ViewLayer.Vector.W").data(), n);
    const auto band = movingEdgeBand(passes, 0.5f);
    size_t inBand = 0;
    for (auto b : band) inBand += b;
    const Score base = rmse(passes, "ViewLayer.Combined.", truth, band);
    std::printf("%s: %dx%d, band %zu px (%.1f%%)\n", dir.c_str(), passes.width(), passes.height(), inBand,
                100.0 * double(inBand) / double(n));
    std::printf("  %-44s %8s %8s %8s %8s %10s\n", "method", "frame", "/unblur", "band", "/unblur", "time ms");
    auto row = [&](const std::string& name, const Score& s, double ms) {
      std::printf("  %-44s %8.5f %8.3f %8.5f %8.3f", name.c_str(), s.frame, s.frame / base.frame, s.band,
                  s.band / base.band);
      if (csv) {
        std::string field = name;
        std::replace(field.begin(), field.end(), ',', ';');
        std::fprintf(csv, "%s,%s,%.5f,%.5f,%.2f\n", shotName.c_str(), field.c_str(), s.frame / base.frame,
                     s.band / base.band, ms);
      }
      if (ms >= 0)
        std::printf(" %10.1f\n", ms);
      else
        std::printf(" %10s\n", "-");
    };
    row("unblurred (passes' Combined)", base, -1);
    auto file = [&](const std::string& name, const std::string& label) {
      const std::string f = dir + "/" + name;
      if (!std::filesystem::exists(f)) return;
      const Image im = readImage(f);
      row(label, rmse(im, im.hasLayer("ViewLayer.Combined") ? "ViewLayer.Combined." : "", truth, band), -1);
    };
    file("motion_blur.exr", "Cycles' motion blur at the passes' spp");
    auto ours = [&](const std::string& label, VectorBlurSettings s) {
      std::vector<double> times;
      Image out;
      for (int r = 0; r < repeat; ++r) {
        const auto t0 = std::chrono::steady_clock::now();
        out = vectorBlur(combined, mv, depth, s);
        times.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
      }
      std::sort(times.begin(), times.end());
      row(label, rmse(out, "", truth, band), times[times.size() / 2]);
    };
    VectorBlurSettings s;  // the node's defaults: [-0.25, 0.25], 32 samples, 64 px, curved
    ours("vectorblur (defaults: 32 samples, curved)", s);
    for (int samples : {1, 2, 4, 8, 16, 64}) {
      VectorBlurSettings t = s;
      t.samples = samples;
      ours("vectorblur, " + std::to_string(samples) + " samples", t);
    }
    VectorBlurSettings lin = s;
    lin.path = MotionPath::Linear;
    ours("vectorblur, path linear", lin);
    VectorBlurSettings one = s;
    one.threads = 1;
    {
      tbb::global_control c(tbb::global_control::max_allowed_parallelism, 1);
      ours("vectorblur (defaults), 1 thread", one);
    }
    // Blender's Vector Blur node, each setting motion_blur.py ran, its compositing time beside.
    nlohmann::json times;
    if (std::filesystem::exists(dir + "/blender_vectorblur_times.json"))
      times = nlohmann::json::parse(std::ifstream(dir + "/blender_vectorblur_times.json"));
    std::vector<std::string> names;
    for (const auto& e : std::filesystem::directory_iterator(dir)) {
      const std::string f = e.path().filename().string();
      if (f.rfind("blender_vectorblur_", 0) == 0 && e.path().extension() == ".exr") names.push_back(f);
    }
    std::sort(names.begin(), names.end());
    std::string best;
    double bestFrame = HUGE_VAL;
    for (const auto& f : names) {
      const std::string key = f.substr(19, f.size() - 19 - 4);
      const Image im = readImage(dir + "/" + f);
      const Score sc = rmse(im, "", truth, band);
      const double ms = times.contains(key) ? 1000.0 * times[key]["seconds"].get<double>() : -1;
      row("Blender Vector Blur, " + key, sc, ms);
      if (sc.frame < bestFrame) bestFrame = sc.frame, best = key;
    }
    if (!best.empty()) std::printf("  Blender's best: %s (%.3f of the unblurred)\n", best.c_str(), bestFrame / base.frame);
  }
  if (csv) std::fclose(csv);
  return 0;
}

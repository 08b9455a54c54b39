#include "cli/commands.h"

#include "core/camera.h"
#include "core/error.h"
#include "core/frames.h"
#include "core/header_keys.h"
#include "core/image_io.h"
#include "core/json_reader.h"
#include "core/memory.h"
#include "core/output_path.h"
#include "core/shading/model.h"
#include "renderer/render.h"
#include "renderer/textures.h"

#include <nlohmann/json.hpp>

#include <cctype>
#include <cerrno>
#include <cstdlib>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <optional>
#include <sstream>
#include <thread>

namespace fs = std::filesystem;

namespace prism::cli {

namespace {

std::map<CLI::App*, std::function<int()>>& actions() {
  static std::map<CLI::App*, std::function<int()>> a;
  return a;
}

std::vector<std::string> splitList(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream in(s);
  std::string item;
  while (std::getline(in, item, ','))
    if (!item.empty()) out.push_back(item);
  return out;
}

// Outputs must never replace an input.
void refuseToOverwrite(const std::string& output, const std::string& input, const std::string& what) {
  if (sameFile(output, input)) throw Error(output + ": refusing to overwrite " + what);
}

std::string humanCount(double n) {
  char buf[32];
  if (n >= 1e9) std::snprintf(buf, sizeof buf, "%.2fG", n / 1e9);
  else if (n >= 1e6) std::snprintf(buf, sizeof buf, "%.2fM", n / 1e6);
  else if (n >= 1e3) std::snprintf(buf, sizeof buf, "%.1fk", n / 1e3);
  else std::snprintf(buf, sizeof buf, "%.0f", n);
  return buf;
}

// NaN or Inf in a pass is reported, never silently written.
size_t reportNonFinite(const Image& image, const std::string& what) {
  size_t total = 0;
  for (const auto& c : image.channels()) {
    const ChannelStats s = channelStats(*c.data);
    if (s.nonFinite) std::fprintf(stderr, "prism: warning: %s: channel %s has %zu NaN/Inf values\n",
                                  what.c_str(), c.name.c_str(), s.nonFinite);
    total += s.nonFinite;
  }
  return total;
}

// WIDTHxHEIGHT, the whole text: a stream read stopped early and took "64x48junk" as 64x48.
bool parseSize(const std::string& text, int& width, int& height) {
  const size_t x = text.find_first_of("xX");
  if (x == std::string::npos) return false;
  auto side = [](const std::string& digits, int& out) {
    if (digits.empty() || digits.size() > 5) return false;  // kMaxResolution has 5 digits
    for (char c : digits)
      if (!std::isdigit(static_cast<unsigned char>(c))) return false;
    out = std::stoi(digits);
    return out >= 1 && out <= kMaxResolution;
  };
  return side(text.substr(0, x), width) && side(text.substr(x + 1), height);
}

// I/N, two decimal integers of at most 7 digits; the ranges are checked by the caller.
bool parseTile(const std::string& text, int& tile, int& tiles) {
  const size_t slash = text.find('/');
  if (slash == std::string::npos) return false;
  auto number = [](const std::string& digits, int& out) {
    if (digits.empty() || digits.size() > 7) return false;
    for (char c : digits)
      if (!std::isdigit(static_cast<unsigned char>(c))) return false;
    out = std::stoi(digits);
    return true;
  };
  return number(text.substr(0, slash), tile) && number(text.substr(slash + 1), tiles);
}

struct RenderArgs {
  std::string scene, output, passes, size, preview, compression = "zip", frames, tile;
  int spp = 0, threads = 0;
  std::optional<int> frame;
  bool half = false, quiet = false;
};

// The planes, plus what writing them adds: a half copy of every plane for --half (a float EXR is
// written straight from the planes, a few scanlines at a time) and the preview's float and 8-bit
// R G B. Known before the render, so a render that cannot be held or written is refused at once.
uint64_t renderBytes(const Scene& scene, const RenderOptions& opt, bool half, bool preview) {
  const uint64_t planes = renderPlaneBytes(scene, opt);
  const int w = opt.width > 0 ? opt.width : scene.camera.width, h = opt.height > 0 ? opt.height : scene.camera.height;
  uint64_t bytes = planes;
  if (half) bytes = addBytes(bytes, planes / 2);
  if (preview) bytes = addBytes(bytes, planeBytes(3, uint64_t(w), uint64_t(h), 4 + 1));
  return bytes;
}

// What the command line asks of every frame alike, checked once before the first.
RenderOptions renderOptions(const RenderArgs& a) {
  RenderOptions opt;
  opt.spp = a.spp;
  opt.threads = a.threads;
  opt.passes = splitList(a.passes);
  opt.progress = !a.quiet;
  if (!a.size.empty()) {
    int w = 0, h = 0;
    if (!parseSize(a.size, w, h))
      throw Error("--size: expected WIDTHxHEIGHT, positive integers of at most " + std::to_string(kMaxResolution) +
                  ", got \"" + clipInput(a.size) + "\"");
    opt.width = w;
    opt.height = h;
  }
  if (!a.preview.empty() && !opt.passes.empty()) {
    bool hasBeauty = false;
    for (const auto& p : opt.passes) hasBeauty = hasBeauty || p == "beauty";
    if (!hasBeauty) throw Error("--preview shows the beauty, so --passes must include 'beauty'");
  }
  if (!a.tile.empty()) {
    if (!parseTile(a.tile, opt.tile, opt.tiles))
      throw Error("--tile: expected I/N, the tile index I (from 0) of N horizontal bands, got \"" + clipInput(a.tile) + "\"");
    if (opt.tiles < 1) throw Error("--tile: the tile count N must be 1 or more, got " + std::to_string(opt.tiles));
    if (opt.tile >= opt.tiles)
      throw Error("--tile: the tile index I must be 0 to " + std::to_string(opt.tiles - 1) + " for " +
                  std::to_string(opt.tiles) + " tiles, got " + std::to_string(opt.tile));
    if (!a.preview.empty()) throw Error("--tile: a tile has no --preview (merge the tiles, then preview the frame)");
  }
  opt.sceneFile = a.scene;
  return opt;
}

// The frames to render: --frame, --frames, or the one frame the scene's curves default to.
std::vector<std::optional<int>> renderFrames(const RenderArgs& a) {
  if (a.frame && !a.frames.empty()) throw Error("--frame and --frames: give one of them");
  if (a.frame) return {a.frame};
  if (a.frames.empty()) return {std::nullopt};
  std::vector<std::optional<int>> frames;
  for (int f : parseFrameRange(a.frames, "--frames")) frames.push_back(f);
  return frames;
}

struct FrameOutputs {
  std::string exr, preview;
};

// The files one frame writes, checked before it renders (and, for the first frame, before any).
FrameOutputs checkFrameOutputs(const RenderArgs& a, std::optional<int> frame) {
  FrameOutputs o{frame ? framePath(a.output, *frame) : a.output,
                 frame && !a.preview.empty() ? framePath(a.preview, *frame) : a.preview};
  checkOutputPath(o.exr);
  std::vector<std::string> outputs = {o.exr};
  if (!o.preview.empty()) {
    checkOutputPath(o.preview);
    if (sameFile(o.preview, o.exr)) throw Error(o.preview + ": --preview names the same file as --output");
    outputs.push_back(o.preview);
  }
  for (const auto& out : outputs) refuseToOverwrite(out, a.scene, "the scene file");
  return o;
}

void printRenderStats(const RenderStats& s, int threads, double writeSeconds, const std::string& output) {
  std::fprintf(stderr,
               "prism: %dx%d, %d spp: %s primary + %s shadow + %s reflection + %s indirect rays, %s shader calls; "
               "build %.3f s, render %.3f s (%s rays/s, %s per thread on %d), write %.3f s -> %s\n",
               s.width, s.height, s.spp, humanCount(double(s.primaryRays)).c_str(),
               humanCount(double(s.shadowRays)).c_str(), humanCount(double(s.reflectionRays)).c_str(),
               humanCount(double(s.indirectRays)).c_str(), humanCount(double(s.shaderCalls)).c_str(),
               s.buildSeconds, s.renderSeconds, humanCount(double(s.rays()) / s.renderSeconds).c_str(),
               humanCount(double(s.rays()) / s.renderSeconds / threads).c_str(), threads, writeSeconds,
               output.c_str());
}

// FNV-1a over a file's bytes, continuing from `h`; throws naming the file where it cannot be read.
uint64_t hashFileContent(const std::string& file, uint64_t h) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw Error(file + ": cannot read (to hash it for the tile's render identity)");
  char buf[1 << 16];
  while (in) {
    in.read(buf, sizeof buf);
    for (std::streamsize i = 0; i < in.gcount(); ++i) h = (h ^ uint8_t(buf[i])) * 1099511628211ull;
  }
  return h;
}

// What makes the tiles of one render one render, though they are rendered apart, on other machines
// and at other times: the scene and every mesh and texture it reads, by content (a sphere moved,
// a texture replaced), what the command line changes (samples, passes, seed) and the frame.
// merge-tiles refuses tiles that differ in one of them, naming it. Threads are left out: a
// pixel's samples do not depend on them (renderer/render.h).
nlohmann::json renderIdentity(const std::string& sceneFile, const Scene& scene, const RenderOptions& opt) {
  uint64_t h = hashFileContent(sceneFile, 1469598103934665603ull);
  for (const auto& f : scene.files) h = hashFileContent(f, h);
  char hex[17];
  std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(h));
  std::string passes;
  for (const auto& p : opt.passes) passes += (passes.empty() ? "" : ",") + p;
  return {{"scene", hex},
          {"spp", opt.spp > 0 ? opt.spp : scene.settings.spp},
          {"passes", passes.empty() ? "all" : passes},
          {"seed", opt.seed},
          {"frame", scene.frame}};
}

int runRender(const RenderArgs& a) {
  // Every output is checked before the render, so a bad one costs a second, not the render.
  if (!isExrPath(a.output)) throw Error(a.output + ": --output must be an .exr file");
  const std::vector<std::optional<int>> frames = renderFrames(a);
  if (frames.size() > 1 && !hasFramePattern(a.output))
    throw Error(a.output + ": --frames renders " + std::to_string(frames.size()) +
                " frames, so --output needs a frame number pattern (####, @@@@ or %04d) or each would replace the last");
  if (frames.size() > 1 && !a.preview.empty() && !hasFramePattern(a.preview))
    throw Error(a.preview + ": --frames renders several frames, so --preview needs a frame number pattern too");
  ExrWriteOptions wo;
  wo.pixelType = a.half ? PixelType::Half : PixelType::Float;
  wo.compression = a.compression;
  checkExrWriteOptions(wo, a.output);
  checkFrameOutputs(a, frames.front());
  const RenderOptions opt = renderOptions(a);
  const int threads = a.threads > 0 ? a.threads : int(std::thread::hardware_concurrency());
  for (const std::optional<int>& frame : frames) {
    const FrameOutputs out = checkFrameOutputs(a, frame);
    Scene scene = loadScene(a.scene, frame);
    for (const auto& f : scene.files) {
      refuseToOverwrite(out.exr, f, "a file the scene reads (" + f + ")");
      if (!out.preview.empty()) refuseToOverwrite(out.preview, f, "a file the scene reads (" + f + ")");
    }
    checkTextureFiles(textureFiles(scene));
    checkMemory(renderBytes(scene, opt, a.half, !out.preview.empty()), a.scene, "this render");
    if (frames.size() > 1 && !a.quiet) std::fprintf(stderr, "prism: frame %d -> %s\n", *frame, out.exr.c_str());
    RenderResult r = render(scene, opt);
    reportNonFinite(r.image, a.scene);
    if (opt.tiles > 1 || !a.tile.empty()) {
      const Box full = renderDataWindow(scene, opt);
      r.image.attributes[header::kTile] =
          nlohmann::json{{"tile", opt.tile}, {"tiles", opt.tiles}, {"window", {full.x0, full.y0, full.x1, full.y1}},
                         {"compression", a.compression}, {"half", a.half},
                         {"render", renderIdentity(a.scene, scene, opt)}}
              .dump();
    }
    auto tw = std::chrono::steady_clock::now();
    writeExr(r.image, out.exr, wo);
    const double writeSeconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - tw).count();
    // A preview shows the frame, without an overscan border.
    if (!out.preview.empty()) writeDisplayImage(r.image, out.preview);
    printRenderStats(r.stats, threads, writeSeconds, out.exr);
  }
  return 0;
}

int runInfo(const std::string& file) {
  Image image = readImage(file);
  std::printf("%s: %dx%d, %zu channels\n", file.c_str(), image.width(), image.height(), image.channels().size());
  if (!image.isFullFrame())
    std::printf("data window %s, display window %s\n", describeBox(image.dataWindow()).c_str(),
                describeBox(image.displayWindow()).c_str());
  if (image.camera) {
    const Camera& c = *image.camera;
    std::printf("camera: from (%g %g %g) to (%g %g %g) up (%g %g %g), fov %g deg, near %g, far %g, "
                "focal length %g mm, aperture radius %g, focus distance %g\n",
                c.position.x, c.position.y, c.position.z, c.target.x, c.target.y, c.target.z, c.up.x, c.up.y,
                c.up.z, c.fovY, c.near, c.far, c.focalLengthMm(), c.apertureRadius, c.effectiveFocusDistance());
  } else {
    std::printf("camera: none in the header\n");
  }
  size_t bad = 0;
  for (const auto& layer : image.layerNames()) {
    Image l = image.layer(layer);
    std::string chans;
    for (const auto& c : l.channels()) chans += (chans.empty() ? "" : " ") + c.name;
    std::printf("%-24s %-8s", layer.empty() ? "(beauty)" : layer.c_str(), chans.c_str());
    for (const auto& c : l.channels()) {
      ChannelStats s = channelStats(*c.data);
      bad += s.nonFinite;
      std::printf("  %s[%.6g, %.6g]%s", c.name.c_str(), s.min, s.max,
                  s.nonFinite ? (" nonfinite=" + std::to_string(s.nonFinite)).c_str() : "");
    }
    std::printf("\n");
  }
  if (bad) std::printf("warning: %zu NaN/Inf values\n", bad);
  return 0;
}

struct DiffArgs {
  std::string a, b, layer, layerB, channels;
  std::string maxAbsText;  // as given: CLI11 reads "nan" and "1e999" as numbers no error exceeds
  bool maxAbsGiven = false;
};

// --max-abs as a tolerance: a finite number >= 0, or -1 where none was given. NaN compares false
// with every error and +Inf is above all, so either passed anything, a non-finite mismatch too.
double parseTolerance(bool given, const std::string& text) {
  if (!given) return -1;
  errno = 0;
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  const std::string got = "got \"" + clipInput(text) + "\"";
  if (end == text.c_str() || *end != '\0' || std::isnan(v))
    throw Error("diff: --max-abs: expected a number >= 0 (the largest error allowed), " + got);
  if (errno == ERANGE && std::isinf(v))
    throw Error("diff: --max-abs: " + got + " is beyond the range of a double (about 1.8e308)");
  if (!std::isfinite(v) || v < 0)
    throw Error("diff: --max-abs: expected a finite number >= 0 (the largest error allowed), " + got);
  return v;
}

int runDiff(const DiffArgs& d) {
  const double maxAbsAllowed = parseTolerance(d.maxAbsGiven, d.maxAbsText);  // before reading: a bad flag costs no read
  Image a = readImage(d.a), b = readImage(d.b);
  if (a.width() != b.width() || a.height() != b.height())
    throw Error(d.b + ": size " + std::to_string(b.width()) + "x" + std::to_string(b.height()) + " differs from " +
                d.a + "'s " + std::to_string(a.width()) + "x" + std::to_string(a.height()));
  // Pixels are compared index by index: equal sizes at other places are other pixels.
  if (a.dataWindow() != b.dataWindow() || a.displayWindow() != b.displayWindow())
    throw Error(d.b + ": data window " + describeBox(b.dataWindow()) + " (display " + describeBox(b.displayWindow()) +
                ") differs from " + d.a + "'s " + describeBox(a.dataWindow()) + " (display " +
                describeBox(a.displayWindow()) + ")");
  std::vector<std::string> layers = d.layer.empty() ? a.layerNames() : std::vector<std::string>{d.layer == "beauty" ? "" : d.layer};
  if (!d.layerB.empty() && d.layer.empty()) throw Error("diff: --layer-b needs --layer (the layer of A it is compared with)");
  std::set<std::string> only;  // --channels: the channels compared, within each layer
  for (size_t start = 0; !d.channels.empty() && start <= d.channels.size();) {
    const size_t comma = std::min(d.channels.find(',', start), d.channels.size());
    if (comma > start) only.insert(d.channels.substr(start, comma - start));
    start = comma + 1;
  }
  bool over = false, missing = false;
  size_t comparedChannels = 0;
  std::printf("%-24s %12s %12s %10s\n", "layer", "max abs", "RMSE", "PSNR dB");
  for (const auto& layer : layers) {
    if (!a.hasLayer(layer)) throw Error(d.a + ": no layer '" + layer + "'");
    const std::string shown = layer.empty() ? "(beauty)" : layer;
    const std::string layerB = d.layerB.empty() ? layer : (d.layerB == "beauty" ? "" : d.layerB);
    if (!b.hasLayer(layerB)) {
      std::printf("%-24s missing in %s\n", (layerB.empty() ? "(beauty)" : layerB).c_str(), d.b.c_str());
      missing = true;
      continue;
    }
    Image la = a.layer(layer), lb = b.layer(layerB);
    // Max abs, RMSE and PSNR are over the values finite in both. A NaN or Inf is equal only to
    // the same non-finite value (NaN to NaN, +Inf to +Inf), otherwise it is a mismatch that no
    // tolerance accepts; both are counted per pixel (kMismatch wins over kBoth).
    enum : uint8_t { kBoth = 1, kMismatch = 2 };
    std::vector<uint8_t> nonFinite(la.pixelCount(), 0);
    double maxAbs = 0, sq = 0, peak = 0;
    size_t n = 0, compared = 0;
    for (const auto& ca : la.channels()) {
      if (!only.empty() && !only.count(ca.name)) continue;
      const Channel* cb = lb.find(ca.name);
      if (!cb) {
        std::printf("%-24s channel %s missing in %s\n", shown.c_str(), ca.name.c_str(), d.b.c_str());
        missing = true;
        continue;
      }
      ++compared;
      for (size_t i = 0; i < ca.data->size(); ++i) {
        const double x = (*ca.data)[i], y = (*cb->data)[i];
        if (std::isfinite(x) && std::isfinite(y)) {
          const double e = std::fabs(x - y);
          maxAbs = std::max(maxAbs, e);
          sq += e * e;
          peak = std::max(peak, std::fabs(x));
          ++n;
        } else {
          const bool same = (std::isnan(x) && std::isnan(y)) || x == y;
          nonFinite[i] |= same ? kBoth : kMismatch;
        }
      }
    }
    comparedChannels += compared;
    if (compared == 0) {
      // No error of 0 and a PSNR of inf: those would say the layers are equal.
      std::printf("%-24s %12s %12s %10s  no channel compared\n", shown.c_str(), "-", "-", "-");
      continue;
    }
    size_t both = 0, mismatched = 0;
    for (uint8_t f : nonFinite) {
      if (f & kMismatch) ++mismatched;
      else if (f & kBoth) ++both;
    }
    const double rmse = n ? std::sqrt(sq / double(n)) : 0;
    // Infinite only for images that are equal; undefined where they differ and the reference is
    // black, or differ in a non-finite value.
    char psnr[32] = "-";
    if (mismatched == 0 && rmse == 0) std::snprintf(psnr, sizeof psnr, "inf");
    else if (mismatched == 0 && peak > 0) std::snprintf(psnr, sizeof psnr, "%.2f", 20 * std::log10(peak / rmse));
    std::printf("%-24s %12.6g %12.6g %10s\n", shown.c_str(), maxAbs, rmse, psnr);
    if (both || mismatched)
      std::printf("%-24s %zu pixels non-finite in both, %zu where only one is (or the two differ)\n", "", both,
                  mismatched);
    if (maxAbsAllowed >= 0 && (!(maxAbs <= maxAbsAllowed) || mismatched)) over = true;
  }
  // A diff that compared nothing proves nothing, with or without a tolerance.
  if (comparedChannels == 0) {
    std::printf("nothing compared: %s and %s have no channel in common%s\n", d.a.c_str(), d.b.c_str(),
                only.empty() ? "" : " among --channels");
    return 1;
  }
  if (maxAbsAllowed >= 0 && (over || missing)) {
    std::printf("over tolerance %g\n", maxAbsAllowed);
    return 1;
  }
  return 0;
}

}  // namespace

void addRenderCommand(CLI::App& app) {
  auto args = std::make_shared<RenderArgs>();
  CLI::App* c = app.add_subcommand("render", "Render a scene's passes into one multi-layer EXR");
  c->add_option("scene", args->scene, "scene JSON file")->required();
  c->add_option("-o,--output", args->output, "output .exr")->required();
  c->add_option("--spp", args->spp, "samples per pixel (default: the scene's settings.spp)")->check(CLI::Range(1, 65536));
  c->add_option("--passes", args->passes, "comma-separated passes to compute (default: all)");
  c->add_option("--size", args->size, "override the resolution, WIDTHxHEIGHT");
  c->add_option("--preview", args->preview, "also write the beauty as an sRGB PNG/JPEG");
  c->add_option("--threads", args->threads, "worker threads (default: all cores)")->check(CLI::Range(1, 1024));
  c->add_option("--compression", args->compression, "EXR compression (none, zip, piz, ...)");
  c->add_flag("--half", args->half, "write half floats");
  c->add_option("--frame", args->frame, "render this frame of an animated scene (its curves' values there)")
      ->check(CLI::Range(-kMaxFrame, kMaxFrame));
  c->add_option("--frames", args->frames,
                "render these frames, A-B[xS] or a comma list; -o (and --preview) then need ####, @@@@ or %04d");
  c->add_option("--tile", args->tile,
                "render only tile I of N (from 0): horizontal bands of whole rows of the data window; "
                "prism merge-tiles puts them together");
  c->add_flag("-q,--quiet", args->quiet, "no progress line");
  actions()[c] = [args] { return runRender(*args); };
}

void addInfoCommand(CLI::App& app) {
  auto file = std::make_shared<std::string>();
  CLI::App* c = app.add_subcommand("info", "Layers, channels, camera and value ranges of an image");
  c->add_option("file", *file, "image file")->required();
  actions()[c] = [file] { return runInfo(*file); };
}

void addDiffCommand(CLI::App& app) {
  auto args = std::make_shared<DiffArgs>();
  CLI::App* c = app.add_subcommand(
      "diff",
      "Per-layer max abs error, RMSE and PSNR of B against A, over the values finite in both. NaN equals NaN and "
      "+Inf equals +Inf; pixels non-finite in both and those non-finite in only one (or differently) are counted, "
      "and the latter fail any --max-abs");
  c->add_option("a", args->a, "reference image")->required();
  c->add_option("b", args->b, "image to compare")->required();
  c->add_option("--layer", args->layer, "compare only this layer ('beauty' for R G B A)");
  c->add_option("--layer-b", args->layerB, "with --layer: B's layer to compare it with (default: the same name)");
  c->add_option("--channels", args->channels, "compare only these channels of each layer, comma-separated (R,G,B)");
  CLI::Option* maxAbs = c->add_option("--max-abs", args->maxAbsText,
                "exit 1 if any layer's max abs error exceeds this (a finite number >= 0), or a value is "
                "non-finite in only one image");
  actions()[c] = [args, maxAbs] {
    args->maxAbsGiven = maxAbs->count() > 0;
    return runDiff(*args);
  };
}

void addModelsCommand(CLI::App& app) {
  CLI::App* c = app.add_subcommand("models", "List the illumination models and their parameters");
  actions()[c] = [] {
    for (const auto& m : shading::models()) {
      std::printf("%s: %s\n", m.name.c_str(), m.summary.c_str());
      for (const auto& p : m.params)
        std::printf("    %-16s %-7s default %-8s %s\n", p.name.c_str(), p.type.c_str(), p.fallback.dump().c_str(),
                    p.doc.c_str());
    }
    return 0;
  };
}

void registerAction(CLI::App* subcommand, std::function<int()> action) {
  actions()[subcommand] = std::move(action);
}

int runSelected(CLI::App& app) {
  for (CLI::App* sub : app.get_subcommands()) {
    if (auto it = actions().find(sub); it != actions().end()) return it->second();
    if (!sub->get_subcommands().empty()) return runSelected(*sub);  // prism farm submit
  }
  return 2;
}

}  // namespace prism::cli

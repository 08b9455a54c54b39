// `prism merge-tiles`: the bands `prism render --tile I/N` wrote, put back into the frame. Every
// band carries, in its header (header::kTile), its index, the count and the whole data window, so
// the merge knows where each goes and which are missing without being told, and refuses bands of
// another split, another render (the other attributes and the camera must agree) or of one index
// twice. The frame is written with the tiles' own compression and pixel type, so it is the whole
// render's file: the same pixels, the same header, without the tile attribute.
#include "cli/commands.h"

#include "core/error.h"
#include "core/frames.h"
#include "core/header_keys.h"
#include "core/image_io.h"
#include "core/json_reader.h"
#include "core/memory.h"
#include "core/output_path.h"
#include "renderer/render.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <memory>
#include <optional>
#include <set>

namespace prism::cli {

namespace {

struct MergeArgs {
  std::vector<std::string> tiles;
  std::string output, frames;
  bool quiet = false;
};

struct TileInfo {
  int tile = 0, tiles = 1;
  Box window;
  std::string compression;
  bool half = false;
  nlohmann::json render;  // the render's identity (cli/commands.cpp, renderIdentity)
};

TileInfo tileInfo(const std::string& file) {
  const std::optional<std::string> text = readExrStringAttribute(file, header::kTile);
  if (!text) {
    std::error_code ec;
    if (!std::filesystem::exists(file, ec)) throw Error(file + ": no such tile file");
    throw Error(file + ": not a tile (no readable EXR header with " + std::string(header::kTile) +
                "; tiles are written by prism render --tile I/N)");
  }
  TileInfo t;
  try {
    const nlohmann::json j = nlohmann::json::parse(*text);
    t.tile = j.at("tile").get<int>();
    t.tiles = j.at("tiles").get<int>();
    const auto& w = j.at("window");
    t.window = {w.at(0).get<int>(), w.at(1).get<int>(), w.at(2).get<int>(), w.at(3).get<int>()};
    t.compression = j.at("compression").get<std::string>();
    t.half = j.at("half").get<bool>();
    t.render = j.value("render", nlohmann::json());
  } catch (const nlohmann::json::exception& e) {
    throw Error(file + ": " + header::kTile + " attribute is malformed: " + clipInput(e.what()));
  }
  if (!t.render.is_object())
    throw Error(file + ": " + header::kTile + " has no render identity (scene hash, settings, frame), so which render "
                "it is a tile of is unknown; render it again with this prism");
  return t;
}

// Why two tiles are not of one render: the first field of their identities that differs, or empty.
std::string identityMismatch(const nlohmann::json& tile, const std::string& file, const nlohmann::json& first,
                             const std::string& firstFile) {
  static const std::map<std::string, std::string> meaning = {
      {"scene", "a hash of the scene file and every file it reads"},
      {"spp", "samples per pixel"},
      {"passes", "passes"},
      {"seed", "seed"},
      {"frame", "frame"}};
  std::set<std::string> keys;
  for (auto it = tile.begin(); it != tile.end(); ++it) keys.insert(it.key());
  for (auto it = first.begin(); it != first.end(); ++it) keys.insert(it.key());
  for (const auto& k : keys) {
    const nlohmann::json a = tile.value(k, nlohmann::json()), b = first.value(k, nlohmann::json());
    if (a == b) continue;
    const auto m = meaning.find(k);
    return file + ": render identity '" + clipInput(k) + "'" + (m == meaning.end() ? "" : " (" + m->second + ")") +
           " is " + clipInput(a.dump()) + ", but " + firstFile + "'s is " + clipInput(b.dump()) +
           ": not a tile of the same render";
  }
  return {};
}

bool sameCamera(const Camera& a, const Camera& b) {
  return a.position == b.position && a.target == b.target && a.up == b.up && a.fovY == b.fovY && a.near == b.near &&
         a.far == b.far && a.width == b.width && a.height == b.height && a.apertureRadius == b.apertureRadius &&
         a.focusDistance == b.focusDistance;
}

// What must be the same in every band of one render: the windows, the channels, the header.
void checkSameRender(const Image& tile, const std::string& file, const Image& first, const std::string& firstFile) {
  const auto differs = [&](const std::string& what) {
    throw Error(file + ": " + what + " differs from " + firstFile + "'s: not a tile of the same render");
  };
  if (tile.displayWindow() != first.displayWindow()) differs("display window " + describeBox(tile.displayWindow()));
  if (tile.channels().size() != first.channels().size()) differs("channel count");
  for (size_t c = 0; c < tile.channels().size(); ++c)
    if (tile.channels()[c].name != first.channels()[c].name) differs("channel " + tile.channels()[c].name);
  if (tile.camera.has_value() != first.camera.has_value() ||
      (tile.camera && !sameCamera(*tile.camera, *first.camera)))
    differs("camera");
  auto withoutTile = [](std::map<std::string, std::string> a) {
    a.erase(header::kTile);
    return a;
  };
  const auto a = withoutTile(tile.attributes), b = withoutTile(first.attributes);
  if (a != b) {
    for (const auto& [k, v] : a)
      if (!b.count(k) || b.at(k) != v) differs("header attribute " + k);
    differs("header attribute list");
  }
}

// Merges one frame's tiles into `output`.
void mergeFrame(const std::vector<std::string>& files, const std::string& output, bool quiet) {
  checkOutputPath(output);
  for (const auto& f : files)
    if (sameFile(output, f)) throw Error(output + ": -o names one of the tiles (" + f + ")");
  // Headers first: a missing or duplicate band is found before any pixel is decoded.
  std::vector<TileInfo> infos;
  for (const auto& f : files) infos.push_back(tileInfo(f));
  const TileInfo& head = infos.front();
  std::vector<int> holder(size_t(std::max(head.tiles, 1)), -1);
  for (size_t i = 0; i < files.size(); ++i) {
    const TileInfo& t = infos[i];
    if (t.tiles != head.tiles || t.window != head.window)
      throw Error(files[i] + ": tile " + std::to_string(t.tile) + " of " + std::to_string(t.tiles) + " of " +
                  describeBox(t.window) + " does not split the frame as " + files.front() + " (tile " +
                  std::to_string(head.tile) + " of " + std::to_string(head.tiles) + " of " + describeBox(head.window) +
                  ") does: its rows overlap others");
    if (t.compression != head.compression || t.half != head.half)
      throw Error(files[i] + ": written as " + t.compression + (t.half ? " half" : " float") + ", " + files.front() +
                  " as " + head.compression + (head.half ? " half" : " float") + ": not tiles of one render");
    if (const std::string why = identityMismatch(t.render, files[i], head.render, files.front()); !why.empty())
      throw Error(why);
    if (t.tile < 0 || t.tile >= t.tiles) throw Error(files[i] + ": tile index " + std::to_string(t.tile) + " out of range");
    int& h = holder[size_t(t.tile)];
    if (h >= 0)
      throw Error(files[i] + ": tile " + std::to_string(t.tile) + " of " + std::to_string(t.tiles) +
                  " is given twice (also " + files[size_t(h)] + ")");
    h = int(i);
  }
  std::vector<int> missing;
  for (int t = 0; t < head.tiles; ++t)
    if (holder[size_t(t)] < 0) missing.push_back(t);
  if (!missing.empty()) {
    std::string list;
    for (int t : missing) {
      const Box band = tileWindow(head.window, t, head.tiles);
      list += (list.empty() ? "" : ", ") + std::to_string(t) + " (rows " + std::to_string(band.y0) + "-" +
              std::to_string(band.y1 - 1) + ")";
    }
    throw Error(output + ": tiles of " + std::to_string(head.tiles) + " missing: " + list + "; " +
                std::to_string(files.size()) + " given, from " + files.front());
  }

  ExrWriteOptions wo;
  wo.pixelType = head.half ? PixelType::Half : PixelType::Float;
  wo.compression = head.compression;
  checkExrWriteOptions(wo, output);
  const Box full = head.window;
  const uint64_t width = uint64_t(full.width());
  Image merged;
  std::vector<std::vector<float>> planes;
  std::string firstFile;
  Image first;
  for (int t = 0; t < head.tiles; ++t) {
    const std::string& file = files[size_t(holder[size_t(t)])];
    Image tile = readExr(file);
    const Box band = tileWindow(full, t, head.tiles);
    if (tile.dataWindow() != band)
      throw Error(file + ": data window " + describeBox(tile.dataWindow()) + " is not tile " + std::to_string(t) +
                  " of " + std::to_string(head.tiles) + "'s band " + describeBox(band));
    if (t == 0) {
      checkMemory(planeBytes(tile.channels().size(), width, uint64_t(full.height())), file, "merging the tiles");
      planes.assign(tile.channels().size(), std::vector<float>(width * uint64_t(full.height())));
      merged = Image(full, tile.displayWindow());
      merged.camera = tile.camera;
      merged.attributes = tile.attributes;
      merged.attributes.erase(header::kTile);
      first = tile;
      firstFile = file;
    } else {
      checkSameRender(tile, file, first, firstFile);
    }
    const size_t offset = size_t(band.y0 - full.y0) * width;
    for (size_t c = 0; c < planes.size(); ++c) {
      const std::vector<float>& src = *tile.channels()[c].data;
      std::copy(src.begin(), src.end(), planes[c].begin() + long(offset));
    }
  }
  for (size_t c = 0; c < planes.size(); ++c) merged.addChannel(first.channels()[c].name, std::move(planes[c]));
  writeExr(merged, output, wo);
  if (!quiet)
    std::fprintf(stderr, "prism: %d tiles -> %s (%s)\n", head.tiles, output.c_str(), describeBox(full).c_str());
}

int runMergeTiles(const MergeArgs& a) {
  if (!isExrPath(a.output)) throw Error(a.output + ": -o/--output must be an .exr file");
  if (a.frames.empty()) {
    if (hasFramePattern(a.output))
      throw Error(a.output + ": -o has a frame number pattern, so give --frames (or name one file)");
    mergeFrame(a.tiles, a.output, a.quiet);
    return 0;
  }
  const std::vector<int> frames = parseFrameRange(a.frames, "--frames");
  if (!hasFramePattern(a.output))
    throw Error(a.output + ": --frames merges frames, so -o needs a frame number pattern (####, @@@@ or %04d)");
  for (const auto& t : a.tiles)
    if (!hasFramePattern(t)) throw Error(t + ": --frames merges frames, so each tile name needs a frame number pattern");
  for (int f : frames) {
    std::vector<std::string> files;
    for (const auto& t : a.tiles) files.push_back(framePath(t, f));
    mergeFrame(files, framePath(a.output, f), a.quiet);
  }
  return 0;
}

}  // namespace

void addMergeTilesCommand(CLI::App& app) {
  auto a = std::make_shared<MergeArgs>();
  CLI::App* c = app.add_subcommand(
      "merge-tiles",
      "Put the tiles of prism render --tile I/N back into the frame, the whole render's file bit for bit");
  c->add_option("tiles", a->tiles, "the N tile EXRs, in any order")->required();
  c->add_option("-o,--output", a->output, "the frame's .exr")->required();
  c->add_option("--frames", a->frames, "merge these frames; -o and the tile names then need ####, @@@@ or %04d");
  c->add_flag("-q,--quiet", a->quiet, "no line per frame");
  registerAction(c, [a] { return runMergeTiles(*a); });
}

}  // namespace prism::cli

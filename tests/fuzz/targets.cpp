#include "tests/fuzz/targets.h"

#include "core/cryptomatte.h"
#include "core/error.h"
#include "core/image_io.h"
#include "core/json_reader.h"
#include "core/graph/graph.h"
#include "nodes/nodes.h"
#include "renderer/scene.h"

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <string_view>
#include <system_error>

namespace fs = std::filesystem;

namespace prism::fuzz {

namespace {

// One folder per process for the files an input is written to; libFuzzer runs millions of inputs
// in one process, so it is made once and removed when the process exits.
class ScratchDir {
 public:
  ScratchDir() {
    std::string pattern = (fs::temp_directory_path() / "prism-fuzz-XXXXXX").string();
    if (!mkdtemp(pattern.data())) std::abort();
    path_ = pattern;
  }
  ~ScratchDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  std::string file(const std::string& name) const { return (path_ / name).string(); }

 private:
  fs::path path_;
};

const ScratchDir& scratch() {
  static const ScratchDir dir;
  return dir;
}

std::string writeInput(const std::string& name, const uint8_t* data, size_t size) {
  const std::string file = scratch().file(name);
  std::ofstream out(file, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), std::streamsize(size));
  if (!out) std::abort();
  return file;
}

// Scenes and graphs may name any file to read (meshes, textures, images). A device or a kernel
// file can block or never end, which says nothing about prism, so such inputs are skipped.
bool namesSpecialFiles(const uint8_t* data, size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  for (const char* prefix : {"/dev", "/proc", "/sys", "\\/"})
    if (text.find(prefix) != std::string_view::npos) return true;
  return false;
}

// Every Cryptomatte group the header names, through what a `cryptomatte` node's or a relight's
// input goes through: the group's own keys, its manifest, each name's id, and each rank's ids
// mapped to manifest entries. Returns whether every group was accepted.
bool cryptomattes(const Image& image) {
  bool accepted = true;
  for (const std::string& layer : cryptomatte::groupNames(image.attributes)) {
    try {
      const auto m = cryptomatte::findManifest(cryptomatte::keysOfGroup(image.attributes, layer), "input.exr",
                                               "Cryptomatte group");
      std::map<uint32_t, int> indexOf;
      for (const auto& entry : m.idOf) {
        const int next = int(indexOf.size());
        indexOf[cryptomatte::idOfName(m, entry.first, "input.exr", "name")] = next;
      }
      // The group's channels as a graph's view of it names them ("00.r", ...).
      std::vector<std::string> view;
      for (const auto& c : image.channelNames())
        if (c.compare(0, layer.size(), layer) == 0) view.push_back(c.substr(layer.size()));
      const size_t n = size_t(image.width()) * size_t(image.height());
      for (const auto& rank : cryptomatte::ranks(view))
        if (const Channel* ids = image.find(layer + rank.id)) cryptomatte::indexPlane(ids->data->data(), n, indexOf, -1);
    } catch (const Error&) {
      accepted = false;
    }
  }
  return accepted;
}

}  // namespace

bool sceneInput(const uint8_t* data, size_t size) {
  if (namesSpecialFiles(data, size)) return false;
  const std::string file = writeInput("scene.json", data, size);
  try {
    parseScene(readJsonFile(file), file);
    return true;
  } catch (const Error&) {
    return false;
  }
}

bool graphInput(const uint8_t* data, size_t size) {
  if (namesSpecialFiles(data, size)) return false;
  const std::string file = writeInput("graph.json", data, size);
  graph::LoadOptions options;
  options.outDir = scratch().file("out");
  // Parsed as if it were in graphs/, so the seeds' relative references to scenes and images
  // resolve and the ops that read them (render, read) are configured past the file lookup. Those
  // files are only read; outputs are only checked, under outDir.
  const std::string asIfIn = std::string(PRISM_GRAPHS_DIR) + "/fuzz-input.json";
  try {
    graph::parseGraph(readJsonFile(file), asIfIn, nodes::builtinOps(), options);
    return true;
  } catch (const Error&) {
    return false;
  }
}

bool exrInput(const uint8_t* data, size_t size) {
  const std::string file = writeInput("input.exr", data, size);
  bool accepted = true;
  try {
    readImageHeader(file);
  } catch (const Error&) {
    accepted = false;
  }
  try {
    accepted = cryptomattes(readExr(file)) && accepted;
  } catch (const Error&) {
    accepted = false;
  }
  return accepted;
}

bool objInput(const uint8_t* data, size_t size) {
  // A mesh of the input's faces, no texture: only the OBJ varies.
  static const char* const kScene = R"({
    "prism_scene": 1,
    "camera": {"from": [0, 0, 5], "to": [0, 0, 0], "resolution": [8, 8]},
    "materials": {"m": {"model": "lambert"}},
    "objects": [{"type": "mesh", "file": "mesh.obj", "material": "m"}]
  })";
  writeInput("mesh.obj", data, size);
  const std::string sceneFile = scratch().file("scene.json");
  try {
    parseScene(nlohmann::json::parse(kScene), sceneFile);
    return true;
  } catch (const Error&) {
    return false;
  }
}

Target target(const std::string& name) {
  if (name == "scene") return sceneInput;
  if (name == "graph") return graphInput;
  if (name == "exr") return exrInput;
  if (name == "obj") return objInput;
  return nullptr;
}

std::vector<std::string> targetNames() { return {"scene", "graph", "exr", "obj"}; }

}  // namespace prism::fuzz

#include "tests/fuzz/targets.h"

#include "cli/farm_script.h"
#include "core/cryptomatte.h"
#include "core/error.h"
#include "core/image_io.h"
#include "core/json_reader.h"
#include "core/graph/graph.h"
#include "nodes/nodes.h"
#include "renderer/scene.h"
#include "viewer/live.h"
#include "viewer/server.h"
#include "viewer/session.h"

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>

#include <cstdio>
#include <cstdlib>
#include <memory>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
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

// A DOT string at `at` ('"' ... '"' with \" and \\ escapes, no raw control character); returns
// the index past it, or npos.
size_t dotStringEnd(const std::string& t, size_t at) {
  if (at >= t.size() || t[at] != '"') return std::string::npos;
  for (size_t i = at + 1; i < t.size(); ++i) {
    if (static_cast<unsigned char>(t[i]) < 0x20) return std::string::npos;
    if (t[i] == '\\') {
      if (++i >= t.size()) return std::string::npos;
      continue;
    }
    if (t[i] == '"') return i + 1;
  }
  return std::string::npos;
}

// Whether `line` is `prefix` STRING `middle` ... in the shapes Graph::dot() writes.
bool matches(const std::string& line, const std::vector<std::string>& parts) {
  // parts alternate literal text and "\x01" for a string.
  size_t at = 0;
  for (const std::string& part : parts) {
    if (part == "\x01") {
      at = dotStringEnd(line, at);
      if (at == std::string::npos) return false;
    } else {
      if (line.compare(at, part.size(), part) != 0) return false;
      at += part.size();
    }
  }
  return at == line.size();
}

// Every line of Graph::dot()'s text is one of its statements, and there is one node statement per
// node and one edge per input.
bool dotIsPrisms(const std::string& dot, size_t nodes, size_t edges) {
  const std::string S = "\x01";
  std::vector<std::string> lines;
  for (size_t at = 0, nl; at < dot.size(); at = nl + 1) {
    nl = dot.find('\n', at);
    if (nl == std::string::npos) return false;  // the text ends with a newline
    lines.push_back(dot.substr(at, nl - at));
  }
  if (lines.size() != 4 + nodes + edges) return false;
  if (!matches(lines[0], {"digraph ", S, " {"}) || lines[1] != "  rankdir=LR;" || lines[2] != "  node [shape=box];" ||
      lines.back() != "}")
    return false;
  for (size_t i = 0; i < nodes; ++i) {
    // "name" [label="name\nop"] or with ", style=bold": the label is one string with DOT's \n.
    const std::string& l = lines[3 + i];
    if (!matches(l, {"  ", S, " [label=", S, "];"}) && !matches(l, {"  ", S, " [label=", S, ", style=bold];"})) return false;
  }
  for (size_t i = 0; i < edges; ++i)
    if (!matches(lines[3 + nodes + i], {"  ", S, " -> ", S, " [label=", S, "];"})) return false;
  return true;
}

// The live harness's session: a 4x3 plate read and graded, in the scratch folder.
view::Server& liveServer() {
  static std::unique_ptr<view::Session> session;
  static std::unique_ptr<view::Server> server;
  if (!server) {
    Image plate(4, 3);
    plate.addChannel("R", std::vector<float>(12, 0.25f));
    plate.addChannel("G", std::vector<float>(12, 0.5f));
    plate.addChannel("B", std::vector<float>(12, 0.75f));
    writeExr(plate, scratch().file("plate.exr"));
    std::ofstream(scratch().file("view.json")) << R"({"prism_graph": 1, "nodes": {
      "plate": {"op": "read", "file": "plate.exr"},
      "g": {"op": "grade", "input": "plate", "gain": 2},
      "out": {"op": "write", "input": "g", "file": "out.exr"}}})";
    session = std::make_unique<view::Session>(scratch().file("view.json"), nodes::builtinOps(), std::vector<std::string>{},
                                              scratch().file("out"));
    server = std::make_unique<view::Server>(*session, std::string(PRISM_VIEWER_WEB_DIR));
  }
  return *server;
}

// Runs bash on `script` with the environment a Slurm task has; returns its exit status.
int runBash(const std::vector<std::string>& args) {
  std::vector<char*> argv;
  for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  char env0[] = "PATH=/usr/bin:/bin", env1[] = "SLURM_ARRAY_TASK_ID=0", env2[] = "SLURM_ARRAY_JOB_ID=7",
       env3[] = "PRISM_TILES_JOB=6";
  char* env[] = {env0, env1, env2, env3, nullptr};
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 1, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&actions, 2, "/dev/null", O_WRONLY, 0);
  pid_t pid = 0;
  const int spawned = posix_spawn(&pid, "/bin/bash", &actions, nullptr, argv.data(), env);
  posix_spawn_file_actions_destroy(&actions);
  if (spawned != 0) std::abort();
  int status = 0;
  waitpid(pid, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

// The commands a batch script may run, by the first word bash shows for each (BASH_COMMAND, before
// expansion): the script's own assignments, tests and tools, and the prism it names.
bool ownCommand(const std::string& command, const std::string& prism) {
  if (command.rfind(prism, 0) == 0) return true;
  for (const char* own : {"set -u", "chunks=(", "frames=", "tile=", "echo ", "rc=$?", "mv ", "exit ", "ok=", "task=",
                          "[[ ", "(( ", "((", "i++", "cat ", ". \"$1\""})
    if (command.rfind(own, 0) == 0) return true;
  return false;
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

namespace {

// The bytes as a graph file, parsed (not run); nullopt where prism refuses it. Parsed as if it
// were in graphs/, so the seeds' relative references to scenes and images resolve and the ops that
// read them (render, read) are configured past the file lookup. Those files are only read;
// outputs are only checked, under the scratch folder.
std::optional<graph::Graph> parsedGraph(const uint8_t* data, size_t size) {
  if (namesSpecialFiles(data, size)) return std::nullopt;
  const std::string file = writeInput("graph.json", data, size);
  graph::LoadOptions options;
  options.outDir = scratch().file("out");
  const std::string asIfIn = std::string(PRISM_GRAPHS_DIR) + "/fuzz-input.json";
  try {
    return graph::parseGraph(readJsonFile(file), asIfIn, nodes::builtinOps(), options);
  } catch (const Error&) {
    return std::nullopt;
  }
}

}  // namespace

bool graphInput(const uint8_t* data, size_t size) { return parsedGraph(data, size).has_value(); }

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

bool dotInput(const uint8_t* data, size_t size) {
  const std::optional<graph::Graph> g = parsedGraph(data, size);
  if (!g) return false;
  size_t edges = 0;
  for (const auto& n : g->nodes) edges += n.inputs.size();
  if (!dotIsPrisms(g->dot(), g->nodes.size(), edges)) {
    std::fprintf(stderr, "fuzz dot: not prism's DOT:\n%s\n", g->dot().c_str());
    std::abort();
  }
  return true;
}

bool requestInput(const uint8_t* data, size_t size) {
  view::Server& server = liveServer();
  try {
    const view::LiveAnswer a = server.answerLive(view::parseLiveRequest(std::string(reinterpret_cast<const char*>(data), size)));
    return a.status == 200;
  } catch (const Error&) {
    return false;
  }
}

bool farmInput(const uint8_t* data, size_t size) {
  std::vector<std::string> fields(1);
  for (size_t i = 0; i < size; ++i) {
    if (data[i] == 0) fields.emplace_back();
    else fields.back() += char(data[i]);
  }
  while (fields.size() < 3) fields.emplace_back();
  const std::string dir = scratch().file("job");
  nlohmann::json job = {{"name", "shot"}, {"dir", dir}, {"out_dir", fields[0]}, {"partition", fields[1]},
                        {"prism", "/bin/true"}, {"graph", fields[2]}, {"scene", fields[2]}, {"output", fields[0] + "/b.####.exr"},
                        {"tiles", 2}, {"max_running", 0}, {"sets", std::vector<std::string>(fields.begin() + 3, fields.end())}};
  try {
    farm::checkJobFields(job, "fuzz");
  } catch (const Error&) {
    return false;
  }
  std::error_code ec;
  fs::create_directories(dir + "/status", ec);
  const std::vector<std::string> chunks = {"1-2", "3"};
  for (const std::string& script : {farm::batchScript(job, chunks), farm::tileScript(job, chunks), farm::mergeScript(job, chunks)}) {
    const std::string file = scratch().file("job.sh"), trace = scratch().file("trace");
    std::ofstream(file, std::ios::trunc) << script;
    if (runBash({"bash", "-n", file}) != 0) {
      std::fprintf(stderr, "fuzz farm: bash -n refuses the script:\n%s\n", script.c_str());
      std::abort();
    }
    // Every simple command bash runs, as it shows it before expanding it, one per NUL.
    fs::remove(trace, ec);
    runBash({"bash", "-c", "trap 'printf \"%s\\0\" \"$BASH_COMMAND\" >> \"$0\"' DEBUG; . \"$1\"", trace, file});
    std::ifstream in(trace, std::ios::binary);
    const std::string text((std::istreambuf_iterator<char>(in)), {});
    for (size_t at = 0, end; at < text.size(); at = end + 1) {
      end = text.find('\0', at);
      if (end == std::string::npos) break;
      const std::string command = text.substr(at, end - at);
      if (!ownCommand(command, "'/bin/true'")) {
        std::fprintf(stderr, "fuzz farm: the script ran a command of the fields' making: %s\n%s\n", command.c_str(),
                     script.c_str());
        std::abort();
      }
    }
  }
  return true;
}

Target target(const std::string& name) {
  if (name == "scene") return sceneInput;
  if (name == "graph") return graphInput;
  if (name == "exr") return exrInput;
  if (name == "obj") return objInput;
  if (name == "dot") return dotInput;
  if (name == "request") return requestInput;
  if (name == "farm") return farmInput;
  return nullptr;
}

std::vector<std::string> targetNames() { return {"scene", "graph", "exr", "obj", "dot", "request", "farm"}; }

}  // namespace prism::fuzz

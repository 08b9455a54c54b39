// `prism run`, `prism graph` and `prism nodes`: the command-line face of the graph engine.
#include "cli/commands.h"
#include "cli/graph_frames.h"

#include "core/error.h"
#include "core/frames.h"
#include "core/header_keys.h"
#include "core/image_io.h"
#include "core/json_reader.h"
#include "core/graph/engine.h"
#include "core/graph/graph.h"
#include "nodes/nodes.h"

#include <cstdio>
#include <set>
#include <memory>
#include <optional>

namespace prism::cli {

graph::Graph loadFor(const GraphArgs& a, std::optional<int> frame) {
  graph::LoadOptions lo;
  lo.outDir = a.outDir;
  lo.frame = frame;
  for (std::string s : a.sets) {
    if (frame)
      for (size_t at; (at = s.find("{frame}")) != std::string::npos;) s.replace(at, 7, std::to_string(*frame));
    lo.sets.push_back(s);
  }
  return graph::loadGraph(a.graph, nodes::builtinOps(), lo);
}

bool outputsCurrent(const graph::Graph& g) {
  bool any = false;
  for (const graph::Node& n : g.nodes) {
    if (!n.op->isSink()) continue;
    for (const std::string& file : n.op->outputFiles()) {
      any = true;
      const auto hash = readExrStringAttribute(file, header::kGraphHash);
      if (!hash || *hash != graph::graphHashText(n.hash)) return false;
      if (!exrReadsToItsEnd(file)) return false;  // a frame cut short keeps its header
    }
  }
  return any;
}

namespace {

// The files of each node (by node index) that graph `g` writes: a sink's, or an op's beside its
// image (relight's fit_file).
std::vector<std::vector<std::string>> nodeOutputs(const graph::Graph& g) {
  std::vector<std::vector<std::string>> out(g.nodes.size());
  for (size_t i = 0; i < g.nodes.size(); ++i) out[i] = g.nodes[i].op->outputFiles();
  return out;
}

Error writesOverAnotherFrame(const GraphArgs& a, const std::string& node, const std::string& file, size_t frames) {
  return Error(a.graph + ": node '" + node + "': --frames runs " + std::to_string(frames) + " frames, and each would write " +
               clipPath(file) + " over the last: its file needs a frame number pattern (####, @@@@ or %04d), or a --set "
               "with {frame}");
}

}  // namespace

void checkFramesWriteApart(const GraphArgs& a, const std::vector<int>& frames) {
  if (frames.size() < 2) return;
  // Two frames are enough: a name that takes the frame differs between any two of them, and one
  // that does not (no pattern, or one prism does not know, %s or %-4d) is the same for all. A
  // frame that does not load (its input is not there yet) is passed over; runGraph checks again
  // as each frame runs.
  std::vector<graph::Graph> loaded;
  for (size_t i = 0; i < frames.size() && loaded.size() < 2; ++i) {
    try {
      loaded.push_back(loadFor(a, frames[i]));
    } catch (const Error&) {
    }
  }
  if (loaded.size() < 2) return;
  const auto one = nodeOutputs(loaded[0]), two = nodeOutputs(loaded[1]);
  for (size_t i = 0; i < one.size(); ++i)
    for (size_t k = 0; k < one[i].size() && k < two[i].size(); ++k)
      if (one[i][k] == two[i][k]) throw writesOverAnotherFrame(a, loaded[0].nodes[i].name, one[i][k], frames.size());
}

namespace {

void addGraphOptions(CLI::App* c, GraphArgs& a) {
  c->add_option("graph", a.graph, "graph JSON file")->required();
  c->add_option("--set", a.sets,
                "override a parameter: node.param=value (JSON, or a plain string; {frame} is the frame); repeatable");
  c->add_option("--out-dir", a.outDir, "folder for relative output names (default: out)");
  c->add_option("--frames", a.frames,
                "frames A-B[xS] or a comma list: the graph runs once per frame, file names' ####, @ or %04d "
                "taking it");
}

// The files a run wrote: the outputs of each node that says it wrote them (a sink, or an op that
// writes a file beside its image, as relight's fit), in graph order.
std::vector<std::string> filesWritten(const graph::Graph& g, const graph::RunResult& r) {
  std::vector<std::string> files;
  for (const auto& n : g.nodes) {
    for (const auto& s : r.nodes)
      if (s.name == n.name && s.counters.count("files_written") && s.counters.at("files_written") > 0)
        for (const auto& f : n.op->outputFiles()) files.push_back(f);
  }
  return files;
}

// "2 files written in 0.500 s: out/a.exr, out/b.exr"; a long list (a sequence) names its first few.
std::string writtenMessage(const std::vector<std::string>& files, double seconds) {
  constexpr size_t kNamed = 8;
  char time[48];
  std::snprintf(time, sizeof time, " in %.3f s", seconds);
  std::string text = std::to_string(files.size()) + (files.size() == 1 ? " file written" : " files written") + time;
  for (size_t i = 0; i < files.size() && i < kNamed; ++i) text += (i ? ", " : ": ") + files[i];
  if (files.size() > kNamed) text += " and " + std::to_string(files.size() - kNamed) + " more";
  return text;
}

int runGraph(const GraphArgs& a) {
  graph::RunOptions ro;
  ro.threads = a.threads;
  if (a.bandRows < 1)
    throw Error("--band-rows: expected a band of at least 1 row, got " + std::to_string(a.bandRows));
  ro.bandRows = a.bandRows;
  ro.progress = !a.quiet;
  std::vector<std::optional<int>> frames;
  if (a.frames.empty()) {
    if (a.skipExisting || a.skipBadFrames) throw Error("--skip-existing and --skip-bad-frames need --frames");
    frames.push_back(std::nullopt);
  } else {
    const std::vector<int> list = parseFrameRange(a.frames, "--frames");
    checkFramesWriteApart(a, list);
    for (int f : list) frames.push_back(f);
  }
  std::vector<int> bad, skipped;
  std::set<std::string> writtenByAFrame;  // what this run's frames wrote, which no later frame may
  std::vector<std::string> files;
  double seconds = 0;
  for (const std::optional<int>& frame : frames) {
    try {
      graph::Graph g = loadFor(a, frame);
      for (const graph::Node& n : g.nodes)
        for (const std::string& file : n.op->outputFiles())
          if (frame && !writtenByAFrame.insert(file).second) {
            std::fprintf(stderr, "prism: error: frame %d: %s\n", *frame,
                         writesOverAnotherFrame(a, n.name, file, frames.size()).what());
            return 2;  // not a bad frame to go past: every later one would do the same
          }
      if (a.skipExisting && outputsCurrent(g)) {
        skipped.push_back(*frame);
        continue;
      }
      const graph::RunResult r = graph::run(g, ro);
      if (a.stats) std::printf("%s", r.table().c_str());
      const std::vector<std::string> written = filesWritten(g, r);
      files.insert(files.end(), written.begin(), written.end());
      seconds += r.seconds;
      if (frame && !a.quiet)
        std::fprintf(stderr, "prism: frame %d: %s\n", *frame, writtenMessage(written, r.seconds).c_str());
    } catch (const Error& e) {
      if (!a.skipBadFrames) throw;
      // The frame is reported and the sequence goes on; the exit status still says it failed.
      std::fprintf(stderr, "prism: error: frame %d: %s\n", *frame, e.what());
      bad.push_back(*frame);
    }
  }
  if (!a.quiet) {
    if (!skipped.empty())
      std::fprintf(stderr, "prism: %s: skipped %zu frames whose outputs are current: %s\n", a.graph.c_str(),
                   skipped.size(), formatFrameRange(skipped).c_str());
    std::fprintf(stderr, "prism: %s: %s\n", a.graph.c_str(), writtenMessage(files, seconds).c_str());
  }
  if (!bad.empty()) {
    std::fprintf(stderr, "prism: error: %s: %zu of %zu frames failed: %s\n", a.graph.c_str(), bad.size(), frames.size(),
                 formatFrameRange(bad).c_str());
    return 2;
  }
  return 0;
}

int showGraph(const GraphArgs& a) {
  std::optional<int> frame;
  if (!a.frames.empty()) frame = parseFrameRange(a.frames, "--frames").front();
  graph::Graph g = loadFor(a, frame);
  if (a.dot) {
    std::printf("%s", g.dot().c_str());
    return 0;
  }
  for (int v : g.order) {
    const graph::Node& n = g.nodes[v];
    std::printf("%s (%s) %dx%d", n.name.c_str(), n.spec->name.c_str(), n.layout.display.width(),
                n.layout.display.height());
    // Only where it differs, so a plain graph prints as before.
    if (n.layout.data != n.layout.display) std::printf(" data %s", describeBox(n.layout.data).c_str());
    for (const auto& r : n.inputs) std::printf(" %s=%s", r.slot.c_str(), r.text.c_str());
    std::printf("\n");
    if (!n.layout.channels.empty()) {
      std::printf("   ");
      for (const auto& c : n.layout.channels) std::printf(" %s", c.c_str());
      std::printf("\n");
    }
  }
  return 0;
}

std::string arityText(graph::InputArity a) {
  switch (a) {
    case graph::InputArity::One: return "reference";
    case graph::InputArity::Optional: return "reference, optional";
    case graph::InputArity::Many: return "list of references";
  }
  return "";
}

std::string typeText(const graph::ParamSpec& p) {
  std::string t = graph::paramTypeName(p.type);
  if (p.type == graph::ParamType::Choice) {
    t += " (";
    for (size_t i = 0; i < p.choices.size(); ++i) t += (i ? "|" : "") + p.choices[i];
    t += ")";
  }
  return t;
}

// "required", "unset" (an optional number), or the default as JSON.
std::string defaultText(const graph::ParamSpec& p, bool markdown) {
  if (p.required()) return markdown ? "required" : "(required)";
  if (p.fallback.is_null()) return markdown ? "unset" : "(unset)";
  return markdown ? "`" + p.fallback.dump() + "`" : p.fallback.dump();
}

int listNodes(bool markdown) {
  for (const auto& op : nodes::builtinOps().all()) {
    if (markdown) {
      std::printf("### %s\n\n%s.\n\nIn bands: %s.\n\n| name | kind | type | default | meaning |\n|---|---|---|---|---|\n",
                  op.name.c_str(), op.summary.c_str(), graph::bandsOf(op).c_str());
      for (const auto& i : op.inputs)
        std::printf("| `%s` | input | %s | | %s |\n", i.name.c_str(), arityText(i.arity).c_str(), i.doc.c_str());
      for (const auto& p : op.params)
        std::printf("| `%s` | parameter | %s | %s | %s |\n", p.name.c_str(), typeText(p).c_str(),
                    defaultText(p, true).c_str(), p.doc.c_str());
      std::printf("\n");
      continue;
    }
    std::printf("%s: %s\n    bands %s\n", op.name.c_str(), op.summary.c_str(), graph::bandsOf(op).c_str());
    for (const auto& i : op.inputs)
      std::printf("    input %-12s %-26s %s\n", i.name.c_str(), arityText(i.arity).c_str(), i.doc.c_str());
    for (const auto& p : op.params)
      std::printf("    param %-12s %-26s default %-10s %s\n", p.name.c_str(), typeText(p).c_str(),
                  defaultText(p, false).c_str(), p.doc.c_str());
  }
  return 0;
}

}  // namespace

void addRunCommand(CLI::App& app) {
  auto a = std::make_shared<GraphArgs>();
  CLI::App* c = app.add_subcommand("run", "Validate a node graph, then run it and write its outputs");
  addGraphOptions(c, *a);
  c->add_option("--threads", a->threads, "worker threads (default: all cores)")->check(CLI::Range(1, 1024));
  c->add_option("--band-rows", a->bandRows,
                "rows per band where the graph streams (a write of an EXR and what feeds it; a frame's height or more: "
                "one band)")
      ->capture_default_str();
  c->add_flag("--stats", a->stats, "print per-node compute counts, times and render statistics");
  c->add_flag("--skip-existing", a->skipExisting,
              "with --frames: skip a frame whose outputs exist and were written by this graph from the same inputs");
  c->add_flag("--skip-bad-frames", a->skipBadFrames,
              "with --frames: report a frame that fails (a missing or corrupt input), go on, and exit 2 at the end");
  c->add_flag("-q,--quiet", a->quiet, "no progress or summary on stderr");
  registerAction(c, [a] { return runGraph(*a); });
}

void addGraphCommand(CLI::App& app) {
  auto a = std::make_shared<GraphArgs>();
  CLI::App* c = app.add_subcommand("graph", "Validate a node graph and show it (text, or Graphviz with --dot)");
  addGraphOptions(c, *a);
  c->add_flag("--dot", a->dot, "print Graphviz dot");
  registerAction(c, [a] { return showGraph(*a); });
}

void addNodesCommand(CLI::App& app) {
  auto markdown = std::make_shared<bool>(false);
  CLI::App* c = app.add_subcommand("nodes", "List every graph op with its inputs, parameters, types and defaults");
  c->add_flag("--markdown", *markdown, "as the Markdown tables of docs/graph-format.md");
  registerAction(c, [markdown] { return listNodes(*markdown); });
}

}  // namespace prism::cli

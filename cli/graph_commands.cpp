// `prism run`, `prism graph` and `prism nodes`: the command-line face of the graph engine.
#include "cli/commands.h"

#include "core/error.h"
#include "core/graph/engine.h"
#include "core/graph/graph.h"
#include "nodes/nodes.h"

#include <cstdio>
#include <memory>

namespace prism::cli {

namespace {

struct GraphArgs {
  std::string graph, outDir = "out";
  std::vector<std::string> sets;
  int threads = 0;
  bool stats = false, quiet = false, dot = false, markdown = false;
};

void addGraphOptions(CLI::App* c, GraphArgs& a) {
  c->add_option("graph", a.graph, "graph JSON file")->required();
  c->add_option("--set", a.sets, "override a parameter: node.param=value (JSON, or a plain string); repeatable");
  c->add_option("--out-dir", a.outDir, "folder for relative output names (default: out)");
}

int runGraph(const GraphArgs& a) {
  graph::LoadOptions lo;
  lo.sets = a.sets;
  lo.outDir = a.outDir;
  graph::Graph g = graph::loadGraph(a.graph, nodes::builtinOps(), lo);
  graph::RunOptions ro;
  ro.threads = a.threads;
  ro.progress = !a.quiet;
  const graph::RunResult r = graph::run(g, ro);
  if (a.stats) std::printf("%s", r.table().c_str());
  size_t files = 0;
  for (const auto& n : r.nodes)
    if (auto it = n.counters.find("files_written"); it != n.counters.end()) files += size_t(it->second);
  if (!a.quiet) std::fprintf(stderr, "prism: %s: %zu files written in %.3f s\n", a.graph.c_str(), files, r.seconds);
  return 0;
}

int showGraph(const GraphArgs& a) {
  graph::LoadOptions lo;
  lo.sets = a.sets;
  lo.outDir = a.outDir;
  graph::Graph g = graph::loadGraph(a.graph, nodes::builtinOps(), lo);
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
      std::printf("### %s\n\n%s.\n\n| name | kind | type | default | meaning |\n|---|---|---|---|---|\n", op.name.c_str(),
                  op.summary.c_str());
      for (const auto& i : op.inputs)
        std::printf("| `%s` | input | %s | | %s |\n", i.name.c_str(), arityText(i.arity).c_str(), i.doc.c_str());
      for (const auto& p : op.params)
        std::printf("| `%s` | parameter | %s | %s | %s |\n", p.name.c_str(), typeText(p).c_str(),
                    defaultText(p, true).c_str(), p.doc.c_str());
      std::printf("\n");
      continue;
    }
    std::printf("%s: %s\n", op.name.c_str(), op.summary.c_str());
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
  c->add_flag("--stats", a->stats, "print per-node compute counts, times and render statistics");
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

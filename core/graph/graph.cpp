#include "core/graph/graph.h"

#include "core/error.h"
#include "core/json_reader.h"
#include "core/output_path.h"

#include <algorithm>
#include <filesystem>
#include <functional>
#include <sstream>

namespace fs = std::filesystem;

namespace prism::graph {

namespace {

constexpr int kFormatVersion = 1;

std::string squote(const std::string& s) { return "'" + s + "'"; }

std::string joinList(const std::vector<std::string>& items) {
  std::string out;
  for (const auto& i : items) out += (out.empty() ? "" : ", ") + i;
  return out;
}

bool validNodeName(const std::string& n) {
  if (n.empty() || !(std::isalpha(static_cast<unsigned char>(n[0])) || n[0] == '_')) return false;
  for (char c : n)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-')) return false;
  return true;
}

std::string numberRange(const ParamSpec& s) {
  std::ostringstream o;
  if (s.min > -HUGE_VAL && s.max < HUGE_VAL) o << " in [" << s.min << ", " << s.max << "]";
  else if (s.min > -HUGE_VAL) o << " >= " << s.min;
  else if (s.max < HUGE_VAL) o << " <= " << s.max;
  return o.str();
}

bool inRange(const ParamSpec& s, double d) { return std::isfinite(d) && d >= s.min && d <= s.max; }

// Checks one parameter value against its spec; returns the normalised value or throws `fail`.
nlohmann::json checkParam(const ParamSpec& s, const nlohmann::json& v,
                          const std::function<void(const std::string&)>& fail) {
  const std::string got = ", got " + describeJson(v);
  switch (s.type) {
    case ParamType::Number:
      if (!v.is_number() || !inRange(s, v.get<double>())) fail("expected a number" + numberRange(s) + got);
      return v;
    case ParamType::Integer:
      if (!v.is_number_integer() || !inRange(s, double(v.get<long long>())))
        fail("expected an integer" + numberRange(s) + got);
      return v;
    case ParamType::Boolean:
      if (!v.is_boolean()) fail("expected true or false" + got);
      return v;
    case ParamType::String:
    case ParamType::InputFile:
    case ParamType::OutputFile:
      if (!v.is_string() || (s.type != ParamType::String && v.get<std::string>().empty()))
        fail(std::string("expected ") + (s.type == ParamType::String ? "a string" : "a file name") + got);
      return v;
    case ParamType::Choice: {
      if (v.is_string())
        for (const auto& c : s.choices)
          if (c == v.get<std::string>()) return v;
      fail("expected one of " + joinList(s.choices) + got);
      return v;
    }
    case ParamType::Colour:
    case ParamType::Numbers: {
      nlohmann::json arr = v.is_number() ? nlohmann::json::array() : v;
      if (v.is_number()) {
        const int n = s.type == ParamType::Colour ? 3 : 1;
        for (int i = 0; i < n; ++i) arr.push_back(v);
      }
      const char* what = s.type == ParamType::Colour ? "a colour: [r, g, b] or one number" : "a number or an array of numbers";
      if (!arr.is_array() || arr.empty() || (s.type == ParamType::Colour && arr.size() != 3))
        fail(std::string("expected ") + what + got);
      for (const auto& x : arr)
        if (!x.is_number() || !inRange(s, x.get<double>())) fail(std::string("expected ") + what + numberRange(s) + got);
      return arr;
    }
    case ParamType::Strings:
      if (!v.is_array()) fail("expected an array of strings" + got);
      for (const auto& x : v)
        if (!x.is_string()) fail("expected an array of strings" + got);
      return v;
    case ParamType::StringMap:
      if (!v.is_object()) fail("expected an object of strings" + got);
      for (const auto& x : v)
        if (!x.is_string()) fail("expected an object of strings" + got);
      return v;
    case ParamType::Json:
      return v;  // the op's configure reads it with a JsonReader that names each bad key
  }
  return v;
}

void applySet(nlohmann::json& json, const std::string& file, const std::string& set) {
  const auto dot = set.find('.');
  const auto eq = set.find('=');
  if (dot == std::string::npos || eq == std::string::npos || dot > eq || dot == 0 || eq == dot + 1)
    throw Error(file + ": --set " + squote(set) + ": expected node.param=value");
  const std::string node = set.substr(0, dot), param = set.substr(dot + 1, eq - dot - 1), text = set.substr(eq + 1);
  if (!json.contains("nodes") || !json["nodes"].is_object() || !json["nodes"].contains(node))
    throw Error(file + ": --set " + squote(set) + ": no node " + squote(node));
  if (param == "op") throw Error(file + ": --set " + squote(set) + ": the op of a node cannot be set");
  nlohmann::json value;
  try {
    value = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception&) {
    value = text;  // plain words are strings: --set out.file=a.exr
  }
  json["nodes"][node][param] = value;
}

uint64_t fnv1a(const std::string& s, uint64_t h = 1469598103934665603ull) {
  for (unsigned char c : s) {
    h ^= c;
    h *= 1099511628211ull;
  }
  return h;
}

std::string canonicalPath(const std::string& p) {
  std::error_code ec;
  fs::path c = fs::weakly_canonical(fs::absolute(p), ec);
  return ec ? fs::absolute(p).lexically_normal().string() : c.string();
}

}  // namespace

std::string Ref::producerChannel(const std::string& consumerChannel) const {
  return whole ? consumerChannel : joinChannelName(layer, consumerChannel);
}

int Graph::find(const std::string& name) const {
  for (size_t i = 0; i < nodes.size(); ++i)
    if (nodes[i].name == name) return int(i);
  return -1;
}

Layout Graph::refLayout(const Ref& ref) const {
  const Layout& p = nodes[ref.node].layout;
  if (ref.whole) return p;
  Layout out{p.width, p.height, {}};
  for (const auto& c : p.channels) {
    auto [l, ch] = splitChannelName(c);
    if (l == ref.layer) out.channels.push_back(ch);
  }
  return out;
}

std::string Graph::dot() const {
  std::ostringstream o;
  o << "digraph \"" << fs::path(file).filename().string() << "\" {\n  rankdir=LR;\n  node [shape=box];\n";
  for (const auto& n : nodes)
    o << "  \"" << n.name << "\" [label=\"" << n.name << "\\n" << n.spec->name << "\""
      << (n.op && n.op->isSink() ? ", style=bold" : "") << "];\n";
  for (const auto& n : nodes)
    for (const auto& r : n.inputs) {
      o << "  \"" << nodes[r.node].name << "\" -> \"" << n.name << "\" [label=\"" << r.slot;
      if (!r.whole) o << ": " << (r.layer.empty() ? "beauty" : r.layer);
      o << "\"];\n";
    }
  o << "}\n";
  return o.str();
}

Graph loadGraph(const std::string& file, const OpRegistry& ops, const LoadOptions& options) {
  return parseGraph(readJsonFile(file), file, ops, options);
}

Graph parseGraph(const nlohmann::json& source, const std::string& file, const OpRegistry& ops,
                 const LoadOptions& options) {
  nlohmann::json json = source;
  if (!json.is_object()) throw Error(file + ": expected a JSON object, got " + describeJson(json));
  for (const auto& s : options.sets) applySet(json, file, s);

  Graph g;
  g.file = file;
  g.dir = fs::absolute(fs::path(file)).parent_path().string();
  g.outDir = options.outDir.empty() ? "out" : options.outDir;

  for (auto it = json.begin(); it != json.end(); ++it)
    if (it.key() != "prism_graph" && it.key() != "nodes" && it.key() != "comment")
      throw Error(file + ": unknown top-level field " + squote(it.key()) + " (expected prism_graph, nodes, comment)");
  if (!json.contains("prism_graph"))
    throw Error(file + ": missing \"prism_graph\": " + std::to_string(kFormatVersion) + " (the format version)");
  if (json["prism_graph"] != kFormatVersion)
    throw Error(file + ": prism_graph: expected format version " + std::to_string(kFormatVersion) + ", got " +
                describeJson(json["prism_graph"]));
  if (!json.contains("nodes") || !json["nodes"].is_object() || json["nodes"].empty())
    throw Error(file + ": \"nodes\": expected an object of one or more nodes");

  // Pass 1: ops, parameters and reference syntax, node by node.
  std::vector<std::vector<std::pair<std::string, std::string>>> refNames;  // per node: (slot, text)
  for (auto it = json["nodes"].begin(); it != json["nodes"].end(); ++it) {
    Node n;
    n.name = it.key();
    const std::string where = file + ": node " + squote(n.name);
    auto failParam = [&](const std::string& p, const std::string& msg) {
      throw Error(where + ": parameter " + squote(p) + ": " + msg);
    };
    if (!validNodeName(n.name))
      throw Error(where + ": a node name is a letter or _ followed by letters, digits, _ or - (no dots)");
    const nlohmann::json& body = it.value();
    if (!body.is_object()) throw Error(where + ": expected an object, got " + describeJson(body));
    if (!body.contains("op") || !body["op"].is_string()) failParam("op", "missing: every node needs an op");
    n.spec = ops.find(body["op"].get<std::string>());
    if (!n.spec)
      failParam("op", "unknown op " + squote(body["op"].get<std::string>()) + " (known: " + ops.names() + ")");
    std::vector<std::pair<std::string, std::string>> refs;
    for (auto kv = body.begin(); kv != body.end(); ++kv) {
      const std::string& key = kv.key();
      if (key == "op" || key == "comment") continue;
      if (const InputSpec* in = n.spec->input(key)) {
        std::vector<std::string> texts;
        if (in->arity == InputArity::Many) {
          if (!kv.value().is_array() || kv.value().empty())
            failParam(key, "expected an array of one or more references (\"node\" or \"node.layer\"), got " +
                               describeJson(kv.value()));
          for (const auto& r : kv.value()) {
            if (!r.is_string()) failParam(key, "expected references as strings, got " + describeJson(r));
            texts.push_back(r.get<std::string>());
          }
        } else {
          if (!kv.value().is_string())
            failParam(key, "expected a reference (\"node\" or \"node.layer\"), got " + describeJson(kv.value()));
          texts.push_back(kv.value().get<std::string>());
        }
        for (const auto& t : texts) refs.emplace_back(key, t);
        continue;
      }
      const ParamSpec* ps = n.spec->param(key);
      if (!ps) {
        std::vector<std::string> known;
        for (const auto& i : n.spec->inputs) known.push_back(i.name);
        for (const auto& p : n.spec->params) known.push_back(p.name);
        failParam(key, "unknown parameter of op " + squote(n.spec->name) + " (it has: " + joinList(known) + ")");
      }
      n.params[key] = checkParam(*ps, kv.value(), [&](const std::string& m) { failParam(key, m); });
    }
    for (const auto& ps : n.spec->params) {
      if (n.params.contains(ps.name)) continue;
      if (ps.fallback.is_null()) failParam(ps.name, "missing (required, " + std::string(paramTypeName(ps.type)) + ")");
      n.params[ps.name] = checkParam(ps, ps.fallback, [&](const std::string& m) { failParam(ps.name, "bad default: " + m); });
    }
    if (n.params.is_null()) n.params = nlohmann::json::object();
    // Inputs in declaration order, so every op sees its references in a fixed order.
    std::vector<std::pair<std::string, std::string>> ordered;
    for (const auto& in : n.spec->inputs) {
      bool present = false;
      for (const auto& r : refs)
        if (r.first == in.name) {
          ordered.push_back(r);
          present = true;
        }
      if (!present && in.arity != InputArity::Optional) failParam(in.name, "missing input (required)");
    }
    g.nodes.push_back(std::move(n));
    refNames.push_back(std::move(ordered));
  }

  // Pass 2: references point at nodes.
  for (size_t i = 0; i < g.nodes.size(); ++i) {
    Node& n = g.nodes[i];
    std::map<std::string, int> perSlot;
    for (const auto& [slot, text] : refNames[i]) {
      const bool many = n.spec->input(slot)->arity == InputArity::Many;
      const int k = perSlot[slot]++;
      std::string label = "parameter " + squote(slot) + (many ? "[" + std::to_string(k) + "]" : "");
      const std::string where = file + ": node " + squote(n.name) + ": " + label;
      Ref r;
      r.text = text;
      r.slot = slot;
      const auto dot = text.find('.');
      const std::string target = text.substr(0, dot);
      if (dot != std::string::npos) {
        r.whole = false;
        r.layer = text.substr(dot + 1);
        if (r.layer.empty()) throw Error(where + ": " + squote(text) + ": empty layer name after the dot");
      }
      r.node = g.find(target);
      if (r.node < 0) throw Error(where + ": " + squote(text) + ": no node " + squote(target) + " in the graph");
      n.inputs.push_back(r);
    }
  }

  // Pass 3: no cycles; topological order (inputs first).
  {
    std::vector<int> state(g.nodes.size(), 0);  // 0 new, 1 on the stack, 2 done
    std::vector<int> stack;
    std::function<void(int)> visit = [&](int v) {
      state[v] = 1;
      stack.push_back(v);
      for (const auto& r : g.nodes[v].inputs) {
        if (state[r.node] == 1) {
          std::string path;
          auto from = std::find(stack.begin(), stack.end(), r.node);
          for (auto p = from; p != stack.end(); ++p) path += g.nodes[*p].name + " -> ";
          path += g.nodes[r.node].name;
          throw Error(file + ": node " + squote(g.nodes[v].name) + ": parameter " + squote(r.slot) + ": " +
                      squote(r.text) + " makes a cycle: " + path);
        }
        if (state[r.node] == 0) visit(r.node);
      }
      stack.pop_back();
      state[v] = 2;
      g.order.push_back(v);
    };
    for (size_t i = 0; i < g.nodes.size(); ++i)
      if (state[i] == 0) visit(int(i));
  }
  for (size_t i = 0; i < g.nodes.size(); ++i)
    for (const auto& r : g.nodes[i].inputs) g.nodes[r.node].consumers.push_back(int(i));

  // Pass 4: configure, resolve layers, layouts and hashes, inputs first.
  for (int v : g.order) {
    Node& n = g.nodes[v];
    std::vector<std::string> labels;
    {
      std::map<std::string, int> perSlot;
      for (const auto& r : n.inputs) {
        const bool many = n.spec->input(r.slot)->arity == InputArity::Many;
        const int k = perSlot[r.slot]++;
        labels.push_back("parameter " + squote(r.slot) + (many ? "[" + std::to_string(k) + "]" : "") + " (" +
                         squote(r.text) + ")");
      }
    }
    NodeContext ctx(file, g.dir, g.outDir, n.name, n.params, labels);
    for (const auto& ps : n.spec->params)
      if (ps.type == ParamType::InputFile) {
        const std::string path = ctx.inputFile(ps.name);
        if (!fs::is_regular_file(path)) ctx.fail(ps.name, "no such file: " + path);
      }
    n.op = n.spec->make();
    n.op->configure(ctx);
    std::vector<Layout> inputs;
    for (size_t k = 0; k < n.inputs.size(); ++k) {
      Ref& r = n.inputs[k];
      const Node& p = g.nodes[r.node];
      if (p.op->isSink()) ctx.failInput(k, "node " + squote(p.name) + " is a " + p.spec->name + " node and has no output");
      if (!r.whole) {
        auto layer = p.op->resolveLayer(p.layout, r.layer);
        if (!layer) {
          std::vector<std::string> names;
          for (const auto& l : p.layout.layers()) names.push_back(l.empty() ? "beauty" : l);
          ctx.failInput(k, "node " + squote(p.name) + " has no layer " + squote(r.layer) + " (it has: " +
                               joinList(names) + ")");
        }
        r.layer = *layer;
      }
      inputs.push_back(g.refLayout(r));
    }
    n.layout = n.op->layout(ctx, inputs);
    uint64_t h = fnv1a(n.spec->name);
    h = fnv1a(n.params.dump(), h);
    h = fnv1a(n.op->hashExtra(), h);
    for (const auto& r : n.inputs) {
      h = fnv1a(std::to_string(g.nodes[r.node].hash) + (r.whole ? "*" : "." + r.layer), h);
    }
    n.hash = h;
  }

  // Pass 5: outputs never replace an input nor each other.
  std::map<std::string, std::string> inputsByPath, outputsByPath;
  for (const auto& n : g.nodes)
    for (const auto& f : n.op->inputFiles()) inputsByPath.emplace(canonicalPath(f), n.name);
  for (const auto& n : g.nodes)
    for (const auto& f : n.op->outputFiles()) {
      const std::string c = canonicalPath(f);
      const std::string where = file + ": node " + squote(n.name) + ": parameter 'file': ";
      if (const std::string problem = outputPathProblem(f); !problem.empty()) throw Error(where + f + ": " + problem);
      if (auto in = inputsByPath.find(c); in != inputsByPath.end())
        throw Error(where + f + " is an input of node " + squote(in->second) + "; refusing to overwrite it");
      if (auto out = outputsByPath.find(c); out != outputsByPath.end())
        throw Error(where + f + " is written by node " + squote(out->second) + " too");
      outputsByPath.emplace(c, n.name);
    }
  return g;
}

}  // namespace prism::graph

#include "core/graph/graph.h"
#include "core/graph/kept.h"

#include "core/error.h"
#include "core/frames.h"
#include "core/json_reader.h"
#include "core/output_path.h"

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <cmath>
#include <filesystem>
#include <functional>
#include <limits>
#include <sstream>
#include <unordered_map>

namespace fs = std::filesystem;

namespace prism::graph {

namespace {

constexpr int kFormatVersion = 1;

// Quoted for a message, and cut as every echo of input is (clipInput): an op, a key or a field
// of ten megabytes would otherwise be printed whole.
std::string squote(const std::string& s) { return "'" + clipInput(s) + "'"; }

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

// Ops compute in float: a value a float cannot hold (1e39) would become inf inside them.
bool inRange(const ParamSpec& s, double d) {
  return std::isfinite(d) && std::fabs(d) <= double(std::numeric_limits<float>::max()) && d >= s.min && d <= s.max;
}

// Integer parameters are read as int; compared before conversion, which would wrap.
bool integerInRange(const ParamSpec& s, const nlohmann::json& v) {
  const double lo = std::max(s.min, double(std::numeric_limits<int>::min()));
  const double hi = std::min(s.max, double(std::numeric_limits<int>::max()));
  return isIntegerIn(v, (long long)std::ceil(lo), (long long)std::floor(hi));
}

// Checks one parameter value against its spec; returns the normalised value or throws `fail`.
nlohmann::json checkParam(const ParamSpec& s, const nlohmann::json& v,
                          const std::function<void(const std::string&)>& fail) {
  const std::string got = ", got " + describeJson(v);
  switch (s.type) {
    case ParamType::Number:
      if (!v.is_number() || !inRange(s, v.get<double>())) fail("expected a number" + numberRange(s) + got);
      return v;
    case ParamType::OptionalNumber:
      if (!v.is_null() && (!v.is_number() || !inRange(s, v.get<double>())))
        fail("expected a number" + numberRange(s) + " or null (unset)" + got);
      return v;
    case ParamType::Integer:
      if (!integerInRange(s, v))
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
    throw Error(file + ": --set " + squote(clipInput(set)) + ": expected node.param=value");
  const std::string node = set.substr(0, dot), param = set.substr(dot + 1, eq - dot - 1), text = set.substr(eq + 1);
  if (!json.contains("nodes") || !json["nodes"].is_object() || !json["nodes"].contains(node))
    throw Error(file + ": --set " + squote(clipInput(set)) + ": no node " + squote(clipInput(node)));
  if (!json["nodes"][node].is_object())
    throw Error(nodeWhere(file, node) + ": expected an object, got " + describeJson(json["nodes"][node]));
  if (param == "op") throw Error(file + ": --set " + squote(clipInput(set)) + ": the op of a node cannot be set");
  // Plain words are strings (--set out.file=a.exr). accept() parses without building a value and
  // without recursion; JSON is then built under the file's rules, so a value nested 100k deep or
  // with a key given twice is refused as it would be in the graph file.
  const bool isJson = nlohmann::json::accept(text, /*ignore_comments=*/true);
  json["nodes"][node][param] =
      isJson ? parseJsonText(text, file + ": --set " + squote(clipInput(set))) : nlohmann::json(text);
}

uint64_t fnv1a(const std::string& s, uint64_t h = 1469598103934665603ull) { return hashText(s, h); }

std::string canonicalPath(const std::string& p) {
  std::error_code ec;
  fs::path c = fs::weakly_canonical(fs::absolute(p), ec);
  return ec ? fs::absolute(p).lexically_normal().string() : c.string();
}

}  // namespace

std::string Ref::producerChannel(const std::string& consumerChannel) const {
  if (group) return layer + consumerChannel;
  return whole ? consumerChannel : joinChannelName(layer, consumerChannel);
}

std::optional<std::string> Ref::consumerChannel(const std::string& producerChannel) const {
  if (whole) return producerChannel;
  auto [l, ch] = splitChannelName(producerChannel);
  if (group) {
    if (!isGroupMember(l, layer)) return std::nullopt;
    return producerChannel.substr(layer.size());
  }
  if (l != layer) return std::nullopt;
  return ch;
}

bool isGroupMember(const std::string& layer, const std::string& group) {
  return layer.size() == group.size() + 2 && layer.compare(0, group.size(), group) == 0 &&
         std::isdigit(static_cast<unsigned char>(layer[group.size()])) &&
         std::isdigit(static_cast<unsigned char>(layer[group.size() + 1]));
}

int Graph::find(const std::string& name) const {
  for (size_t i = 0; i < nodes.size(); ++i)
    if (nodes[i].name == name) return int(i);
  return -1;
}

Layout Graph::refLayout(const Ref& ref) const {
  const Layout& p = nodes[ref.node].layout;
  if (ref.whole) return p;
  Layout out{p.data, p.display, {}};
  for (const auto& c : p.channels)
    if (auto seen = ref.consumerChannel(c)) out.channels.push_back(*seen);
  return out;
}

namespace {

// A DOT double-quoted string holding `text` as data: a quote or a backslash is escaped, and a
// control character, which Graphviz would take as a line break of the label or choke on, is
// shown as '?'. Nothing in a name can then end the string and start attributes of its own (a URL
// that the viewer's SVG would make a link of).
std::string dotString(const std::string& text) {
  std::string out = "\"";
  for (char c : text) {
    if (c == '"' || c == '\\') out += '\\';
    out += static_cast<unsigned char>(c) < 0x20 || c == 0x7f ? '?' : c;
  }
  return out + "\"";
}

}  // namespace

std::string Graph::dot() const {
  std::ostringstream o;
  o << "digraph " << dotString(fs::path(file).filename().string()) << " {\n  rankdir=LR;\n  node [shape=box];\n";
  // The label's line break is DOT's own escape, between two escaped texts.
  for (const auto& n : nodes) {
    const std::string label = dotString(n.name);
    o << "  " << dotString(n.name) << " [label=" << label.substr(0, label.size() - 1) << "\\n"
      << dotString(n.spec->name).substr(1) << (n.op && n.op->isSink() ? ", style=bold" : "") << "];\n";
  }
  for (const auto& n : nodes)
    for (const auto& r : n.inputs) {
      std::string label = r.slot;
      if (!r.whole) label += ": " + (r.layer.empty() ? std::string("beauty") : r.layer);
      o << "  " << dotString(nodes[r.node].name) << " -> " << dotString(n.name) << " [label=" << dotString(label) << "];\n";
    }
  o << "}\n";
  return o.str();
}

namespace {

using FailParam = std::function<void(const std::string& param, const std::string& message)>;

// The graph's JSON with --set applied, its top level checked: fields, format version, nodes.
nlohmann::json readTopLevel(const nlohmann::json& source, const std::string& file, const LoadOptions& options) {
  nlohmann::json json = source;
  if (!json.is_object()) throw Error(file + ": expected a JSON object, got " + describeJson(json));
  for (const auto& s : options.sets) applySet(json, file, s);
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
  return json;
}

// The reference texts one input key holds: a list input takes an array, any other one string.
std::vector<std::string> referenceTexts(const InputSpec& in, const nlohmann::json& v, const FailParam& fail) {
  std::vector<std::string> texts;
  if (in.arity == InputArity::Many) {
    if (!v.is_array() || v.empty())
      fail(in.name, "expected an array of one or more references (\"node\" or \"node.layer\"), got " + describeJson(v));
    for (const auto& r : v) {
      if (!r.is_string()) fail(in.name, "expected references as strings, got " + describeJson(r));
      texts.push_back(r.get<std::string>());
    }
  } else {
    if (!v.is_string()) fail(in.name, "expected a reference (\"node\" or \"node.layer\"), got " + describeJson(v));
    texts.push_back(v.get<std::string>());
  }
  return texts;
}

void failUnknownKey(const OpSpec& spec, const std::string& key, const FailParam& fail) {
  std::vector<std::string> known;
  for (const auto& i : spec.inputs) known.push_back(i.name);
  for (const auto& p : spec.params) known.push_back(p.name);
  fail(key, "unknown parameter of op " + squote(spec.name) + " (it has: " + joinList(known) + ")" + spellingHint(key));
}

// Parameters the node leaves out take their defaults; a required one must not be left out.
void fillDefaults(Node& n, const FailParam& fail) {
  for (const auto& ps : n.spec->params) {
    if (n.params.contains(ps.name)) continue;
    if (ps.required()) fail(ps.name, "missing (required, " + std::string(paramTypeName(ps.type)) + ")");
    // A file parameter whose default is "" is optional: unset, no file (relight's fit_file).
    if ((ps.type == ParamType::OutputFile || ps.type == ParamType::InputFile) && ps.fallback == "") {
      n.params[ps.name] = "";
      continue;
    }
    n.params[ps.name] = checkParam(ps, ps.fallback, [&](const std::string& m) { fail(ps.name, "bad default: " + m); });
  }
  if (n.params.is_null()) n.params = nlohmann::json::object();
}

// The references, unresolved, in the op's declaration order; every input but an optional one has some.
void addReferences(Node& n, const std::map<std::string, std::vector<std::string>>& textsBySlot, const FailParam& fail) {
  for (const auto& in : n.spec->inputs) {
    auto texts = textsBySlot.find(in.name);
    if (texts == textsBySlot.end()) {
      if (in.arity != InputArity::Optional) fail(in.name, "missing input (required)");
      continue;
    }
    for (const auto& t : texts->second) {
      Ref r;
      r.text = t;
      r.slot = in.name;
      n.inputs.push_back(r);
    }
  }
}

// Pass 1, one node: its name and op, its parameters checked and defaulted, and its references as
// written (not yet resolved), in the op's declaration order so every op sees a fixed order.
// Keys are checked in the order the object holds them (by name), so the first bad key is named.
// A file name with a frame pattern (beauty.####.exr) names the frame of the run.
nlohmann::json frameFileName(const nlohmann::json& value, std::optional<int> frame, const FailParam& fail,
                             const std::string& key) {
  const std::string name = value.get<std::string>();
  if (!hasFramePattern(name)) return value;
  if (!frame)
    fail(key, "\"" + clipInput(name) + "\" names a frame sequence (####, @ or %0Nd): run the graph with --frames");
  return framePath(name, *frame);
}

// A {"file": "camera.json", "pointer": "/lights_relit_move"} anywhere in a parameter's value is
// replaced by the JSON at that pointer (RFC 6901) of a file in the graph's folder, so a file a
// renderer delivers (Blender's camera.json) is used as it comes. The file must lie in the graph's
// folder or below it once links and '..' are resolved: a graph names what it reads, and a pointer
// must not reach what the graph's own files would not. What a pointer yields is not searched again.
void resolvePointers(nlohmann::json& value, const fs::path& dir, const FailParam& fail, const std::string& key) {
  if (value.is_array()) {
    for (auto& v : value) resolvePointers(v, dir, fail, key);
    return;
  }
  if (!value.is_object()) return;
  const bool reference = value.size() == 2 && value.contains("file") && value.contains("pointer") &&
                         value["file"].is_string() && value["pointer"].is_string();
  if (!reference) {
    for (auto it = value.begin(); it != value.end(); ++it) resolvePointers(it.value(), dir, fail, key);
    return;
  }
  const std::string name = value["file"].get<std::string>(), pointer = value["pointer"].get<std::string>();
  const std::string what = "{\"file\": \"" + clipInput(name) + "\", \"pointer\": \"" + clipInput(pointer) + "\"}: ";
  std::error_code ec;
  const fs::path folder = fs::canonical(dir, ec);
  const fs::path target = fs::canonical(dir / name, ec);
  if (ec) fail(key, what + "no file " + clipPath((dir / name).string()));
  const fs::path inside = target.lexically_relative(folder);
  if (inside.empty() || *inside.begin() == "..")
    fail(key, what + clipPath(target.string()) + " lies outside the graph's folder " + clipPath(folder.string()) +
                  " (links and '..' resolved); a pointer reads files beside the graph or below it");
  nlohmann::json document;
  try {
    document = readJsonFile(target.string());
  } catch (const Error& e) {
    fail(key, what + e.what());
  }
  try {
    value = document.at(nlohmann::json::json_pointer(pointer));
  } catch (const nlohmann::json::exception& e) {
    fail(key, what + "the pointer leads nowhere in " + clipPath(target.string()) + " (" + clipInput(e.what()) +
                  "); a JSON Pointer is /key/key/index, as \"/lights_relit_move\"");
  }
}

Node readNode(const std::string& name, const nlohmann::json& body, const std::string& file, const OpRegistry& ops,
              std::optional<int> frame) {
  Node n;
  n.name = name;
  const std::string where = nodeWhere(file, name);
  const FailParam fail = [&](const std::string& p, const std::string& msg) {
    throw Error(where + ": parameter " + squote(p) + ": " + msg);
  };
  if (!validNodeName(name))
    throw Error(where + ": a node name is a letter or _ followed by letters, digits, _ or - (no dots)");
  if (!body.is_object()) throw Error(where + ": expected an object, got " + describeJson(body));
  if (!body.contains("op") || !body["op"].is_string()) fail("op", "missing: every node needs an op");
  n.spec = ops.find(body["op"].get<std::string>());
  if (!n.spec) fail("op", "unknown op " + squote(body["op"].get<std::string>()) + " (known: " + ops.names() + ")");
  std::map<std::string, std::vector<std::string>> textsBySlot;
  for (auto kv = body.begin(); kv != body.end(); ++kv) {
    const std::string& key = kv.key();
    if (key == "op" || key == "comment") continue;
    if (const InputSpec* in = n.spec->input(key)) {
      textsBySlot[key] = referenceTexts(*in, kv.value(), fail);
    } else if (const ParamSpec* ps = n.spec->param(key)) {
      nlohmann::json value = kv.value();
      resolvePointers(value, fs::absolute(fs::path(file)).parent_path(), fail, key);
      n.params[key] = checkParam(*ps, value, [&](const std::string& m) { fail(key, m); });
      if (ps->type == ParamType::InputFile || ps->type == ParamType::OutputFile)
        n.params[key] = frameFileName(n.params[key], frame, fail, key);
    } else {
      failUnknownKey(*n.spec, key, fail);
    }
  }
  fillDefaults(n, fail);
  addReferences(n, textsBySlot, fail);
  return n;
}

// How messages name each reference of a node: "parameter 'inputs'[1]"; only list inputs count.
std::vector<std::string> referenceNames(const Node& n) {
  std::vector<std::string> names;
  std::map<std::string, int> perSlot;
  for (const auto& r : n.inputs) {
    const bool many = n.spec->input(r.slot)->arity == InputArity::Many;
    const int k = perSlot[r.slot]++;
    names.push_back("parameter " + squote(r.slot) + (many ? "[" + std::to_string(k) + "]" : ""));
  }
  return names;
}

// Pass 2: each reference's node exists; its layer is split off, still as written.
void resolveReferences(Graph& g) {
  std::unordered_map<std::string, int> indexOf;  // Graph::find is linear: 100k nodes took 12 s
  for (size_t i = 0; i < g.nodes.size(); ++i) indexOf.emplace(g.nodes[i].name, int(i));
  for (Node& n : g.nodes) {
    const auto names = referenceNames(n);
    for (size_t k = 0; k < n.inputs.size(); ++k) {
      Ref& r = n.inputs[k];
      const std::string where = nodeWhere(g.file, n.name) + ": " + names[k];
      const auto dot = r.text.find('.');
      const std::string target = r.text.substr(0, dot);
      if (dot != std::string::npos) {
        r.whole = false;
        r.layer = r.text.substr(dot + 1);
        if (r.layer.empty()) throw Error(where + ": " + squote(clipInput(r.text)) + ": empty layer name after the dot");
      }
      const auto found = indexOf.find(target);
      r.node = found == indexOf.end() ? -1 : found->second;
      if (r.node < 0) throw Error(where + ": " + squote(clipInput(r.text)) + ": no node " + squote(clipInput(target)) + " in the graph");
    }
  }
}

// Pass 3: no cycles; g.order topological (inputs first), and each node's consumers.
void orderTopologically(Graph& g) {
  // Depth first without recursion: a chain of 100k nodes is a flat, valid file.
  struct Visit {
    int node;
    size_t nextInput;
  };
  std::vector<int> state(g.nodes.size(), 0);  // 0 new, 1 on the stack, 2 done
  std::vector<Visit> stack;
  for (size_t i = 0; i < g.nodes.size(); ++i) {
    if (state[i] != 0) continue;
    state[i] = 1;
    stack.push_back({int(i), 0});
    while (!stack.empty()) {
      const int v = stack.back().node;
      const auto& inputs = g.nodes[v].inputs;
      if (stack.back().nextInput == inputs.size()) {
        state[v] = 2;
        g.order.push_back(v);
        stack.pop_back();
        continue;
      }
      const Ref& r = inputs[stack.back().nextInput++];
      if (state[r.node] == 1) {
        std::string path;
        auto from = std::find_if(stack.begin(), stack.end(), [&](const Visit& s) { return s.node == r.node; });
        for (auto p = from; p != stack.end(); ++p) path += clipInput(g.nodes[p->node].name) + " -> ";
        path += clipInput(g.nodes[r.node].name);
        throw Error(nodeWhere(g.file, g.nodes[v].name) + ": parameter " + squote(r.slot) + ": " + squote(clipInput(r.text)) +
                    " makes a cycle: " + path);
      }
      if (state[r.node] == 0) {
        state[r.node] = 1;
        stack.push_back({r.node, 0});
      }
    }
  }
  for (size_t i = 0; i < g.nodes.size(); ++i)
    for (const auto& r : g.nodes[i].inputs) g.nodes[r.node].consumers.push_back(int(i));
}

std::vector<NodeContext::Reference> contextReferences(const Node& n) {
  const auto names = referenceNames(n);
  std::vector<NodeContext::Reference> refs;
  for (size_t k = 0; k < n.inputs.size(); ++k)
    refs.push_back({n.inputs[k].slot, names[k] + " (" + squote(clipInput(n.inputs[k].text)) + ")"});
  return refs;
}

void checkInputFilesExist(const Node& n, const NodeContext& ctx) {
  for (const auto& ps : n.spec->params)
    if (ps.type == ParamType::InputFile) {
      const std::string path = ctx.inputFile(ps.name);
      if (!fs::is_regular_file(path)) ctx.fail(ps.name, "no such file: " + path);
    }
}

// Each reference's layer, now that its producer's layout is known, and the layouts it sees.
std::vector<Layout> resolveLayers(Graph& g, Node& n, const NodeContext& ctx) {
  std::vector<Layout> inputs;
  for (size_t k = 0; k < n.inputs.size(); ++k) {
    Ref& r = n.inputs[k];
    const Node& p = g.nodes[r.node];
    if (p.op->isSink())
      ctx.failInput(k, "node " + squote(clipInput(p.name)) + " is a " + p.spec->name + " node and has no output");
    if (!r.whole) {
      auto layer = p.op->resolveLayer(p.layout, r.layer);
      // Not a layer: a group of numbered ones, as the producer names its first (layer00).
      if (!layer)
        if (auto first = p.op->resolveLayer(p.layout, r.layer + "00"); first && first->size() >= 2) {
          layer = first->substr(0, first->size() - 2);
          r.group = true;
        }
      if (!layer) {
        std::vector<std::string> names;
        for (const auto& l : p.layout.layers()) names.push_back(l.empty() ? "beauty" : l);
        ctx.failInput(k, "node " + squote(clipInput(p.name)) + " has no layer " + squote(clipInput(r.layer)) + " (it has: " +
                             joinList(names) + ")");
      }
      r.layer = *layer;
    }
    inputs.push_back(g.refLayout(r));
  }
  return inputs;
}

// A reference as the hashes see it: the producer's hash and the layer read of it.
std::string referenceText(const Graph& g, const Ref& r) {
  return std::to_string(g.nodes[r.node].hash) + (r.whole ? "*" : (r.group ? "#" : ".") + r.layer);
}

// What makes two nodes' results interchangeable: op, parameters, what the op adds (file stamps),
// and the hashes and layers of its inputs. The engine shares results of equal hashes.
uint64_t nodeHash(const Graph& g, const Node& n) {
  uint64_t h = fnv1a(n.spec->name);
  h = fnv1a(n.params.dump(), h);
  h = fnv1a(n.op->hashExtra(), h);
  for (const auto& r : n.inputs) h = fnv1a(referenceText(g, r), h);
  return h;
}

// What an op of `n` sees of its node while it is configured and laid out.
NodeContext contextOf(const Graph& g, const Node& n) {
  return NodeContext(g.file, g.dir, g.outDir, n.name, *n.spec, n.params, contextReferences(n), g.frame);
}

// Pass 4, one node after its inputs: the op configured, its layers resolved, its layout and hash.
void configureNode(Graph& g, Node& n) {
  NodeContext ctx = contextOf(g, n);
  checkInputFilesExist(n, ctx);
  n.op = n.spec->make();
  n.op->configure(ctx);
  const std::vector<Layout> inputs = resolveLayers(g, n, ctx);
  n.layout = n.op->layout(ctx, inputs);
  n.hash = nodeHash(g, n);
}

// Pass 5: outputs never replace an input nor each other.
void checkOutputs(const Graph& g) {
  std::map<std::string, std::string> inputsByPath, outputsByPath;
  for (const auto& n : g.nodes)
    for (const auto& f : n.op->inputFiles()) inputsByPath.emplace(canonicalPath(f), n.name);
  for (const auto& n : g.nodes)
    for (const auto& f : n.op->outputFiles()) {
      const std::string c = canonicalPath(f);
      const std::string where = nodeWhere(g.file, n.name) + ": parameter '" + n.op->outputFileParameter() + "': ";
      if (const std::string problem = outputPathProblem(f); !problem.empty()) throw Error(where + clipPath(f) + ": " + problem);
      if (auto in = inputsByPath.find(c); in != inputsByPath.end())
        throw Error(where + clipPath(f) + " is an input of node " + squote(in->second) + "; refusing to overwrite it");
      if (auto out = outputsByPath.find(c); out != outputsByPath.end())
        throw Error(where + clipPath(f) + " is written by node " + squote(out->second) + " too");
      outputsByPath.emplace(c, n.name);
    }
}

}  // namespace

uint64_t referenceHash(const Graph& g, const Ref& r) { return fnv1a(referenceText(g, r)); }

std::string graphHashText(uint64_t hash) {
  char text[17];
  std::snprintf(text, sizeof text, "%016llx", static_cast<unsigned long long>(hash));
  return text;
}

void reframe(Graph& g, int width, int height) {
  const Box frame{0, 0, width, height};
  for (int v : g.order) {
    Node& n = g.nodes[v];
    if (n.inputs.empty() || (!n.op->pointwise() && !n.op->previewsAtAnyFrame() && !n.op->isSink())) {
      n.layout = Layout{frame, frame, n.layout.channels};
      continue;
    }
    NodeContext ctx = contextOf(g, n);
    std::vector<Layout> inputs;
    for (const Ref& r : n.inputs) inputs.push_back(g.refLayout(r));
    n.layout = n.op->layout(ctx, inputs);
  }
}

Graph loadGraph(const std::string& file, const OpRegistry& ops, const LoadOptions& options) {
  return parseGraph(readJsonFile(file), file, ops, options);
}

// Each pass finishes over every node before the next starts. That order decides which problem is
// reported when a graph has several, so it is part of the format's behaviour.
Graph parseGraph(const nlohmann::json& source, const std::string& file, const OpRegistry& ops,
                 const LoadOptions& options) {
  const nlohmann::json json = readTopLevel(source, file, options);
  Graph g;
  g.file = file;
  g.dir = fs::absolute(fs::path(file)).parent_path().string();
  g.outDir = options.outDir.empty() ? "out" : options.outDir;
  g.frame = options.frame;
  const nlohmann::json& nodes = json.at("nodes");
  for (auto it = nodes.begin(); it != nodes.end(); ++it)
    g.nodes.push_back(readNode(it.key(), it.value(), file, ops, options.frame));
  resolveReferences(g);
  orderTopologically(g);
  for (int v : g.order) configureNode(g, g.nodes[v]);
  checkOutputs(g);
  return g;
}

}  // namespace prism::graph

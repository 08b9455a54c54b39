#include "core/graph/op.h"

#include "core/error.h"
#include "core/files.h"
#include "core/json_reader.h"

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <filesystem>
#include <mutex>
#include <set>

namespace fs = std::filesystem;

namespace prism::graph {

const char* paramTypeName(ParamType type) {
  switch (type) {
    case ParamType::Number: return "number";
    case ParamType::Integer: return "integer";
    case ParamType::Boolean: return "boolean";
    case ParamType::String: return "string";
    case ParamType::Choice: return "choice";
    case ParamType::OptionalNumber: return "number (optional)";
    case ParamType::Colour: return "color";
    case ParamType::Numbers: return "numbers";
    case ParamType::Strings: return "strings";
    case ParamType::StringMap: return "string map";
    case ParamType::InputFile: return "input file";
    case ParamType::OutputFile: return "output file";
    case ParamType::Json: return "JSON";
  }
  return "?";
}

Box RowSpan::of(const Box& box) const {
  const int top = std::max(box.y0, y0);
  return {box.x0, top, box.x1, std::max(top, std::min(box.y1, y1))};
}

Layout Layout::frame(int width, int height, std::vector<std::string> channels) {
  const Box b{0, 0, width, height};
  return {b, b, std::move(channels)};
}

bool Layout::has(const std::string& channel) const {
  for (const auto& c : channels)
    if (c == channel) return true;
  return false;
}

std::vector<std::string> Layout::layers() const {
  std::vector<std::string> out;
  for (const auto& c : channels) {
    std::string l = splitChannelName(c).first;
    bool seen = false;
    for (const auto& x : out) seen = seen || x == l;
    if (!seen) out.push_back(l);
  }
  return out;
}

std::optional<std::string> Op::resolveLayer(const Layout& out, const std::string& name) const {
  const auto layers = out.layers();
  for (const auto& l : layers)
    if (l == name) return l;
  if (name == "beauty")
    for (const auto& l : layers)
      if (l.empty()) return l;
  return std::nullopt;
}

std::vector<ChannelSet> Op::needs(const ChannelSet& demanded, const std::vector<Layout>& inputs) const {
  if (perPixel()) {
    std::vector<std::string> out(demanded.begin(), demanded.end());
    PixelPlan p = plan(inputs, out);
    std::vector<ChannelSet> result;
    for (const auto& r : p.reads) result.emplace_back(r.begin(), r.end());
    return result;
  }
  // Default for non-pixel ops: everything of every input.
  std::vector<ChannelSet> result;
  for (const auto& l : inputs) result.emplace_back(l.channels.begin(), l.channels.end());
  return result;
}

Image Op::compute(ComputeContext&, const std::vector<Image>&, const ChannelSet&) {
  throw Error("internal: op has no compute()");
}

PixelPlan Op::plan(const std::vector<Layout>&, const std::vector<std::string>&) const {
  throw Error("internal: op is not per-pixel");
}

const ParamSpec* OpSpec::param(const std::string& n) const {
  for (const auto& p : params)
    if (p.name == n) return &p;
  return nullptr;
}

const InputSpec* OpSpec::input(const std::string& n) const {
  for (const auto& i : inputs)
    if (i.name == n) return &i;
  return nullptr;
}

void OpRegistry::add(OpSpec spec) {
  if (find(spec.name)) throw Error("internal: op '" + spec.name + "' registered twice");
  // Unset is what makes it optional; with a number default it would be a Number that null unsets.
  for (const auto& p : spec.params)
    if (p.type == ParamType::OptionalNumber && !p.fallback.is_null())
      throw Error("internal: op '" + spec.name + "': optional number '" + p.name + "' has a default (it is unset)");
  specs_.push_back(std::move(spec));
}

const OpSpec* OpRegistry::find(const std::string& name) const {
  for (const auto& s : specs_)
    if (s.name == name) return &s;
  return nullptr;
}

std::string OpRegistry::names() const {
  std::string list;
  for (const auto& s : specs_) list += (list.empty() ? "" : ", ") + s.name;
  return list;
}

std::string nodeWhere(const std::string& graphFile, const std::string& node) {
  return graphFile + ": node '" + clipInput(node) + "'";
}

namespace {

std::string aboutParam(const std::string& param, const std::string& message) {
  return "parameter '" + param + "': " + message;
}

}  // namespace

std::string NodeContext::where() const { return nodeWhere(graphFile_, node_); }

void NodeContext::fail(const std::string& param, const std::string& message) const {
  throw Error(where() + ": " + aboutParam(param, message));
}

void NodeContext::failInput(size_t index, const std::string& message) const {
  throw Error(where() + ": " + inputLabel(index) + ": " + message);
}

const InputSpec& NodeContext::declared(const std::string& slot) const {
  const InputSpec* in = spec_.input(slot);
  if (!in) throw Error("internal: op '" + spec_.name + "' has no input '" + slot + "'");
  return *in;
}

std::optional<size_t> NodeContext::input(const std::string& slot) const {
  if (declared(slot).arity == InputArity::Many)
    throw Error("internal: input '" + slot + "' of op '" + spec_.name + "' is a list; use inputs()");
  const InputRange r = inputs(slot);
  if (r.empty()) return std::nullopt;
  return r.begin;
}

InputRange NodeContext::inputs(const std::string& slot) const {
  declared(slot);
  InputRange r;
  while (r.begin < references_.size() && references_[r.begin].slot != slot) ++r.begin;
  r.end = r.begin;
  while (r.end < references_.size() && references_[r.end].slot == slot) ++r.end;
  return r;
}

double NodeContext::number(const std::string& p) const { return params_.at(p).get<double>(); }

std::optional<double> NodeContext::optionalNumber(const std::string& p) const {
  const auto& v = params_.at(p);
  if (v.is_null()) return std::nullopt;
  return v.get<double>();
}

int NodeContext::integer(const std::string& p) const { return params_.at(p).get<int>(); }
bool NodeContext::boolean(const std::string& p) const { return params_.at(p).get<bool>(); }
std::string NodeContext::string(const std::string& p) const { return params_.at(p).get<std::string>(); }

glm::vec3 NodeContext::colour(const std::string& p) const {
  const auto& v = params_.at(p);
  return {v[0].get<float>(), v[1].get<float>(), v[2].get<float>()};
}

std::vector<double> NodeContext::numbers(const std::string& p) const {
  return params_.at(p).get<std::vector<double>>();
}

std::vector<std::string> NodeContext::strings(const std::string& p) const {
  return params_.at(p).get<std::vector<std::string>>();
}

std::map<std::string, std::string> NodeContext::stringMap(const std::string& p) const {
  return params_.at(p).get<std::map<std::string, std::string>>();
}

std::string NodeContext::inputFile(const std::string& p) const {
  fs::path path(string(p));
  if (path.is_relative()) path = fs::path(graphDir_) / path;
  const std::string file = path.lexically_normal().string();
  // A folder or a device is there, but is no input: "no such file" (the validator's word for a
  // path that is not a regular file) sent the user looking for a missing file.
  if (const std::string why = inputFileProblem(file); !why.empty() && why != "no such file")
    fail(p, clipPath(file) + ": " + why);
  return file;
}

std::string NodeContext::outputPath(const std::string& name) const {
  fs::path path(name);
  if (path.is_relative()) path = fs::path(outDir_) / path;
  return path.lexically_normal().string();
}

std::string NodeContext::outputFile(const std::string& p) const { return outputPath(string(p)); }

std::string ComputeContext::where() const { return nodeWhere(graphFile, node); }

void ComputeContext::fail(const std::string& param, const std::string& message) const {
  fail(aboutParam(param, message));
}

void ComputeContext::fail(const std::string& message) const { throw Error(where() + ": " + message); }

void ComputeContext::warn(const std::string& message) const { warnAbout(node, message); }

namespace {
std::atomic<bool> gShowRepeatedWarnings{true};
std::mutex gWarnedMutex;
std::set<std::pair<std::string, std::string>> gWarned;  // (node, message) printed while off
std::atomic<WarningObserver*> gWarningObserver{nullptr};
}  // namespace

void showRepeatedWarnings(bool show) { gShowRepeatedWarnings = show; }
void setWarningObserver(WarningObserver* observer) { gWarningObserver.store(observer, std::memory_order_release); }

void warnAbout(const std::string& node, const std::string& message) {
  if (!gShowRepeatedWarnings) {
    std::lock_guard<std::mutex> lock(gWarnedMutex);
    if (!gWarned.emplace(node, message).second) return;
  }
  std::fprintf(stderr, "prism: warning: node '%s': %s\n", clipInput(node).c_str(), message.c_str());
  if (WarningObserver* o = gWarningObserver.load(std::memory_order_acquire)) o->warned(node, message);
}

std::string bandsOf(const OpSpec& spec) {
  if (!spec.bands.empty()) return spec.bands;
  return spec.make()->perPixel() ? "rows" : "whole frame";
}

nlohmann::json describeOps(const OpRegistry& ops) {
  nlohmann::json out = nlohmann::json::array();
  for (const auto& op : ops.all()) {
    nlohmann::json inputs = nlohmann::json::array(), params = nlohmann::json::array();
    for (const auto& i : op.inputs)
      inputs.push_back({{"name", i.name},
                        {"arity", i.arity == InputArity::One ? "one" : i.arity == InputArity::Optional ? "optional" : "many"},
                        {"doc", i.doc}});
    for (const auto& p : op.params) {
      nlohmann::json j = {{"name", p.name}, {"type", paramTypeName(p.type)}, {"default", p.fallback},
                          {"doc", p.doc}, {"required", p.required()}};
      if (!p.choices.empty()) j["choices"] = p.choices;
      if (std::isfinite(p.min)) j["min"] = p.min;
      if (std::isfinite(p.max)) j["max"] = p.max;
      params.push_back(j);
    }
    out.push_back({{"name", op.name}, {"summary", op.summary}, {"bands", bandsOf(op)}, {"inputs", inputs},
                   {"params", params}});
  }
  return out;
}

}  // namespace prism::graph

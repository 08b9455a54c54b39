#include "viewer/session.h"

#include "core/camera.h"
#include "core/error.h"
#include "core/graph/engine.h"
#include "core/image_io.h"
#include "core/json_reader.h"
#include "core/output_path.h"
#include "core/plane.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <filesystem>

namespace fs = std::filesystem;

namespace prism::view {

namespace {

// Image files are never a graph's save target, whatever else the graph reads.
bool looksLikeImage(const fs::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  for (const char* e : {".exr", ".png", ".jpg", ".jpeg", ".tif", ".tiff", ".hdr", ".obj"})
    if (ext == e) return true;
  return false;
}

// Whether `image` holds every channel of `demanded`.
bool holds(const Image& image, const graph::ChannelSet& demanded) {
  for (const auto& c : demanded)
    if (!image.find(c)) return false;
  return true;
}

}  // namespace

Image sampleFrame(const Image& full, Frame frame, const graph::ChannelSet* only) {
  const Image framed = full.isFullFrame() ? full : conformTo(full, full.displayWindow());
  const int W = framed.width(), H = framed.height(), w = frame.width, h = frame.height;
  // The source column and row under each proxy pixel's centre.
  std::vector<size_t> xs(static_cast<size_t>(w)), ys(static_cast<size_t>(h));
  for (int x = 0; x < w; ++x) xs[size_t(x)] = size_t(std::min(W - 1, int((x + 0.5) * W / w)));
  for (int y = 0; y < h; ++y) ys[size_t(y)] = size_t(std::min(H - 1, int((y + 0.5) * H / h)));
  Image out(w, h);
  out.camera = framed.camera;
  if (out.camera) {
    out.camera->width = w;
    out.camera->height = h;
  }
  out.attributes = framed.attributes;
  for (const auto& c : framed.channels()) {
    if (only && !only->count(c.name)) continue;
    // Mapped in one go (core/plane.h): first-touch faults were most of a proxy's first sampling.
    auto v = newPlane(size_t(w) * size_t(h));
    const float* src = c.data->data();
    for (int y = 0; y < h; ++y) {
      const float* row = src + ys[size_t(y)] * size_t(W);
      float* dst = v->data() + size_t(y) * size_t(w);
      for (int x = 0; x < w; ++x) dst[x] = row[xs[size_t(x)]];
    }
    out.addChannel(c.name, std::move(v));
  }
  return out;
}

Session::Session(const std::string& file, const graph::OpRegistry& ops, const std::vector<std::string>& sets,
                 std::string outDir)
    : Session(readJsonFile(file), file, ops, sets, std::move(outDir)) {}

Session::Session(nlohmann::json doc, const std::string& file, const graph::OpRegistry& ops,
                 const std::vector<std::string>& sets, std::string outDir)
    : ops_(ops), file_(file), outDir_(std::move(outDir)) {
  // Every edit evaluates again; a warning it repeats word for word is not news.
  graph::showRepeatedWarnings(false);
  graph::LoadOptions lo;
  lo.sets = sets;
  lo.outDir = outDir_;
  // The loader applies the sets and validates; the document keeps them so that Save writes them.
  graph_ = std::make_unique<graph::Graph>(graph::parseGraph(doc, file, ops_, lo));
  for (const std::string& s : sets) {
    const auto dot = s.find('.'), eq = s.find('=');
    const std::string text = s.substr(eq + 1);
    doc["nodes"][s.substr(0, dot)][s.substr(dot + 1, eq - dot - 1)] =
        nlohmann::json::accept(text, true) ? parseJsonText(text, file + ": --set") : nlohmann::json(text);
  }
  doc_ = std::move(doc);
  savedDoc_ = doc_;
}

void Session::reparse(const nlohmann::json& doc) {
  graph::LoadOptions lo;
  lo.outDir = outDir_;
  auto g = std::make_unique<graph::Graph>(graph::parseGraph(doc, file_, ops_, lo));
  graph_ = std::move(g);
  // Results of hashes the graph no longer has go: a drag makes a new hash at every move, and
  // keeping each would grow without bound. Every node the edit left alone keeps its result.
  std::set<uint64_t> live;
  for (const auto& n : graph_->nodes) live.insert(n.hash);
  for (auto it = cache_.begin(); it != cache_.end();) it = live.count(it->first) ? std::next(it) : cache_.erase(it);
  for (auto it = previewCache_.begin(); it != previewCache_.end();)
    it = live.count(it->first) ? std::next(it) : previewCache_.erase(it);
}

bool Session::previewDiffers(int v) const {
  // Memoised per request (image() clears it): evaluate() asks it of every node it visits, and a
  // long chain would otherwise walk its whole upstream once per node.
  if (auto it = previewDiffers_.find(v); it != previewDiffers_.end()) return it->second;
  const graph::Node& n = graph_->nodes[size_t(v)];
  bool differs = n.op->hasPreview();
  for (const auto& r : n.inputs) differs = differs || previewDiffers(r.node);
  previewDiffers_[v] = differs;
  return differs;
}

nlohmann::json Session::busy() const {
  std::lock_guard<std::mutex> lock(busyMutex_);
  if (!busy_.evaluations) return {{"busy", false}};
  const auto now = std::chrono::steady_clock::now();
  const auto ms = [&](std::chrono::steady_clock::time_point t) { return std::chrono::duration<double, std::milli>(now - t).count(); };
  nlohmann::json j = {{"busy", true}, {"ms", ms(busy_.since)}, {"node", busy_.node}, {"op", busy_.op}};
  if (!busy_.node.empty()) j["node_ms"] = ms(busy_.nodeSince);
  if (busy_.total) j["progress"] = {{"label", busy_.label}, {"done", busy_.done}, {"total", busy_.total}};
  return j;
}

void Session::progressed(const std::string& label, size_t done, size_t total) {
  std::lock_guard<std::mutex> lock(busyMutex_);
  if (!busy_.evaluations) return;  // another user of the process (none in prism view)
  // Threads report out of order: a count never goes back within one label.
  if (label != busy_.label || total != busy_.total) busy_.done = 0;
  busy_.label = label;
  busy_.total = total;
  busy_.done = std::max(busy_.done, done);
}

void Session::warned(const std::string& node, const std::string& message) {
  std::lock_guard<std::mutex> lock(busyMutex_);
  warnings_.push_back({++warningCount_, node, message});
  if (warnings_.size() > 256) warnings_.erase(warnings_.begin());
}

nlohmann::json Session::warnings(uint64_t since) const {
  std::lock_guard<std::mutex> lock(busyMutex_);
  nlohmann::json out = nlohmann::json::array();
  for (const auto& w : warnings_)
    if (w.seq > since) out.push_back({{"seq", w.seq}, {"node", w.node}, {"message", w.message}});
  return out;
}

uint64_t Session::warningCount() const {
  std::lock_guard<std::mutex> lock(busyMutex_);
  return warningCount_;
}

void Session::computing(const graph::Node& n) {
  std::lock_guard<std::mutex> lock(busyMutex_);
  busy_.node = n.name;
  busy_.op = n.spec ? n.spec->name : "";
  busy_.nodeSince = std::chrono::steady_clock::now();
  busy_.label.clear();
  busy_.done = busy_.total = 0;
}

std::shared_ptr<const Image> Session::image(const std::string& node, const std::vector<std::string>& channels,
                                            std::optional<Frame> proxy, bool preview, bool* previewed) {
  // Busy from the request's arrival, waiting for the lock included: the page asks while it waits.
  struct Evaluating {
    Session& s;
    explicit Evaluating(Session& session) : s(session) {
      std::lock_guard<std::mutex> lock(s.busyMutex_);
      if (!s.busy_.evaluations++) s.busy_ = Busy{1, {}, {}, {}, 0, 0, std::chrono::steady_clock::now(), {}};
    }
    ~Evaluating() {
      std::lock_guard<std::mutex> lock(s.busyMutex_);
      if (!--s.busy_.evaluations) s.busy_ = Busy{};
    }
  } evaluating(*this);
  std::lock_guard<std::mutex> lock(mutex_);
  const int v = nodeIndex(node);
  previewDiffers_.clear();
  preview_ = preview && previewDiffers(v);
  if (previewed) *previewed = preview_;
  // A proxy's results are for one kind of picture at a time: a drag's previews, then the full one.
  if (proxy && proxyHoldsPreviews_ != preview_) {
    proxyCache_.clear();
    proxyHoldsPreviews_ = preview_;
  }
  const graph::Layout shown = shownLayout(v);
  const std::vector<std::string>& all = shown.channels;
  graph::ChannelSet demanded;
  for (const auto& c : channels.empty() ? all : channels) {
    if (std::find(all.begin(), all.end(), c) == all.end()) {
      // A layer's name where its channels are meant: say which they are (the file's names, clipped).
      std::string ofLayer;
      for (const auto& have : all)
        if (splitChannelName(have).first == c) ofLayer += (ofLayer.empty() ? "" : ", ") + have;
      throw Error(graph::nodeWhere(file_, node) + ": has no channel '" + clipInput(c) + "'" +
                  (ofLayer.empty() ? "" : " (a layer: its channels are " + clipInput(ofLayer) + ")"));
    }
    demanded.insert(c);
  }
  if (!proxy) return evaluate(v, demanded);
  if (proxy->width < 1 || proxy->height < 1 || proxy->width > kMaxResolution || proxy->height > kMaxResolution)
    throw Error("proxy frame " + std::to_string(proxy->width) + "x" + std::to_string(proxy->height) +
                ": expected 1 to " + std::to_string(kMaxResolution) + " pixels a side");
  if (proxyGraph(*proxy)) return evaluate(v, demanded, true, true);
  return std::make_shared<const Image>(sampleFrame(*evaluate(v, demanded), *proxy, &demanded));
}

graph::Graph* Session::proxyGraph(Frame frame) {
  const bool sameFrame = frame.width == proxyFrame_.width && frame.height == proxyFrame_.height;
  if (proxyVersion_ == version_ && sameFrame) return proxyGraph_.get();
  if (!sameFrame) proxyCache_.clear();
  proxyFrame_ = frame;
  proxyVersion_ = version_;
  proxyGraph_.reset();
  graph::LoadOptions lo;
  lo.outDir = outDir_;
  auto g = std::make_unique<graph::Graph>(graph::parseGraph(doc_, file_, ops_, lo));
  try {
    graph::reframe(*g, frame.width, frame.height);
  } catch (const Error&) {
    return nullptr;  // an op that refuses the smaller frame: the full picture is sampled instead
  }
  std::set<uint64_t> live;
  for (const auto& n : g->nodes) live.insert(n.hash);
  for (auto it = proxyCache_.begin(); it != proxyCache_.end();)
    it = live.count(it->first) ? std::next(it) : proxyCache_.erase(it);
  proxyGraph_ = std::move(g);
  return proxyGraph_.get();
}

int Session::nodeIndex(const std::string& node) const {
  const int v = graph_->find(node);
  if (v < 0) throw Error(file_ + ": no node '" + clipInput(node) + "'");
  return v;
}

graph::Layout Session::shownLayout(int v) const {
  const graph::Node& n = graph_->nodes[v];
  return n.op->isSink() && !n.inputs.empty() ? graph_->refLayout(n.inputs[0]) : n.layout;
}

Box Session::frameOf(const std::string& node) const {
  std::lock_guard<std::mutex> lock(mutex_);
  return shownLayout(nodeIndex(node)).display;
}

std::vector<std::string> Session::layerChannels(const std::string& node, const std::string& layer) const {
  std::lock_guard<std::mutex> lock(mutex_);
  const graph::Layout l = shownLayout(nodeIndex(node));
  const std::string want = layer == "beauty" ? "" : layer;
  std::vector<std::string> out;
  for (const auto& c : l.channels)
    if (splitChannelName(c).first == want) out.push_back(c);
  if (out.empty()) throw Error(graph::nodeWhere(file_, node) + ": has no layer '" + clipInput(layer) + "'");
  return out;
}

std::shared_ptr<const Image> Session::evaluate(int v, graph::ChannelSet demanded, bool proxy, bool prepareInputs) {
  graph::Graph& g = proxy ? *proxyGraph_ : *graph_;
  // A preview of a full-size node that differs from its full result is held apart from it.
  const bool previewing = preview_ && !proxy && previewDiffers(v);
  auto& cache = proxy ? proxyCache_ : previewing ? previewCache_ : cache_;
  graph::Node& n = g.nodes[v];
  if (n.op->isSink()) {
    // A sink's picture is what it would write; its demand passes straight to its input.
    const graph::Ref& r = n.inputs.at(0);
    graph::ChannelSet up;
    for (const auto& c : demanded) up.insert(r.producerChannel(c));
    return std::make_shared<const Image>(graph::narrow(*evaluate(r.node, up, proxy, prepareInputs), r));
  }
  // Sources decode or render everything once: another layer later must not render again. (A
  // proxy samples only what is asked of it from that.)
  if (n.inputs.empty() && !proxy) demanded = graph::ChannelSet(n.layout.channels.begin(), n.layout.channels.end());
  if (previewing)  // the full result, where there is one, is better and costs nothing
    if (auto full = cache_.find(n.hash); full != cache_.end() && holds(*full->second, demanded)) return full->second;
  auto cached = cache.find(n.hash);
  if (cached != cache.end()) {
    if (holds(*cached->second, demanded)) return cached->second;
    for (const auto& c : cached->second->channels()) demanded.insert(c.name);
  }
  std::vector<graph::Layout> layouts;
  for (const auto& r : n.inputs) layouts.push_back(g.refLayout(r));
  auto evaluateInputs = [&] {
    const std::vector<graph::ChannelSet> needs = n.op->needs(demanded, layouts);
    std::vector<Image> inputs;
    for (size_t k = 0; k < n.inputs.size(); ++k) {
      const graph::Ref& r = n.inputs[k];
      graph::ChannelSet up;
      if (k < needs.size())
        for (const auto& c : needs[k]) up.insert(r.producerChannel(c));
      inputs.push_back(up.empty() ? Image() : graph::narrow(*evaluate(r.node, up, proxy), r));
    }
    return inputs;
  };
  // A drag's preview of a node that previews at any frame computes at the proxy, as a pointwise
  // node does: the pixels drawn, not the frame's.
  const bool proxyPreview = proxy && preview_ && n.op->previewsAtAnyFrame() && previewDiffers(v);
  if (proxy) {
    // A source, a node that needs its neighbours, or one the full graph holds already: sampled.
    const auto full = cache_.find(n.hash);
    const bool fullHeld = full != cache_.end() && holds(*full->second, demanded);
    if (n.inputs.empty() || !(n.op->pointwise() || proxyPreview) || fullHeld) {
      // A pointwise node the full graph holds is what the page asks for before a drag (its picture
      // at the zoom): its inputs' samples are made now, so that the drag's first edit computes
      // the node alone (15-51 ms sooner on a 640x480 frame, docs/view.md). Only the node asked
      // for (evaluateInputs does not pass prepareInputs on): its inputs are sampled, not prepared
      // in turn.
      if (prepareInputs && fullHeld && !n.inputs.empty() && n.op->pointwise()) evaluateInputs();
      auto shared = std::make_shared<const Image>(sampleFrame(*evaluate(v, demanded), proxyFrame_, &demanded));
      cache[n.hash] = shared;
      return shared;
    }
  }

  std::vector<Image> inputs = evaluateInputs();
  std::vector<std::string> outChannels;  // layout order, as kernels and the engine want them
  for (const auto& c : n.layout.channels)
    if (demanded.count(c)) outChannels.push_back(c);
  Image out;
  computing(n);
  if (n.op->perPixel()) {
    // The engine's fused path needs a whole run; one node's kernel over its own window is the
    // same arithmetic, span by span.
    const graph::PixelPlan plan = n.op->plan(layouts, outChannels);
    std::vector<const float*> in;
    std::vector<Image> conformed;
    conformed.reserve(inputs.size());
    for (size_t k = 0; k < inputs.size() && k < plan.reads.size(); ++k) {
      conformed.push_back(inputs[k].dataWindow() == n.layout.data || inputs[k].empty()
                              ? inputs[k] : conformTo(inputs[k], n.layout.data));
      for (const auto& c : plan.reads[k]) in.push_back(conformed.back().channel(c).data->data());
    }
    const size_t npix = size_t(n.layout.width()) * size_t(n.layout.height());
    std::vector<std::vector<float>> planes(outChannels.size(), std::vector<float>(npix));
    const size_t spans = (npix + graph::kSpanPixels - 1) / graph::kSpanPixels;
    tbb::parallel_for(size_t(0), spans, [&](size_t s) {
      const size_t begin = s * graph::kSpanPixels, count = std::min(graph::kSpanPixels, npix - begin);
      std::vector<const float*> i(in.size());
      std::vector<float*> o(planes.size());
      for (size_t k = 0; k < in.size(); ++k) i[k] = in[k] + begin;
      for (size_t k = 0; k < planes.size(); ++k) o[k] = planes[k].data() + begin;
      plan.kernel(i.data(), o.data(), count);
    });
    out = Image(n.layout.data, n.layout.display);
    for (const Image& im : inputs) {
      if (!out.camera && im.camera) out.camera = im.camera;
      if (out.attributes.empty()) out.attributes = im.attributes;
    }
    for (size_t c = 0; c < planes.size(); ++c) out.addChannel(outChannels[c], std::move(planes[c]));
  } else {
    graph::ComputeContext ctx;
    ctx.graphFile = g.file;
    ctx.node = n.name;
    ctx.nodeHash = n.hash;
    for (const auto& r : n.inputs) ctx.inputHashes.push_back(graph::referenceHash(g, r));
    ctx.kept = &kept_;
    ctx.preview = previewing || proxyPreview;
    ctx.writesFiles = false;
    out = n.op->compute(ctx, inputs, demanded);
    (proxy ? proxyCounters_ : counters_)[n.name] = std::move(ctx.counters);
  }
  if (!proxy && !previewing) ++computes_[n.name];
  auto shared = std::make_shared<const Image>(std::move(out));
  cache[n.hash] = shared;
  return shared;
}

bool Session::setParam(const std::string& node, const std::string& param, const nlohmann::json& value,
                       const EditStep& step) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!doc_["nodes"].contains(node)) throw Error(file_ + ": no node '" + clipInput(node) + "'");
  if (param == "op") throw Error(graph::nodeWhere(file_, node) + ": the op of a node cannot be changed here");
  // A drag's move that two sockets delivered after a later one: applying it would put the light
  // back where the pointer was a move ago.
  if (history_.stale(step)) return false;
  nlohmann::json doc = doc_;
  if (value.is_null()) doc["nodes"][node].erase(param);  // back to the op's default
  else doc["nodes"][node][param] = value;
  history_.saw(step);
  // The same value again (a colour picker's repeated input) is no step to undo.
  if (doc == doc_) return true;
  reparse(doc);  // throws, leaving doc_, the graph, the cache and the history as they were
  history_.record(std::move(doc_), step, node + "." + param);
  doc_ = std::move(doc);
  ++version_;
  return true;
}

void Session::restore(bool undo) {
  const History::Entry* e = undo ? history_.undoable() : history_.redoable();
  if (!e) throw Error(file_ + (undo ? ": nothing to undo" : ": nothing to redo"));
  reparse(e->doc);  // throws, leaving everything as it was
  nlohmann::json target = e->doc;
  if (undo) history_.undone(std::move(doc_));
  else history_.redone(std::move(doc_));
  doc_ = std::move(target);
  ++version_;
}

void Session::undo() {
  std::lock_guard<std::mutex> lock(mutex_);
  restore(true);
}

void Session::redo() {
  std::lock_guard<std::mutex> lock(mutex_);
  restore(false);
}

bool Session::unsaved() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return doc_ != savedDoc_;
}

nlohmann::json Session::historyState() const {
  std::lock_guard<std::mutex> lock(mutex_);
  nlohmann::json h = history_.describe();
  h["unsaved"] = doc_ != savedDoc_;
  return h;
}

namespace {

// A save comes from the page, so it may do less than a CLI output: it writes a .json file that is
// there already as a regular file, or a new name, in a folder that exists. It follows no symbolic
// link (one could lead anywhere the user can write) and creates no folder.
void checkSaveTarget(const std::string& target) {
  const fs::path p(target);
  if (p.extension() != ".json") throw Error(target + ": a graph is saved as a .json file");
  std::error_code ec;
  const fs::file_status st = fs::symlink_status(p, ec);
  if (fs::is_symlink(st)) throw Error(target + ": is a symbolic link; the viewer saves to regular files only");
  if (fs::exists(st) && !fs::is_regular_file(st)) throw Error(target + ": exists and is not a regular file");
  const fs::path folder = fs::absolute(p).parent_path();
  const fs::file_status dir = fs::status(folder, ec);
  if (!fs::is_directory(dir)) throw Error(target + ": the folder " + folder.string() + " does not exist (the viewer creates none)");
}

}  // namespace

std::string Session::save(const std::string& file) {
  std::lock_guard<std::mutex> lock(mutex_);
  const std::string target = file.empty() ? file_ : file;
  if (looksLikeImage(target)) throw Error(target + ": a graph is saved as JSON, not over an image file");
  checkSaveTarget(target);
  for (const auto& n : graph_->nodes)
    for (const std::string& in : n.op->inputFiles())
      if (sameFile(in, target)) throw Error(target + ": node '" + n.name + "' reads this file; not saving over it");
  // Input paths are relative to the graph's folder, which a save elsewhere changes.
  nlohmann::json doc = doc_;
  const fs::path oldDir = fs::absolute(fs::path(file_)).parent_path();
  const fs::path newDir = fs::absolute(fs::path(target)).parent_path();
  for (const auto& n : graph_->nodes)
    for (const auto& p : n.spec->params) {
      if (p.type != graph::ParamType::InputFile) continue;
      nlohmann::json& v = doc["nodes"][n.name];
      if (!v.contains(p.name) || !v[p.name].is_string() || fs::path(v[p.name].get<std::string>()).is_absolute()) continue;
      v[p.name] = fs::relative(oldDir / v[p.name].get<std::string>(), newDir).lexically_normal().string();
    }
  graph::LoadOptions lo;
  lo.outDir = outDir_;
  graph::parseGraph(doc, target, ops_, lo);  // what is written must load from where it is written
  writeTextAtomically(target, doc.dump(2) + "\n");
  savedDoc_ = doc_;
  return fs::absolute(target).string();
}

nlohmann::json Session::describe() const {
  std::lock_guard<std::mutex> lock(mutex_);
  const graph::Graph& g = *graph_;
  nlohmann::json nodes = nlohmann::json::array();
  for (int v : g.order) {
    const graph::Node& n = g.nodes[v];
    nlohmann::json inputs = nlohmann::json::array();
    for (const auto& r : n.inputs)
      inputs.push_back({{"slot", r.slot}, {"ref", r.text}, {"node", g.nodes[r.node].name}, {"layer", r.layer},
                        {"whole", r.whole}});
    const graph::Layout& l = n.layout;
    nodes.push_back({{"name", n.name},
                     {"op", n.spec->name},
                     {"sink", n.op->isSink()},
                     {"inputs", inputs},
                     {"written", doc_["nodes"][n.name]},
                     {"params", n.params},
                     {"hash", graph::graphHashText(n.hash)},
                     {"cached", cache_.count(n.hash) > 0},
                     {"layout",
                      {{"data", {l.data.x0, l.data.y0, l.data.x1, l.data.y1}},
                       {"display", {l.display.x0, l.display.y0, l.display.x1, l.display.y1}},
                       {"channels", l.channels},
                       {"layers", l.layers()}}}});
  }
  nlohmann::json history = history_.describe();
  history["unsaved"] = doc_ != savedDoc_;
  return {{"file", file_}, {"version", version_}, {"nodes", nodes}, {"history", history}};
}

std::string Session::dot() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return graph_->dot();
}

nlohmann::json Session::document() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return doc_;
}

uint64_t Session::version() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return version_;
}

std::map<std::string, int> Session::computeCounts() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return computes_;
}

size_t Session::proxyResults() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return proxyCache_.size();
}

std::map<std::string, double> Session::counters(const std::string& node) const {
  std::lock_guard<std::mutex> lock(mutex_);
  nodeIndex(node);  // throws for an unknown name
  auto it = counters_.find(node);
  return it == counters_.end() ? std::map<std::string, double>() : it->second;
}

std::map<std::string, double> Session::proxyCounters(const std::string& node) const {
  std::lock_guard<std::mutex> lock(mutex_);
  nodeIndex(node);
  auto it = proxyCounters_.find(node);
  return it == proxyCounters_.end() ? std::map<std::string, double>() : it->second;
}

size_t Session::keptBytes() const { return kept_.bytes(); }

std::vector<std::string> Session::heldChannels(const std::string& node) const {
  std::lock_guard<std::mutex> lock(mutex_);
  const graph::Node& n = graph_->nodes[size_t(nodeIndex(node))];
  std::vector<std::string> held;
  if (n.op->isSink()) return held;
  const auto it = cache_.find(n.hash);
  if (it == cache_.end()) return held;
  for (const auto& c : n.layout.channels)
    if (it->second->find(c)) held.push_back(c);
  return held;
}

size_t Session::cachedResults() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return cache_.size();
}

}  // namespace prism::view

#include "core/graph/engine.h"

#include "core/cryptomatte.h"
#include "core/error.h"
#include "core/json_reader.h"
#include "core/memory.h"
#include "core/plane.h"
#include "core/progress.h"

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_pipeline.h>
#include <tbb/parallel_reduce.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <climits>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <map>
#include <set>
#include <sstream>

namespace prism::graph {

namespace {

using Clock = std::chrono::steady_clock;

double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

// The layout's channels that are demanded, in layout order (the order kernels and files use).
std::vector<std::string> demandedInOrder(const Layout& layout, const ChannelSet& demand) {
  std::vector<std::string> out;
  for (const auto& c : layout.channels)
    if (demand.count(c)) out.push_back(c);
  return out;
}

// NaN and Inf are the floats whose exponent bits are all set; an integer test the compiler
// vectorises, cheap enough to run on each span while it is still in cache.
size_t countNonFinite(const float* v, size_t n) {
  size_t count = 0;
  for (size_t i = 0; i < n; ++i) {
    uint32_t bits;
    std::memcpy(&bits, v + i, sizeof bits);
    count += (bits & 0x7f800000u) == 0x7f800000u;
  }
  return count;
}

// A materialised result (a decoded file, a render) is scanned in parallel: serially, the 18
// channels of a six-layer 1080p read took longer than the add that follows.
size_t countNonFiniteParallel(const std::vector<float>& v) {
  return tbb::parallel_reduce(
      tbb::blocked_range<size_t>(0, v.size(), size_t(1) << 16), size_t(0),
      [&](const tbb::blocked_range<size_t>& r, size_t n) { return n + countNonFinite(v.data() + r.begin(), r.size()); },
      [](size_t x, size_t y) { return x + y; });
}

// The band the calling thread computes (null: none), which resultFor reads before the whole
// results. Per thread, as the pipeline's stages compute different bands at once; a stage sets it
// for its body and puts back what was there (a thread waiting inside one stage may run another's).
thread_local const std::map<int, Image>* tBand = nullptr;
struct BandScope {
  explicit BandScope(const std::map<int, Image>& band) : saved(tBand) { tBand = &band; }
  ~BandScope() { tBand = saved; }
  BandScope(const BandScope&) = delete;
  BandScope& operator=(const BandScope&) = delete;
  const std::map<int, Image>* saved;
};

class Runner {
 public:
  Runner(Graph& g, const RunOptions& o) : g_(g), o_(o), n_(g.nodes.size()) {}

  RunResult run() {
    const auto t0 = Clock::now();
    stats_.resize(n_);
    for (size_t i = 0; i < n_; ++i) {
      stats_[i].name = g_.nodes[i].name;
      stats_[i].op = g_.nodes[i].spec->name;
    }
    if (o_.bandRows < 1)
      throw Error(g_.file + ": a band of " + std::to_string(o_.bandRows) + " rows: expected at least 1 row");
    propagateDemand();
    markBanded();
    planUnits();
    checkPeakMemory();
    execute();
    streamBands();
    RunResult r;
    r.nodes = std::move(stats_);
    r.seconds = since(t0);
    return r;
  }

 private:
  std::vector<Layout> inputLayouts(int v) const {
    std::vector<Layout> in;
    for (const auto& r : g_.nodes[v].inputs) in.push_back(g_.refLayout(r));
    return in;
  }

  // Outputs ask their inputs for channels; each node, once all its consumers have asked, asks its
  // own inputs. Reverse topological order guarantees the "once all have asked".
  void propagateDemand() {
    demand_.assign(n_, {});
    reached_.assign(n_, false);
    demandEdges_.assign(n_, {});
    for (auto it = g_.order.rbegin(); it != g_.order.rend(); ++it) {
      const int v = *it;
      Node& node = g_.nodes[v];
      if (node.op->isSink()) reached_[v] = true;
      if (!reached_[v]) continue;
      const auto needs = node.op->needs(demand_[v], inputLayouts(v));
      for (size_t k = 0; k < node.inputs.size(); ++k) {
        const Ref& r = node.inputs[k];
        if (k >= needs.size() || needs[k].empty()) continue;
        for (const auto& c : needs[k]) demand_[r.node].insert(r.producerChannel(c));
        reached_[r.node] = true;
        demandEdges_[r.node].push_back(v);
      }
    }
    for (size_t i = 0; i < n_; ++i) {
      stats_[i].reached = reached_[i];
      stats_[i].demanded = demandedInOrder(g_.nodes[i].layout, demand_[i]);
    }
  }

  // A sink that streams and has one input takes bands; so does a node whose op gives a row margin
  // and whose every consumer takes bands. Reverse topological order sees the consumers first.
  // reach_: the rows beyond a band a node is asked for, each side, the margins on its way to a sink.
  void markBanded() {
    banded_.assign(n_, false);
    reach_.assign(n_, 0);
    for (auto it = g_.order.rbegin(); it != g_.order.rend(); ++it) {
      const int v = *it;
      const Op& op = *g_.nodes[v].op;
      if (!reached_[v] || !op.rowMargin()) continue;
      if (op.isSink()) {
        banded_[v] = g_.nodes[v].inputs.size() == 1;
        continue;
      }
      const auto& consumers = demandEdges_[v];
      banded_[v] = !consumers.empty() &&
                   std::all_of(consumers.begin(), consumers.end(), [&](int c) { return banded_[c]; });
      if (!banded_[v]) continue;
      for (int c : consumers) reach_[v] = std::max(reach_[v], reach_[c] + margin(c));
    }
  }

  std::vector<int> allUnits() const {
    std::vector<int> all = units_;
    all.insert(all.end(), bandUnits_.begin(), bandUnits_.end());
    return all;
  }

  int margin(int v) const { return std::max(0, g_.nodes[v].op->rowMargin().value_or(0)); }

  // A per-pixel node read by exactly one per-pixel node of the same data window runs inside that
  // node's tiles; every other reached node is a unit whose result is materialised. A member of
  // another window cannot run on the consumer's grid: outside its own window it is 0, not what
  // its kernel makes of 0 inputs (a grade's offset), so it is materialised and read padded.
  void planUnits() {
    fusedInto_.assign(n_, -1);
    for (int v : g_.order) {
      if (!reached_[v] || !g_.nodes[v].op->perPixel()) continue;
      const auto& edges = demandEdges_[v];
      if (edges.size() == 1 && g_.nodes[edges[0]].op->perPixel() &&
          g_.nodes[edges[0]].layout.data == g_.nodes[v].layout.data)
        fusedInto_[v] = edges[0];
    }
    for (int v : g_.order)
      if (reached_[v] && fusedInto_[v] < 0) (banded_[v] ? bandUnits_ : units_).push_back(v);
    leaves_.assign(n_, {});
    uses_.assign(n_, 0);
    for (int u : allUnits()) {
      std::set<int> leaves;
      std::vector<int> stack{u};
      while (!stack.empty()) {
        const int v = stack.back();
        stack.pop_back();
        for (const auto& r : g_.nodes[v].inputs) {
          if (fusedInto_[r.node] == v) stack.push_back(r.node);
          else if (reached_[r.node] && demand_[r.node].size()) leaves.insert(r.node);
        }
      }
      leaves_[u].assign(leaves.begin(), leaves.end());
      for (int l : leaves) ++uses_[l];
    }
    shareBandedResults();
  }

  // A banded node of the hash and demand of another node computes nothing: it reads a whole
  // node's result where one has its key (kept for the bands), else the first banded one's, which
  // is asked for the rows of both. As a run shares whole results, so that equal nodes compute
  // once whichever way their readers take them.
  void shareBandedResults() {
    aliasOf_.assign(n_, -1);
    std::map<std::string, int> whole, banded;
    for (int u : units_)
      if (!g_.nodes[u].op->isSink()) whole.emplace(resultKey(u), u);
    for (int u : bandUnits_) {
      if (g_.nodes[u].op->isSink()) continue;
      const std::string k = resultKey(u);
      if (auto w = whole.find(k); w != whole.end()) {
        aliasOf_[u] = w->second;
        ++uses_[w->second];  // never read down to 0: the bands read it to the end
      } else if (auto b = banded.find(k); b != banded.end()) {
        aliasOf_[u] = b->second;
      } else {
        banded.emplace(k, u);
        continue;
      }
      stats_[u].sharedWith = g_.nodes[aliasOf_[u]].name;
    }
  }

  // What makes two results the same: the node's hash and the channels asked of it.
  std::string resultKey(int u) const {
    std::string key = std::to_string(g_.nodes[u].hash);
    for (const auto& c : demand_[u]) key += "|" + c;
    return key;
  }

  // Before anything computes, the run's peak memory by the rule execute() keeps results: a unit's
  // result lives from its compute until its last reader ran (for ever, when another unit has its
  // hash and may share it). While a unit computes, what is alive and its output count; a sink's
  // "output" is the channels it reads, which bounds what a write adds (a half copy), plus its
  // writeBytes (a preview's frame, which may be far larger than its data window). Fused members
  // live in per-span scratch and count nothing. Outputs are the channels demanded, four bytes a
  // pixel; buffers an op keeps inside its compute are not counted.
  void checkPeakMemory() {
    std::vector<uint64_t> held(n_, 0);
    std::vector<int> uses = uses_;
    uint64_t live = 0, peak = 0;
    int peakUnit = -1;
    for (int u : units_) {
      const Node& node = g_.nodes[u];
      uint64_t out = 0;
      if (node.op->isSink()) {
        const auto needs = node.op->needs(demand_[u], inputLayouts(u));
        for (size_t k = 0; k < node.inputs.size() && k < needs.size(); ++k) {
          const Layout in = g_.refLayout(node.inputs[k]);
          out = addBytes(out, planeBytes(needs[k].size(), uint64_t(in.width()), uint64_t(in.height())));
        }
        out = addBytes(out, node.op->writeBytes(inputLayouts(u)));
      } else {
        out = planeBytes(demand_[u].size(), uint64_t(node.layout.width()), uint64_t(node.layout.height()));
      }
      if (addBytes(live, out) > peak) {
        peak = addBytes(live, out);
        peakUnit = u;
      }
      if (!node.op->isSink()) {
        held[u] = out;
        live = addBytes(live, out);
      }
      for (int l : leaves_[u]) {
        if (--uses[l] != 0 || hashShared(l)) continue;
        live -= std::min(live, held[l]);
        held[l] = 0;
      }
    }
    if (peakUnit >= 0)
      checkMemory(peak, g_.file,
                  "running the graph (at its peak, while node '" + clipInput(g_.nodes[peakUnit].name) + "' computes)");
    // The banded nodes run after the whole ones, beside what those left for them.
    if (!bandUnits_.empty()) {
      int largest = -1;
      const uint64_t band = bandBytes(&largest);
      checkMemory(addBytes(live, band), g_.file,
                  "running the graph in bands of " + std::to_string(o_.bandRows) + " rows (" +
                      std::to_string(bandsInFlight()) + (bandsInFlight() == 1 ? " band" : " bands") + " in flight" +
                      (largest >= 0 ? ", the most for node '" + clipInput(g_.nodes[largest].name) + "'" : "") +
                      ", beside " + formatBytes(live) + " of whole-frame results)");
    }
  }

  // The rows the banded sinks write, top to bottom: the bands' grid.
  std::pair<int, int> bandedRows() const {
    int top = INT_MAX, bottom = INT_MIN;
    for (int u : bandUnits_)
      if (g_.nodes[u].op->isSink()) {
        top = std::min(top, g_.nodes[u].layout.data.y0);
        bottom = std::max(bottom, g_.nodes[u].layout.data.y1);
      }
    return {top, bottom};
  }
  int64_t bandCount() const {
    const auto [top, bottom] = bandedRows();
    return bottom > top ? (int64_t(bottom) - top + o_.bandRows - 1) / o_.bandRows : 0;
  }
  // A frame of fewer bands than the pipeline's stages has no more than those in flight.
  int bandsInFlight() const { return int(std::max<int64_t>(1, std::min<int64_t>(kBandsInFlight, bandCount()))); }

  // Bands at once: band k + 2 decoded while band k + 1 is computed and band k compressed and written.
  static constexpr int kBandsInFlight = 3;

  // What the banded nodes hold at once: each band-evaluated node's demanded channels over the
  // band and its reach, and for an op computed apart (not fused) its inputs cut to its rows, for
  // each band in flight. A sink reads its input's band in place; its writer's chunk buffers are
  // a few chunks' worth and not counted.
  // `largest`, where given, receives the node that holds the most.
  uint64_t bandBytes(int* largest = nullptr) const {
    uint64_t bytes = 0, most = 0;
    for (int u : bandUnits_) {
      const Node& node = g_.nodes[u];
      if (node.op->isSink() || aliasOf_[u] >= 0) continue;
      const uint64_t rows = uint64_t(std::min<int64_t>(node.layout.height(), int64_t(o_.bandRows) + 2 * reach_[u]));
      uint64_t held = planeBytes(demand_[u].size(), uint64_t(node.layout.width()), rows);
      if (!node.op->perPixel()) {
        const auto needs = node.op->needs(demand_[u], inputLayouts(u));
        for (size_t k = 0; k < node.inputs.size() && k < needs.size(); ++k) {
          const Layout in = g_.refLayout(node.inputs[k]);
          const uint64_t inRows = uint64_t(std::min<int64_t>(in.height(), int64_t(rows) + 2 * margin(u)));
          held = addBytes(held, planeBytes(needs[k].size(), uint64_t(in.width()), inRows));
        }
      }
      if (largest && (*largest < 0 || held > most)) {
        *largest = u;
        most = held;
      }
      bytes = addBytes(bytes, held);
    }
    const uint64_t inFlight = uint64_t(bandsInFlight());
    return bytes > UINT64_MAX / inFlight ? UINT64_MAX : bytes * inFlight;
  }

  bool hashShared(int v) const {
    for (int u : units_)
      if (u != v && g_.nodes[u].hash == g_.nodes[v].hash) return true;
    return false;
  }

  void execute() {
    // Short graphs finish before a progress line would tell anyone anything.
    Progress progress("prism run", units_.size(), o_.progress && units_.size() >= 8);
    std::map<std::string, int> byKey;  // hash + demand -> the unit that computed it
    for (int u : units_) {
      Node& node = g_.nodes[u];
      const auto t = Clock::now();
      const std::string key = resultKey(u);
      auto same = byKey.find(key);
      if (!node.op->isSink() && same != byKey.end() && results_.count(same->second)) {
        results_[u] = results_[same->second];
        stats_[u].sharedWith = g_.nodes[same->second].name;
      } else {
        std::vector<size_t> nonFinite;
        Image result = node.op->perPixel() ? evaluateFused(u, node.layout.data, nonFinite) : computeOne(u);
        if (!node.op->isSink()) {
          reportNonFinite(u, result, nonFinite);
          results_[u] = std::move(result);
          byKey[key] = u;
        }
        ++stats_[u].computes;
      }
      stats_[u].seconds = since(t);
      for (int l : leaves_[u])
        if (--uses_[l] == 0 && !keepForSharing(l)) results_.erase(l);
      progress.advance();
    }
    progress.finish();
  }

  // A result another unit may take by hash stays; anything else goes once its last reader ran.
  bool keepForSharing(int v) const {
    for (int u : units_)
      if (u != v && g_.nodes[u].hash == g_.nodes[v].hash && stats_[u].computes == 0 && stats_[u].sharedWith.empty())
        return true;
    return false;
  }

  ComputeContext contextFor(int v) {
    const Node& node = g_.nodes[v];
    ComputeContext ctx;
    ctx.graphFile = g_.file;
    ctx.node = node.name;
    ctx.nodeHash = node.hash;
    ctx.threads = o_.threads;
    ctx.progress = o_.progress;
    for (const auto& r : node.inputs) ctx.inputHashes.push_back(referenceHash(g_, r));
    ctx.kept = o_.kept ? o_.kept : &ownKept_;
    return ctx;
  }

  Image computeOne(int v) {
    Node& node = g_.nodes[v];
    std::vector<Image> inputs;
    for (const auto& r : node.inputs) {
      auto it = results_.find(r.node);
      inputs.push_back(it == results_.end() ? Image() : narrow(it->second, r));
    }
    ComputeContext ctx = contextFor(v);
    Image out = node.op->compute(ctx, inputs, demand_[v]);
    stats_[v].counters = std::move(ctx.counters);
    return out;
  }

  // A producer's result as a banded consumer reads it: the band's own for a banded producer, the
  // whole result otherwise, cut to `window` (a copy only where the windows differ).
  Image resultIn(int producer, const Box& window) const {
    if (window.empty()) return noRows(producer);
    const Image* source = resultFor(producer);
    if (!source) throw Error("internal: node '" + g_.nodes[producer].name + "' has no result to read");
    return conformTo(*source, window);
  }

  // What a consumer reads of a node none of whose rows it wants: an image holds at least one row,
  // so it is one row of zeros at the top of the node's data window, outside the rows the consumer
  // computes (which do not meet that window), where it reads as 0.
  Image noRows(int v) const {
    const Box& data = g_.nodes[v].layout.data;
    Image none(Box{data.x0, data.y0, data.x1, data.y0 + 1}, g_.nodes[v].layout.display);
    for (const auto& c : demandedInOrder(g_.nodes[v].layout, demand_[v]))
      none.addChannel(c, std::vector<float>(none.pixelCount(), 0.0f));
    return none;
  }

  // The result a consumer reads of `v`: this band's for a banded node, else the whole one.
  const Image* resultFor(int v) const {
    if (!aliasOf_.empty() && aliasOf_[v] >= 0) v = aliasOf_[v];
    if (tBand && banded_[v]) {
      auto it = tBand->find(v);
      return it == tBand->end() ? nullptr : &it->second;
    }
    auto it = results_.find(v);
    return it == results_.end() ? nullptr : &it->second;
  }

  // One band of a node that is not fused: its inputs cut to its rows widened by its margin.
  Image computeRows(int v, const RowSpan& rows) {
    Node& node = g_.nodes[v];
    const int m = margin(v);
    const RowSpan wanted{rows.y0 - m, rows.y1 + m};
    std::vector<Image> inputs;
    for (const auto& r : node.inputs) {
      if (!reached_[r.node] || demand_[r.node].empty()) {
        inputs.emplace_back();
        continue;
      }
      inputs.push_back(narrow(resultIn(r.node, wanted.of(g_.refLayout(r).data)), r));
    }
    ComputeContext ctx = contextFor(v);
    ctx.rows = rows;
    Image out = node.op->compute(ctx, inputs, demand_[v]);
    // A counter of a banded node is what one band reports at most: the ops that take bands count
    // per frame things (channels read, channels filtered), the same in every band.
    for (const auto& [k, value] : ctx.counters) stats_[v].counters[k] = std::max(stats_[v].counters[k], value);
    const Box expected = rows.of(node.layout.data);
    return out.dataWindow() == expected ? out : conformTo(out, expected);
  }

  struct Source {
    int member = -1;           // a fused member's output ...
    size_t index = 0;          // ... channel index, or
    const float* leaf = nullptr;  // a materialised input's channel
    // A leaf of another data window than the chain's is gathered span by span into scratch, 0
    // outside its window; a leaf of the chain's window is read in place (the common case, as fast
    // as before windows existed).
    const Box* window = nullptr;
    size_t padded = 0;  // its scratch channel, after the members'
  };
  struct Member {
    int node;
    std::vector<std::string> out;
    PixelPlan plan;
    std::vector<Source> sources;
    size_t scratch = 0;  // offset in the span scratch, in spans of kSpanPixels floats
  };

  // The chain that ends at `root`: each member after the members it reads, so the root is last.
  std::vector<Member> chainMembers(int root, std::map<int, int>& memberOf) const {
    // Depth first without recursion: a fused chain can be as long as the graph (100k grades).
    struct Visit {
      int node;
      size_t nextInput;
    };
    std::vector<Member> members;
    std::vector<Visit> stack{{root, 0}};
    while (!stack.empty()) {
      const int v = stack.back().node;
      const auto& inputs = g_.nodes[v].inputs;
      if (stack.back().nextInput < inputs.size()) {
        const int u = inputs[stack.back().nextInput++].node;
        if (fusedInto_[u] == v && !memberOf.count(u)) stack.push_back({u, 0});
        continue;
      }
      memberOf[v] = int(members.size());
      members.push_back({v, demandedInOrder(g_.nodes[v].layout, demand_[v]), {}, {}, 0});
      stack.pop_back();
    }
    return members;
  }

  // What a fused result carries over from the chain's materialised inputs.
  struct Header {
    std::optional<Camera> camera;
    std::map<std::string, std::string> attributes;
  };

  // Plans each member and points every channel it reads at a member's scratch span or at a
  // materialised input. Returns the scratch channels one span needs (the root writes its output).
  size_t wireSources(std::vector<Member>& members, const std::map<int, int>& memberOf, int root, const Box& chain,
                     Header& header) {
    size_t scratchChannels = 0;
    std::vector<Source*> padded;
    for (auto& m : members) {
      const Node& node = g_.nodes[m.node];
      m.plan = node.op->plan(inputLayouts(m.node), m.out);
      for (size_t k = 0; k < node.inputs.size() && k < m.plan.reads.size(); ++k) {
        const Ref& r = node.inputs[k];
        for (const auto& c : m.plan.reads[k]) {
          const std::string pc = r.producerChannel(c);
          Source s;
          if (auto mi = memberOf.find(r.node); mi != memberOf.end() && mi->second != int(members.size()) - 1 &&
                                               fusedInto_[r.node] >= 0) {
            const auto& po = members[mi->second].out;
            s.member = mi->second;
            s.index = size_t(std::find(po.begin(), po.end(), pc) - po.begin());
            if (s.index >= po.size()) throw Error("internal: fused input channel " + pc + " not computed");
          } else {
            const Image* res = resultFor(r.node);
            const Channel* ch = res ? res->find(pc) : nullptr;
            if (!ch) throw Error("internal: node '" + g_.nodes[r.node].name + "' did not compute " + pc);
            s.leaf = ch->data->data();
            if (res->dataWindow() != chain) s.window = &res->dataWindow();
            if (!header.camera) header.camera = res->camera;
            if (header.attributes.empty()) header.attributes = res->attributes;
          }
          m.sources.push_back(s);
        }
      }
      for (auto& s : m.sources)
        if (s.window) padded.push_back(&s);
      if (m.node != root) {
        m.scratch = scratchChannels;
        scratchChannels += m.out.size();
      }
    }
    for (Source* s : padded) s->padded = scratchChannels++;
    return scratchChannels;
  }

  // The span [begin, begin + count) of the chain's window `chain` (row-major), read from a plane
  // of window `from`: 0 where `from` has no pixel.
  static void gather(const float* plane, const Box& from, const Box& chain, size_t begin, size_t count, float* out) {
    const size_t cw = size_t(chain.width());
    size_t i = begin;
    while (i < begin + count) {
      const int y = chain.y0 + int(i / cw);
      const size_t col = i % cw, n = std::min(cw - col, begin + count - i);
      float* o = out + (i - begin);
      std::fill(o, o + n, 0.0f);
      if (y >= from.y0 && y < from.y1) {
        const int x0 = std::max(chain.x0 + int(col), from.x0), x1 = std::min(chain.x0 + int(col + n), from.x1);
        if (x0 < x1)
          std::copy(plane + size_t(y - from.y0) * size_t(from.width()) + size_t(x0 - from.x0),
                    plane + size_t(y - from.y0) * size_t(from.width()) + size_t(x1 - from.x0),
                    o + (x0 - (chain.x0 + int(col))));
      }
      i += n;
    }
  }

  // Runs the members span by span in parallel, the root's output into `outputs`; returns the
  // NaN/Inf count of each output channel, counted while each span is still in cache.
  std::vector<size_t> runSpans(const std::vector<Member>& members, int root, const Box& chain, size_t scratchChannels,
                               const std::vector<std::shared_ptr<std::vector<float>>>& outputs, size_t npix) const {
    const size_t outChannels = outputs.size();
    const size_t spans = (npix + kSpanPixels - 1) / kSpanPixels;
    struct PerThread {
      std::vector<float> scratch;
      std::vector<const float*> in;
      std::vector<float*> out;
      std::vector<size_t> nonFinite;
    };
    tbb::enumerable_thread_specific<PerThread> perThread([&] {
      return PerThread{std::vector<float>(scratchChannels * kSpanPixels), {}, {}, std::vector<size_t>(outChannels)};
    });
    tbb::parallel_for(tbb::blocked_range<size_t>(0, spans, 1), [&](const tbb::blocked_range<size_t>& range) {
      PerThread& t = perThread.local();
      for (size_t s = range.begin(); s != range.end(); ++s) {
        const size_t begin = s * kSpanPixels, count = std::min(kSpanPixels, npix - begin);
        for (const auto& m : members) {
          t.in.clear();
          t.out.clear();
          for (const auto& src : m.sources) {
            if (src.window) {
              float* span = t.scratch.data() + src.padded * kSpanPixels;
              gather(src.leaf, *src.window, chain, begin, count, span);
              t.in.push_back(span);
              continue;
            }
            t.in.push_back(src.leaf ? src.leaf + begin
                                    : t.scratch.data() + (members[src.member].scratch + src.index) * kSpanPixels);
          }
          for (size_t c = 0; c < m.out.size(); ++c)
            t.out.push_back(m.node == root ? outputs[c]->data() + begin
                                           : t.scratch.data() + (m.scratch + c) * kSpanPixels);
          m.plan.kernel(t.in.data(), t.out.data(), count);
        }
        for (size_t c = 0; c < outChannels; ++c) t.nonFinite[c] += countNonFinite(outputs[c]->data() + begin, count);
      }
    });
    std::vector<size_t> nonFinite(outChannels, 0);
    for (const PerThread& t : perThread)
      for (size_t c = 0; c < outChannels; ++c) nonFinite[c] += t.nonFinite[c];
    return nonFinite;
  }

  // The chain rooted at `root` over `chain`, its data window or a band of it. `nonFinite`
  // receives the NaN/Inf count of each output channel, counted span by span.
  Image evaluateFused(int root, const Box& chain, std::vector<size_t>& nonFinite) {
    std::map<int, int> memberOf;
    std::vector<Member> members = chainMembers(root, memberOf);
    Header header;
    const size_t scratchChannels = wireSources(members, memberOf, root, chain, header);

    const Node& rootNode = g_.nodes[root];
    const size_t npix = size_t(chain.width()) * size_t(chain.height());
    const std::vector<std::string>& out = members.back().out;
    // Resident before the parallel pass: first-touch faults on fresh planes cost more than the pass.
    std::vector<std::shared_ptr<std::vector<float>>> outputs = newPlanes(out.size(), npix);
    nonFinite = runSpans(members, root, chain, scratchChannels, outputs, npix);

    for (const auto& m : members) {
      if (m.node != root) {
        stats_[m.node].fusedInto = rootNode.name;
        stats_[m.node].computes = 1;
        if (tBand) ++stats_[m.node].bands;
      }
    }
    Image image(chain, rootNode.layout.display);
    image.camera = header.camera;
    image.attributes = std::move(header.attributes);
    for (size_t c = 0; c < out.size(); ++c) image.addChannel(out[c], ChannelData(std::move(outputs[c])));
    return image;
  }

  // The banded nodes, band after band, pulled from the sinks that stream, in three stages that run
  // at once on different bands: the nodes that read no banded node (the reads: chunks decoded in
  // parallel), the others (spans on every core), and the appends to the files (chunks compressed
  // in parallel and written in order).
  void streamBands() {
    if (bandUnits_.empty()) return;
    std::vector<int> sinks;
    for (int u : bandUnits_)
      if (g_.nodes[u].op->isSink()) sinks.push_back(u);
    const auto [top, bottom] = bandedRows();
    firstStage_.assign(n_, false);
    for (int u : bandUnits_)
      firstStage_[u] = std::none_of(leaves_[u].begin(), leaves_[u].end(), [&](int l) { return banded_[l]; });
    // Each sink's row sink, made before the first band (a write opens its files at its first band,
    // which brings the header's camera and attributes; the graph's validation checked the paths).
    std::map<int, std::unique_ptr<RowSink>> open;
    std::map<int, ComputeContext> sinkContexts;
    for (int u : sinks) {
      sinkContexts.emplace(u, contextFor(u));
      open[u] = g_.nodes[u].op->openRows(sinkContexts.at(u), inputLayouts(u));
      if (!open[u]) throw Error("internal: node '" + g_.nodes[u].name + "' gives a row margin but no row sink");
    }
    // Ops that kept something for their bands (an open file) let go, however the run ends.
    struct FinishRows {
      Runner& runner;
      ~FinishRows() {
        for (int u : runner.bandUnits_) runner.g_.nodes[u].op->finishRows();
      }
    } finishRows{*this};

    // Each band frees what the one before took: kept for it, not faulted in again.
    const uint64_t held = bandBytes();
    reuseFreedMemory(addBytes(held, held));
    const int rows = o_.bandRows;
    const int64_t bandCount = this->bandCount();
    Progress progress("prism run: bands", size_t(bandCount), o_.progress && bandCount >= 8);
    int64_t next = 0;
    for (int u : bandUnits_) {  // made here: the stages fill them side by side
      bandNonFinite_[u];
      bandCountedTo_[u] = INT_MIN;
    }
    tbb::parallel_pipeline(
        kBandsInFlight,
        tbb::make_filter<void, std::shared_ptr<Band>>(
            tbb::filter_mode::serial_in_order,
            [&](tbb::flow_control& fc) -> std::shared_ptr<Band> {
              if (next >= bandCount) {
                fc.stop();
                return nullptr;
              }
              const int64_t y0 = top + next * rows;
              ++next;
              auto band = planBand(sinks, {int(y0), int(std::min<int64_t>(bottom, y0 + rows))});
              computeBand(*band, true);
              return band;
            }) &
            tbb::make_filter<std::shared_ptr<Band>, std::shared_ptr<Band>>(
                tbb::filter_mode::serial_in_order,
                [&](std::shared_ptr<Band> band) {
                  computeBand(*band, false);
                  for (int u : sinks)
                    if (auto at = band->need.find(u); at != band->need.end()) {
                      const Ref& r = g_.nodes[u].inputs[0];
                      const BandScope scope(band->results);
                      band->toSinks.push_back({u, narrow(resultIn(r.node, at->second.of(g_.refLayout(r).data)), r)});
                    }
                  band->results.clear();
                  return band;
                }) &
            tbb::make_filter<std::shared_ptr<Band>, void>(tbb::filter_mode::serial_in_order,
                                                          [&](std::shared_ptr<Band> band) {
                                                            for (auto& [u, image] : band->toSinks) {
                                                              const auto t = Clock::now();
                                                              open.at(u)->append(image);
                                                              stats_[u].seconds += since(t);
                                                              ++stats_[u].bands;
                                                            }
                                                            progress.advance();
                                                          }));
    for (int u : sinks) {
      const auto t = Clock::now();
      ComputeContext& ctx = sinkContexts.at(u);
      open.at(u)->finish(ctx);
      stats_[u].counters = std::move(ctx.counters);
      stats_[u].computes = 1;
      stats_[u].seconds += since(t);
    }
    progress.finish();
    for (int u : bandUnits_) {
      if (g_.nodes[u].op->isSink() || stats_[u].bands == 0) continue;
      stats_[u].computes = 1;
      size_t total = 0;
      for (const auto& c : demandedInOrder(g_.nodes[u].layout, demand_[u]))
        total += warnNonFinite(u, c, bandNonFinite_[u][c]);
      stats_[u].nonFinite = total;
    }
  }

  // One band as it goes through the pipeline: the rows each banded node is asked for, their
  // results, and what each streaming sink appends.
  struct Band {
    std::map<int, RowSpan> need;
    std::map<int, Image> results;
    std::vector<std::pair<int, Image>> toSinks;
  };

  // The rows each banded node is asked for in the band `span`, from the sinks back: each
  // consumer's rows widened by its margin, clipped to the node's data window, the hull over its
  // consumers.
  std::shared_ptr<Band> planBand(const std::vector<int>& sinks, const RowSpan& span) const {
    auto band = std::make_shared<Band>();
    std::map<int, RowSpan>& need = band->need;
    // Node v is asked for `rows` of it too: the hull with what it was asked, within its data window.
    const auto ask = [&](int v, const RowSpan& rows) {
      const Box within = rows.of(g_.nodes[v].layout.data);
      if (within.empty()) return;
      auto [have, fresh] = need.emplace(v, RowSpan{within.y0, within.y1});
      if (!fresh) have->second = {std::min(have->second.y0, within.y0), std::max(have->second.y1, within.y1)};
    };
    for (int u : sinks) ask(u, span);
    for (auto it = bandUnits_.rbegin(); it != bandUnits_.rend(); ++it) {
      auto at = need.find(*it);
      if (at == need.end()) continue;
      const RowSpan& asked = at->second;  // ask() adds to other nodes' entries only
      // A node sharing another's result asks its rows of that one (earlier, so later here).
      if (const int r = aliasOf_[*it]; r >= 0) {
        if (banded_[r]) ask(r, asked);
        continue;
      }
      const int m = margin(*it);
      for (int l : leaves_[*it])
        if (banded_[l]) ask(l, {asked.y0 - m, asked.y1 + m});
    }
    return band;
  }

  // Computes the banded nodes of the pipeline's first stage (`first`: those that read no banded
  // node, the reads and constants, so decoding band k + 1 overlaps computing band k) or of its
  // second, in topological order, each over its rows. A node sharing another's result
  // (shareBandedResults) computes nothing.
  void computeBand(Band& band, bool first) {
    const BandScope scope(band.results);
    for (int u : bandUnits_) {
      const Node& node = g_.nodes[u];
      if (node.op->isSink() || firstStage_[u] != first) continue;
      if (aliasOf_[u] >= 0) continue;
      auto at = band.need.find(u);
      if (at == band.need.end()) {
        // No row of this band is asked of it: what reads it reads 0 there.
        band.results.emplace(u, noRows(u));
        continue;
      }
      const auto t = Clock::now();
      std::vector<size_t> counted;
      Image out = node.op->perPixel() ? evaluateFused(u, at->second.of(node.layout.data), counted)
                                      : computeRows(u, at->second);
      countBandNonFinite(u, out, counted);
      band.results.emplace(u, std::move(out));
      stats_[u].seconds += since(t);
      ++stats_[u].bands;
    }
  }

  // Adds the NaN/Inf of a band's result to its node's count, each row once: a node read with a
  // margin computes the rows round each band again for the next, and bands come in increasing
  // rows. `counted`, where the fused pass counted the whole window already, serves when none of it
  // was counted before.
  void countBandNonFinite(int u, const Image& out, const std::vector<size_t>& counted) {
    const Box& w = out.dataWindow();
    int& from = bandCountedTo_.at(u);
    const int y0 = std::max(w.y0, from);
    auto& bad = bandNonFinite_.at(u);
    if (y0 < w.y1)
      for (size_t i = 0; i < out.channels().size(); ++i) {
        const Channel& c = out.channels()[i];
        if (y0 == w.y0 && i < counted.size()) {
          bad[c.name] += counted[i];
          continue;
        }
        const size_t skip = size_t(y0 - w.y0) * size_t(w.width());
        bad[c.name] += countNonFinite(c.data->data() + skip, c.data->size() - skip);
      }
    from = std::max(from, w.y1);
  }

  // `counted`: per channel, when the fused pass counted already; otherwise the channels are scanned.
  void reportNonFinite(int v, const Image& image, const std::vector<size_t>& counted) {
    size_t total = 0;
    for (size_t i = 0; i < image.channels().size(); ++i) {
      const Channel& c = image.channels()[i];
      total += warnNonFinite(v, c.name, i < counted.size() ? counted[i] : countNonFiniteParallel(*c.data));
    }
    stats_[v].nonFinite = total;
  }

  // Warns of `bad` NaN/Inf values in `channel` of node v, where there are any; returns `bad`.
  size_t warnNonFinite(int v, const std::string& channel, size_t bad) const {
    if (bad) warnAbout(g_.nodes[v].name, "channel " + channel + " has " + std::to_string(bad) + " NaN/Inf values");
    return bad;
  }

  Graph& g_;
  const RunOptions& o_;
  KeptState ownKept_;  // where the run is given no store
  size_t n_;
  std::vector<NodeStats> stats_;
  std::vector<ChannelSet> demand_;
  std::vector<bool> reached_;
  std::vector<std::vector<int>> demandEdges_;
  std::vector<int> fusedInto_;
  std::vector<int> units_;
  std::vector<std::vector<int>> leaves_;
  std::vector<int> uses_;
  std::map<int, Image> results_;
  // Evaluation in bands.
  std::vector<bool> banded_;
  std::vector<int> reach_;
  std::vector<int> bandUnits_;  // banded units, sinks among them, in topological order
  std::vector<bool> firstStage_;  // banded units computed in the pipeline's first stage
  std::vector<int> aliasOf_;      // per node, the node whose result it shares (-1: its own)
  std::map<int, std::map<std::string, size_t>> bandNonFinite_;
  std::map<int, int> bandCountedTo_;  // per banded node, the row its NaN/Inf count has reached
};

}  // namespace

// Channels the run did not compute are simply absent; the consumer's demand never asks for them.
Image narrow(const Image& image, const Ref& ref) {
  if (ref.whole || image.empty()) return image;
  Image out(image.dataWindow(), image.displayWindow());
  out.camera = image.camera;
  // A Cryptomatte group's view carries its own manifest only, so its consumer finds that one.
  out.attributes = ref.group ? cryptomatte::keysOfGroup(image.attributes, ref.layer) : image.attributes;
  for (const auto& c : image.channels())
    if (auto seen = ref.consumerChannel(c.name)) out.addChannel(*seen, c.data);
  return out;
}

const NodeStats& RunResult::node(const std::string& name) const {
  for (const auto& n : nodes)
    if (n.name == name) return n;
  throw Error("no node '" + clipInput(name) + "' in the run");
}

std::string RunResult::table() const {
  std::ostringstream o;
  char line[512];
  std::snprintf(line, sizeof line, "%-20s %-10s %8s %9s  %s\n", "node", "op", "computes", "seconds", "notes");
  o << line;
  for (const auto& n : nodes) {
    std::string notes;
    if (!n.reached) notes = "not reached";
    if (!n.fusedInto.empty()) notes += "fused into " + n.fusedInto;
    if (!n.sharedWith.empty()) notes += "same hash as " + n.sharedWith;
    if (n.bands) notes += (notes.empty() ? "" : "; ") + std::to_string(n.bands) + (n.bands == 1 ? " band" : " bands");
    if (n.reached) notes += (notes.empty() ? "" : "; ") + std::to_string(n.demanded.size()) + " channels";
    for (const auto& [k, v] : n.counters) {
      char buf[96];
      std::snprintf(buf, sizeof buf, "; %s=%.0f", k.c_str(), v);
      notes += buf;
    }
    if (n.nonFinite) notes += "; " + std::to_string(n.nonFinite) + " NaN/Inf";
    // The notes go after the fixed columns whole: a relight's counters run past any line buffer.
    std::snprintf(line, sizeof line, "%-20s %-10s %8d %9.4f  ", n.name.c_str(), n.op.c_str(), n.computes, n.seconds);
    o << line << notes << "\n";
  }
  std::snprintf(line, sizeof line, "total %.4f s\n", seconds);
  o << line;
  return o.str();
}

RunResult run(Graph& graph, const RunOptions& options) {
  Runner runner(graph, options);
  if (options.threads > 0) {
    tbb::task_arena arena(options.threads);
    return arena.execute([&] { return runner.run(); });
  }
  return runner.run();
}

}  // namespace prism::graph

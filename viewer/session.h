#pragma once
// What `prism view` holds between requests: the graph's JSON as the user edits it, the validated
// graph it parses to, and every node result computed so far, keyed by the engine's node hash.
// An edit re-parses the whole document (so validation is the file loader's, message for message)
// and then evaluates lazily: a node whose hash did not change is served from the cache, so only
// the nodes downstream of the edit compute again.
//
// The viewer evaluates one node at a time, through the ops' own compute and per-pixel kernels,
// for the channels asked of it (the layer on screen; every channel for the probe): demand flows
// to the inputs through each op's needs(), as in the engine, so a relight dragged on screen
// computes its beauty, not its 19 channels. Nodes without inputs (render, read) compute all of
// their channels once. A cached result lacking a channel asked for is recomputed with the union,
// so a node's entry only grows. It never runs a sink, so looking at a graph writes no file.
#include "core/graph/graph.h"
#include "core/graph/kept.h"
#include "core/image.h"
#include "core/progress.h"

#include <nlohmann/json.hpp>

#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include "viewer/history.h"

namespace prism::view {

// A smaller frame for a proxy: while a parameter is dragged at a zoom under 1:1 the page asks for
// the picture at the size it is drawn. Each of its pixels is the full frame's pixel under its
// centre, which is what the page would show of the full picture drawn without smoothing. The
// nodes downstream of the edit that are pointwise (Op::pointwise) compute at that size from their
// inputs' samples (graph::reframe), so a dragged relight costs the pixels on screen; any other
// node computes at full size and is sampled. A proxy never goes into the full cache.
struct Frame {
  int width = 0, height = 0;
};
// `full`'s frame (display window) sampled at `frame`'s size, every channel or those of `only`;
// the camera keeps the frame it sees at the new pixel count.
Image sampleFrame(const Image& full, Frame frame, const graph::ChannelSet* only = nullptr);

class Session : public ProgressObserver, public graph::WarningObserver {
 public:
  // `sets` are "node.param=value" as for `prism run --set`, applied to the document itself so
  // that a saved graph keeps them.
  Session(const std::string& file, const graph::OpRegistry& ops, const std::vector<std::string>& sets = {},
          std::string outDir = "out");
  // A graph given as its JSON (the Python API's Graph.from_dict): `file` is where it is taken to
  // be, for relative paths and messages; nothing is read from it.
  Session(nlohmann::json doc, const std::string& file, const graph::OpRegistry& ops,
          const std::vector<std::string>& sets = {}, std::string outDir = "out");

  // The result of a node (a sink shows its input's), computed or taken from the cache. Throws
  // prism::Error naming the node for an unknown name or a failed compute.
  // `channels`: the ones needed (full names, "diffuse.R"); empty: all of the node's.
  // `proxy`: the picture at that smaller frame instead (see Frame).
  // `preview`: a drag's picture, where an op upstream has a cheaper one (Op::hasPreview: the
  // relight's one shadow march and last bounce); `previewed` says whether one did. Previews are
  // held apart from the full results, which they never replace.
  std::shared_ptr<const Image> image(const std::string& node, const std::vector<std::string>& channels = {},
                                     std::optional<Frame> proxy = std::nullopt, bool preview = false,
                                     bool* previewed = nullptr);
  // The node's channels in `layer` ("" or "beauty": R G B A), for image(); throws for an unknown layer.
  std::vector<std::string> layerChannels(const std::string& node, const std::string& layer) const;

  // The node's frame (its display window; a sink's is its input's); throws for an unknown node.
  Box frameOf(const std::string& node) const;

  // Sets one parameter. The edited document is validated in full first; on any problem it throws
  // prism::Error with the loader's message and the session keeps its previous graph and images
  // (and no undo step is made). An edit is an undo step of its own, or part of `step`'s run (a
  // drag). Returns false where the edit is older than one of its run already applied (not applied).
  bool setParam(const std::string& node, const std::string& param, const nlohmann::json& value,
                const EditStep& step = {});

  // Take back the last step (do again the last undone one): the document, and with it the graph
  // and its pictures, as they were. Throws prism::Error where there is none, or where the document
  // no longer loads (an input file gone); the session is then unchanged.
  void undo();
  void redo();
  // Whether the document differs from the one last saved (or, before any save, from the one
  // loaded with its --set values).
  bool unsaved() const;
  // History::describe() plus "unsaved", for the page.
  nlohmann::json historyState() const;

  // Writes the edited document to `file` (the graph file itself when empty) atomically; relative
  // input paths are rewritten for the new folder. Refuses a file the graph reads.
  std::string save(const std::string& file = {});

  // A snapshot for the page: nodes with op, inputs, params (as written and with defaults), layout
  // and hash, plus the version, which each successful edit increments.
  nlohmann::json describe() const;
  std::string dot() const;
  nlohmann::json document() const;
  uint64_t version() const;

  // How many nodes computed since the session began (the full cache's misses; a proxy's are not
  // counted), per node name.
  std::map<std::string, int> computeCounts() const;
  // The statistics of the node's last compute in the full graph (prism run --stats' counters, a
  // relight's phase times among them); empty before it computes. Throws for an unknown node.
  std::map<std::string, double> counters(const std::string& node) const;
  // The same of its last compute at a proxy's size (a drag's preview of a node that previews at
  // any frame, or a pointwise node); empty where it has computed only in full.
  std::map<std::string, double> proxyCounters(const std::string& node) const;
  // The channels of the node's full result held now (in layout order), without computing
  // anything: what a probe can read for free beside the layer on screen. Empty for a sink or a
  // node not computed yet. Throws for an unknown node.
  std::vector<std::string> heldChannels(const std::string& node) const;
  // What ops keep across edits, in bytes (graph::KeptState).
  size_t keptBytes() const;
  size_t cachedResults() const;
  size_t proxyResults() const;  // held for the current proxy frame

  const std::string& file() const { return file_; }
  const graph::OpRegistry& ops() const { return ops_; }

  // What is being evaluated now, for the page's busy sign (GET /api/busy): whether an evaluation
  // runs, the node computing and its op, how long each has run, and the last progress an op
  // reported (core/progress.h: a render's tiles). Answered without the session's lock, which the
  // evaluation holds; {"busy": false} between evaluations.
  nlohmann::json busy() const;
  // A Progress advanced (prism view's server makes the session the process's observer).
  void progressed(const std::string& label, size_t done, size_t total) override;
  // A warning printed (its repeats word for word are not: core/graph/op.h), kept for the page:
  // those after the `since`th, each {"seq", "node", "message"}; how many there have been.
  void warned(const std::string& node, const std::string& message) override;
  nlohmann::json warnings(uint64_t since) const;
  uint64_t warningCount() const;

 private:
  // In the full graph or, with `proxy`, in the proxy graph. `prepareInputs`: the node asked for
  // by image(), whose inputs a proxy prepares for a drag (mutex held for all five).
  std::shared_ptr<const Image> evaluate(int node, graph::ChannelSet demanded, bool proxy = false,
                                        bool prepareInputs = false);
  int nodeIndex(const std::string& node) const;  // throws for an unknown name
  // The layout of what the node shows: a sink shows its input.
  graph::Layout shownLayout(int node) const;
  void reparse(const nlohmann::json& doc);
  // The graph reframed to `frame` for this version of the document; null where an op refuses it.
  graph::Graph* proxyGraph(Frame frame);

  const graph::OpRegistry& ops_;
  std::string file_, outDir_;
  mutable std::mutex mutex_;
  nlohmann::json doc_;
  History history_;
  nlohmann::json savedDoc_;  // what the file holds, as far as this session knows
  // Undo (redo): the document of that stack's last step, the other stack taking the one it replaces.
  void restore(bool undo);
  std::unique_ptr<graph::Graph> graph_;
  uint64_t version_ = 1;
  std::map<uint64_t, std::shared_ptr<const Image>> cache_;
  // The proxy graph and its results, for one frame size and one version at a time.
  std::unique_ptr<graph::Graph> proxyGraph_;
  uint64_t proxyVersion_ = 0;
  Frame proxyFrame_;
  std::map<uint64_t, std::shared_ptr<const Image>> proxyCache_;
  std::map<std::string, int> computes_;
  // What ops keep across edits (a relight's geometry while its lights are dragged), proxy or full.
  graph::KeptState kept_;
  std::map<std::string, std::map<std::string, double>> counters_, proxyCounters_;
  // The request's preview flag (image(), mutex held), and the previews of this version.
  bool preview_ = false;
  bool proxyHoldsPreviews_ = false;
  std::map<uint64_t, std::shared_ptr<const Image>> previewCache_;
  // Whether a node or one upstream of it has a preview (Op::hasPreview).
  bool previewDiffers(int node) const;
  mutable std::map<int, bool> previewDiffers_;
  // busy(): its own lock, never held while anything computes.
  struct Busy {
    int evaluations = 0;  // image() calls under way (one computes; others wait for the lock)
    std::string node, op, label;
    size_t done = 0, total = 0;
    std::chrono::steady_clock::time_point since, nodeSince;
  };
  mutable std::mutex busyMutex_;  // busy_ and the warnings
  Busy busy_;
  struct Warning {
    uint64_t seq;
    std::string node, message;
  };
  std::vector<Warning> warnings_;  // the latest 256
  uint64_t warningCount_ = 0;
  void computing(const graph::Node& n);
};

}  // namespace prism::view

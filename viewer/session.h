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
#include "core/image.h"

#include <nlohmann/json.hpp>

#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>

namespace prism::view {

class Session {
 public:
  // `sets` are "node.param=value" as for `prism run --set`, applied to the document itself so
  // that a saved graph keeps them.
  Session(const std::string& file, const graph::OpRegistry& ops, const std::vector<std::string>& sets = {},
          std::string outDir = "out");

  // The result of a node (a sink shows its input's), computed or taken from the cache. Throws
  // prism::Error naming the node for an unknown name or a failed compute.
  // `channels`: the ones needed (full names, "diffuse.R"); empty: all of the node's.
  std::shared_ptr<const Image> image(const std::string& node, const std::vector<std::string>& channels = {});
  // The node's channels in `layer` ("" or "beauty": R G B A), for image(); throws for an unknown layer.
  std::vector<std::string> layerChannels(const std::string& node, const std::string& layer) const;

  // Sets one parameter. The edited document is validated in full first; on any problem it throws
  // prism::Error with the loader's message and the session keeps its previous graph and images.
  void setParam(const std::string& node, const std::string& param, const nlohmann::json& value);

  // Writes the edited document to `file` (the graph file itself when empty) atomically; relative
  // input paths are rewritten for the new folder. Refuses a file the graph reads.
  std::string save(const std::string& file = {});

  // A snapshot for the page: nodes with op, inputs, params (as written and with defaults), layout
  // and hash, plus the version, which each successful edit increments.
  nlohmann::json describe() const;
  std::string dot() const;
  nlohmann::json document() const;
  uint64_t version() const;

  // How many nodes computed since the session began (the cache's misses), per node name.
  std::map<std::string, int> computeCounts() const;
  size_t cachedResults() const;

  const std::string& file() const { return file_; }
  const graph::OpRegistry& ops() const { return ops_; }

 private:
  std::shared_ptr<const Image> evaluate(int node, graph::ChannelSet demanded);  // mutex held
  void reparse(const nlohmann::json& doc);          // mutex held

  const graph::OpRegistry& ops_;
  std::string file_, outDir_;
  mutable std::mutex mutex_;
  nlohmann::json doc_;
  std::unique_ptr<graph::Graph> graph_;
  uint64_t version_ = 1;
  std::map<uint64_t, std::shared_ptr<const Image>> cache_;
  std::map<std::string, int> computes_;
};

}  // namespace prism::view

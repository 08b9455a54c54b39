#pragma once
// A graph file (docs/graph-format.md) parsed and validated in full: ops and parameters exist and
// have the right types, references point at existing nodes and layers, there is no cycle, files
// to read exist, inputs agree in size and channels, and no output would overwrite an input.
// Nothing runs and nothing is written until all of that holds.
#include "core/graph/op.h"

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace prism::graph {

// One input reference: `node` (the whole image) or `node.layer`.
// `layer` is a member of the group of numbered layers `group` (group00, group01, ...).
bool isGroupMember(const std::string& layer, const std::string& group);

struct Ref {
  int node = -1;
  std::string text;       // as written
  std::string slot;       // the input parameter ("inputs", "a", ...)
  bool whole = true;      // no layer given
  std::string layer;      // the producer's layer it resolved to ("" is the beauty)
  // The layer names a group of numbered layers, layer00, layer01, ... (Cryptomatte's ranks,
  // `ViewLayer.CryptoMaterial`), which no single layer holds.
  bool group = false;
  // The consumer sees the layer's channels without the layer prefix; a group's as "00.r".
  std::string producerChannel(const std::string& consumerChannel) const;
  // What the consumer calls a producer's channel; nullopt where the reference does not see it.
  std::optional<std::string> consumerChannel(const std::string& producerChannel) const;
};

struct Node {
  std::string name;
  const OpSpec* spec = nullptr;
  nlohmann::json params;  // validated, defaults filled in
  std::vector<Ref> inputs;
  std::unique_ptr<Op> op;
  Layout layout;
  uint64_t hash = 0;
  std::vector<int> consumers;  // one entry per referencing edge
};

struct LoadOptions {
  std::vector<std::string> sets;  // "node.param=value", the value JSON or else a plain string
  std::string outDir = "out";
  // The frame of a sequence run (prism run --frames): file names' frame patterns (core/frames.h)
  // take it, and render nodes evaluate their scene's curves at it. Unset, a frame pattern in a
  // file name is an error.
  std::optional<int> frame;
};

class Graph {
 public:
  std::string file, dir, outDir;
  std::optional<int> frame;
  std::vector<Node> nodes;
  std::vector<int> order;  // topological: inputs first
  int find(const std::string& name) const;
  Layout refLayout(const Ref& ref) const;  // the producer's layout narrowed to the referenced layer
  std::string dot() const;                 // Graphviz
};

// The graph keeps pointers to the registry's op specs, so the registry must outlive it: a
// temporary (loadGraph(file, someOps())) was freed before the run read it (ASan, heap-use-after-free).
Graph loadGraph(const std::string& file, const OpRegistry& ops, const LoadOptions& options = {});
Graph loadGraph(const std::string& file, OpRegistry&& ops, const LoadOptions& options = {}) = delete;
Graph parseGraph(const nlohmann::json& json, const std::string& file, const OpRegistry& ops,
                 const LoadOptions& options = {});
Graph parseGraph(const nlohmann::json& json, const std::string& file, OpRegistry&& ops,
                 const LoadOptions& options = {}) = delete;

// What one reference reads, as a hash: its producer's hash and the layer (ComputeContext::inputHashes).
uint64_t referenceHash(const Graph& g, const Ref& r);

// A node hash as written into a file's header (header::kGraphHash): 16 hex digits.
std::string graphHashText(uint64_t hash);

// The graph over a smaller frame of `width` x `height` pixels (a viewer's proxy): each node
// without inputs or not pointwise (Op::pointwise) is given that frame with its own channels (its
// proxy is its full result sampled over the frame, so a crop's box never meets the smaller
// frame), and every pointwise node, node whose preview computes at any frame
// (Op::previewsAtAnyFrame) and sink lays itself out again from its inputs' new layouts.
// Hashes stay the full graph's: a node's proxy result is a picture of the same result. Throws
// prism::Error where an op refuses the frame; the graph is then not fit for a proxy.
void reframe(Graph& g, int width, int height);

}  // namespace prism::graph

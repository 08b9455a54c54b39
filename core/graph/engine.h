#pragma once
// Runs a validated graph. Outputs (sinks) pull: demand flows from them toward the inputs as sets
// of channels, so a node no output reaches never runs and a render node renders only the layers
// read downstream. A node computes once per run however many consumers it has, and nodes with
// equal hashes (op, parameters, inputs' hashes) share one result. Chains of per-pixel nodes whose
// intermediate results feed only the next node are fused and evaluated span by span in parallel,
// so an intermediate lives in a per-thread scratch buffer, never as a full image.
#include "core/graph/graph.h"
#include "core/graph/kept.h"

#include <string>
#include <vector>

namespace prism::graph {

struct RunOptions {
  int threads = 0;        // 0: all cores
  bool progress = false;  // a progress line on stderr
  // What ops keep across evaluations (kept.h); null: the run's own, gone when it ends.
  KeptState* kept = nullptr;
};

struct NodeStats {
  std::string name, op;
  bool reached = false;      // some output needs it
  int computes = 0;          // times its compute or kernel ran (0 or 1 in a run)
  std::string fusedInto;     // per-pixel node run inside this node's tiles
  std::string sharedWith;    // equal hash: took this node's result
  std::vector<std::string> demanded;  // channels asked of it
  size_t nonFinite = 0;      // NaN/Inf values in its result
  double seconds = 0;
  std::map<std::string, double> counters;
};

struct RunResult {
  std::vector<NodeStats> nodes;  // in graph order
  double seconds = 0;
  const NodeStats& node(const std::string& name) const;  // throws for an unknown name
  std::string table() const;     // the per-node report `prism run --stats` prints
};

// Pixels per span of fused per-pixel evaluation: a 64x64 tile's worth, so a chain's working set
// stays in L2. Spans are fixed by this size, not by the thread count.
constexpr size_t kSpanPixels = 4096;

RunResult run(Graph& graph, const RunOptions& options = {});

// What a consumer sees of a producer's result through one reference: the referenced layer's
// channels under the consumer's names (or the whole image). prism view evaluates nodes one by one
// and reads references through this too, so it cannot see a layer otherwise than a run does.
Image narrow(const Image& image, const Ref& ref);

}  // namespace prism::graph

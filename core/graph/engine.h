#pragma once
// Runs a validated graph. Outputs (sinks) pull: demand flows from them toward the inputs as sets
// of channels, so a node no output reaches never runs and a render node renders only the layers
// read downstream. A node computes once per run however many consumers it has, and nodes with
// equal hashes (op, parameters, inputs' hashes) share one result. Chains of per-pixel nodes whose
// intermediate results feed only the next node are fused and evaluated span by span in parallel,
// so an intermediate lives in a per-thread scratch buffer, never as a full image.
//
// A write that streams (an EXR) and every node whose consumers all take bands are evaluated in
// bands of rows: each band is pulled from the writes through the DAG, every op asked for the rows
// its consumers need (Op::rowMargin), so such a node holds a band, not a frame, and a file is
// decoded and encoded a band at a time. Band k + 2 is decoded and band k + 1 computed while band
// k is compressed and written. Nodes that need whole frames (and everything they read) run first, whole, as before;
// their results are cut into bands for the banded nodes that read them.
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
  // The height of a band, in rows (>= 1); a frame's height or more: one band.
  int bandRows = kDefaultBandRows;
  static constexpr int kDefaultBandRows = 64;
};

struct NodeStats {
  std::string name, op;
  bool reached = false;      // some output needs it
  int computes = 0;          // 1 where it computed in a run, whole or in bands; else 0
  int bands = 0;             // the bands it computed (0: it ran whole)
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

#pragma once
// What `prism run --frames` and `prism farm` share: a graph loaded as one frame of a sequence, and
// whether a frame's outputs are already current.
#include "core/graph/engine.h"
#include "core/graph/graph.h"

#include <optional>
#include <string>
#include <vector>

namespace prism::cli {

struct GraphArgs {
  std::string graph, outDir = "out", frames;
  std::vector<std::string> sets;
  int threads = 0;
  int bandRows = graph::RunOptions::kDefaultBandRows;
  bool stats = false, quiet = false, dot = false, markdown = false, skipExisting = false, skipBadFrames = false;
};

// The graph as frame `frame` loads it (a single run where unset): --set values' {frame} replaced.
graph::Graph loadFor(const GraphArgs& a, std::optional<int> frame);

// Whether every file the graph writes is there and was written from this very graph: its header
// carries the writing node's hash (op, parameters, inputs and their files' stamps). A display
// image has no such header, so a frame that writes one always runs again. A file whose chunks do
// not all reach the file's end is not current (exrReadsToItsEnd), whatever its header says.
bool outputsCurrent(const graph::Graph& g);

// Throws naming the write node and its file where two of `frames` would write the same file (its
// name has no frame pattern that prism knows), before any frame runs.
void checkFramesWriteApart(const GraphArgs& a, const std::vector<int>& frames);

}  // namespace prism::cli

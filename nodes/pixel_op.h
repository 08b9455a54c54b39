#pragma once
// Shared pieces of the per-pixel ops: input checks and the element-wise kernel shape.
#include "core/cryptomatte.h"
#include "core/graph/op.h"

#include <algorithm>
#include <string>
#include <vector>

namespace prism::nodes {

class PixelOp : public graph::Op {
 public:
  bool perPixel() const override { return true; }
};

std::string describeChannels(const std::vector<std::string>& channels);

// Inputs [first, first + count) must all have the display window and the channels of input
// `first`; the error names the input that differs and what each has. Returns that common layout
// over the union of their data windows: per-pixel ops combine inputs over the union, each input
// 0 outside its own data window (Nuke's rule), which the engine arranges (core/graph/engine.cpp).
graph::Layout sameLayout(graph::NodeContext& ctx, const std::vector<graph::Layout>& in, size_t first = 0,
                         size_t count = size_t(-1));

// Nuke's rule for inputs whose channels differ (issue 11: subtract(Combined, Combined_key), RGBA
// and RGB): the output has input 0's channels; each is computed from the inputs that have it, so
// a channel only input 0 has passes through unchanged, and a later input's channels that input 0
// lacks are not read. Inputs must share the display window and at least one channel; the union
// of their data windows, as sameLayout.
graph::Layout firstInputLayout(graph::NodeContext& ctx, const std::vector<graph::Layout>& in);

// For each of `out` (channels of input 0), where each input's plane sits among a kernel's `in`
// pointers, -1 where that input lacks the channel; and the reads that put them there.
struct ChannelSources {
  std::vector<std::vector<int>> at;  // [output channel][input]
  std::vector<std::vector<std::string>> reads;
};
ChannelSources channelSources(const std::vector<graph::Layout>& in, const std::vector<std::string>& out);

// The Cryptomatte ranks of input `index` (a layer group reference); fails naming the input where
// its channels are not a group's.
std::vector<cryptomatte::Rank> cryptomatteRanks(graph::NodeContext& ctx, size_t index,
                                                const std::vector<std::string>& channels);

// Inputs must have the display window of input 0 (channels and data windows may differ).
void sameDisplay(graph::NodeContext& ctx, const std::vector<graph::Layout>& in);

// The union of the inputs' data windows.
Box dataUnion(const std::vector<graph::Layout>& in);

// A per-pixel op that reads the same channels of `inputs` inputs and combines them value by value.
template <class F>
graph::PixelPlan elementwise(size_t inputs, const std::vector<std::string>& out, F f) {
  graph::PixelPlan p;
  p.reads.assign(inputs, out);
  const size_t channels = out.size();
  p.kernel = [channels, f](const float* const* in, float* const* o, size_t n) {
    for (size_t c = 0; c < channels; ++c) f(in, channels, c, o[c], n);
  };
  return p;
}

// The plan of a per-pixel op over firstInputLayout's channels, folding the inputs left to right:
// `fold(acc, b, o, n)` writes o = acc (op) b, where acc is input 0's plane for the first input
// folded in and the output so far after that. Inputs that lack a channel are skipped, so a
// channel only input 0 has is copied through.
template <class Fold>
graph::PixelPlan foldOverInputs(const std::vector<graph::Layout>& in, const std::vector<std::string>& out, Fold fold) {
  ChannelSources sources = channelSources(in, out);
  graph::PixelPlan p;
  p.reads = std::move(sources.reads);
  p.kernel = [at = std::move(sources.at), fold](const float* const* src, float* const* o, size_t n) {
    for (size_t c = 0; c < at.size(); ++c) {
      const float* a = src[at[c][0]];
      bool folded = false;
      for (size_t j = 1; j < at[c].size(); ++j) {
        if (at[c][j] < 0) continue;
        fold(folded ? o[c] : a, src[at[c][j]], o[c], n);
        folded = true;
      }
      if (!folded) std::copy(a, a + n, o[c]);
    }
  };
  return p;
}

// A two-input op that combines A and B value by value with `Combine` (a - b, a * b, ...):
// subtract, multiply and divide differ only in that function. Where B lacks a channel of A, A's
// passes through (firstInputLayout).
template <class Combine>
class BinaryPixelOp : public PixelOp {
 public:
  graph::Layout layout(graph::NodeContext& ctx, const std::vector<graph::Layout>& in) override {
    return firstInputLayout(ctx, in);
  }
  graph::PixelPlan plan(const std::vector<graph::Layout>& in, const std::vector<std::string>& out) const override {
    return foldOverInputs(in, out, [](const float* a, const float* b, float* o, size_t n) {
      const Combine combine;
      for (size_t i = 0; i < n; ++i) o[i] = combine(a[i], b[i]);
    });
  }
};

}  // namespace prism::nodes

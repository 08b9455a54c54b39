#pragma once
// The ops that are one ImageBufAlgo call (blur, median, fixnan, premultiply, crop, reformat,
// transform): they hand the demanded channels to the OpenImageIO module (core/oiio.h) and take
// its result back as an Image with the result's windows. OpenImageIO works per set of channels,
// so only what is demanded is converted and filtered.
#include "core/graph/op.h"
#include "core/oiio.h"

#include <string>
#include <vector>

namespace prism::nodes {

oiio::Window windowOf(const Box& box);
Box boxOf(const oiio::Window& window);

// Runs `algorithm` on `channels` of `in` (names in `in`), `alpha` indexing them for premult.
// The result has those channels under the same names, the module's windows, and `in`'s camera
// and attributes. Errors name the node (through ctx); counters add to ctx.counters.
Image runAlgorithm(graph::ComputeContext& ctx, oiio::Algorithm algorithm, const Image& in,
                   const std::vector<std::string>& channels, int alpha = -1);

// OpenImageIO's 2D filter names, as prism offers them: "default" (the operation's own choice)
// first. Kept here as a list, not asked of the module, so validating a graph loads no
// OpenImageIO; a test checks it against the module's list.
const std::vector<std::string>& filterChoices();
inline std::string filterName(const std::string& choice) { return choice == "default" ? std::string() : choice; }

// Base of the ops whose output has the input's size and channels and whose channel c depends
// on channel c of the input alone (blur, median, fixnan): asked for some channels, they need
// just those.
class ChannelwiseOp : public graph::Op {
 public:
  graph::Layout layout(graph::NodeContext& ctx, const std::vector<graph::Layout>& in) override;
  // A filter `reach` rows tall each side, in bands: its rows and that margin. OpenImageIO takes a
  // tap outside the data window from the display window's edge (WrapClamp clamps to the full
  // window), so where the data window runs past the frame's top or bottom (an overscan render) a
  // band's taps can need that edge row, far from the band: such an input is filtered whole.
  std::optional<int> filterRows(int reach) const;
  std::vector<graph::ChannelSet> needs(const graph::ChannelSet& demanded,
                                       const std::vector<graph::Layout>& in) const override;
  Image compute(graph::ComputeContext& ctx, const std::vector<Image>& in, const graph::ChannelSet& demanded) override;

 protected:
  virtual oiio::Algorithm algorithm() const = 0;
  graph::Layout layout_;
  std::vector<std::string> channels_;  // the input's, in layout order
};

// The demanded channels of `layout`, in layout order.
std::vector<std::string> inLayoutOrder(const std::vector<std::string>& layout, const graph::ChannelSet& demanded);

// A size parameter: one number for both axes or [width, height], each within [min, max] and,
// with `integers`, whole. Fails through ctx naming the parameter.
std::pair<double, double> sizeParam(graph::NodeContext& ctx, const std::string& param, bool integers, double min,
                                    double max);

}  // namespace prism::nodes

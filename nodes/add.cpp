// add: the sum of any number of inputs, channel by channel. Summed left to right in float, the
// order the inputs are listed, so a rebuilt beauty is reproducible to the bit.
#include "nodes/nodes.h"
#include "nodes/pixel_op.h"

namespace prism::nodes {

namespace {

class Add : public PixelOp {
 public:
  graph::Layout layout(graph::NodeContext& ctx, const std::vector<graph::Layout>& in) override {
    return firstInputLayout(ctx, in);
  }
  graph::PixelPlan plan(const std::vector<graph::Layout>& in, const std::vector<std::string>& out) const override {
    ChannelSources sources = channelSources(in, out);
    graph::PixelPlan p;
    p.reads = std::move(sources.reads);
    p.kernel = [at = std::move(sources.at)](const float* const* src, float* const* o, size_t n) {
      for (size_t c = 0; c < at.size(); ++c) {
        const float* a = src[at[c][0]];
        for (size_t i = 0; i < n; ++i) o[c][i] = a[i];
        for (size_t j = 1; j < at[c].size(); ++j) {
          if (at[c][j] < 0) continue;  // that input lacks the channel: it adds nothing
          const float* b = src[at[c][j]];
          for (size_t i = 0; i < n; ++i) o[c][i] += b[i];
        }
      }
    };
    return p;
  }
};

}  // namespace

graph::OpSpec addOp() {
  return {"add", "the sum of its inputs, channel by channel",
          {{"inputs", graph::InputArity::Many, "images of one frame, summed in the listed order; a channel the first has and another lacks counts that one as 0"}},
          {},
          [] { return std::make_unique<Add>(); }};
}

}  // namespace prism::nodes

// multiply: plain A·B, channel by channel (a pass times its colour pass, as Cycles rebuilds).
#include "nodes/nodes.h"
#include "nodes/pixel_op.h"

namespace prism::nodes {

namespace {

struct MultiplyValues {
  float operator()(float a, float b) const { return a * b; }
};

}  // namespace

graph::OpSpec multiplyOp() {
  return {"multiply", "A * B, channel by channel",
          {{"a", graph::InputArity::One, "first factor"},
           {"b", graph::InputArity::One, "second factor; same frame as a, whose channels b lacks pass through"}},
          {},
          [] { return std::make_unique<BinaryPixelOp<MultiplyValues>>(); }};
}

}  // namespace prism::nodes

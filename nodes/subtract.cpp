// subtract: A - B, channel by channel.
#include "nodes/nodes.h"
#include "nodes/pixel_op.h"

namespace prism::nodes {

namespace {

struct SubtractValues {
  float operator()(float a, float b) const { return a - b; }
};

}  // namespace

graph::OpSpec subtractOp() {
  return {"subtract", "A - B, channel by channel",
          {{"a", graph::InputArity::One, "the image to subtract from"},
           {"b", graph::InputArity::One, "the image subtracted; same frame as a, whose channels b lacks pass through"}},
          {},
          [] { return std::make_unique<BinaryPixelOp<SubtractValues>>(); }};
}

}  // namespace prism::nodes

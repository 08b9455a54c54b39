// divide: A / B, channel by channel, and 0 where B is 0. Dividing a pass by its colour pass (to
// recover lighting from Cycles' DiffDir / DiffCol, say) meets B = 0 on every pixel with no such
// surface; 0 there is the value that multiplies back correctly, where Inf or NaN would poison
// every later node.
#include "nodes/nodes.h"
#include "nodes/pixel_op.h"

namespace prism::nodes {

namespace {

struct DivideValues {
  float operator()(float a, float b) const { return b == 0.0f ? 0.0f : a / b; }
};

}  // namespace

graph::OpSpec divideOp() {
  return {"divide", "A / B, channel by channel; 0 where B is 0 (safe division)",
          {{"a", graph::InputArity::One, "numerator"},
           {"b", graph::InputArity::One, "denominator; same frame as a, whose channels b lacks pass through"}},
          {},
          [] { return std::make_unique<BinaryPixelOp<DivideValues>>(); }};
}

}  // namespace prism::nodes

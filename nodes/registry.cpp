#include "nodes/nodes.h"

namespace prism::nodes {

const graph::OpRegistry& builtinOps() {
  static const graph::OpRegistry registry = [] {
    graph::OpRegistry r;
    for (auto make : {readOp, writeOp, renderOp, constantOp, shuffleOp, addOp, subtractOp, multiplyOp, divideOp,
                      mixOp, overOp, gradeOp, clampOp, colorspaceOp, relightOp, fresnelMixOp, lightMixOp, cryptomatteOp, zdefocusOp,
                      blurOp, medianOp, fixnanOp, premultiplyOp, unpremultiplyOp, expressionOp, cropOp, reformatOp,
                      transformOp, vectorblurOp})
      r.add(make());
    return r;
  }();
  return registry;
}

}  // namespace prism::nodes

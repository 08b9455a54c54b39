#pragma once
// The built-in ops of the graph engine, one file per op. Registration is an explicit list
// (registry.cpp), not static registrars, because a static library drops object files nothing
// references and their registrars with them.
#include "core/graph/op.h"

namespace prism::nodes {

// Every built-in op, in the order `prism nodes` lists them.
const graph::OpRegistry& builtinOps();

// Each node file defines one of these.
graph::OpSpec readOp();
graph::OpSpec writeOp();
graph::OpSpec renderOp();
graph::OpSpec constantOp();
graph::OpSpec shuffleOp();
graph::OpSpec addOp();
graph::OpSpec subtractOp();
graph::OpSpec multiplyOp();
graph::OpSpec divideOp();
graph::OpSpec mixOp();
graph::OpSpec overOp();
graph::OpSpec gradeOp();
graph::OpSpec clampOp();
graph::OpSpec colorspaceOp();

}  // namespace prism::nodes

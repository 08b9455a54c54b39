#pragma once
// The built-in ops of the graph engine, one file per op. Registration is an explicit list
// (registry.cpp), not static registrars, because a static library drops object files nothing
// references and their registrars with them.
#include "core/graph/op.h"

#include <string>

namespace prism::nodes {

// Every built-in op, in the order `prism nodes` lists them.
const graph::OpRegistry& builtinOps();

// Size and modification time of a file, for the hash of nodes that read it: an edited input
// must not be served from an earlier result.
std::string fileStamp(const std::string& file);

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
graph::OpSpec cryptomatteOp();
graph::OpSpec relightOp();
graph::OpSpec fresnelMixOp();
graph::OpSpec lightMixOp();
graph::OpSpec zdefocusOp();
graph::OpSpec blurOp();
graph::OpSpec medianOp();
graph::OpSpec fixnanOp();
graph::OpSpec premultiplyOp();
graph::OpSpec unpremultiplyOp();
graph::OpSpec expressionOp();
graph::OpSpec cropOp();
graph::OpSpec reformatOp();
graph::OpSpec transformOp();
graph::OpSpec vectorblurOp();

}  // namespace prism::nodes

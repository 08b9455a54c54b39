#include "nodes/nodes.h"

#include <filesystem>

namespace prism::nodes {

const graph::OpRegistry& builtinOps() {
  static const graph::OpRegistry registry = [] {
    graph::OpRegistry r;
    for (auto make : {readOp, writeOp, renderOp, constantOp, shuffleOp, addOp, subtractOp, multiplyOp, divideOp,
                      mixOp, overOp, gradeOp, clampOp, colorspaceOp, relightOp, fresnelMixOp, lightMixOp, zdefocusOp})
      r.add(make());
    return r;
  }();
  return registry;
}

std::string fileStamp(const std::string& file) {
  std::error_code ec;
  return std::to_string(std::filesystem::file_size(file, ec)) + "@" +
         std::to_string(std::filesystem::last_write_time(file, ec).time_since_epoch().count());
}

}  // namespace prism::nodes

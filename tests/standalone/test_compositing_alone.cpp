// Links prism_nodes and prism_core alone, without the renderer or Embree, and runs a graph of
// compositing ops in it. It stops building the day a compositing op starts to need the renderer:
// only the render op may (docs/architecture.md, "Libraries").
#include "core/graph/engine.h"
#include "core/graph/graph.h"
#include "core/image_io.h"
#include "nodes/nodes.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <filesystem>
#include <fstream>

namespace prism {
namespace {

// Every built-in op but render, from the same factories the full registry lists.
graph::OpRegistry compositingOps() {
  graph::OpRegistry r;
  for (auto make : {nodes::readOp, nodes::writeOp, nodes::constantOp, nodes::shuffleOp, nodes::addOp,
                    nodes::subtractOp, nodes::multiplyOp, nodes::divideOp, nodes::mixOp, nodes::overOp,
                    nodes::gradeOp, nodes::clampOp, nodes::colorspaceOp, nodes::relightOp, nodes::fresnelMixOp,
                    nodes::lightMixOp, nodes::zdefocusOp})
    r.add(make());
  return r;
}

TEST(CompositingAlone, RunsAGraphWithoutTheRenderer) {
  const std::filesystem::path dir = std::filesystem::path(::testing::TempDir()) / "prism-compositing-alone";
  std::filesystem::create_directories(dir);
  const nlohmann::json nodes = {
      {"a", {{"op", "constant"}, {"width", 8}, {"height", 4}, {"value", {0.25, 0.5, 1.0}}}},
      {"b", {{"op", "constant"}, {"width", 8}, {"height", 4}, {"value", 0.5}}},
      {"sum", {{"op", "add"}, {"inputs", {"a", "b"}}}},
      {"out", {{"op", "write"}, {"input", "sum"}, {"file", "sum.exr"}}}};
  const std::string file = (dir / "graph.json").string();
  std::ofstream(file) << nlohmann::json{{"prism_graph", 1}, {"nodes", nodes}}.dump(2);
  graph::LoadOptions lo;
  lo.outDir = (dir / "out").string();
  const graph::OpRegistry ops = compositingOps();  // the graph points into it
  graph::Graph g = graph::loadGraph(file, ops, lo);
  graph::run(g);

  const Image sum = readImage((dir / "out" / "sum.exr").string());
  ASSERT_EQ(sum.width(), 8);
  ASSERT_EQ(sum.height(), 4);
  const float expected[] = {0.75f, 1.0f, 1.5f};
  const char* names[] = {"R", "G", "B"};
  for (int c = 0; c < 3; ++c)
    for (float v : *sum.channel(names[c]).data) EXPECT_EQ(v, expected[c]) << names[c];
}

TEST(CompositingAlone, TheRenderOpIsNotAmongThem) {
  const graph::OpRegistry ops = compositingOps();
  EXPECT_EQ(ops.find("render"), nullptr);
  EXPECT_NE(ops.find("relight"), nullptr);
}

}  // namespace
}  // namespace prism

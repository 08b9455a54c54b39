// Graph input that the first hardening round left open (issue 15): --set values under the file's
// JSON rules, node names echoed whole, numbers beyond a float, and graphs long enough that
// recursive code on them ran out of stack. Each is refused with exit status 2 and a message
// naming the graph file and node, or (the long chain) runs.
#include "tests/support.h"

#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <sys/wait.h>

namespace fs = std::filesystem;
using namespace prism;
using nlohmann::json;

namespace {

constexpr int kTimeout = 60;

std::string writeGraph(const std::string& dir, const json& nodes) {
  const std::string file = dir + "/graph.json";
  test::writeText(file, json{{"prism_graph", 1}, {"nodes", nodes}}.dump());
  return file;
}

json constantToFile(const std::string& dir) {
  return {{"c", {{"op", "constant"}, {"width", 4}, {"height", 4}, {"value", 1}}},
          {"w", {{"op", "write"}, {"input", "c"}, {"file", dir + "/out/c.exr"}}}};
}

void expectRefused(const test::CommandResult& r, const std::string& dir, const std::vector<std::string>& words) {
  EXPECT_EQ(r.status, 2) << r.output;
  for (const auto& w : words) EXPECT_NE(r.output.find(w), std::string::npos) << w << " in " << r.output.substr(0, 600);
  EXPECT_EQ(r.output.find("unexpected error"), std::string::npos) << r.output.substr(0, 600);
  EXPECT_FALSE(fs::exists(dir + "/out"));
}

}  // namespace

// A --set value is JSON under the same rules as the file: nested 50k deep (the most one argument holds) it
// stack where the message printed it; a key given twice let the last win.
TEST(HardeningGraph, SetValuesAreParsedUnderTheFileRules) {
  const std::string dir = test::scratchDir(), graph = writeGraph(dir, constantToFile(dir));
  const std::string deep = std::string(50000, '[') + std::string(50000, ']');
  test::writeText(dir + "/deep.txt", deep);
  auto r = test::runPrism("run " + graph + " -q --set \"c.value=$(cat " + dir + "/deep.txt)\"", kTimeout);
  expectRefused(r, dir, {graph + ": --set 'c.value=[[[[", "expected JSON nested at most 128 levels deep"});
  EXPECT_LT(r.output.size(), graph.size() + 400) << r.output.substr(0, 600);

  auto twice = test::runPrism("run " + graph + " -q --set 'c.value={\"a\": 1, \"a\": 2}'", kTimeout);
  expectRefused(twice, dir, {graph + ": --set", "expected each key once, got \"a\" a second time"});

  // Plain words stay strings, and JSON values still apply.
  auto ok = test::runPrism("run " + graph + " -q --set c.value=[0.25] --set w.file=" + dir + "/out/d.exr", kTimeout);
  EXPECT_EQ(ok.status, 0) << ok.output;
  EXPECT_TRUE(fs::exists(dir + "/out/d.exr"));
}

// A node name is input too: a 1 MB name was echoed whole in every message about its node.
TEST(HardeningGraph, MessagesClipLongNodeNames) {
  const std::string dir = test::scratchDir();
  const std::string huge(1 << 20, 'n');
  const std::vector<json> graphs = {
      {{huge, {{"op", "constant"}, {"width", 4}, {"height", 4}, {"bogus", 1}}}},                 // unknown parameter
      {{"c", {{"op", "constant"}, {"width", 4}, {"height", 4}}}, {"w", {{"op", "write"}, {"input", huge}, {"file", "x.exr"}}}},
      {{huge, {{"op", "grade"}, {"input", huge}}}},  // a cycle through itself
  };
  for (const auto& nodes : graphs) {
    const std::string graph = writeGraph(dir, nodes);
    auto r = test::runPrism("run " + graph + " -q --out-dir " + dir + "/out", kTimeout);
    expectRefused(r, dir, {graph + ": node '"});
    EXPECT_LT(r.output.size(), graph.size() + 600) << r.output.substr(0, 600);
  }
}

// Ops compute in float: 1e39 fits a double and became inf inside them. Integers are compared
// before conversion, where 18446744073709551615 read as -1.
TEST(HardeningGraph, NumberParametersMustFitWhatTheOpComputesIn) {
  const std::string dir = test::scratchDir();
  const std::vector<std::pair<json, std::string>> cases = {
      {{{"c", {{"op", "constant"}, {"width", 4}, {"height", 4}, {"value", 1e39}}}}, "node 'c': parameter 'value'"},
      {{{"c", {{"op", "constant"}, {"width", 4}, {"height", 4}, {"value", {1, -1e39, 1}}}}}, "node 'c': parameter 'value'"},
      {{{"c", {{"op", "constant"}, {"width", 4}, {"height", 4}}}, {"g", {{"op", "grade"}, {"input", "c"}, {"gain", 1e39}}}},
       "node 'g': parameter 'gain'"},
      {{{"c", {{"op", "constant"}, {"width", 18446744073709551615ull}, {"height", 4}}}}, "node 'c': parameter 'width'"},
      {{{"c", {{"op", "constant"}, {"width", 4294967300ull}, {"height", 4}}}}, "node 'c': parameter 'width'"},
  };
  for (const auto& [nodes, where] : cases) {
    json withWrite = nodes;
    withWrite["w"] = {{"op", "write"}, {"input", "c"}, {"file", dir + "/out/c.exr"}};
    const std::string graph = writeGraph(dir, withWrite);
    auto r = test::runPrism("run " + graph + " -q", kTimeout);
    expectRefused(r, dir, {graph + ": " + where + ": expected"});
  }
}

// Ordering the graph and gathering a fused chain recursed once per node: 10k grades in a row, a
// flat and valid file, overflowed a 256 KiB stack (SIGSEGV).
TEST(HardeningGraph, LongChainsRunWithoutRecursion) {
  const std::string dir = test::scratchDir();
  json nodes = {{"c", {{"op", "constant"}, {"width", 4}, {"height", 4}, {"value", 0.5}}}};
  std::string previous = "c";
  for (int i = 0; i < 10000; ++i) {
    const std::string name = "g" + std::to_string(i);
    nodes[name] = {{"op", "grade"}, {"input", previous}};
    previous = name;
  }
  nodes["w"] = {{"op", "write"}, {"input", previous}, {"file", dir + "/out/chain.exr"}};
  const std::string graph = writeGraph(dir, nodes);
  const std::string cmd = "ulimit -s 256 && exec timeout -s KILL " + std::to_string(kTimeout) + " " PRISM_BINARY
                          " run " + graph + " -q 2>&1";
  FILE* pipe = popen(cmd.c_str(), "r");
  ASSERT_NE(pipe, nullptr);
  std::string out;
  std::array<char, 4096> buf;
  for (size_t n; (n = fread(buf.data(), 1, buf.size(), pipe)) > 0;) out.append(buf.data(), n);
  const int status = pclose(pipe);
  ASSERT_TRUE(WIFEXITED(status)) << "killed by signal " << (WIFSIGNALED(status) ? WTERMSIG(status) : 0) << ": " << out;
  EXPECT_EQ(WEXITSTATUS(status), 0) << out;
  EXPECT_TRUE(fs::exists(dir + "/out/chain.exr"));
}

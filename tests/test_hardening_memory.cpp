// Resource exhaustion (issue 15, cases 15 and 16). Renders, reads and graphs that cannot fit in
// memory are refused before the work with both figures and the file named (PRISM_MEMORY_LIMIT
// stands in for a small machine), sizes are bounded by the documented maximum, and an EXR whose
// header claims more bytes than the file holds is refused before OpenEXR allocates for it.
#include "core/exr_header.h"
#include "core/image_io.h"
#include "core/memory.h"
#include "tests/support.h"

#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfFrameBuffer.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfMultiPartOutputFile.h>
#include <OpenEXR/ImfOutputPart.h>
#include <OpenEXR/ImfPartType.h>
#include <OpenEXR/ImfPreviewImage.h>
#include <OpenEXR/ImfOutputFile.h>
#include <OpenEXR/ImfStringAttribute.h>
#include <OpenEXR/ImfStringVectorAttribute.h>
#include <OpenImageIO/imageio.h>
#include <gtest/gtest.h>

#include <cstdlib>
#include <functional>
#include <filesystem>
#include <fstream>

namespace fs = std::filesystem;
using namespace prism;
using namespace prism::test;
using nlohmann::json;

namespace {

// The prism processes the test starts inherit it.
class MemoryLimit {
 public:
  explicit MemoryLimit(const char* bytes) { setenv("PRISM_MEMORY_LIMIT", bytes, 1); }
  ~MemoryLimit() { unsetenv("PRISM_MEMORY_LIMIT"); }
};

std::string writeScene(const std::string& dir) {
  fs::copy(sourcePath("tests/data/render_tetra.obj"), dir + "/tetra.obj");
  const json scene = {
      {"prism_scene", 1},
      {"camera", {{"from", {0, 0.5, 6}}, {"to", {0, 0.5, 0}}, {"resolution", {40, 30}}}},
      {"materials", {{"m", {{"model", "lambert"}}}}},
      {"lights", {{{"type", "point"}, {"name", "key"}, {"from", {2, 3, 3}}, {"intensity", 10}}}},
      {"objects", {{{"type", "mesh"}, {"file", "tetra.obj"}, {"material", "m"}}}}};
  writeText(dir + "/scene.json", scene.dump());
  return dir + "/scene.json";
}

std::string writeGraph(const std::string& dir, const json& nodes) {
  const std::string file = dir + "/graph.json";
  writeText(file, json{{"prism_graph", 1}, {"nodes", nodes}}.dump(2));
  return file;
}

// A small valid EXR with one string attribute, `name`.
void writeSmallExr(const std::string& file, const std::string& name) {
  Image image(8, 8);
  for (const char* c : {"R", "G", "B"}) image.addChannel(c, std::vector<float>(64, 0.5f));
  image.attributes[name] = "a short value";
  writeExr(image, file);
}

// A 4x4 one-channel EXR written by OpenEXR itself, with what `extend` adds to its header.
void writeTinyExr(const std::string& file, const std::function<void(Imf::Header&)>& extend) {
  Imf::Header header(4, 4);
  header.channels().insert("R", Imf::Channel(Imf::FLOAT));
  extend(header);
  Imf::OutputFile out(file.c_str(), header);
  std::vector<float> pixels(16, 0.5f);
  Imf::FrameBuffer fb;
  fb.insert("R", Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(pixels.data()), sizeof(float), 4 * sizeof(float)));
  out.setFrameBuffer(fb);
  out.writePixels(4);
}

// An attribute is stored as its name, a zero, its type, a zero, a little-endian int32 size and the
// value. Overwrites little-endian 32-bit `words` from `offset` bytes after the type's zero (0: the
// size field, 4: the value) in every header that has the attribute.
void patchAttribute(const std::string& file, const std::string& name, const std::string& type, size_t offset,
                    const std::vector<uint32_t>& words) {
  std::string bytes = readText(file);
  const std::string key = name + std::string(1, '\0') + type + std::string(1, '\0');
  size_t at = bytes.find(key);
  ASSERT_NE(at, std::string::npos);
  for (; at != std::string::npos; at = bytes.find(key, at + 1))
    for (size_t w = 0; w < words.size(); ++w)
      for (size_t i = 0; i < 4; ++i) bytes[at + key.size() + offset + 4 * w + i] = char((words[w] >> (8 * i)) & 0xff);
  std::ofstream(file, std::ios::binary | std::ios::trunc).write(bytes.data(), std::streamsize(bytes.size()));
}

void patchAttributeSize(const std::string& file, const std::string& name, const std::string& type, uint32_t size) {
  patchAttribute(file, name, type, 0, {size});
}

}  // namespace

TEST(HardeningMemory, RenderThatDoesNotFitIsRefusedBeforeTracing) {
  const std::string dir = scratchDir(), scene = writeScene(dir);
  MemoryLimit limit("1M");
  // N alone is three planes of 1000x1000 floats, 11.4 MiB.
  auto r = runPrism("render " + scene + " -o " + dir + "/big.exr --size 1000x1000 --passes N --spp 1 -q");
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find(scene + ": this render needs 11.4 MiB of memory, but only 1.0 MiB is available "
                                  "(PRISM_MEMORY_LIMIT)"),
            std::string::npos)
      << r.output;
  EXPECT_FALSE(fs::exists(dir + "/big.exr"));
  // The preview's R G B, float and 8-bit, count too.
  auto p = runPrism("render " + scene + " -o " + dir + "/big.exr --size 300x300 --passes beauty --spp 1 -q "
                    "--preview " + dir + "/big.png");
  EXPECT_EQ(p.status, 2) << p.output;
  EXPECT_NE(p.output.find("this render needs 2.7 MiB"), std::string::npos) << p.output;
  // What fits renders.
  auto small = runPrism("render " + scene + " -o " + dir + "/small.exr --spp 1 -q");
  EXPECT_EQ(small.status, 0) << small.output;
}

TEST(HardeningMemory, RenderNodeThatDoesNotFitIsRefusedBeforeTheGraphRuns) {
  const std::string dir = scratchDir(), scene = writeScene(dir);
  MemoryLimit limit("1M");
  const std::string graph =
      writeGraph(dir, {{"r", {{"op", "render"}, {"scene", scene}, {"width", 1000}, {"height", 1000}, {"spp", 1}}},
                       {"w", {{"op", "write"}, {"input", "r.N"}, {"file", dir + "/out/n.exr"}}}});
  auto r = runPrism("run " + graph + " -q");
  EXPECT_EQ(r.status, 2) << r.output;
  // The render's N, 1000 x 1000 x 3 floats; the write streams it in bands, sharing its buffers.
  EXPECT_NE(r.output.find(graph + ": running the graph (at its peak, while node 'r' computes) needs 11.4 MiB of "
                                  "memory, but only 1.0 MiB is available (PRISM_MEMORY_LIMIT)"),
            std::string::npos)
      << r.output;
  EXPECT_FALSE(fs::exists(dir + "/out"));
}

TEST(HardeningMemory, GraphPeakCountsTheResultsAliveAtOnce) {
  const std::string dir = scratchDir();
  // Two 512x512 RGB constants (3 MiB each) added, then transformed, which needs whole frames, so
  // everything runs whole: while the add computes, both inputs and the sum are alive, 9 MiB; once
  // it ran, the inputs go, and the transform holds the sum and its own result, 6 MiB. The write
  // streams the transform's result in bands, sharing its buffers.
  const json nodes = {{"a", {{"op", "constant"}, {"width", 512}, {"height", 512}, {"value", 1}}},
                      {"b", {{"op", "constant"}, {"width", 512}, {"height", 512}, {"value", 2}}},
                      {"s", {{"op", "add"}, {"inputs", {"a", "b"}}}},
                      {"t", {{"op", "transform"}, {"input", "s"}, {"translate", 1}}},
                      {"w", {{"op", "write"}, {"input", "t"}, {"file", dir + "/out/s.exr"}}}};
  const std::string graph = writeGraph(dir, nodes);
  {
    MemoryLimit limit("8M");
    auto r = runPrism("run " + graph + " -q");
    EXPECT_EQ(r.status, 2) << r.output;
    EXPECT_NE(r.output.find(graph + ": running the graph (at its peak, while node 's' computes) needs 9.0 MiB of "
                                    "memory, but only 8.0 MiB is available"),
              std::string::npos)
        << r.output;
    EXPECT_FALSE(fs::exists(dir + "/out"));
  }
  MemoryLimit limit("9M");
  auto ok = runPrism("run " + graph + " -q");
  EXPECT_EQ(ok.status, 0) << ok.output;
}

TEST(HardeningMemory, GraphInBandsHoldsItsBandsAndRefusesABandThatDoesNotFit) {
  const std::string dir = scratchDir();
  // The same sum streamed to its file: in bands of 64 rows each constant and the sum hold 64 x 512
  // x 3 floats, 384 KiB, 3.4 MiB for three bands in flight (one decoded, one computed, one
  // written), where the whole frames took 9 MiB; the write reads the sum's band in place.
  const json nodes = {{"a", {{"op", "constant"}, {"width", 512}, {"height", 512}, {"value", 1}}},
                      {"b", {{"op", "constant"}, {"width", 512}, {"height", 512}, {"value", 2}}},
                      {"s", {{"op", "add"}, {"inputs", {"a", "b"}}}},
                      {"w", {{"op", "write"}, {"input", "s"}, {"file", dir + "/out/s.exr"}}}};
  const std::string graph = writeGraph(dir, nodes);
  MemoryLimit limit("4M");
  // One band of the whole frame is the three frames, and it is the only band in flight.
  auto whole = runPrism("run " + graph + " -q --band-rows 512");
  EXPECT_EQ(whole.status, 2) << whole.output;
  EXPECT_NE(whole.output.find(graph + ": running the graph in bands of 512 rows (1 band in flight, the most for node 'a', beside 0 bytes "
                                      "of whole-frame results) needs 9.0 MiB of memory, but only 4.0 MiB is available"),
            std::string::npos)
      << whole.output;
  EXPECT_FALSE(fs::exists(dir + "/out"));
  auto zero = runPrism("run " + graph + " -q --band-rows 0");
  EXPECT_EQ(zero.status, 2) << zero.output;
  EXPECT_NE(zero.output.find("--band-rows: expected a band of at least 1 row, got 0"), std::string::npos)
      << zero.output;
  auto banded = runPrism("run " + graph + " -q --band-rows 64");
  ASSERT_EQ(banded.status, 0) << banded.output;
  const Image sum = readExr(dir + "/out/s.exr");
  ASSERT_EQ(sum.pixelCount(), size_t(512 * 512));
  for (const char* c : {"R", "G", "B"})
    for (float v : *sum.channel(c).data) ASSERT_EQ(v, 3.0f) << c;
}

TEST(HardeningMemory, ReadThatDoesNotFitIsRefusedNamingTheFile) {
  const std::string dir = scratchDir(), file = dir + "/wide.exr";
  Image image(1024, 512);
  for (const char* c : {"R", "G", "B", "A"}) image.addChannel(c, std::vector<float>(image.pixelCount(), 0.25f));
  writeExr(image, file);
  MemoryLimit limit("1M");
  auto info = runPrism("info " + file);
  EXPECT_EQ(info.status, 2) << info.output;
  EXPECT_NE(info.output.find(file + ": decoding 4 channels of 1024x512 needs 8.0 MiB of memory, but only 1.0 MiB is "
                                    "available (PRISM_MEMORY_LIMIT)"),
            std::string::npos)
      << info.output;
}

// Apart from the EXR case: loading OpenImageIO takes a second of its own.
TEST(HardeningMemory, ReadOfOtherFormatsCountsTheInterleavedDecode) {
  const std::string dir = scratchDir();
  // A PNG is decoded interleaved and then split into planes: twice its channels.
  MemoryLimit limit("1M");
  {
    const std::vector<uint8_t> pixels(size_t(1024) * 512 * 3, 64);
    auto out = OIIO::ImageOutput::create(dir + "/wide.png");
    ASSERT_TRUE(out);
    ASSERT_TRUE(out->open(dir + "/wide.png", OIIO::ImageSpec(1024, 512, 3, OIIO::TypeDesc::UINT8)));
    ASSERT_TRUE(out->write_image(OIIO::TypeDesc::UINT8, pixels.data()));
    ASSERT_TRUE(out->close());
  }
  auto png = runPrism("info " + dir + "/wide.png");
  EXPECT_EQ(png.status, 2) << png.output;
  EXPECT_NE(png.output.find(dir + "/wide.png: decoding 3 channels of 1024x512 needs 12.0 MiB"), std::string::npos)
      << png.output;
}

TEST(HardeningMemory, SizesAreBoundedByTheResolutionMaximum) {
  const std::string dir = scratchDir(), scene = writeScene(dir);
  // Thin, so that without the bound they would render (and pass) in a moment.
  auto r = runPrism("render " + scene + " -o " + dir + "/wide.exr --size 40000x2 --passes N --spp 1 -q");
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("--size: expected WIDTHxHEIGHT, positive integers of at most 32768, got \"40000x2\""),
            std::string::npos)
      << r.output;
  EXPECT_FALSE(fs::exists(dir + "/wide.exr"));
  auto huge = runPrism("render " + scene + " -o " + dir + "/wide.exr --size 100000x100000 -q");
  EXPECT_EQ(huge.status, 2) << huge.output;
  EXPECT_NE(huge.output.find("at most 32768"), std::string::npos) << huge.output;
  for (const json& node : {json{{"op", "constant"}, {"width", 40000}, {"height", 2}},
                           json{{"op", "render"}, {"scene", scene}, {"width", 40000}, {"height", 2}}}) {
    const std::string graph =
        writeGraph(dir, {{"n", node}, {"w", {{"op", "write"}, {"input", "n"}, {"file", dir + "/out/n.exr"}}}});
    auto g = runPrism("run " + graph + " -q");
    EXPECT_EQ(g.status, 2) << g.output;
    EXPECT_NE(g.output.find("32768"), std::string::npos) << g.output;
    EXPECT_FALSE(fs::exists(dir + "/out"));
  }
}

TEST(HardeningMemory, ExrAttributeClaimingMoreThanTheFileIsRefused) {
  const std::string dir = scratchDir(), file = dir + "/claim.exr";
  writeSmallExr(file, "prism:note");
  ASSERT_LT(fs::file_size(file), 4096u);
  patchAttributeSize(file, "prism:note", "string", 0x7fffffffu);
  const std::string message = file + ": damaged EXR header: attribute 'prism:note' (string) claims 2147483647 bytes";
  auto info = runPrism("info " + file);
  EXPECT_EQ(info.status, 2) << info.output;
  EXPECT_NE(info.output.find(message), std::string::npos) << info.output;
  // A graph's read opens the header when the graph is validated.
  const std::string graph =
      writeGraph(dir, {{"r", {{"op", "read"}, {"file", file}}},
                       {"w", {{"op", "write"}, {"input", "r"}, {"file", dir + "/out/r.exr"}}}});
  auto run = runPrism("run " + graph + " -q");
  EXPECT_EQ(run.status, 2) << run.output;
  EXPECT_NE(run.output.find(message), std::string::npos) << run.output;
  // Under another name it goes to OpenImageIO, which reads it through OpenEXR all the same.
  fs::copy(file, dir + "/claim.png");
  auto png = runPrism("info " + dir + "/claim.png");
  EXPECT_EQ(png.status, 2) << png.output;
  EXPECT_NE(png.output.find(dir + "/claim.png: cannot read image: damaged EXR header: attribute 'prism:note'"),
            std::string::npos)
      << png.output;
  // A negative size too.
  patchAttributeSize(file, "prism:note", "string", 0x80000000u);
  auto negative = runPrism("info " + file);
  EXPECT_EQ(negative.status, 2) << negative.output;
  EXPECT_NE(negative.output.find("attribute 'prism:note' (string) claims -2147483648 bytes"), std::string::npos)
      << negative.output;
  // And the in-process reads.
  EXPECT_THROW(readImageHeader(file), std::exception);
  EXPECT_THROW(readExr(file), std::exception);
}

TEST(HardeningMemory, ExrTextureClaimingMoreThanTheFileIsRefused) {
  const std::string dir = scratchDir(), scene = writeScene(dir), texture = dir + "/tex.exr";
  writeSmallExr(texture, "prism:note");
  patchAttributeSize(texture, "prism:note", "string", 0x7fffffffu);
  json s = json::parse(readText(scene));
  s["materials"]["m"]["texture"] = "tex.exr";
  writeText(scene, s.dump());
  auto r = runPrism("render " + scene + " -o " + dir + "/out.exr -q");
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("cannot read texture " + texture +
                          ": damaged EXR header: attribute 'prism:note' (string) claims 2147483647 bytes"),
            std::string::npos)
      << r.output;
}

TEST(HardeningMemory, ExrAttributeCheckWalksEveryPartOfAMultiPartFile) {
  const std::string dir = scratchDir(), file = dir + "/parts.exr";
  {
    std::vector<Imf::Header> headers(2, Imf::Header(4, 4));
    for (int i = 0; i < 2; ++i) {
      headers[size_t(i)].setName(i == 0 ? "first" : "second");
      headers[size_t(i)].setType(Imf::SCANLINEIMAGE);
      headers[size_t(i)].channels().insert("R", Imf::Channel(Imf::FLOAT));
    }
    headers[1].insert("second_only", Imf::StringAttribute("in the second header"));
    Imf::MultiPartOutputFile out(file.c_str(), headers.data(), 2);
    std::vector<float> pixels(16, 1.0f);
    for (int i = 0; i < 2; ++i) {
      Imf::OutputPart part(out, i);
      Imf::FrameBuffer fb;
      fb.insert("R", Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(pixels.data()), sizeof(float), 4 * sizeof(float)));
      part.setFrameBuffer(fb);
      part.writePixels(4);
    }
  }
  auto fine = runPrism("info " + file);
  ASSERT_EQ(fine.status, 0) << fine.output;
  patchAttributeSize(file, "second_only", "string", 0x7fffffffu);
  auto r = runPrism("info " + file);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find(file + ": damaged EXR header: attribute 'second_only' (string) claims 2147483647 bytes"),
            std::string::npos)
      << r.output;
}

// The offset table after the headers holds 8 bytes per chunk, and the data window sets how many
// chunks there are. OpenEXR 3.1 reads it as it goes and stops at the file's end ("Early end of
// file"); the check names the cause before any OpenEXR reads it, whatever its version does.
TEST(HardeningMemory, ExrDataWindowBeyondTheFileIsRefused) {
  const std::string dir = scratchDir(), file = dir + "/window.exr";
  writeSmallExr(file, "prism:note");
  auto fine = runPrism("info " + file);
  ASSERT_EQ(fine.status, 0) << fine.output;
  patchAttribute(file, "dataWindow", "box2i", 4, {0, 0, 40000, 40000});  // xMin yMin xMax yMax
  auto r = runPrism("info " + file);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find(file + ": damaged EXR header: its data windows need "), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("not enough even for their offset table"), std::string::npos) << r.output;
}

// A container or a Slurm job is killed at its cgroup's limit, however much the machine has free.
TEST(HardeningMemory, CgroupLimitsBindBelowTheMachine) {
  const std::string dir = scratchDir();
  const auto write = [](const std::string& file, const std::string& text) {
    fs::create_directories(fs::path(file).parent_path());
    writeText(file, text);
  };
  // v2: the tightest of the job's cgroup and its ancestors.
  write(dir + "/v2/self", "0::/slurm/job_7/step_0\n");
  write(dir + "/v2/root/slurm/memory.max", "max\n");
  write(dir + "/v2/root/slurm/job_7/memory.max", "1073741824\n");
  write(dir + "/v2/root/slurm/job_7/memory.current", "268435456\n");
  write(dir + "/v2/root/slurm/job_7/step_0/memory.max", "max\n");
  EXPECT_EQ(cgroupHeadroom(dir + "/v2/self", dir + "/v2/root"), 805306368u);
  // v1, the memory controller among others, and usage over the limit leaves nothing.
  write(dir + "/v1/self", "5:cpu,cpuacct:/x\n4:cpuset,memory:/docker/abc\n0::/\n");
  write(dir + "/v1/root/memory/docker/abc/memory.limit_in_bytes", "536870912\n");
  write(dir + "/v1/root/memory/docker/abc/memory.usage_in_bytes", "600000000\n");
  EXPECT_EQ(cgroupHeadroom(dir + "/v1/self", dir + "/v1/root"), 0u);
  // No limit anywhere (a container that sees only its own root).
  write(dir + "/none/self", "4:memory:/process_api/d56\n0::/\n");
  write(dir + "/none/root/memory/memory.limit_in_bytes", "9223372036854771712\n");
  write(dir + "/none/root/memory/memory.usage_in_bytes", "3555328\n");
  EXPECT_EQ(cgroupHeadroom(dir + "/none/self", dir + "/none/root"), 9223372036854771712u - 3555328u);
  EXPECT_EQ(cgroupHeadroom(dir + "/missing", dir + "/none/root"), UINT64_MAX);
}

// Found by the 10-minute EXR fuzz run: OpenEXR reads a channel list to its empty name, not to its
// size, so a list whose terminator sits after its declared size made OpenEXR read the following
// bytes as attributes the size walk had skipped, one of them a string claiming ~2 GB: 1.8 KB took
// 9 s and 1.9 GB before failing. Now the walk checks the list's structure against its size.
TEST(HardeningMemory, ExrChannelListThatDisagreesWithItsSizeIsRefused) {
  const std::string dir = scratchDir();
  for (const char* name : {"oom", "slow", "timeout"}) {
    const std::string file = dir + "/" + name + ".exr";
    fs::copy(sourcePath(std::string("tests/data/regressions/exr/chlist-shorter-than-its-size-") + name + ".exr"), file);
    auto r = runPrism("info " + file, 60);
    EXPECT_EQ(r.status, 2) << r.output;
    EXPECT_NE(r.output.find(file + ": damaged EXR header: attribute 'channels' (chlist) holds a channel list"),
              std::string::npos)
        << r.output;
  }
  // A well-formed channel list still reads.
  const std::string fine = dir + "/fine.exr";
  writeSmallExr(fine, "prism:note");
  auto ok = runPrism("info " + fine);
  EXPECT_EQ(ok.status, 0) << ok.output;
}

// OpenEXR reads a preview as width x height x 4 bytes whatever its size field says.
TEST(HardeningMemory, ExrPreviewThatDisagreesWithItsSizeIsRefused) {
  const std::string dir = scratchDir(), file = dir + "/preview.exr";
  writeTinyExr(file, [](Imf::Header& header) { header.setPreviewImage(Imf::PreviewImage(2, 2)); });
  auto fine = runPrism("info " + file);
  ASSERT_EQ(fine.status, 0) << fine.output;
  // The preview's width field (after its name, type and size) claims 60000 pixels a row.
  patchAttribute(file, "preview", "preview", 4, {60000});
  auto r = runPrism("info " + file, 60);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find(file + ": damaged EXR header: attribute 'preview' (preview) claims 60000x2 pixels"),
            std::string::npos)
      << r.output;
}

// Found by the second 10-minute EXR fuzz run: 1-2 KB files whose data windows claim gigabytes of
// pixels (22 GB in one, which took 89 s and 22 GB of memory to fail). No codec expands a chunk
// more than its format allows, so the file's size bounds its pixels before anything is allocated.
TEST(HardeningMemory, ExrPixelsBeyondWhatTheFileCanHoldAreRefused) {
  const std::string dir = scratchDir(), file = dir + "/wide.exr";
  writeSmallExr(file, "prism:note");
  // 10^6 x 8 pixels fit one zip chunk, so the offset table is no longer what gives it away: three
  // float channels are 96 MB, which the file's few hundred bytes cannot hold at zlib's 1032:1.
  patchAttribute(file, "dataWindow", "box2i", 4, {0, 0, 999999, 7});
  auto r = runPrism("info " + file);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find(file + ": damaged EXR header: its data windows and channels hold 96000000 bytes of pixels"),
            std::string::npos)
      << r.output;
  for (const char* name : {"22gb", "3gb", "2gb", "timeout"}) {
    const std::string found = dir + "/" + name + ".exr";
    fs::copy(sourcePath(std::string("tests/data/regressions/exr/pixels-beyond-the-file-") + name + ".exr"), found);
    // Some of them also give an attribute twice, which the walk finds first; either way they are
    // refused by the header check, before OpenEXR allocates.
    auto f = runPrism("info " + found, 60);
    EXPECT_EQ(f.status, 2) << f.output;
    EXPECT_NE(f.output.find(found + ": damaged EXR header: "), std::string::npos) << f.output;
  }
}

// The other side of that bound: the most compressible image there is, a constant one, in every
// codec and wide enough that each chunk compresses as far as the codec goes, is not refused.
TEST(HardeningMemory, ExrConstantImagesInEveryCompressionStillRead) {
  const std::string dir = scratchDir();
  for (const char* compression : {"none", "rle", "zips", "zip", "piz", "pxr24", "b44", "b44a", "dwaa", "dwab"})
    for (const OIIO::TypeDesc type : {OIIO::TypeDesc::HALF, OIIO::TypeDesc::FLOAT}) {
      const std::string file = dir + "/" + compression + "-" + type.c_str() + ".exr";
      OIIO::ImageSpec spec(4096, 256, 4, type);
      spec.attribute("compression", compression);
      auto out = OIIO::ImageOutput::create(file);
      ASSERT_TRUE(out && out->open(file, spec)) << file;
      std::vector<float> pixels(size_t(4096) * 256 * 4, 0.25f);
      ASSERT_TRUE(out->write_image(OIIO::TypeDesc::FLOAT, pixels.data())) << file;
      out->close();
      EXPECT_EQ(exrHeaderProblem(file), "") << file << ": " << fs::file_size(file) << " bytes";
    }
  // The furthest-packed of them, read whole.
  const Image dwab = readExr(dir + "/dwab-float.exr");
  ASSERT_EQ(dwab.width(), 4096);
  EXPECT_FLOAT_EQ((*dwab.channel("A").data)[4096 * 256 - 1], 0.25f);
}

// OpenEXR's C++ library reads a box, a compression or an int by its own layout, whatever the
// size field says, and then reads what follows as further attributes: a 1.9 KB file whose
// compression claimed 513 bytes took 10 s and 2 GB to fail that way, and one whose display window
// claimed 1 byte 7 s and 1.8 GB.
TEST(HardeningMemory, ExrFixedSizeAttributeOfAnotherSizeIsRefused) {
  const std::string dir = scratchDir();
  const std::pair<const char*, const char*> found[] = {
      {"compression-of-513-bytes", "attribute 'compression' (compression) has a size of 513 bytes, but a compression is 1"},
      {"box2i-of-1-byte", "attribute 'displayWindow' (box2i) has a size of 1 bytes, but a box2i is 16"}};
  for (const auto& [name, message] : found) {
    const std::string file = dir + "/" + name + ".exr";
    fs::copy(sourcePath(std::string("tests/data/regressions/exr/") + name + ".exr"), file);
    auto r = runPrism("info " + file, 60);
    EXPECT_EQ(r.status, 2) << r.output;
    EXPECT_NE(r.output.find(file + ": damaged EXR header: " + message), std::string::npos) << r.output;
  }
  const std::string file = dir + "/ratio.exr";
  writeSmallExr(file, "prism:note");
  patchAttributeSize(file, "pixelAspectRatio", "float", 2);
  auto r = runPrism("info " + file);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("attribute 'pixelAspectRatio' (float) has a size of 2 bytes, but a float is 4"),
            std::string::npos)
      << r.output;
}

// A string vector is read as length-prefixed strings, each allocated at the length it claims.
TEST(HardeningMemory, ExrStringVectorClaimingMoreThanItsSizeIsRefused) {
  const std::string dir = scratchDir(), file = dir + "/strings.exr";
  writeTinyExr(file, [](Imf::Header& header) { header.insert("views", Imf::StringVectorAttribute({"left", "right"})); });
  auto fine = runPrism("info " + file);
  ASSERT_EQ(fine.status, 0) << fine.output;
  patchAttribute(file, "views", "stringvector", 4, {0x7fffffffu});  // the first string's length
  auto r = runPrism("info " + file, 60);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find(file + ": damaged EXR header: attribute 'views' (stringvector) holds a string of 2147483647 bytes"),
            std::string::npos)
      << r.output;
}

// Found by the EXR fuzz run after the libdeflate reader landed: a header giving dataWindow twice.
// OpenEXR's C++ library keeps the last (4 pixels wide), OpenEXRCore the first (67 million): Core
// then decoded a 7 GB chunk (29 s), and had the decode succeeded it would have written its rows
// past planes sized for 4 pixels. A name given twice is refused before either library reads it.
TEST(HardeningMemory, ExrAttributeGivenTwiceIsRefused) {
  const std::string dir = scratchDir(), file = dir + "/twice.exr";
  fs::copy(sourcePath("tests/data/regressions/exr/data-window-twice.exr"), file);
  auto r = runPrism("info " + file, 60);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find(file + ": damaged EXR header: attribute 'dataWindow' appears twice in the header of part 0"),
            std::string::npos)
      << r.output;
  // The same through the graph's read node, which is what a pipeline runs.
  writeText(dir + "/graph.json", json{{"prism_graph", 1},
                                      {"nodes",
                                       {{"in", {{"op", "read"}, {"file", file}}},
                                        {"out", {{"op", "write"}, {"input", "in"}, {"file", "copy.exr"}}}}}}
                                     .dump());
  auto g = runPrism("run " + dir + "/graph.json --out-dir " + dir + "/out", 60);
  EXPECT_EQ(g.status, 2) << g.output;
  EXPECT_NE(g.output.find("appears twice"), std::string::npos) << g.output;
  EXPECT_FALSE(fs::exists(dir + "/out/copy.exr"));
}

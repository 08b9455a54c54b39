// Bad input files and unsafe outputs (issue 15). Each case is refused before any work with a
// message naming the file (or the graph node and parameter), exit 2, nothing written and earlier
// outputs intact; `prism diff` compares NaN and Inf by a stated rule.
#include "core/image_io.h"
#include "core/output_path.h"
#include "tests/support.h"

#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfFrameBuffer.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfOutputFile.h>
#include <OpenImageIO/imageio.h>
#include <gtest/gtest.h>

#include <signal.h>
#include <spawn.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cctype>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <thread>

extern char** environ;

namespace fs = std::filesystem;
using namespace prism;
using namespace prism::test;
using nlohmann::json;

namespace {

// The machine's name as temporaries carry it (core/output_path.cpp): '.' and the like become '_'.
std::string thisHost() {
  char name[256] = {};
  if (gethostname(name, sizeof name - 1) != 0) return "host";
  std::string host = name;
  for (char& c : host)
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '-' && c != '_') c = '_';
  return host;
}

// A scene of one textured plane filling the frame and a mesh.
json texturedScene(const std::string& texture) {
  return {{"prism_scene", 1},
          {"camera", {{"from", {0, 0.5, 6}}, {"to", {0, 0.5, 0}}, {"resolution", {40, 30}}}},
          {"materials", {{"m", {{"model", "lambert"}}}, {"tex", {{"model", "lambert"}, {"texture", texture}}}}},
          {"lights", {{{"type", "point"}, {"name", "key"}, {"from", {2, 3, 3}}, {"intensity", 10}}}},
          {"objects",
           {{{"type", "mesh"}, {"file", "tetra.obj"}, {"material", "m"}, {"transform", {{"translate", {-1.5, 0, 0}}}}},
            {{"type", "plane"}, {"size", 2}, {"material", "tex"}, {"transform", {{"rotate", {90, 0, 0}}}}}}}};
}

// A noise texture (incompressible, so 60% of the file holds only part of the pixels).
void writeNoiseTexture(const std::string& file, OIIO::TypeDesc type) {
  const int w = 64, h = 64;
  std::vector<float> px(size_t(w) * h * 3);
  uint32_t s = 12345;
  for (auto& v : px) {
    s = s * 1664525u + 1013904223u;
    v = float(s >> 8) / float(1 << 24);
  }
  auto out = OIIO::ImageOutput::create(file);
  ASSERT_TRUE(out);
  ASSERT_TRUE(out->open(file, OIIO::ImageSpec(w, h, 3, type)));
  ASSERT_TRUE(out->write_image(OIIO::TypeDesc::FLOAT, px.data()));
  ASSERT_TRUE(out->close());
}

void truncateTo(const std::string& file, double fraction) {
  const std::string bytes = readText(file);
  std::ofstream(file, std::ios::binary | std::ios::trunc).write(bytes.data(), std::streamsize(bytes.size() * fraction));
}

std::string sceneDir(const std::string& dir, const std::string& texture) {
  fs::copy(sourcePath("tests/data/render_tetra.obj"), dir + "/tetra.obj");
  writeText(dir + "/scene.json", texturedScene(texture).dump());
  return dir + "/scene.json";
}

std::string writeGraph(const std::string& dir, const json& nodes) {
  const std::string file = dir + "/bad.json";
  writeText(file, json{{"prism_graph", 1}, {"nodes", nodes}}.dump(2));
  return file;
}

// Every output the graph names goes under out/, which a refused graph must not create; `early` is
// a valid write that a graph refused late (while running) would already have written.
CommandResult runGraph(const std::string& dir, json nodes, const std::string& outDir = "") {
  nodes["early"] = {{"op", "write"}, {"input", "early_src"}, {"file", "early.exr"}};
  nodes["early_src"] = {{"op", "constant"}, {"width", 4}, {"height", 4}};
  return runPrism("run " + writeGraph(dir, nodes) + " --out-dir " + (outDir.empty() ? dir + "/out" : outDir) + " -q");
}

void writeExrWithLayers(const std::string& file, const std::vector<std::string>& layers) {
  const int w = 2, h = 2;
  static std::vector<float> px(size_t(w) * h, 0.5f);
  Imf::Header header(w, h);
  Imf::FrameBuffer fb;
  for (const auto& l : layers)
    for (const char* c : {".R", ".G", ".B"}) {
      header.channels().insert(l + c, Imf::Channel(Imf::FLOAT));
      fb.insert(l + c, Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(px.data()), sizeof(float), sizeof(float) * w));
    }
  Imf::OutputFile out(file.c_str(), header);
  out.setFrameBuffer(fb);
  out.writePixels(h);
}

Image smallImage(float value) {
  Image img(4, 2);
  img.addChannel("R", std::vector<float>(8, value));
  return img;
}

bool contains(const CommandResult& r, const std::string& s) { return r.output.find(s) != std::string::npos; }

// Whether a render ran (its last progress line, or the summary, is in the output).
bool rendered(const CommandResult& r) { return contains(r, "render 100%") || contains(r, "rays/s"); }

pid_t deadPid() {
  const pid_t pid = fork();
  if (pid == 0) _exit(0);
  waitpid(pid, nullptr, 0);
  return pid;
}

}  // namespace

// Case 5: OpenImageIO's texture system reads a truncated file lazily and renders whatever its
// buffers held, exit 0. Every texture is decoded in full once before anything renders.
TEST(HardeningFiles, TruncatedTexturesAreAnErrorNamingTheFile) {
  const std::string root = scratchDir();
  for (const char* ext : {"png", "exr"}) {
    SCOPED_TRACE(ext);
    const std::string dir = root + "/" + ext;
    fs::create_directories(dir);
    const std::string tex = dir + "/tex." + ext;
    writeNoiseTexture(tex, std::string(ext) == "png" ? OIIO::TypeDesc::UINT8 : OIIO::TypeDesc::HALF);
    const std::string scene = sceneDir(dir, "tex." + std::string(ext));
    // Whole, it renders.
    auto good = runPrism("render " + scene + " -o " + dir + "/good.exr -q");
    ASSERT_EQ(good.status, 0) << good.output;
    truncateTo(tex, 0.6);
    auto r = runPrism("render " + scene + " -o " + dir + "/out.exr -q");
    EXPECT_EQ(r.status, 2) << r.output;
    EXPECT_TRUE(contains(r, tex + ": cannot read texture")) << r.output;
    EXPECT_FALSE(fs::exists(dir + "/out.exr"));
    // A graph finds it while it is validated, before its first write.
    auto g = runGraph(dir, {{"r", {{"op", "render"}, {"scene", scene}}},
                            {"w", {{"op", "write"}, {"input", "r"}, {"file", "r.exr"}}}});
    EXPECT_EQ(g.status, 2) << g.output;
    EXPECT_TRUE(contains(g, "bad.json: node 'r': parameter 'scene': " + tex + ": cannot read texture")) << g.output;
    EXPECT_FALSE(fs::exists(dir + "/out")) << g.output;
  }
}

// Case 9: NaN equals NaN and +Inf equals +Inf; any other non-finite pair fails the tolerance, and
// a PSNR is infinite only for equal images.
TEST(HardeningFiles, DiffComparesNonFiniteValues) {
  const std::string dir = scratchDir();
  std::vector<float> v = {1, NAN, INFINITY, -INFINITY, 2, 3, 4, 5};
  Image a(4, 2);
  a.addChannel("R", v);
  a.addChannel("G", std::vector<float>(8, 1.0f));
  writeExr(a, dir + "/nan.exr");
  auto same = runPrism("diff " + dir + "/nan.exr " + dir + "/nan.exr --max-abs 0");
  EXPECT_EQ(same.status, 0) << same.output;
  EXPECT_TRUE(contains(same, "3 pixels non-finite in both, 0 where only one is")) << same.output;
  EXPECT_FALSE(contains(same, "over tolerance")) << same.output;

  // NaN against a number, +Inf against -Inf: two mismatched pixels, over any tolerance.
  std::vector<float> w = v;
  w[1] = 1.0f;
  w[2] = -INFINITY;
  Image b(4, 2);
  b.addChannel("R", w);
  b.addChannel("G", std::vector<float>(8, 1.0f));
  writeExr(b, dir + "/other.exr");
  auto diff = runPrism("diff " + dir + "/nan.exr " + dir + "/other.exr --max-abs 1e9");
  EXPECT_EQ(diff.status, 1) << diff.output;
  EXPECT_TRUE(contains(diff, "1 pixels non-finite in both, 2 where only one is")) << diff.output;
  EXPECT_FALSE(contains(diff, "inf\n")) << diff.output;

  // Finite images that differ against a black reference: no PSNR, never an infinite one.
  writeExr(smallImage(0.0f), dir + "/black.exr");
  writeExr(smallImage(0.5f), dir + "/grey.exr");
  auto black = runPrism("diff " + dir + "/black.exr " + dir + "/grey.exr");
  EXPECT_EQ(black.status, 0) << black.output;
  EXPECT_FALSE(contains(black, "inf")) << black.output;
}

// Case 10: a layer name is image data; with separate: true it must not pick the folder.
TEST(HardeningFiles, SeparateWriteRefusesLayerNamesThatAreNotAFileName) {
  const std::string dir = scratchDir();
  fs::create_directories(dir + "/a/b");
  const std::string outDir = dir + "/a/b/out";
  for (const std::string& layer : {std::string("../../ESCAPED"), dir + "/abs/ABS", std::string("..")}) {
    SCOPED_TRACE(layer);
    const std::string src = dir + "/layers.exr";
    writeExrWithLayers(src, {"good", layer});
    auto r = runGraph(dir, {{"src", {{"op", "read"}, {"file", src}}},
                            {"w", {{"op", "write"}, {"input", "src"}, {"file", "{layer}.exr"}, {"separate", true}}}},
                      outDir);
    EXPECT_EQ(r.status, 2) << r.output;
    EXPECT_TRUE(contains(r, "bad.json: node 'w': parameter 'file': layer " + json(layer).dump())) << r.output;
    EXPECT_FALSE(fs::exists(outDir)) << r.output;
    EXPECT_FALSE(fs::exists(dir + "/a/ESCAPED.exr"));
    EXPECT_FALSE(fs::exists(dir + "/abs"));
    EXPECT_FALSE(fs::exists(dir + "/a/b/....exr"));
  }
  // Dots inside a name are fine: it stays one file in the folder.
  writeExrWithLayers(dir + "/dots.exr", {"cycles.ViewLayer.DiffDir"});
  auto ok = runGraph(dir, {{"src", {{"op", "read"}, {"file", dir + "/dots.exr"}}},
                           {"w", {{"op", "write"}, {"input", "src"}, {"file", "{layer}.exr"}, {"separate", true}}}},
                     outDir);
  EXPECT_EQ(ok.status, 0) << ok.output;
  EXPECT_TRUE(fs::is_regular_file(outDir + "/cycles.ViewLayer.DiffDir.exr"));
}

// Case 11: the OBJ and texture files a scene reads are its inputs too.
TEST(HardeningFiles, OutputsNeverReplaceAFileTheSceneReads) {
  const std::string dir = scratchDir();
  writeNoiseTexture(dir + "/tex.png", OIIO::TypeDesc::UINT8);
  const std::string scene = sceneDir(dir, "tex.png");
  const std::string texture = readText(dir + "/tex.png"), mesh = readText(dir + "/tetra.obj");
  auto preview = runPrism("render " + scene + " -o " + dir + "/out.exr --preview " + dir + "/tex.png -q");
  EXPECT_EQ(preview.status, 2) << preview.output;
  EXPECT_TRUE(contains(preview, dir + "/tex.png: refusing to overwrite a file the scene reads")) << preview.output;
  EXPECT_FALSE(fs::exists(dir + "/out.exr"));
  // Through a link, too.
  fs::create_symlink(dir + "/tetra.obj", dir + "/mesh.png");
  auto obj = runPrism("render " + scene + " -o " + dir + "/out.exr --preview " + dir + "/mesh.png -q");
  EXPECT_EQ(obj.status, 2) << obj.output;
  EXPECT_TRUE(contains(obj, "refusing to overwrite a file the scene reads")) << obj.output;

  auto g = runGraph(dir, {{"r", {{"op", "render"}, {"scene", scene}}},
                          {"w", {{"op", "write"}, {"input", "r"}, {"file", dir + "/tex.png"}}}});
  EXPECT_EQ(g.status, 2) << g.output;
  EXPECT_TRUE(contains(g, "bad.json: node 'w': parameter 'file': " + dir + "/tex.png is an input of node 'r'"))
      << g.output;
  EXPECT_FALSE(fs::exists(dir + "/out"));
  EXPECT_EQ(readText(dir + "/tex.png"), texture);
  EXPECT_EQ(readText(dir + "/tetra.obj"), mesh);
}

// Case 12: --preview and --output may not be one file, however it is spelled.
TEST(HardeningFiles, RenderRefusesTwoOutputsThatAreOneFile) {
  const std::string dir = scratchDir();
  fs::copy(sourcePath("tests/data/light_point.json"), dir + "/scene.json");
  auto fresh = runPrism("render " + dir + "/scene.json -o " + dir + "/a.exr --preview " + dir + "/./a.exr -q");
  EXPECT_EQ(fresh.status, 2) << fresh.output;
  EXPECT_TRUE(contains(fresh, "a.exr: --preview names the same file as --output")) << fresh.output;
  EXPECT_FALSE(fs::exists(dir + "/a.exr"));
  writeExr(smallImage(0.25f), dir + "/a.exr");
  const std::string before = readText(dir + "/a.exr");
  fs::create_symlink("a.exr", dir + "/link.exr");
  auto linked = runPrism("render " + dir + "/scene.json -o " + dir + "/a.exr --preview " + dir + "/link.exr");
  EXPECT_EQ(linked.status, 2) << linked.output;
  EXPECT_FALSE(rendered(linked)) << linked.output;
  EXPECT_EQ(readText(dir + "/a.exr"), before);
}

// Case 13: a FIFO, a device or a folder is never replaced by a file; a link to a regular file
// is written through, and stays a link.
TEST(HardeningFiles, OnlyRegularFilesAreReplaced) {
  const std::string dir = scratchDir();
  fs::copy(sourcePath("tests/data/light_point.json"), dir + "/scene.json");
  ASSERT_EQ(mkfifo((dir + "/fifo.exr").c_str(), 0644), 0);
  fs::create_symlink(dir + "/fifo.exr", dir + "/to_fifo.exr");
  fs::create_symlink("/dev/null", dir + "/to_null.exr");
  fs::create_directory(dir + "/folder.exr");
  for (const char* name : {"fifo.exr", "to_fifo.exr", "to_null.exr", "folder.exr"}) {
    SCOPED_TRACE(name);
    const std::string out = dir + "/" + name;
    const auto type = fs::symlink_status(out).type();
    auto r = runPrism("render " + dir + "/scene.json -o " + out + " --spp 1");
    EXPECT_EQ(r.status, 2) << r.output;
    EXPECT_TRUE(contains(r, out + ": is a")) << r.output;
    EXPECT_FALSE(rendered(r)) << r.output;
    EXPECT_EQ(fs::symlink_status(out).type(), type);
    auto g = runGraph(dir, {{"w", {{"op", "write"}, {"input", "early_src"}, {"file", out}}}});
    EXPECT_EQ(g.status, 2) << g.output;
    EXPECT_TRUE(contains(g, "bad.json: node 'w': parameter 'file': " + out + ": is a")) << g.output;
    EXPECT_FALSE(fs::exists(dir + "/out"));
    EXPECT_EQ(fs::symlink_status(out).type(), type);
  }
  EXPECT_TRUE(fs::is_character_file("/dev/null"));

  writeExr(smallImage(0.25f), dir + "/real.exr");
  fs::create_symlink("real.exr", dir + "/link.exr");
  auto r = runPrism("render " + dir + "/scene.json -o " + dir + "/link.exr --spp 1 -q");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_TRUE(fs::is_symlink(dir + "/link.exr"));
  EXPECT_TRUE(readExr(dir + "/real.exr").hasLayer("N"));
  fs::create_symlink("missing/nothing.exr", dir + "/dangling.exr");
  auto d = runPrism("render " + dir + "/scene.json -o " + dir + "/dangling.exr --spp 1");
  EXPECT_EQ(d.status, 2) << d.output;
  EXPECT_TRUE(contains(d, "dangling.exr: is a symbolic link to a missing file")) << d.output;
  EXPECT_FALSE(fs::exists(dir + "/missing"));
}

// Case 14: temporaries start with a dot and carry the writer's pid; a later write to the same
// output removes those of dead processes and leaves those of live ones.
TEST(HardeningFiles, StaleTemporariesOfDeadWritersAreRemoved) {
  const std::string dir = scratchDir();
  const std::string host = thisHost();
  const auto temporary = [&](const std::string& name, const std::string& writer, long pid) {
    return dir + "/." + name + ".prism-tmp-" + writer + std::to_string(pid) + ".exr";
  };
  EXPECT_EQ(temporaryPathFor(dir + "/k.exr"), temporary("k.exr", host + "-", getpid()));
  fs::copy(sourcePath("tests/data/light_point.json"), dir + "/scene.json");
  const std::string dead = temporary("k.exr", host + "-", deadPid());
  const std::string live = temporary("k.exr", host + "-", getpid());
  const std::string other = temporary("j.exr", host + "-", deadPid());
  // A farm node's: its pid means nothing here, so it is never taken for dead.
  const std::string elsewhere = temporary("k.exr", "other-node-", deadPid());
  // Written before hosts were named: this machine's.
  const std::string legacy = temporary("k.exr", "", deadPid());
  for (const auto& f : {dead, live, other, elsewhere, legacy}) writeText(f, "partial");
  auto r = runPrism("render " + dir + "/scene.json -o " + dir + "/k.exr --spp 1 -q");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_FALSE(fs::exists(dead));
  EXPECT_FALSE(fs::exists(legacy));
  EXPECT_TRUE(fs::exists(live));
  EXPECT_TRUE(fs::exists(elsewhere));
  EXPECT_TRUE(fs::exists(other));  // another output's: its next write removes it
  // A graph's write cleans up the same way.
  writeText(dead, "partial");
  auto g = runPrism("run " + writeGraph(dir, {{"c", {{"op", "constant"}, {"width", 4}, {"height", 4}}},
                                              {"w", {{"op", "write"}, {"input", "c"}, {"file", dir + "/k.exr"}}}}) +
                    " -q");
  ASSERT_EQ(g.status, 0) << g.output;
  EXPECT_FALSE(fs::exists(dead));
  EXPECT_TRUE(fs::exists(live));
}

// Case 14, for real: kill -9 while the EXR is being written, then write again.
TEST(HardeningFiles, KilledWriteLeavesOnlyADotTemporaryTheNextRunRemoves) {
  const std::string dir = scratchDir();
  fs::copy(sourcePath("tests/data/light_point.json"), dir + "/scene.json");
  const std::string out = dir + "/k.exr", scene = dir + "/scene.json";
  std::vector<std::string> args = {PRISM_BINARY, "render", scene, "-o", out, "--passes", "N,P",
                                   "--size", "1500x1500", "--compression", "zip", "-q"};
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  pid_t pid;
  ASSERT_EQ(posix_spawn(&pid, PRISM_BINARY, nullptr, nullptr, argv.data(), environ), 0);
  // The first file to appear beside the scene is what the write is writing.
  std::string temporary;
  bool exited = false;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  while (temporary.empty() && !exited && std::chrono::steady_clock::now() < deadline) {
    for (auto& e : fs::directory_iterator(dir))
      if (e.path() != scene) temporary = e.path().string();
    exited = waitpid(pid, nullptr, WNOHANG) == pid;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  if (!exited) {
    kill(pid, SIGKILL);
    waitpid(pid, nullptr, 0);
  }
  ASSERT_FALSE(temporary.empty()) << "never saw the file being written";
  EXPECT_FALSE(fs::exists(out));
  EXPECT_EQ(fs::path(temporary).filename().string(), ".k.exr.prism-tmp-" + thisHost() + "-" + std::to_string(pid) + ".exr");
  ASSERT_TRUE(fs::exists(temporary));
  auto r = runPrism("render " + scene + " -o " + out + " --spp 1 -q");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_FALSE(fs::exists(temporary));
  size_t entries = 0;
  for (auto& e : fs::directory_iterator(dir)) entries += e.path() != scene;
  EXPECT_EQ(entries, 1u);
}

// Case 18: an output that cannot be written is found before the render, naming the file.
TEST(HardeningFiles, UnwritableOutputsAreFoundBeforeRendering) {
  const std::string dir = scratchDir();
  fs::copy(sourcePath("tests/data/light_point.json"), dir + "/scene.json");
  writeText(dir + "/file.txt", "not a folder");
  writeExr(smallImage(0.25f), dir + "/earlier.exr");
  const std::string earlier = readText(dir + "/earlier.exr");
  const std::string scene = dir + "/scene.json";

  auto folder = runPrism("render " + scene + " -o " + dir + "/file.txt/x.exr");
  EXPECT_EQ(folder.status, 2) << folder.output;
  EXPECT_TRUE(contains(folder, dir + "/file.txt/x.exr: " + dir + "/file.txt is not a directory")) << folder.output;
  EXPECT_FALSE(rendered(folder)) << folder.output;

  auto preview = runPrism("render " + scene + " -o " + dir + "/earlier.exr --preview " + dir + "/file.txt/x.png");
  EXPECT_EQ(preview.status, 2) << preview.output;
  EXPECT_TRUE(contains(preview, dir + "/file.txt/x.png: ")) << preview.output;
  EXPECT_FALSE(rendered(preview)) << preview.output;

  auto compression = runPrism("render " + scene + " -o " + dir + "/earlier.exr --compression bogus");
  EXPECT_EQ(compression.status, 2) << compression.output;
  EXPECT_TRUE(contains(compression, dir + "/earlier.exr: unknown EXR compression 'bogus'")) << compression.output;
  EXPECT_FALSE(rendered(compression)) << compression.output;
  EXPECT_EQ(readText(dir + "/earlier.exr"), earlier);

  auto g = runGraph(dir, {{"w", {{"op", "write"}, {"input", "early_src"}, {"file", dir + "/file.txt/x.exr"}}}});
  EXPECT_EQ(g.status, 2) << g.output;
  EXPECT_TRUE(contains(g, "bad.json: node 'w': parameter 'file': " + dir + "/file.txt/x.exr: " + dir +
                              "/file.txt is not a directory"))
      << g.output;
  EXPECT_FALSE(fs::exists(dir + "/out"));

  // Root writes in read-only folders, so this part needs an ordinary user.
  if (geteuid() != 0) {
    fs::create_directory(dir + "/ro");
    fs::permissions(dir + "/ro", fs::perms::owner_read | fs::perms::owner_exec);
    auto ro = runPrism("render " + scene + " -o " + dir + "/ro/x.exr");
    EXPECT_EQ(ro.status, 2) << ro.output;
    EXPECT_TRUE(contains(ro, dir + "/ro/x.exr: cannot write in folder " + dir + "/ro")) << ro.output;
    EXPECT_FALSE(rendered(ro)) << ro.output;
    fs::permissions(dir + "/ro", fs::perms::owner_all);
  }
}

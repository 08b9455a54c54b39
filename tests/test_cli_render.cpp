// `prism render`, `info` and `diff` from the command line, and every bad-input path of a scene:
// the message names the file and the JSON path, the exit is non-zero, nothing is written and an
// existing output is untouched.
#include "core/image_io.h"
#include "tests/support.h"

#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfInputFile.h>
#include <OpenEXR/ImfStandardAttributes.h>
#include <OpenImageIO/imageio.h>
#include <gtest/gtest.h>

#include <filesystem>

namespace fs = std::filesystem;
using namespace prism;
using nlohmann::json;

namespace {

json goodScene() {
  return {{"prism_scene", 1},
          {"camera", {{"from", {0, 1, 5}}, {"to", {0, 0.5, 0}}, {"resolution", {40, 30}}}},
          {"materials", {{"m", {{"model", "plastic"}}}}},
          {"lights", {{{"type", "point"}, {"name", "key"}, {"from", {2, 3, 3}}, {"intensity", 10}}}},
          {"objects", {{{"type", "sphere"}, {"center", {0, 0.5, 0}}, {"radius", 0.5}, {"material", "m"}},
                       {{"type", "plane"}, {"material", "m"}}}}};
}

struct BadCase {
  const char* name;
  std::function<void(json&)> edit;  // null: the file is not JSON
  const char* path;                  // the JSON path the message must name
  const char* words;                 // and what it must say
};

}  // namespace

TEST(CliRender, WritesPassesPreviewAndSummary) {
  std::string dir = test::scratchDir();
  test::writeText(dir + "/scene.json", goodScene().dump());
  auto r = test::runPrism("render " + dir + "/scene.json -o " + dir + "/out.exr --spp 4 --preview " + dir +
                          "/out.png --size 64x48");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("render 100%"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("rays/s"), std::string::npos);
  Image img = readExr(dir + "/out.exr");
  EXPECT_EQ(img.width(), 64);
  EXPECT_TRUE(img.hasLayer("diffuse_key"));
  auto png = OIIO::ImageInput::open(dir + "/out.png");
  ASSERT_TRUE(png);
  EXPECT_EQ(png->spec().width, 64);
  // OpenEXR's standard camera attributes are in the header for other tools to read.
  Imf::InputFile in((dir + "/out.exr").c_str());
  EXPECT_TRUE(Imf::hasWorldToCamera(in.header()));
  EXPECT_TRUE(Imf::hasWorldToNDC(in.header()));
  // No temporary file is left beside the outputs.
  int files = 0;
  for (auto& e : fs::directory_iterator(dir)) files += e.is_regular_file();
  EXPECT_EQ(files, 3);
}

TEST(CliRender, PassesOptionLimitsTheLayersWritten) {
  std::string dir = test::scratchDir();
  test::writeText(dir + "/scene.json", goodScene().dump());
  auto r = test::runPrism("render " + dir + "/scene.json -o " + dir + "/np.exr --passes N,P -q");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find(" 0 shadow + 0 reflection + 0 indirect rays, 0 shader calls"), std::string::npos)
      << r.output;
  Image img = readExr(dir + "/np.exr");
  EXPECT_EQ(img.layerNames(), (std::vector<std::string>{"N", "P"}));
}

TEST(CliRender, InfoReportsLayersCameraAndNonFiniteValues) {
  std::string dir = test::scratchDir();
  Image img(4, 2);
  std::vector<float> v(8, 1.0f);
  v[3] = NAN;
  v[5] = INFINITY;
  img.addChannel("diffuse.R", v);
  img.addChannel("diffuse.G", std::vector<float>(8, 0.5f));
  writeExr(img, dir + "/bad.exr");
  auto r = test::runPrism("info " + dir + "/bad.exr");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("diffuse"), std::string::npos);
  EXPECT_NE(r.output.find("nonfinite=2"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("camera: none"), std::string::npos);
}

TEST(CliRender, DiffExitsOneOverTolerance) {
  std::string dir = test::scratchDir();
  Image a(4, 4), b(4, 4);
  a.addChannel("R", std::vector<float>(16, 1.0f));
  std::vector<float> off(16, 1.0f);
  off[7] = 1.25f;
  b.addChannel("R", off);
  writeExr(a, dir + "/a.exr");
  writeExr(b, dir + "/b.exr");
  auto same = test::runPrism("diff " + dir + "/a.exr " + dir + "/a.exr --max-abs 0");
  EXPECT_EQ(same.status, 0) << same.output;
  auto over = test::runPrism("diff " + dir + "/a.exr " + dir + "/b.exr --max-abs 0.1");
  EXPECT_EQ(over.status, 1) << over.output;
  EXPECT_NE(over.output.find("0.25"), std::string::npos) << over.output;
  auto under = test::runPrism("diff " + dir + "/a.exr " + dir + "/b.exr --max-abs 0.3");
  EXPECT_EQ(under.status, 0) << under.output;
}

TEST(CliRender, MeshesAndTexturesLoad) {
  std::string dir = test::scratchDir();
  // A 2x2 sRGB texture: its decoded colours must reach the albedo pass.
  {
    auto out = OIIO::ImageOutput::create(dir + "/tex.png");
    OIIO::ImageSpec spec(2, 2, 3, OIIO::TypeDesc::UINT8);
    const unsigned char px[12] = {255, 0, 0, 255, 0, 0, 255, 0, 0, 255, 0, 0};
    ASSERT_TRUE(out->open(dir + "/tex.png", spec));
    ASSERT_TRUE(out->write_image(OIIO::TypeDesc::UINT8, px));
    out->close();
  }
  fs::copy(test::sourcePath("tests/data/render_tetra.obj"), dir + "/tetra.obj");
  json scene = goodScene();
  scene["materials"]["tex"] = {{"model", "lambert"}, {"texture", "tex.png"}, {"Cs", {0.5, 1, 1}}};
  scene["objects"] = {{{"type", "mesh"}, {"file", "tetra.obj"}, {"material", "m"}, {"transform", {{"translate", {-1.5, 0, 0}}}}},
                      {{"type", "plane"}, {"size", 2}, {"material", "tex"}, {"transform", {{"rotate", {90, 0, 0}}}}}};
  scene["camera"]["from"] = {0, 0.5, 6};
  test::writeText(dir + "/scene.json", scene.dump());
  auto r = test::runPrism("render " + dir + "/scene.json -o " + dir + "/out.exr -q");
  ASSERT_EQ(r.status, 0) << r.output;
  Image img = readExr(dir + "/out.exr");
  // The centre of the frame sees the textured plane: red texel x Cs (0.5, 1, 1).
  EXPECT_NEAR(test::at(img, "albedo.R", 20, 15), 0.5f, 1e-3f);
  EXPECT_NEAR(test::at(img, "albedo.G", 20, 15), 0.0f, 1e-3f);
  // The tetrahedron is visible left of centre.
  float coverage = 0;
  for (int y = 0; y < 30; ++y)
    for (int x = 0; x < 12; ++x) coverage += test::at(img, "A", x, y);
  EXPECT_GT(coverage, 10);
}

// Texels 0 and 255 decode to 0 and 1 under any gamma; mid-grey ones tell the sRGB curve
// (exponent 2.4 after the linear toe) from a plain 2.2 power, which is off by up to 0.03 here.
TEST(CliRender, EightBitTexturesDecodeThroughTheSrgbCurve) {
  std::string dir = test::scratchDir();
  // Uniform, so the texture filter has nothing to blend: every lookup is the one texel.
  {
    auto out = OIIO::ImageOutput::create(dir + "/grey.png");
    OIIO::ImageSpec spec(2, 2, 3, OIIO::TypeDesc::UINT8);
    unsigned char px[12];
    for (int i = 0; i < 4; ++i) px[3 * i] = 128, px[3 * i + 1] = 64, px[3 * i + 2] = 10;
    ASSERT_TRUE(out->open(dir + "/grey.png", spec));
    ASSERT_TRUE(out->write_image(OIIO::TypeDesc::UINT8, px));
    out->close();
  }
  json scene = goodScene();
  scene["materials"]["tex"] = {{"model", "lambert"}, {"texture", "grey.png"}, {"Cs", {1, 1, 1}}};
  scene["objects"] = {{{"type", "plane"}, {"size", 4}, {"material", "tex"}, {"transform", {{"rotate", {90, 0, 0}}}}}};
  scene["camera"]["from"] = {0, 0.5, 6};
  test::writeText(dir + "/scene.json", scene.dump());
  auto r = test::runPrism("render " + dir + "/scene.json -o " + dir + "/out.exr -q");
  ASSERT_EQ(r.status, 0) << r.output;
  Image img = readExr(dir + "/out.exr");
  // ((c/255 + 0.055) / 1.055)^2.4 for 128 and 64; 10/255 is on the linear toe, c/255/12.92.
  EXPECT_NEAR(test::at(img, "albedo.R", 20, 15), 0.2158605f, 2e-5f);
  EXPECT_NEAR(test::at(img, "albedo.G", 20, 15), 0.0512695f, 2e-5f);
  EXPECT_NEAR(test::at(img, "albedo.B", 20, 15), 0.0030353f, 2e-6f);
}

TEST(CliRender, BadScenesNameFileAndJsonPathAndWriteNothing) {
  const std::vector<BadCase> cases = {
      {"not-json", nullptr, "not valid JSON", "line"},
      {"unknown-model", [](json& s) { s["materials"]["m"]["model"] = "velvet"; }, "$.materials.m.model", "velvet"},
      {"missing-field", [](json& s) { s["camera"].erase("from"); }, "$.camera.from", "missing"},
      {"negative-radius", [](json& s) { s["objects"][0]["radius"] = -1; }, "$.objects[0].radius", "positive"},
      {"missing-obj", [](json& s) { s["objects"][1] = {{"type", "mesh"}, {"file", "nope.obj"}, {"material", "m"}}; },
       "$.objects[1].file", "nope.obj"},
      {"missing-texture", [](json& s) { s["materials"]["m"]["texture"] = "nope.png"; }, "$.materials.m.texture", "nope.png"},
      {"zero-resolution", [](json& s) { s["camera"]["resolution"] = {0, 30}; }, "$.camera.resolution", "positive"},
      {"unknown-field", [](json& s) { s["objects"][0]["radious"] = 1; }, "$.objects[0].radious", "unknown"},
      {"unknown-material", [](json& s) { s["objects"][0]["material"] = "gold"; }, "$.objects[0].material", "gold"},
      {"bad-version", [](json& s) { s["prism_scene"] = 7; }, "$.prism_scene", "version"},
      {"bad-light", [](json& s) { s["lights"][0]["type"] = "area"; }, "$.lights[0].type", "area"},
      {"wrong-type", [](json& s) { s["lights"][0]["intensity"] = "bright"; }, "$.lights[0].intensity", "number"},
  };
  std::string dir = test::scratchDir();
  const std::string existing = dir + "/existing.exr";
  Image previous(2, 2);
  previous.addChannel("R", std::vector<float>(4, 0.25f));
  writeExr(previous, existing);
  const auto before = test::readText(existing);
  for (const auto& c : cases) {
    const std::string file = dir + "/" + c.name + ".json";
    if (c.edit) {
      json s = goodScene();
      c.edit(s);
      test::writeText(file, s.dump(2));
    } else {
      test::writeText(file, "{\"prism_scene\": 1, \"camera\": {\n  \"from\": [0, 1, 5],,\n}");
    }
    for (const std::string& out : {dir + "/" + c.name + ".exr", existing}) {
      auto r = test::runPrism("render " + file + " -o " + out + " -q");
      EXPECT_EQ(r.status, 2) << c.name << ": " << r.output;
      EXPECT_NE(r.output.find(file), std::string::npos) << c.name << ": " << r.output;
      EXPECT_NE(r.output.find(c.path), std::string::npos) << c.name << ": " << r.output;
      EXPECT_NE(r.output.find(c.words), std::string::npos) << c.name << ": " << r.output;
    }
    EXPECT_FALSE(fs::exists(dir + "/" + c.name + ".exr")) << c.name;
  }
  EXPECT_EQ(test::readText(existing), before);
  // Nothing but the scenes and the untouched earlier output is in the folder: no temporaries.
  for (auto& e : fs::directory_iterator(dir))
    EXPECT_TRUE(e.path().extension() == ".json" || e.path() == existing) << e.path();
}

TEST(CliRender, RefusesToOverwriteItsInput) {
  std::string dir = test::scratchDir();
  test::writeText(dir + "/scene.json", goodScene().dump());
  const auto before = test::readText(dir + "/scene.json");
  auto r = test::runPrism("render " + dir + "/scene.json -o " + dir + "/scene.json -q");
  EXPECT_EQ(r.status, 2);
  EXPECT_EQ(test::readText(dir + "/scene.json"), before);
}

TEST(CliRender, PreviewGoesThroughTheOcioDisplayAndOcioEnvOverridesIt) {
  std::string dir = test::scratchDir();
  // A frame of background only, linear 0.2 everywhere.
  json scene = goodScene();
  scene["background"] = 0.2;
  scene["objects"] = {{{"type", "sphere"}, {"center", {0, 0, 50}}, {"radius", 0.1}, {"material", "m"}}};
  test::writeText(dir + "/scene.json", scene.dump());
  auto readFirstPixel = [](const std::string& file) {
    auto in = OIIO::ImageInput::open(file);
    std::vector<unsigned char> px(size_t(in->spec().width) * in->spec().height * 3);
    in->read_image(0, 0, 0, 3, OIIO::TypeDesc::UINT8, px.data());
    return int(px[0]);
  };
  auto r = test::runPrism("render " + dir + "/scene.json -o " + dir + "/a.exr --preview " + dir + "/srgb.png -q");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NEAR(readFirstPixel(dir + "/srgb.png"), 124, 1);  // sRGB encoding of 0.2
  // A config whose default view is the raw one: the preview then holds the linear value.
  std::string config = test::readText(test::sourcePath("data/ocio/config.ocio"));
  const std::string views = "active_views: [Standard, Raw]";
  config.replace(config.find(views), views.size(), "active_views: [Raw, Standard]");
  test::writeText(dir + "/raw.ocio", config);
  setenv("OCIO", (dir + "/raw.ocio").c_str(), 1);
  r = test::runPrism("render " + dir + "/scene.json -o " + dir + "/b.exr --preview " + dir + "/raw.png -q");
  unsetenv("OCIO");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NEAR(readFirstPixel(dir + "/raw.png"), 51, 1);  // 0.2 * 255
}

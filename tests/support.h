#pragma once
// Helpers shared by the tests: scratch folders, running the prism binary, comparing layers.
#include "core/image.h"

#include <nlohmann/json.hpp>

#include <functional>
#include <string>
#include <vector>

namespace prism::test {

// A fresh, empty folder under the test binary's folder, named after the running test.
std::string scratchDir();
std::string sourcePath(const std::string& relative);

struct CommandResult {
  int status;          // the exit status
  std::string output;  // stdout and stderr together
};
// Runs the prism binary with `args` (shell-quoted by the caller where needed). With a timeout a
// run that would never end (reading /dev/zero) is killed, and its status is then not 2.
CommandResult runPrism(const std::string& args, int timeoutSeconds = 0);

void writeText(const std::string& file, const std::string& text);
std::string readText(const std::string& file);

// Largest |a - b| over the channels of one layer, and the largest |a| (the frame's peak).
struct LayerError {
  double maxAbs = 0;
  double peak = 0;
  double relative() const { return peak > 0 ? maxAbs / peak : maxAbs; }
};
LayerError compareLayers(const Image& a, const std::string& layerA, const Image& b, const std::string& layerB);

// The message of the prism::Error that `f` throws, or "(no error)" where it throws none.
std::string errorOf(const std::function<void()>& f);

// The value of channel `name` at pixel (x, y).
float at(const Image& image, const std::string& name, int x, int y);

// The pixels of channel `name` (throws naming it where the image lacks it).
const std::vector<float>& plane(const Image& image, const std::string& name);

// The renderer's pass identity, beauty.RGB = ambient + diffuse + specular + reflection + indirect
// + emission + background: the largest error per pixel and channel, relative to the frame's peak.
double passIdentityError(const Image& render);

// tests/data/cycles-set/camera.json: the Cycles set's camera and lights in Blender's terms.
const nlohmann::json& cyclesSetJson();

}  // namespace prism::test

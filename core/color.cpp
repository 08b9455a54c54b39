#include "core/color.h"

#include "core/error.h"

#include <OpenColorIO/OpenColorIO.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <mutex>

namespace OCIO = OCIO_NAMESPACE;

#ifndef PRISM_DATA_DIR
#define PRISM_DATA_DIR "data"
#endif

namespace prism {

namespace {

OCIO::ConstConfigRcPtr config() {
  static std::once_flag once;
  static OCIO::ConstConfigRcPtr cfg;
  static std::string failure;
  std::call_once(once, [] {
    try {
      cfg = OCIO::Config::CreateFromFile(ocioConfigPath().c_str());
    } catch (const OCIO::Exception& e) {
      failure = ocioConfigPath() + ": cannot load OpenColorIO config: " + e.what();
    }
  });
  if (!cfg) throw Error(failure);
  return cfg;
}

void applyProcessor(const OCIO::ConstProcessorRcPtr& processor, float* rgb, long width, long height) {
  OCIO::PackedImageDesc desc(rgb, width, height, 3);
  processor->getDefaultCPUProcessor()->apply(desc);
}

}  // namespace

std::string ocioConfigPath() {
  if (const char* env = std::getenv("OCIO"); env && *env) return env;
  return std::string(PRISM_DATA_DIR) + "/ocio/config.ocio";
}

void applyDisplayTransform(float* rgb, int width, int height) {
  auto cfg = config();
  try {
    const char* display = cfg->getDefaultDisplay();
    const char* view = cfg->getDefaultView(display);
    auto transform = OCIO::DisplayViewTransform::Create();
    transform->setSrc(OCIO::ROLE_SCENE_LINEAR);
    transform->setDisplay(display);
    transform->setView(view);
    applyProcessor(cfg->getProcessor(transform), rgb, width, height);
  } catch (const OCIO::Exception& e) {
    throw Error(ocioConfigPath() + ": display transform failed: " + e.what());
  }
  const size_t n = size_t(width) * size_t(height) * 3;
  for (size_t i = 0; i < n; ++i) rgb[i] = std::isnan(rgb[i]) ? 0.0f : std::fmin(1.0f, std::fmax(0.0f, rgb[i]));
}

void convertColorSpace(float* rgb, size_t pixelCount, const std::string& from, const std::string& to) {
  auto cfg = config();
  for (const std::string& name : {from, to}) {
    if (!cfg->getColorSpace(name.c_str())) {
      std::string list;
      for (int i = 0; i < cfg->getNumColorSpaces(); ++i)
        list += std::string(i ? ", " : "") + cfg->getColorSpaceNameByIndex(i);
      throw Error("colour space '" + name + "' is not in " + ocioConfigPath() + " (it has " + list + ")");
    }
  }
  try {
    applyProcessor(cfg->getProcessor(from.c_str(), to.c_str()), rgb, long(pixelCount), 1);
  } catch (const OCIO::Exception& e) {
    throw Error("colour conversion " + from + " -> " + to + " failed: " + e.what());
  }
}

}  // namespace prism

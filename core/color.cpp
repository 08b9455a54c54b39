#include "core/color.h"

#include "core/error.h"

#include <OpenColorIO/OpenColorIO.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <mutex>

#include <tbb/parallel_for.h>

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

void applyDisplayTransform(float* rgb, int width, int height) { applyDisplayTransform(rgb, width, height, {}); }

namespace {

struct DisplayProcessor {
  OCIO::ConstCPUProcessorRcPtr cpu;
  bool crosstalk = true;
};

// The config's names of one kind, for a message: "a, b, c", or "none".
template <class NameAt>
std::string namesOf(int count, NameAt nameAt) {
  std::string list;
  for (int i = 0; i < count; ++i) list += std::string(i ? ", " : "") + nameAt(i);
  return list.empty() ? "none" : list;
}

DisplayProcessor displayProcessor(const DisplayView& choice) {
  auto cfg = config();
  const char* display = choice.display.empty() ? cfg->getDefaultDisplay() : choice.display.c_str();
  bool knownDisplay = false;
  for (int i = 0; i < cfg->getNumDisplays(); ++i) knownDisplay |= choice.display.empty() || choice.display == cfg->getDisplay(i);
  if (!knownDisplay)
    throw Error("display '" + choice.display + "' is not in " + ocioConfigPath() + " (it has " +
                namesOf(cfg->getNumDisplays(), [&](int i) { return cfg->getDisplay(i); }) + ")");
  const char* view = choice.view.empty() ? cfg->getDefaultView(display) : choice.view.c_str();
  bool knownView = choice.view.empty();
  for (int i = 0; i < cfg->getNumViews(display); ++i) knownView |= choice.view == cfg->getView(display, i);
  if (!knownView)
    throw Error("view '" + choice.view + "' is not a view of display '" + display + "' in " + ocioConfigPath() +
                " (it has " + namesOf(cfg->getNumViews(display), [&](int i) { return cfg->getView(display, i); }) + ")");
  if (!choice.look.empty() && !cfg->getLook(choice.look.c_str()))
    throw Error("look '" + choice.look + "' is not in " + ocioConfigPath() + " (it has " +
                namesOf(cfg->getNumLooks(), [&](int i) { return cfg->getLookNameByIndex(i); }) + ")");
  try {
    auto transform = OCIO::DisplayViewTransform::Create();
    transform->setSrc(OCIO::ROLE_SCENE_LINEAR);
    transform->setDisplay(display);
    transform->setView(view);
    OCIO::ConstProcessorRcPtr processor;
    if (choice.look.empty()) {
      processor = cfg->getProcessor(transform);
    } else {
      auto vt = OCIO::LegacyViewingPipeline::Create();
      vt->setDisplayViewTransform(transform);
      vt->setLooksOverrideEnabled(true);
      vt->setLooksOverride(choice.look.c_str());
      processor = vt->getProcessor(cfg);
    }
    return {processor->getDefaultCPUProcessor(), processor->hasChannelCrosstalk()};
  } catch (const OCIO::Exception& e) {
    throw Error(ocioConfigPath() + ": display transform failed: " + e.what());
  }
}

}  // namespace

bool displayTransformIsPerChannel(const DisplayView& choice) { return !displayProcessor(choice).crosstalk; }

void applyDisplayTransform(float* rgb, int width, int height, const DisplayView& choice) {
  const OCIO::ConstCPUProcessorRcPtr cpu = displayProcessor(choice).cpu;
  // Row bands: the transform is per pixel, so bands give the same values as one call.
  tbb::parallel_for(tbb::blocked_range<int>(0, height, 16), [&](const tbb::blocked_range<int>& r) {
    float* band = rgb + size_t(r.begin()) * size_t(width) * 3;
    OCIO::PackedImageDesc desc(band, width, r.end() - r.begin(), 3);
    cpu->apply(desc);
    const size_t n = size_t(width) * size_t(r.end() - r.begin()) * 3;
    for (size_t i = 0; i < n; ++i) band[i] = std::isnan(band[i]) ? 0.0f : std::fmin(1.0f, std::fmax(0.0f, band[i]));
  });
}

DisplayChoices displayChoices() {
  auto cfg = config();
  DisplayChoices c;
  c.defaultDisplay = cfg->getDefaultDisplay();
  for (int i = 0; i < cfg->getNumDisplays(); ++i) {
    c.displays.push_back(cfg->getDisplay(i));
    c.views.emplace_back();
    for (int v = 0; v < cfg->getNumViews(cfg->getDisplay(i)); ++v) c.views.back().push_back(cfg->getView(cfg->getDisplay(i), v));
  }
  for (int i = 0; i < cfg->getNumLooks(); ++i) c.looks.push_back(cfg->getLookNameByIndex(i));
  return c;
}

void convertColorSpace(float* rgb, size_t pixelCount, const std::string& from, const std::string& to) {
  auto cfg = config();
  for (const std::string& name : {from, to}) {
    if (!cfg->getColorSpace(name.c_str())) {
      throw Error("colour space '" + name + "' is not in " + ocioConfigPath() + " (it has " +
                  namesOf(cfg->getNumColorSpaces(), [&](int i) { return cfg->getColorSpaceNameByIndex(i); }) + ")");
    }
  }
  try {
    applyProcessor(cfg->getProcessor(from.c_str(), to.c_str()), rgb, long(pixelCount), 1);
  } catch (const OCIO::Exception& e) {
    throw Error("colour conversion " + from + " -> " + to + " failed: " + e.what());
  }
}

}  // namespace prism

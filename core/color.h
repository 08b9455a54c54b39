#pragma once
// Colour management through OpenColorIO. prism works in scene-linear; previews go through a
// display transform. The config is $OCIO when set, else the small config the project ships
// (data/ocio/config.ocio), since OpenColorIO 2.1 on Debian 12 has no built-in configs.
#include <string>
#include <vector>

namespace prism {

// The config file in use (for messages and `prism info`).
std::string ocioConfigPath();

// In place, packed RGB floats: scene-linear -> the default display's default view, clamped to
// [0,1]; NaN becomes 0 so a preview never hides a broken pixel as white.
void applyDisplayTransform(float* rgb, int width, int height);

// A display, view and look of the config; empty fields are the default display, its default view
// and no look, which is the transform applyDisplayTransform uses for previews.
struct DisplayView {
  std::string display, view, look;
};
// The same transform as above for a chosen display/view/look (prism view), run on row bands in
// parallel; unknown names are reported with the config's list.
void applyDisplayTransform(float* rgb, int width, int height, const DisplayView& choice);

// True where each output channel depends on its own input channel alone (no matrix, no look
// that mixes channels): prism view then maps floats to 8 bits through per-channel thresholds.
bool displayTransformIsPerChannel(const DisplayView& choice);

// What the config offers: its displays, each display's views, and its looks.
struct DisplayChoices {
  std::vector<std::string> displays, looks;
  std::vector<std::vector<std::string>> views;  // per display
  std::string defaultDisplay;
};
DisplayChoices displayChoices();

// In place, packed RGB floats, between two colour spaces of the config; names are checked and a
// bad one is reported with the list of spaces the config has.
void convertColorSpace(float* rgb, size_t pixelCount, const std::string& from, const std::string& to);

}  // namespace prism

#pragma once
// Colour management through OpenColorIO. prism works in scene-linear; previews go through a
// display transform. The config is $OCIO when set, else the small config the project ships
// (data/ocio/config.ocio), since OpenColorIO 2.1 on Debian 12 has no built-in configs.
#include <string>

namespace prism {

// The config file in use (for messages and `prism info`).
std::string ocioConfigPath();

// In place, packed RGB floats: scene-linear -> the default display's default view, clamped to
// [0,1]; NaN becomes 0 so a preview never hides a broken pixel as white.
void applyDisplayTransform(float* rgb, int width, int height);

// In place, packed RGB floats, between two colour spaces of the config; names are checked and a
// bad one is reported with the list of spaces the config has.
void convertColorSpace(float* rgb, size_t pixelCount, const std::string& from, const std::string& to);

}  // namespace prism

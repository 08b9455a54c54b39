#pragma once
// The names prism gives its own EXR header attributes. The renderer writes them, image_io reads
// and writes them, and the relight nodes look them up: one spelling, so a rename cannot leave a
// reader looking for a key nobody writes.
namespace prism::header {

// Every prism attribute starts with this; image_io carries string attributes with it through a
// graph unchanged.
inline constexpr const char* kPrefix = "prism:";
// Cryptomatte's manifests (core/cryptomatte.h) travel the same way, so a graph that reads a
// Cryptomatte render and writes it keeps them, as Nuke's Write does.
inline constexpr const char* kCryptomattePrefix = "cryptomatte/";

// JSON string attributes the renderer writes beside the camera.
inline constexpr const char* kMaterials = "prism:materials";  // the scene's materials, in material-id order
inline constexpr const char* kLights = "prism:lights";        // the scene's lights as authored

// What a graph's write node wrote the file from: its node hash (op, parameters, inputs, their
// files' stamps), so `prism run --skip-existing` can tell a finished frame from a stale one.
inline constexpr const char* kGraphHash = "prism:graphHash";
// A band of a frame written by `prism render --tile I/N`: JSON {"tile", "tiles", "window" (the whole
// data window, [x0, y0, x1, y1]), "compression", "half"}, what `prism merge-tiles` needs to check
// the bands and write the frame as the whole render would. The merged frame does not carry it.
inline constexpr const char* kTile = "prism:tile";
// The frame an animated scene was rendered at.
inline constexpr const char* kFrame = "prism:frame";
// A render with ray-traced motion blur: its shutter [open, close], in frames about the frame (JSON).
inline constexpr const char* kShutter = "prism:shutter";

// The camera, beside OpenEXR's standard worldToCamera / worldToNDC (which cannot be inverted into
// the look-at form without losing the up vector the user gave).
inline constexpr const char* kCameraPosition = "prism:cameraPosition";
inline constexpr const char* kCameraTarget = "prism:cameraTarget";
inline constexpr const char* kCameraUp = "prism:cameraUp";
inline constexpr const char* kFovY = "prism:fovY";
inline constexpr const char* kNear = "prism:near";
inline constexpr const char* kFar = "prism:far";
inline constexpr const char* kFocalLength = "prism:focalLength";
inline constexpr const char* kApertureRadius = "prism:apertureRadius";
inline constexpr const char* kFocusDistance = "prism:focusDistance";

}  // namespace prism::header

#pragma once
// Blender's camera and lights in Blender's own terms, as a render from Cycles is delivered with
// them (the keys of tests/data/cycles-set/camera.json), converted to prism's camera and lights.
// docs/relight.md gives the formulas; tests/test_blender.cpp checks them against a Cycles render.
#include "core/camera.h"
#include "core/json_reader.h"
#include "core/lights.h"

namespace prism {

// A Blender camera: `camera_to_world` (4x4, rows; the camera looks down its -Z with +Y up),
// `lens_mm`, `sensor_width_mm`, `sensor_height_mm`, `sensor_fit` (AUTO, HORIZONTAL, VERTICAL),
// and optionally `location` and `rotation_euler_deg` (XYZ), which must agree with the matrix.
// The frame is `width` x `height` pixels, square. The camera's focal length is the real one,
// so an f-stop means what it means in Blender: aperture radius = lens / (2 fstop).
Camera parseBlenderCamera(JsonReader reader, int width, int height);

// A Blender light: `type` (POINT, SPOT or SUN), `location`, `direction` (or `rotation_euler_deg`,
// the light shining down its -Z), `color`, `energy` (watts; a sun's strength in W/m^2),
// `spot_size_deg`, `spot_blend`, and optionally `shadow_soft_size` (the radius, for soft shadows).
// With Cycles' calibration against the lecture's Lambert (Kd * I * cos, no 1/pi): a point or
// spot of P watts is I = P / (4 pi^2) with inverse-square falloff, a sun of strength S is a
// distant light of I = S / pi, and a spot's edge is Cycles' cos * smoothstep over its blend.
Light parseBlenderLight(JsonReader reader, const std::string& name);

}  // namespace prism

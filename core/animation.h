#pragma once
// Scene fields that change over a shot. In a scene's camera, lights, objects and materials, any
// number or array of numbers may be written as a curve:
//
//   "from": {"keys": [[1, [4, 3, 5]], [24, [-4, 3, 5]]], "interp": "linear"}
//
// Keys are [frame, value] in increasing frame order, their values all of one shape (a number, or
// arrays of one length). Before the first key the curve holds the first value, after the last the
// last. `interp` is "linear" (the default), "step" (each key's value until the next key) or
// "smooth" (a cubic through the keys: Catmull-Rom tangents from the neighbouring keys, flat at the
// first and last key, so a move eases in and out).
//
// The curves are evaluated on the JSON before the scene is parsed, so every field keeps its own
// checks (a radius curve that dips below zero is refused at the frame where it does, naming the
// field) and the rest of prism never sees a curve.
#include <nlohmann/json.hpp>

#include <string>

namespace prism {

// Whether a scene holds any curve (then it is animated and its frames matter).
bool hasCurves(const nlohmann::json& scene);

// `scene` with every curve replaced by its value at `frame`. Throws prism::Error naming `file` and
// the curve's JSON path ($.lights[0].from.keys[2]) for a malformed curve.
nlohmann::json evaluateCurves(const nlohmann::json& scene, double frame, const std::string& file);

}  // namespace prism

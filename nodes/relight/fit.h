#pragma once
// Materials fitted from the render itself (relight's `materials: "fit"`, docs/relight.md, "Materials
// fitted from the render"): the render's own lights, relit through a Principled material of each
// candidate roughness, compared per material with the render's direct diffuse and glossy light.
#include "nodes/relight.h"

#include <nlohmann/json.hpp>

#include <string>
#include <vector>

namespace prism::relight {

// The render's direct light of its own lights, per pixel: Cycles' DiffDir x DiffCol and GlossDir x
// GlossCol (prism: diffuse and specular).
struct FitTargets {
  Planes3 diffuse{}, specular{};
};

struct FittedMaterial {
  std::string name;
  size_t pixels = 0;       // the pixels the fit compared (one material alone, a unit normal)
  size_t distrusted = 0;   // and those it left out: the relight's diffuse light there is not the render's
  bool metal = false;      // no diffuse colour: a metal, its colour the glossy light's
  float roughness = 0.5f;  // Principled inputs
  float metallic = 0.0f;
  float specular = 0.5f;
  glm::vec3 baseColour{0.8f};
  // The material's direct light the fit leaves unexplained: RMS over its pixels of (relit −
  // rendered), as a fraction of the rendered light's RMS. Diffuse and glossy together, and glossy
  // alone (1 where it has none to explain).
  double residual = 0.0, glossyResidual = 0.0;
  // False where the fit leaves more than half the glossy light's energy unexplained (glossy
  // residual above 0.71), or had fewer than kFewestFitted pixels: the render's own lights show too
  // little of this material's highlights (they did not reach it, or the relight's screen-space
  // shadows do not know what hid them) to say its roughness. False too for a material not fitted
  // at all (pixels 0: every pixel distrusted, or none in the frame).
  bool constrained = true;
  // {"model": "principled", ...}: what 'materials' takes, to paste or edit.
  nlohmann::json material() const;
};

// A fit from fewer pixels than this is not said to be constrained.
inline constexpr size_t kFewestFitted = 32;

// The candidate roughnesses, Blender's 0 to 1 (below 0.018 Cycles' GGX reflects no light sample).
const std::vector<float>& fitRoughnesses();

// Fits one Principled material per index of `materialOf` (a plane over the frame: the material
// index each pixel is compared under, < 0 where it is not, such as a pixel shared by two materials).
// `base` gives the camera, pixel filter and the render's lights (Setup::lights, area lights
// expanded); its materials are ignored. `in` gives N, P, albedo (DiffCol) and depth; its id,
// coverage and ranks are ignored. At most `samplesPerMaterial` pixels of each material are shaded
// (a quarter of them its brightest glossy pixels, the rest every k-th of the others, each weighted
// by the pixels it stands for), so the fit's cost does not grow with the frame.
std::vector<FittedMaterial> fitMaterials(const Setup& base, const Inputs& in, const std::vector<float>& materialOf,
                                         const std::vector<std::string>& names, const FitTargets& targets,
                                         int threads, size_t samplesPerMaterial = 2048);

// Materials from the albedo alone, where a render has neither material ids nor Cryptomatte: the
// surface pixels' DiffCol on a grid of 1/64 per channel, each bin holding 0.2 % of them (and 16
// pixels) a cluster in the order of their size unless within 0.03 of one already taken (at most
// 64), every surface pixel then the nearest's. Cycles 3.4 writes GlossCol 1 for every Principled
// material, so it tells none apart; all metals (DiffCol 0) are one cluster (docs/relight.md).
struct Clusters {
  std::vector<float> id;  // per pixel, the cluster (-1: no surface)
  std::vector<glm::vec3> albedo;
  std::vector<size_t> pixels;
};
Clusters clusterByAlbedo(const Inputs& in);

}  // namespace prism::relight

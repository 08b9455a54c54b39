#pragma once
// The illumination models of the lecture, in one place. The renderer shades with them and the
// relight and Fresnel nodes call the very same functions, so a relight from N/P equals a direct
// render wherever the method holds.
//
// A model answers three questions about a surface point: what it emits (the constant model),
// what it reflects of the ambient light, and what it reflects toward the viewer from one light,
// split into a diffuse and a specular part (the two passes). Lights are summed by the caller, as
// RenderMan's illuminance loop does; the caller also applies the illuminance cone (lights below
// the horizon, N.L <= 0, never reach a model).
#include "core/json_reader.h"

#include <glm/vec3.hpp>

#include <cstddef>
#include <cmath>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace prism::shading {

// All vectors unit length, world space.
struct SurfacePoint {
  glm::vec3 N;              // shading normal, faced toward the viewer
  glm::vec3 V;              // toward the viewer
  glm::vec3 T{1, 0, 0};     // tangent from the surface parameterisation (anisotropic models)
  glm::vec3 Cs{1, 1, 1};    // surface colour after textures
  // The variance of the normals a pixel averaged into N (rad^2 per axis), 0 for one normal: a
  // relight from a pixel-filtered normal of length |N| < 1 sets it to (1 - |N|) / |N| (Toksvig), and
  // each specular lobe widens by it (widenedSlopeVariance, docs/relight.md). N itself stays unit.
  float spread = 0.0f;
};

// Toksvig's spread of the normals behind a pixel-filtered normal of squared length `length2`: a
// cone of normals of per-axis variance s averages to length 1 / (1 + s), so s = (1 - |N|) / |N|.
// 0 for a unit normal (to float rounding, so a one-sample pass shades as it was rendered).
inline float normalSpread(float length2) {
  if (!(length2 > 0.0f) || !(length2 < 1.0f - 2e-6f)) return 0.0f;
  const float length = std::sqrt(length2);
  return (1.0f - length) / length;
}

struct LightSample {
  glm::vec3 L;   // unit, from the surface toward the light
  glm::vec3 Cl;  // colour arriving: intensity x colour x falloff
};

struct Response {
  glm::vec3 diffuse{0.0f};
  glm::vec3 specular{0.0f};
};

class Model {
 public:
  virtual ~Model() = default;
  virtual glm::vec3 emission(const SurfacePoint&) const { return glm::vec3(0.0f); }
  virtual glm::vec3 ambient(const SurfacePoint&, const glm::vec3& /*Ia*/) const {
    return glm::vec3(0.0f);
  }
  virtual Response illuminate(const SurfacePoint&, const LightSample&) const { return {}; }
  // illuminate() for n points, each with its own light sample, added into sum[i] where lit[i]
  // (lit: the light reaches the point, above its horizon). One virtual call for the batch; models
  // built on BatchedModel run the loop without one per point (the relight shades whole spans of
  // pixels of one material). Points not lit may hold any sample, even NaN: they are computed
  // and dropped, which costs less than a branch per point.
  virtual void illuminateBatch(const SurfacePoint* sp, const LightSample* ls, const uint8_t* lit, Response* sum,
                               size_t n) const {
    for (size_t i = 0; i < n; ++i)
      if (lit[i]) addResponse(sum[i], illuminate(sp[i], ls[i]));
  }
  // illuminate()'s diffuse alone, for a caller that reflects the light through the specular lobe
  // otherwise (the relight's area light samples, each widening the lobe by its solid angle:
  // specularFromAreas); the batch adds it into sum[i].diffuse where lit[i], as illuminateBatch.
  virtual glm::vec3 illuminateDiffuse(const SurfacePoint& s, const LightSample& l) const { return illuminate(s, l).diffuse; }
  virtual void illuminateDiffuseBatch(const SurfacePoint* sp, const LightSample* ls, const uint8_t* lit, Response* sum,
                                      size_t n) const {
    for (size_t i = 0; i < n; ++i)
      if (lit[i]) sum[i].diffuse += illuminateDiffuse(sp[i], ls[i]);
  }
  // What the point's specular lobe reflects of n small area sources, source k arriving from ls[k].L
  // with ls[k].Cl (its radiance times solidAngle[k] over pi, prism's light convention) within
  // solidAngle[k] steradians, summed. The default treats each as a point light. A lobe narrower
  // than the sources would alias, each source sampling its peak or missing it, so a model with a
  // microfacet lobe widens it by each source's angular radius (principled).
  virtual glm::vec3 specularFromAreas(const SurfacePoint& sp, const LightSample* ls, const float* solidAngle,
                                      size_t n) const;
  static void addResponse(Response& sum, const Response& r) {
    sum.diffuse += r.diffuse;
    sum.specular += r.specular;
  }
  // False for models that never look at lights (constant, ambient): the renderer then casts no
  // shadow ray and calls illuminate() for no light.
  virtual bool usesLights() const { return true; }
  // True for models that read SurfacePoint::T; callers without a tangent at hand (relighting from
  // passes) need not build one for the others.
  virtual bool usesTangent() const { return false; }
  // About how far (radians) from the mirror direction the specular lobe reaches for light it
  // reflects noticeably: what a caller clustering many small sources (the relight's bounce) must
  // resolve near that direction. pi / 2 for a lobe without a narrow peak, the default.
  virtual float specularLobeWidth() const { return 1.5707963f; }
  // About what share (0 to 1) of the light the surface at `s` sends toward s.V its specular lobe
  // carries, against its diffuse: for a caller that spends its error between the lobes (the
  // relight's bounce resolves a dim lobe's sources less finely). 1, the default: the model does not
  // say, and its lobe is taken as all of it.
  virtual float specularShare(const SurfacePoint& s) const { return 1.0f; }
  // How far (radians) from the mirror direction the directions begin that together carry less than
  // `fraction` (0 to 1) of what the specular lobe reflects: a caller may take the sources beyond it
  // coarsely (the relight's bounce, one point per cluster of them), its error a part of that share.
  // pi, the default: the model does not say, and no direction is its tail.
  virtual float specularTailAngle(float fraction) const { return 3.14159265f; }
};

// The base of a model whose illuminate() the batch should call directly (Derived is final).
template <class Derived>
class BatchedModel : public Model {
 public:
  void illuminateBatch(const SurfacePoint* sp, const LightSample* ls, const uint8_t* lit, Response* sum,
                       size_t n) const override {
    const Derived& self = static_cast<const Derived&>(*this);
    for (size_t i = 0; i < n; ++i) {
      const Response r = self.Derived::illuminate(sp[i], ls[i]);
      const Response none{};
      addResponse(sum[i], lit[i] ? r : none);
    }
  }
  void illuminateDiffuseBatch(const SurfacePoint* sp, const LightSample* ls, const uint8_t* lit, Response* sum,
                              size_t n) const override {
    const Derived& self = static_cast<const Derived&>(*this);
    for (size_t i = 0; i < n; ++i) {
      const glm::vec3 d = self.Derived::illuminateDiffuse(sp[i], ls[i]);
      sum[i].diffuse += lit[i] ? d : glm::vec3(0.0f);
    }
  }
};

// One parameter of a model, for validation, defaults and `prism models`.
struct ParamInfo {
  std::string name;
  std::string type;  // "number", "color", "vector" (a world direction) or "choice"
  nlohmann::json fallback;
  std::string doc;
  std::vector<std::string> choices = {};  // the allowed values of a "choice"
};

struct ModelInfo {
  std::string name;
  std::string summary;
  std::vector<ParamInfo> params;
  std::function<std::unique_ptr<Model>(class ModelParams&)> create;
};

// Reads a model's parameters with the defaults its ModelInfo declares, so a default is written in
// exactly one place.
class ModelParams {
 public:
  ModelParams(const ModelInfo& info, JsonReader& reader) : info_(info), reader_(reader) {}
  float number(const std::string& name);
  float nonNegative(const std::string& name);
  float positive(const std::string& name);
  float fraction(const std::string& name);  // in [0, 1]
  glm::vec3 colour(const std::string& name);
  glm::vec3 vec3(const std::string& name);
  std::string choice(const std::string& name);
  JsonReader& reader() { return reader_; }

 private:
  const ParamInfo& param(const std::string& name) const;
  const ModelInfo& info_;
  JsonReader& reader_;
};

// Every registered model, in the order `prism models` lists them.
const std::vector<ModelInfo>& models();
const ModelInfo* findModel(const std::string& name);
// Reads "model" and that model's parameters from `reader`; other keys are left for the caller.
std::unique_ptr<Model> createModel(JsonReader& reader);

}  // namespace prism::shading

#pragma once
// Relighting from N, P and albedo passes: the renderer's own lights (core/lights.h) and
// illumination models (core/shading/) applied per pixel to the surface the passes describe, so a
// relight equals a direct render of the new lights wherever the passes hold the whole truth (one
// sample per pixel, no shadows). The relight, fresnel_mix and light_mix nodes, the tests and the
// benchmark share this code; the nodes only wire it to the graph (see docs/relight.md).
#include "core/camera.h"
#include "core/image.h"
#include "core/lights.h"
#include "core/shading/fresnel.h"
#include "core/shading/model.h"
#include "core/shading/reflection.h"

#include <nlohmann/json.hpp>

#include <glm/geometric.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <initializer_list>
#include <map>
#include <memory>
#include <string>
#include <vector>

namespace prism::relight {

// Screen-space shadows for one light: march from P toward the light in world space and test
// each step against the depth of the visible surface at the pixel it projects to. An
// approximation: only what the camera sees can occlude (see docs/relight.md).
struct ScreenShadows {
  bool enabled = false;
  int steps = 32;
  float thickness = 0.5f;    // scene units an occluder is assumed to extend behind its visible surface
  float maxDistance = 0.0f;  // 0: up to the light (distant lights: the extent of the P pass)
  int grid = 1;              // marches per pixel: grid x grid over its footprint (shadow_samples = grid^2)
};

struct RelightLight {
  Light light;
  ScreenShadows shadows;
  // Where a light is one of the samples of an area light (expandAreaLights): the index among the
  // node's direct lights whose passes it adds to, and the area of the surface it stands for,
  // which widens its highlight (Model::specularFromAreas). -1 and 0 for a light of its own.
  int group = -1;
  float sampleArea = 0.0f;
  // Its place among its area light's samples, the four corners of the light first (-1 for a light
  // of its own): where all four corners reach a pixel, or none does, the rest need not march.
  int areaSample = -1;
};

// Samples a side of an area light's surface takes (kAreaSide^2 spots in all).
constexpr int kAreaSide = 4;

// The lights as the kernel shades them: each AREA light replaced by side^2 spots over its surface
// (areaSamples), each marching its own screen-space shadow once (together, a soft shadow of that
// many samples), all adding to the area light's own passes; every light numbered by its place
// among the direct lights (`group`). A drag's preview takes kPreviewAreaSide: one spot at the
// centre standing for the whole surface, one shadow march.
std::vector<RelightLight> expandAreaLights(const std::vector<RelightLight>& lights, int side = kAreaSide);
constexpr int kPreviewAreaSide = 1;

// The lights of a node's "lights" array, each read by the renderer's parseLight (the same JSON as a
// scene's lights) after the screen-space keys are taken out. `where` and `path` name the source in
// messages ("graph.json: node 'relit'", "$.lights").
std::vector<RelightLight> parseLights(const nlohmann::json& lights, const std::string& where, const std::string& path);

struct MaterialInfo {
  std::string name;
  std::shared_ptr<const shading::Model> model;
  Reflection reflection;  // Kr = 0 where the material has none
};

// One material: "model" and its parameters, read with shading::createModel. Scene keys the relight
// does not use (Cs: the albedo pass has it; texture) are accepted; `strict` rejects anything else.
MaterialInfo parseMaterial(const nlohmann::json& material, const std::string& where, const std::string& path,
                           bool strict);
// The header's "prism:materials" (a JSON array in material-id order). Throws naming `where`.
std::vector<MaterialInfo> parseHeaderMaterials(const std::string& text, const std::string& where);
// The header's "prism:materials" text of the first of `images` that has one (null entries are
// absent inputs); empty where none has.
std::string headerMaterials(std::initializer_list<const Image*> images);

struct Setup {
  std::vector<RelightLight> lights;
  // Indexed by material id; with perId false, materials[0] shades every pixel.
  std::vector<std::shared_ptr<const shading::Model>> materials;
  // Parallel to materials (or empty): a Fresnel-blended material's local shading enters the
  // beauty, and so its passes, weighted by 1 − Kr·F, as the renderer weights it.
  std::vector<Reflection> reflections;
  bool perId = false;
  Camera camera;  // width and height are the frame's (the display window's)
  // The render's pixel filter, Blackman-Harris of this width in pixels as Cycles takes it (its
  // default 1.5); 0: none, a pinhole through each pixel's centre, as prism's own renders at 1 spp.
  // A specular lobe narrower than the filter's footprint is averaged over it (docs/relight.md,
  // "Highlights narrower than a pixel").
  float pixelFilter = 0.0f;
  // The footprint's strata a side that such a highlight is averaged over (6: 36 evaluations of
  // the lobe a light sample); a drag's preview takes 3.
  int footprintStrata = 6;
  // A light marching shadow_samples over each pixel marches them only where the pixel's and its
  // eight neighbours' centre marches disagree, and an area light's samples beyond its four corners
  // march only where the corners disagree (docs/relight.md, "Screen-space shadows"); false marches
  // every one at every pixel, the reference these approximations are measured against.
  bool adaptiveShadows = true;
  // A light's screen-space shadow marched from the centre of one pixel of every n x n only: a pixel
  // between takes what the centres round it found where they are all on its surface and agree, and
  // marches for itself where not (docs/relight.md, "Shadows at a reduced resolution"). 1: every
  // pixel marches.
  int shadowFactor = 1;
};

using Planes3 = std::array<const float*, 3>;
struct FramePlanes;
using OutPlanes3 = std::array<float*, 3>;

// Planar input buffers of width x height pixels. N, P and albedo are required.
// A normal shorter than this is counted as short (--stats: short_normals): the mean of two
// halves of a pixel 28 degrees apart, a crease rather than a smooth surface's curvature across it.
inline constexpr float kShortNormal = 0.97f;

// A silhouette pixel (a normal shorter than kEdgeNormal) is split between the two surfaces its
// neighbours show with normals at least that long, where they face apart by a chord of at least
// kEdgeTurn (15 degrees) and the two explain its normal to within kEdgeResidual. Their albedos
// say each one's share where they differ by a chord of kEdgeColour.
inline constexpr float kEdgeNormal = 0.98f, kEdgeTurn = 0.26f, kEdgeResidual = 0.25f, kEdgeColour = 0.1f;

// The most Cryptomatte ranks a pixel is shaded by (the standard's largest depth writes 16).
inline constexpr size_t kMaxRanks = 16;

struct Inputs {
  int width = 0, height = 0;
  // Display coordinates of the first pixel (the data window's origin): pixel (x, y) of the planes
  // is the camera's pixel (x + x0, y + y0), so an overscan render relights as its frame does.
  int x0 = 0, y0 = 0;
  Planes3 N{}, P{}, albedo{};
  const float* id = nullptr;     // material ids (required with perId); < 0: background
  const float* depth = nullptr;  // distance along the camera axis, for screen-space shadows; else from P
  // Scales the new lighting (the beauty's A): N and P describe only the covered part of an
  // antialiased edge pixel, while the renderer's colour passes are coverage-weighted.
  const float* coverage = nullptr;
  // Materials by coverage (Cryptomatte): per rank, each pixel's material index (< 0: none) and
  // its coverage. A pixel is shaded once per rank it has, by that rank's material, weighted by
  // its coverage, and the results summed: an antialiased edge gets both materials' share.
  // Replaces `id` and `coverage`.
  struct CoverageRank {
    const float* material = nullptr;
    const float* coverage = nullptr;
  };
  std::vector<CoverageRank> ranks;
  // The frame's large planes (nodes/relight/planes.h), which hide a light on their far side from
  // screen-space shadows where the screen does not show them; null: only what the camera sees
  // occludes.
  const FramePlanes* planes = nullptr;
  // Per pixel, how deep a convex curved surface is behind what the pixel shows (convexChords in
  // nodes/relight/screen_shadows.h), for screen-space shadows; null: every surface `thickness`.
  const float* chords = nullptr;
  std::array<const float*, 4> beauty{};  // delta mode: R G B (A)
  std::vector<Planes3> remove;   // delta mode: the old lights' passes, subtracted from the beauty
};

// Planar outputs; a null pointer is a channel nobody asked for. Every pixel of a non-null plane is
// written (0 where nothing could be lit), so the buffers need no clearing.
struct Outputs {
  OutPlanes3 ambient{}, diffuse{}, specular{}, lighting{};  // lighting = ambient + diffuse + specular
  std::array<float*, 4> beauty{};
  // Per direct light, in the order of Setup::lights without the ambient ones.
  std::vector<OutPlanes3> lightDiffuse, lightSpecular;
};

struct Counts {
  size_t background = 0;  // N = P = 0, or material id < 0: nothing to light
  size_t nonFinite = 0;   // NaN or Inf in N, P, albedo, id or the beauty
  size_t unknownId = 0;   // a material id with no material
  size_t shadowed = 0;    // light samples a screen-space shadow removed, wholly or (shadow_samples) in part
  // Edge pixels with a normal but no position (Cycles keeps one sample's Position, which may
  // have missed): P from the depth and the camera, or else a neighbour's P of the same surface.
  size_t positionFromDepth = 0, positionFromNeighbour = 0;
  size_t noPosition = 0;  // neither: left unlit
  // Pixels whose covered normal is shorter than 0.97 (a pixel-filtered mix of directions, as on a
  // crease): shaded with each lobe widened by the spread (Toksvig).
  size_t shortNormals = 0;
  // Silhouette pixels whose mean normal mixes two surfaces, each shaded on its own (splitEdge).
  size_t edgesSplit = 0;
  // Light samples (per light and shading) of short-normal pixels whose new light exceeded what the
  // materials reflect of it at any normal within the pixel's spread, and were clamped to that.
  size_t bounded = 0;
  size_t footprint = 0;  // light samples whose highlight was averaged over the pixel filter
  size_t shadowGrids = 0;  // light samples marched over the pixel's footprint: a shadow's edge is near
  size_t areaShared = 0;   // area light samples that took their corners' shadow instead of marching
  size_t shadowsShared = 0;  // light samples that took the marched centres' shadow round them (shadowFactor)
  size_t unlit() const { return background + nonFinite + unknownId + noPosition; }
};

// One material's share of a pixel. No initialisers: the kernel keeps an array of them per pixel,
// and zeroing it cost 5 % of the kernel's read.
struct PixelShading {
  size_t material;
  float coverage;
};

// The shadings of pixel i: its material, or one per rank of a coverage by material (at most
// kMaxRanks). 0 where none applies; `unknown` then says whether an id had no material. `covered`
// is the ranks' summed coverage (0 without ranks), by which coverage-weighted colour passes divide.
size_t pixelShadings(const Setup& setup, const Inputs& in, size_t i, PixelShading (&out)[kMaxRanks], bool& unknown,
                     float& covered);

// A pixel's colour pass Cs for shading its covered part: a renderer's colour passes (Cycles'
// DiffCol) are filtered like the beauty, so an edge pixel's holds the covered part's colour times
// the coverage, which the coverage weights of pixelShadings would count twice.
inline glm::vec3 coveredColour(const glm::vec3& Cs, float covered) {
  return covered > 0.0f ? Cs / std::min(1.0f, covered) : Cs;
}

// Lights every pixel. threads 0: all cores. Thread-count independent (each pixel on its own).
Counts run(const Setup& setup, const Inputs& in, const Outputs& out, int threads = 0);

// The view direction of pixel i as the relight and fresnel_mix see it. The renderer's V is minus
// its camera ray; at one sample per pixel that ray is the pinhole ray through the pixel centre,
// and a lobe of exponent 100 turns the float rounding of normalize(camera − P) into 1e-4 relative
// error. So the pixel-centre ray is used wherever it passes within a pixel of P, and
// normalize(camera − P) elsewhere (another camera than the passes', a thin lens, an offset frame).
class ViewDirections {
 public:
  explicit ViewDirections(const Camera& camera);
  // (x, y): the pixel in display coordinates.
  glm::vec3 operator()(int x, int y, const glm::vec3& P) const {
    return at(f_.filmX(float(x) + 0.5f), f_.filmY(float(y) + 0.5f), P);
  }
  // The same from the pixel's film offsets (CameraFrame::filmX / filmY of its centre).
  glm::vec3 at(float sx, float sy, const glm::vec3& P) const {
    const glm::vec3 toEye = f_.position - P;
    const glm::vec3 ray = -f_.direction(sx, sy);
    const float len2 = glm::dot(toEye, toEye);
    const float d = glm::dot(ray, toEye);
    // Within a pixel of P: cos(angle) > cosPixel, compared without dividing by |toEye|.
    if (d > 0.0f && d * d > cosPixel2_ * len2) return ray;
    return len2 > 0.0f ? toEye / std::sqrt(len2) : -f_.forward;
  }
  const CameraFrame& frame() const { return f_; }

 private:
  CameraFrame f_;
  float cosPixel2_;
};

// What `model` can reflect of one light sample at any normal within the spread of a pixel's
// normals (sp.spread; docs/relight.md, "A stability bound"): the unwidened model, per part and
// channel, at the largest of sp.N, the normal of the spread's cone nearest H (where a specular lobe
// peaks) and the one nearest L (where a diffuse lobe does). A pixel's true value, the mean of its
// samples' values, cannot exceed the largest of them; the widened lobe, a smooth stand-in for that
// mean, can, where its tails reach a highlight no normal of the pixel lines up. The kernel clamps
// each short-normal pixel's light to it.
shading::Response reflectableBound(const shading::Model& model, const shading::SurfacePoint& sp,
                                   const shading::LightSample& l);

// The direct lights of a list (what has diffuse_<light> / specular_<light> passes).
std::vector<const Light*> directLights(const std::vector<RelightLight>& lights);

// Empty where `camera` puts P (planes over `data`, a data window in the camera's pixels) onto its
// own pixels to within one pixel at the median; else a warning naming the median error and the
// likely cause. A camera typed by hand with a wrong fov, fit or up otherwise runs silently.
std::string cameraMismatch(const Camera& camera, const Planes3& P, const Box& data);

}  // namespace prism::relight

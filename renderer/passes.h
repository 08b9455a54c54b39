#pragma once
// The passes a render can write, as tables: one row per fixed pass (its name, channels, what the
// plan computes for it, what a camera sample adds to its sum and how the pixel's value comes from
// the sums) and one row per kind of per-light pass. The layer list, availablePasses(),
// passChannels(), the plan, the accumulation and the writing all read these tables, so a new pass
// is a row here plus its part of the shading.
#include "renderer/integrator.h"
#include "renderer/scene.h"

#include <glm/vec2.hpp>
#include <glm/vec3.hpp>

#include <array>
#include <cstddef>
#include <string>
#include <vector>

namespace prism::renderer {

// What the plan computes for a pass; a pass's needs are these flags or'ed together.
enum Needs : unsigned {
  kNeedsNothing = 0,
  kNeedsAmbientAndEmission = 1u << 0,
  kNeedsShadowedLights = 1u << 1,    // every direct light, shadow-tested
  kNeedsUnshadowedLights = 1u << 2,  // every direct light, shadows ignored
  kNeedsReflection = 1u << 3,        // reflection rays from the materials that reflect
  kNeedsIndirect = 1u << 4,          // indirect diffuse, when the scene gathers it
  kNeedsBackground = 1u << 5,        // the background colour of samples that miss
  kNeedsAlbedo = 1u << 6,            // the surface colour after textures
  kNeedsMotion = 1u << 7,            // the camera and objects at the next and previous frames (renderer/motion.h)
};

// Where a pass sits in the file: the passes the lights shade, then the per-light passes, then the
// passes of the surface alone.
enum class Section { Shaded, Surface };

// The channels of a layer, by their names' list (channelNames()).
// Motion: u v toward the next frame, bu bv toward the previous one (renderer/motion.h).
enum class Channels { RGBA, RGB, XYZ, Z, Y, Id, Motion };
const std::vector<std::string>& channelNames(Channels channels);

// What a camera sample that hits nothing adds to a pass's sum.
enum class Miss { Nothing, Background };

// How a pixel's value of a pass comes from its sums (PixelSum); one float per channel.
enum class Resolve {
  Average,  // the pass's sum over the samples, background samples counting as 0
  Beauty,   // Average, and the coverage as alpha
  Albedo,   // the surface colours' average, background samples counting as 0
  // The data passes average the samples that hit something: a mean with the background would be
  // a point in mid-air and a normal of no surface.
  Normal,
  Position,
  Depth,     // the far plane's where no sample hits
  Zdepth,    // depth, 1 at the near plane to 0 at the far one
  Material,  // the majority of the samples' materials
  Motion,    // each way, the average motion of the samples whose motion is defined, 0 where none is
};

// What a shaded first hit adds to the pixel's sum of a pass, as the pass enters the beauty.
using ShadedShare = glm::vec3 (*)(const Shading&);

// A row of the fixed passes' table (passes.cpp), which lists them in file order within each section.
struct FixedPass {
  const char* name;
  Channels channels;
  Section section;
  unsigned needs;           // Needs
  ShadedShare shadedShare;  // null for passes not summed from the shading
  Miss miss;
  Resolve resolve;
};
// The rows of the fixed passes' table; passes.cpp checks the count against the table.
constexpr size_t kFixedPassCount = 19;

// A row of the per-light passes' table (passes.cpp): one layer per direct light, named prefix + the
// light's name, its value the light's shadowed response lobe, weighted as it enters the beauty.
struct LightGroupPass {
  const char* prefix;
  glm::vec3 shading::Response::*lobe;
};

// One layer of the output file: a fixed pass, or one light's pass of a light group.
struct Layer {
  std::string name;
  const std::vector<std::string>* channels;
  const FixedPass* fixed = nullptr;
  const LightGroupPass* group = nullptr;  // with the light's index among directLights()
  size_t light = 0;
};

// The lights that have per-light passes and shadows: every light but the ambient ones.
std::vector<const Light*> directLights(const Scene& scene);
// Every layer a full render of this scene writes, in file order.
std::vector<Layer> sceneLayers(const Scene& scene);
// The file's name of a layer's channel ("diffuse.R"; the beauty's are the image's own, "R").
std::string channelName(const Layer& layer, const std::string& channel);

// A pixel's sums over its camera samples.
struct PixelSum {
  explicit PixelSum(size_t lightCount);
  void clear();

  void addMiss(const glm::vec3& background);
  // A sample's hit point, counted for the passes of the surface.
  void addSurface(const Surface& surf, int material, float depth);
  void addMotion(const glm::vec2& uv) {
    motion += uv;
    motionHits += 1;
  }
  void addBackward(const glm::vec2& uv) {
    backward += uv;
    backwardHits += 1;
  }
  void addAlbedo(const glm::vec3& Cs) { albedo += Cs; }
  void addShading(const Shading& sh);
  float majorityMaterial() const;

  // Per fixed pass (table row) summed from the samples. An array, not a vector: the per-pixel
  // clear and the per-sample adds then need no pointer of their own.
  std::array<glm::vec3, kFixedPassCount> passes;
  std::vector<shading::Response> lightGroups;  // per direct light, filled by the integrator
  glm::vec3 albedo{0}, N{0}, P{0};
  float depth = 0;
  int hits = 0;
  // Not every hit has a motion: a point behind the next (previous) frame's camera has none.
  glm::vec2 motion{0}, backward{0};
  int motionHits = 0, backwardHits = 0;
  // The materials the samples hit, with counts, for the majority that labels the pixel.
  int materialIds[8];
  int materialCounts[8];
  int materialsSeen = 0;
};

// What a pixel's value is resolved with beside its sums.
struct ResolveContext {
  float invSpp;
  float near, far;  // the camera's clipping distances (depth of a background pixel, zdepth's range)
};

// One layer as written at every pixel of a tile: its row's resolve, the sum it averages (a fixed
// pass's or a light's lobe, in the tile's PixelSum) and its channels' planes. Found once per tile
// rather than per pixel: a call through the row per layer and pixel, the planes found from the
// layer's index and the sums in a vector cost some 14% of the renderer's instructions.
struct LayerWrite {
  Resolve resolve;
  const glm::vec3* sum = nullptr;  // the row's or the lobe's sum; only Average and Beauty read it
  float* planes[4] = {};
};
LayerWrite layerWrite(const Layer& layer, const PixelSum& sum, float* const* planes);

// Every layer's value at one pixel, from the tile's sums, into its planes.
void writePixel(const std::vector<LayerWrite>& layers, const PixelSum& sum, const ResolveContext& context,
                size_t pixel);

}  // namespace prism::renderer

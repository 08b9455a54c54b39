#pragma once
// A scene as read from its JSON file (docs/scene-format.md): camera, materials, lights, objects.
#include "core/camera.h"
#include "core/lights.h"
#include "core/shading/model.h"
#include "core/shading/reflection.h"

#include <glm/mat4x4.hpp>
#include <glm/vec2.hpp>

#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace prism {

struct Material {
  std::string name;
  std::unique_ptr<shading::Model> model;
  glm::vec3 Cs{1.0f};
  std::string texture;  // absolute path, empty for none; multiplies Cs
  Reflection reflection;
  nlohmann::json json;  // as authored (texture made absolute), for the file header
};

enum class ShapeType { Sphere, Plane, Box, Mesh };

// Triangles in world space. Normals per vertex (smooth) or empty (flat, the geometric normal).
struct TriangleMesh {
  std::vector<glm::vec3> positions;
  std::vector<glm::vec3> normals;
  std::vector<glm::vec2> uvs;
  std::vector<uint32_t> indices;  // 3 per triangle
};

struct Object {
  ShapeType type;
  std::string name;
  int material = 0;
  // Sphere: world-space centre and radius (a sphere's transform must be a similarity).
  glm::vec3 center{0.0f};
  float radius = 1.0f;
  // Sphere orientation for its uv parameterisation (and the tangent anisotropic models use).
  glm::mat3 frame{1.0f};
  TriangleMesh mesh;  // plane, box, mesh
  std::string file;   // mesh: the OBJ it came from
  // Object space to world space: the OBJ's coordinates for a mesh, the unit shape (radius 1, size
  // 1) for the others, so an animated radius or size moves the surface's points as a transform
  // does. The motion pass maps a hit back through it and forward through the next frame's.
  glm::mat4 placement{1.0f};
};

// How indirect diffuse light is estimated (docs/scene-format.md, docs/architecture.md).
enum class IndirectMethod {
  Gather,  // indirect_samples hemisphere rays at the first hit, one below it
  Path,    // one hemisphere ray per camera sample at every hit, Russian roulette past a depth
  Photon,  // a photon map: estimated at the first hit, or through a final gather
};

struct RenderSettings {
  int spp = 1;
  int reflectionDepth = 2;  // mirror bounces along a path
  int indirectSamples = 0;  // hemisphere samples at the first hit per camera sample; 0: none
  int indirectDepth = 1;    // diffuse bounces along a path
  int overscan = 0;         // pixels rendered beyond the frame on each side
  IndirectMethod indirectMethod = IndirectMethod::Gather;
  int rouletteDepth = 3;          // path: diffuse bounces before Russian roulette may end a path
  int photonCount = 200000;       // photon: photons shot, over every emitter
  float photonRadius = 0.0f;      // photon: the estimate's radius; 0: the k nearest decide it
  int photonNearest = 50;         // photon: k nearest photons (used where photon_radius is 0)
  bool photonFinalGather = true;  // photon: indirect_samples gather rays look the map up at their hits
  // Ray-traced motion blur: [open, close] in frames relative to the frame; none when absent. Each
  // camera sample is taken at its own time of the shutter (renderer/shutter.h).
  std::optional<std::pair<float, float>> shutter;
  int shutterSteps = 9;  // times the camera and objects are placed at, across the shutter
};

// Whether indirect diffuse is traced at all: gather and the photon map's final gather need
// indirect_samples > 0; a path, or the photon map looked up at the first hit, only a depth.
inline bool indirectOn(const RenderSettings& s) {
  if (s.indirectDepth <= 0) return false;
  if (s.indirectMethod == IndirectMethod::Path) return true;
  if (s.indirectMethod == IndirectMethod::Photon && !s.photonFinalGather) return true;
  return s.indirectSamples > 0;
}

// Overscan bound: a border this wide already exceeds any blur or shadow march a node reaches for,
// and it keeps every data window's pixel count far below the renderer's seed space.
constexpr int kMaxOverscan = 4096;

struct Scene {
  std::string file;
  Camera camera;
  glm::vec3 background{0.0f};
  std::vector<Material> materials;
  std::vector<Light> lights;
  nlohmann::json lightsJson;  // as authored, each with its name, for the file header
  std::vector<Object> objects;
  RenderSettings settings;
  std::vector<std::string> files;  // the OBJ and texture files it reads, absolute
  // The frame its curves were evaluated at (core/animation.h), and the shot's frames
  // (settings.frames) where the file gives them.
  int frame = 1;
  std::optional<std::pair<int, int>> frames;
  bool animated = false;  // it holds curves
  // The JSON with its curves, where it holds any: what the motion pass evaluates at frame + 1.
  std::shared_ptr<const nlohmann::json> source;
};

// Where an animated scene's camera and objects are at another time: the curves evaluated there and
// the camera and each object's placement read with the scene's own checks (meshes and textures are
// not loaded again). A value the curves take there that its field refuses is an error naming the
// field, that frame and `reader`, what asked for it ("the motion pass", "the shutter").
struct Placements {
  Camera camera;
  std::vector<glm::mat4> objects;  // Object::placement, in object order
};
Placements placementsAt(const Scene& scene, double frame, const std::string& reader);

// Throws prism::Error naming the file and the JSON path of the first problem. The curves are
// evaluated at `frame`, else at the first of settings.frames, else at frame 1.
Scene loadScene(const std::string& file, std::optional<int> frame = std::nullopt);
// Per material, its texture file ("" for none), in material order: what Textures and
// checkTextureFiles take.
std::vector<std::string> textureFiles(const Scene& scene);
Scene parseScene(const nlohmann::json& json, const std::string& file, std::optional<int> frame = std::nullopt);

}  // namespace prism
